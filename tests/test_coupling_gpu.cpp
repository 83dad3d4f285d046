// The CUDA coupling gives the CPU's numbers (label gpu): moving spheres near walls and a box, 300 steps with
// re-mapping every step; fields, forces and torques compared. The only difference between the backends is the
// order of the atomic force sums, so double agrees to round-off.
#include <algorithm>
#include <cmath>
#include <gtest/gtest.h>
#include "coupling/coupled.hpp"
#include "core/scene.hpp"
#include "sim/simulation.hpp"
#include "fluid/fluid_solver.hpp"
#include "validate/cases.hpp"

using namespace caisson;

namespace {

double max_rel(const std::vector<double>& a, const std::vector<double>& b) {
  double num = 0, den = 1e-300;
  for (size_t i = 0; i < a.size(); ++i) {
    num = std::max(num, std::abs(a[i] - b[i]));
    den = std::max(den, std::abs(b[i]));
  }
  return num / den;
}

// force: with a body force (a kernel of its own); without, D3Q27 in float is the bucket scenes' configuration (C3's:
// the GPU's coupled kernel with its compiled-in variants for Noble-Torczynski, fluid_solver_impl.hpp). remap: a remap
// distance (the incremental mapping; the box then stays where it is, so that the mappings after the first are
// incremental).
void compare(LatticeKind l, Precision p, SolidOperator op, double tol, bool force = true, double remap = 0) {
  FluidSetup s = make_box_setup(32, 24, 20, {true, false, false}, l);
  s.tau = 0.65;
  if (force) s.body_force = {3e-6, 0, -1e-6};
  else s.initial_velocity = {0.004, 0, -0.002};
  s.solid_operator = op;
  s.remap_distance = remap;
  auto cpu = FluidSolver::create(s, Backend::Cpu, p);
  auto gpu = FluidSolver::create(s, Backend::Cuda, p);
  std::vector<double> fc, fg;
  for (int k = 0; k < 300; ++k) {
    SolidSet set;
    set.add_sphere({5.0 + 0.03 * k, 12.2, 6.1}, 4.6, {0.03, 0, 0.001}, {0, 0.003, 0});
    set.add_sphere({14.0, 11.0 - 0.01 * k, 10.5}, 3.4, {0, -0.01, 0}, {0.002, 0, 0.001});
    set.add_sphere({30.5, 5.0, 4.0}, 3.0);  // crosses the periodic x boundary, touches the second sphere's cells
    SolidBox b;
    b.lo[0] = 20.2; b.hi[0] = 24.7; b.lo[1] = 0; b.hi[1] = 24; b.lo[2] = 12.4 - (remap > 0 ? 0 : 0.002 * k);
    b.hi[2] = 21;
    b.v[2] = remap > 0 ? 0 : -0.002;
    set.boxes.push_back(b);
    cpu->set_solids(set);
    gpu->set_solids(set);
    cpu->step();
    gpu->step();
  }
  const SolidForces a = gpu->solid_forces(), b = cpu->solid_forces();
  for (size_t k = 0; k < a.force.size(); ++k)
    for (int c = 0; c < 3; ++c) {
      fg.push_back(a.force[k][c]), fc.push_back(b.force[k][c]);
      if (k < 3) fg.push_back(a.torque[k][c]), fc.push_back(b.torque[k][c]);
    }
  const MacroFields mg = gpu->macroscopic(), mc = cpu->macroscopic();
  const double du = std::max({max_rel(mg.ux, mc.ux), max_rel(mg.uy, mc.uy), max_rel(mg.uz, mc.uz)});
  const double dF = max_rel(fg, fc);
  std::printf("  %s %s op %d%s: max rel diff velocity %.3e, forces/torques %.3e\n", to_string(l).c_str(),
              to_string(p).c_str(), int(op), force ? "" : " no force", du, dF);
  EXPECT_LT(du, tol);
  EXPECT_LT(dF, tol);
  EXPECT_EQ(gpu->mapping_stats().covered_cells, cpu->mapping_stats().covered_cells);
  const MappingWork wg = gpu->mapping_work(), wc = cpu->mapping_work();
  EXPECT_EQ(wg.spheres, wc.spheres);
  EXPECT_EQ(wg.full, wc.full);
  if (remap > 0) {  // the incremental mappings: the same cells, ids and fractions (to the float's rounding)
    std::printf("  remap distance %.3g: %lld spheres mapped in %lld mappings (%lld full)\n", remap, wg.spheres,
                wg.mappings, wg.full);
    EXPECT_EQ(wg.full, 1);
    EXPECT_LT(wg.spheres, 3 * 300 * 3 / 4);
    const MappedCells mg = gpu->mapped_cells(), mc = cpu->mapped_cells();
    ASSERT_EQ(mg.n, mc.n);
    long long slots = 0;
    for (index_t i = 0; i < mg.n; ++i) {
      const int n = std::min<int>(mg.count[size_t(i)], kCellSolidSlots);
      ASSERT_EQ(n, std::min<int>(mc.count[size_t(i)], kCellSolidSlots)) << "cell " << i;
      std::vector<std::pair<int, float>> a, b;
      for (int k = 0; k < n; ++k) {
        a.push_back({mg.id[size_t(k * mg.n + i)], mg.eps[size_t(k * mg.n + i)]});
        b.push_back({mc.id[size_t(k * mc.n + i)], mc.eps[size_t(k * mc.n + i)]});
      }
      std::sort(a.begin(), a.end()), std::sort(b.begin(), b.end());
      for (int k = 0; k < n; ++k) {
        ASSERT_EQ(a[size_t(k)].first, b[size_t(k)].first) << "cell " << i;
        EXPECT_NEAR(a[size_t(k)].second, b[size_t(k)].second, 1e-6) << "cell " << i;
      }
      slots += n;
    }
    EXPECT_GT(slots, 1000);
  }
}

}  // namespace

