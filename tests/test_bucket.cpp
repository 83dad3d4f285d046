// The suction-bucket application (issue 5): scenes C1-C5, the free wall, and the quasi-static Darcy oracle.
#include <gtest/gtest.h>
#include <cmath>
#include <cstdio>
#include <string>
#include <fmt/format.h>
#include "core/error.hpp"
#include "core/scene.hpp"
#include "grains/bed.hpp"
#include "sim/simulation.hpp"
#include "validate/cases.hpp"

using namespace caisson;

namespace {
const std::string kScenes = std::string(CAISSON_SOURCE_DIR) + "/data/scenes/";

// The geometry of data/scenes/bucket_small.toml without its grains, the wall free (no suction: the top left is the
// only open face).
Scene free_wall_scene(double force_N, double mass_kg) {
  return parse_scene(fmt::format(
      "[scene]\nname = \"free_wall\"\n[domain]\nsize_m = [0.036, 0.012, 0.06]\nperiodic = [false, true, false]\n"
      "[resolution]\ndx_m = 1.5e-3\nreference_dx_m = 1.5e-4\nreference_dt_s = 1.0e-5\ntime_scaling = \"acoustic\"\n"
      "[fluid]\ndensity_kg_m3 = 1179.0\nkinematic_viscosity_m2_s = 2.12e-5\n"
      "[wall]\nmin_m = [0.015, 0.0, 0.012]\nmax_m = [0.021, 0.012, 0.06]\nmode = \"free\"\nforce_N = {}\nmass_kg = {}\n"
      "[[boundary]]\nface = \"z+\"\ntype = \"pressure\"\nfrom_m = [0.0, 0.0, 0.06]\nto_m = [0.015, 0.012, 0.06]\n"
      "[run]\nsteps = 1\n", force_N, mass_kg), "<free_wall>");
}
}  // namespace

// Every case of CASES.md is a scene with the paper's values; the resolution key derives the rest.
TEST(BucketScenes, CasesCarryThePapersValues) {
  struct Case { const char* name; double q_l_min, u_m_s; bool free; double force_N; };
  const Case cases[] = {{"c1", 1.4, 1.87e-3, false, 0}, {"c2", 2.8, 3.74e-3, false, 0}, {"c3", 4.2, 5.61e-3, false, 0},
                        {"c4", 1.6, 2.14e-3, true, 0.223}, {"c5", 3.1, 4.14e-3, true, 0.315},
                        {"c5_pushed", 3.1, 4.14e-3, true, 0.315}};
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const Scene s = load_scene(kScenes + c.name + ".toml");
    EXPECT_EQ(s.lattice.nx, 740);
    EXPECT_EQ(s.lattice.ny, 140);
    EXPECT_EQ(s.lattice.nz, 870);
    EXPECT_NEAR(s.lattice.dx_m, 1.5e-4, 1e-12);
    EXPECT_NEAR(s.lattice.dt_s, 1e-5, 1e-15);
    EXPECT_NEAR(s.suction.velocity_m_s, c.u_m_s, 0.005 * c.u_m_s);  // CASES.md gives 3 digits
    EXPECT_NEAR(s.suction.flow_rate_from_velocity(s.suction.velocity_m_s), c.q_l_min, 1e-9);
    EXPECT_EQ(s.wall.free, c.free);
    if (c.free) EXPECT_DOUBLE_EQ(s.wall.force_N, c.force_N);
    EXPECT_NEAR(s.wall.min_m.z, 0.0795, 1e-12);  // tip 20 mm below the bed surface near 0.0995
    EXPECT_EQ(s.particles.dem.substeps, 1);      // T_C = 88 dt
    EXPECT_NEAR(s.particles.dem.collision_time_s / s.lattice.dt_s, 88, 1e-9);
    EXPECT_NEAR(s.total_steps(), 1.5e6, 1);
  }
  // One key sets the resolution: at 2.2 cells per D_max, dx is ten times the paper's and (acoustic scaling) so is
  // dt; the DEM keeps T_C and sub-steps twice per fluid step.
  const Scene coarse = load_scene(kScenes + "c1.toml", {"resolution.particle_diameter_cells=2.2"});
  EXPECT_EQ(coarse.lattice.nx, 74);
  EXPECT_EQ(coarse.lattice.ny, 14);
  EXPECT_NEAR(coarse.lattice.dt_s, 1e-4, 1e-15);
  EXPECT_EQ(coarse.particles.dem.substeps, 2);
  EXPECT_NEAR(coarse.lattice.pressure_scale(), load_scene(kScenes + "c1.toml").lattice.pressure_scale(), 1e-6);
  // A resolution whose cells do not tile the periodic depth is refused with the reason.
  try {
    load_scene(kScenes + "c1.toml", {"resolution.particle_diameter_cells=3"});
    FAIL() << "accepted a resolution that does not tile the periodic depth";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("whole number of cells"), std::string::npos) << e.what();
  }
}