TEST(CouplingGpu, MatchesCpuDouble) {
  compare(LatticeKind::D3Q27, Precision::Double, SolidOperator::Superposition, 1e-10);
  compare(LatticeKind::D3Q19, Precision::Double, SolidOperator::NobleTorczynski, 1e-10);
}
// The bucket scenes' configuration: the GPU's defaults for it (the free tiles in the coupled kernel's launch, the
// first slot early, the registers capped), and another operator of the same configuration (no variants).
TEST(CouplingGpu, MatchesCpuFloatBucketConfiguration) {
  compare(LatticeKind::D3Q27, Precision::Float, SolidOperator::NobleTorczynski, 1e-4, false);
  compare(LatticeKind::D3Q27, Precision::Float, SolidOperator::Superposition, 1e-4, false);
}
// The same with half storage (C3's precision mode; no gpu test had compared the coupled step in half with the CPU):
// both backends round each stored population stochastically with the same bits, so they differ only where float
// round-off moves a value across a rounding boundary (one binary16 unit, 4.9e-4 relative, in a few populations a
// step). The tolerance, ten such units, is not yet checked against a run (docs/VALIDATION.md, session 16).
TEST(CouplingGpu, MatchesCpuHalfBucketConfiguration) {
  compare(LatticeKind::D3Q27, Precision::Half, SolidOperator::NobleTorczynski, 5e-3, false);
}
// The incremental mapping (a remap distance of 0.05 cells: the spheres moving 0.03 and 0.01 cells a step are mapped
// again every second and fifth step, the third not at all) in the bucket scenes' configuration, and in double.
TEST(CouplingGpu, IncrementalMappingMatchesCpu) {
  compare(LatticeKind::D3Q27, Precision::Float, SolidOperator::NobleTorczynski, 1e-4, false, 0.05);
  compare(LatticeKind::D3Q27, Precision::Double, SolidOperator::NobleTorczynski, 1e-10, true, 0.05);
}
TEST(CouplingGpu, MatchesCpuFloat) {
  compare(LatticeKind::D3Q27, Precision::Float, SolidOperator::Superposition, 1e-4);
}

// The coupled step with the DEM on the device: one settling sphere, CPU and CUDA trajectories agree.
TEST(CouplingGpu, SettlingSphereMatchesCpu) {
  ValidateOptions o;
  o.quick = true;
  o.knobs["time_s"] = 0.3;
  o.backend = Backend::Cpu;
  const ValidationResult c = validate_settling_sphere(o);
  o.backend = Backend::Cuda;
  const ValidationResult g = validate_settling_sphere(o);
  const double vc = c.metrics.at("E1_max_velocity_m_s"), vg = g.metrics.at("E1_max_velocity_m_s");
  std::printf("  settling sphere, 0.3 s: max velocity cpu %.9g, cuda %.9g\n", vc, vg);
  EXPECT_NEAR(vg / vc, 1.0, 1e-9);
}

// The bucket application on the device: the small bucket scene (its settled bed of grains, the fixed wall, the
// suction, the dP probes) stepped on the CPU and with CUDA in double; the monitors agree. The backends differ only in
// the order of atomic sums (the coupling's force reduction, the DEM's contact sums), so the trajectories agree to
// round-off that grows slowly over the 100 steps compared.
TEST(CouplingGpu, BucketSceneMonitorsMatchCpu) {
  const Scene sc = load_scene(std::string(CAISSON_SOURCE_DIR) + "/data/scenes/bucket_small.toml");
  Simulation cpu(sc, Backend::Cpu, Precision::Double), gpu(sc, Backend::Cuda, Precision::Double);
  ASSERT_GT(cpu.grains()->size(), 300u);
  cpu.run(100);
  gpu.run(100);
  const MonitorRow a = cpu.monitors(), b = gpu.monitors();
  auto rel = [](double x, double y) { return std::abs(x - y) / std::max(std::abs(x), 1e-300); };
  std::printf("  bucket_small, 100 steps: dP cpu %.12g cuda %.12g Pa; mean particle speed %.9g / %.9g m/s; "
              "outflow %.9g / %.9g m^3/s; wall fluid force %.9g / %.9g N\n", a.dP_Pa, b.dP_Pa,
              a.mean_particle_speed_m_s, b.mean_particle_speed_m_s, a.outflow_m3_s, b.outflow_m3_s,
              a.wall_fluid_force_N, b.wall_fluid_force_N);
  EXPECT_LT(rel(a.dP_Pa, b.dP_Pa), 1e-8);
  EXPECT_LT(rel(a.outflow_m3_s, b.outflow_m3_s), 1e-8);
  EXPECT_LT(rel(a.wall_fluid_force_N, b.wall_fluid_force_N), 1e-8);
  EXPECT_LT(rel(a.mean_particle_speed_m_s, b.mean_particle_speed_m_s), 1e-6);
  EXPECT_LT(rel(a.mean_contact_force_N, b.mean_contact_force_N), 1e-6);
}

// Issue 5's oracle at two resolutions that resolve the loose band along the wall: the bucket's dP at low suction within
// 15% of the Darcy solution with the bed's own permeability field, dP linear in the suction and the mass balanced
// (the fixed bed that gives the permeability settles and runs on the CPU, so the oracle is the same on every run).
class BucketDarcyGpu : public ::testing::TestWithParam<double> {};
TEST_P(BucketDarcyGpu, AgreesWithTheFieldOracle) {
  ValidateOptions o;
  o.backend = Backend::Cuda;
  o.precision = Precision::Double;
  o.knobs["diameter_cells"] = GetParam();
  const ValidationResult r = find_validation_case("bucket-darcy")->run(o);
  std::printf("  %.1f cells: dP %.6g Pa, Darcy %.6g Pa, rel error %.4g; linearity %.3g, mass balance %.3g\n", GetParam(),
              r.metrics.at("dP_Pa_u1"), r.reference.at("dP_darcy_Pa"), r.rel_error, r.metrics.at("linearity"),
              r.metrics.at("mass_balance"));
  EXPECT_LE(r.rel_error, 0.15);
  EXPECT_LE(r.metrics.at("linearity"), 0.05);
  EXPECT_LE(r.metrics.at("mass_balance"), 1e-3);
  EXPECT_TRUE(r.passed);
}
INSTANTIATE_TEST_SUITE_P(Resolutions, BucketDarcyGpu, ::testing::Values(4.4, 6.6));