// With no grains the free wall accelerates under its force against the fluid alone: every step adds
// (F + F_fluid) dt / m to its velocity, the fluid force opposes the motion, and at the start (fluid at rest) the
// acceleration is F / m.
TEST(FreeWall, AcceleratesAsForceOverMassAgainstTheFluid) {
  const double F = 0.02, m = 0.02;  // 1 m/s^2 downward
  const Scene sc = free_wall_scene(F, m);
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  ASSERT_NE(sim.grains(), nullptr);
  EXPECT_EQ(sim.grains()->size(), 0u);
  const double dt = sc.lattice.dt_s, z0 = sim.wall().lo.z;
  sim.step();
  EXPECT_NEAR(sim.wall().velocity_m_s, -F / m * dt, 1e-12 * F / m * dt);  // the fluid was at rest
  double v = sim.wall().velocity_m_s;
  double expect_v = v, expect_z = z0 + 0.5 * v * dt;  // half-step position of the first step
  expect_z = sim.wall().lo.z;
  double fluid_max = 0;
  const int n = 400;
  for (int k = 1; k < n; ++k) {
    sim.step();
    const Simulation::WallNow w = sim.wall();
    expect_v += (-F + w.fluid_force_N) / m * dt;
    fluid_max = std::max(fluid_max, w.fluid_force_N);
    v = w.velocity_m_s;
  }
  const double t = n * dt;
  EXPECT_NEAR(v, expect_v, 1e-9 * std::abs(expect_v));
  EXPECT_LT(v, 0.0);
  EXPECT_GT(fluid_max, 0.0);                  // the fluid pushes back (upward) on the descending wall
  EXPECT_GT(v, -F / m * t);                   // so it falls slower than F / m alone ...
  EXPECT_LT(v, -0.5 * F / m * t);             // ... but the fluid only resists, it does not hold it
  EXPECT_LT(sim.wall().lo.z, expect_z);
  std::printf("free wall after %.3g s: v = %.6g m/s, F t / m = %.6g m/s, fluid force up to %.4g N of %.4g N\n", t, v,
              -F / m * t, fluid_max, F);
}

// The free wall's force is steerable (wall.force_N, applied at a step boundary): from the step after the change the
// wall accelerates under the new force; a scene without a free wall refuses the key.
TEST(FreeWall, SteeredForceTakesEffectAtTheNextStep) {
  const double F = 0.02, m = 0.02;
  const Scene sc = free_wall_scene(F, m);
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  const double dt = sc.lattice.dt_s;
  sim.run(20);
  double v0 = sim.wall().velocity_m_s;
  sim.step();
  const double a_before = (sim.wall().velocity_m_s - v0) / dt;
  EXPECT_NEAR(a_before, (-F + sim.wall().fluid_force_N) / m, 1e-9 * F / m);
  sim.apply_setting("wall.force_N", 3 * F);
  v0 = sim.wall().velocity_m_s;
  sim.step();
  const double a_after = (sim.wall().velocity_m_s - v0) / dt;
  EXPECT_NEAR(a_after, (-3 * F + sim.wall().fluid_force_N) / m, 1e-9 * F / m);
  EXPECT_LT(a_after, 2.5 * a_before);  // (both downward: the steered force is three times the scene's)
  std::printf("free wall acceleration %.6g m/s^2 before, %.6g m/s^2 after steering F from %.3g to %.3g N\n", a_before,
              a_after, F, 3 * F);
  Simulation fixed(load_scene(kScenes + "bucket_fluid.toml"), Backend::Cpu, Precision::Double);
  try {
    fixed.apply_setting("wall.force_N", 1.0);
    FAIL() << "a scene without a free wall took wall.force_N";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no free wall"), std::string::npos) << e.what();
  }
}

// With grains and no force the wall stays where it was placed: the bed holds it (0.15 s, 1% of a diameter).
TEST(FreeWall, StaysPutOnTheGrainsWithoutForce) {
  const Scene sc = load_scene(kScenes + "bucket_small.toml", {"wall.mode=free", "wall.force_N=0.0",
                                                               "suction.velocity_m_s=0.0", "run.time_s=0.15"});
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  ASSERT_GT(sim.grains()->size(), 300u);
  const double z0 = sim.wall().lo.z;
  double worst = 0;
  while (sim.step_count() < sc.total_steps()) {
    sim.run(50);
    worst = std::max(worst, std::abs(sim.wall().lo.z - z0));
  }
  std::printf("free wall without force on %zu grains: largest displacement %.3g m (%.3g D) over %.2g s\n",
              sim.grains()->size(), worst, worst / 3e-3, sim.time_s());
  EXPECT_LT(worst, 0.01 * 3e-3);
}

// The quasi-static oracle: fixed grains at low suction against Darcy with the bed's permeability field (the bed's
// own porosity per cell, Kozeny-Carman from the fixed-bed permeability at the same dx, tau and coupling) (15%), dP
// linear in the suction (5%), inflow = outflow once steady (1e-3). At 2.2 cells per D_max here (the 4.4-cell run
// is `caisson validate bucket-darcy --knob diameter_cells=4.4`, docs/VALIDATION.md).
// At 2.2 cells per grain the loose band next to the wall (porosity 0.65 within half a diameter) is one lattice cell
// wide and the coupled bed cannot carry its permeability: the Darcy oracle with the bed's permeability field is met at
// 4.4 and 6.6 cells (test_coupling_gpu: BucketDarcyGpu), not here (docs/VALIDATION.md). CI checks the rest of the case
// on the coarse grid: dP linear in the suction velocity and the mass balance, and that the oracle was computed.
TEST(BucketDarcy, CoarseLinearAndBalanced) {
  ValidateOptions o;
  o.quick = true;
  o.knobs["diameter_cells"] = 2.2;
  const ValidationResult r = find_validation_case("bucket-darcy")->run(o);
  for (auto& [k, v] : r.metrics) std::printf("  %s = %.6g\n", k.c_str(), v);
  for (auto& [k, v] : r.reference) std::printf("  %s = %.6g\n", k.c_str(), v);
  std::printf("  dP Darcy = %.6g Pa, rel error %.4g (the 15%% check is made at 4.4 and 6.6 cells)\n",
              r.reference.at("dP_darcy_Pa"), r.rel_error);
  EXPECT_GT(r.reference.at("dP_darcy_Pa"), 0.0);
  EXPECT_LE(r.metrics.at("linearity"), 0.05);
  EXPECT_LE(r.metrics.at("mass_balance"), 1e-3);
}

// C5*: the wall pushed into a settled bed from above instead of cut out: no sphere is deleted, none overlaps the wall
// at its final place by more than the bed's tolerance, and the grains it displaced raise the bed beside it.
TEST(PushedWall, DisplacesTheGrainsInsteadOfDeletingThem) {
  const Scene placed = load_scene(kScenes + "bed_small.toml");
  const Scene pushed = load_scene(kScenes + "bed_small.toml", {"bed.push_wall=true"});
  BedReport rp, rq;
  const Spheres a = generate_bed(placed, Backend::Cpu, rp);
  const Spheres b = generate_bed(pushed, Backend::Cpu, rq);
  EXPECT_GT(rp.removed_at_wall, 0);
  EXPECT_EQ(rq.removed_at_wall, 0);
  EXPECT_EQ(b.size(), size_t(placed.particles.count));
  EXPECT_TRUE(rq.second.settled);
  const ObstacleBox w = pushed.solid_boxes().back();
  double worst = 0;
  for (size_t i = 0; i < b.size(); ++i) {
    Vec3 q;
    for (int k = 0; k < 3; ++k) q[k] = std::min(std::max(b.position[i][k], w.min_m[k]), w.max_m[k]);
    worst = std::max(worst, (b.radius[i] - length(q - b.position[i])) / (2 * b.radius[i]));
  }
  std::printf("pushed wall: %zu spheres kept (placed: %zu), largest overlap with the wall %.3g D, bed height %.4g m "
              "(placed: %.4g m)\n", b.size(), a.size(), worst, rq.bed_height, rp.bed_height);
  EXPECT_LT(worst, pushed.particles.bed.overlap_tolerance);
  EXPECT_GT(rq.bed_height, rp.bed_height);
}
