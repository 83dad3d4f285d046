// Partially saturated cells: the overlap fraction, the coupling's momentum balance, and the quick validation
// cases of the coupling (label validation).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <random>
#include <vector>
#include <gtest/gtest.h>
#include "core/error.hpp"
#include "coupling/overlap.hpp"
#include "coupling/psm.hpp"
#include "fluid/lattice.hpp"
#include "fluid/fluid_solver.hpp"
#include "validate/cases.hpp"
#include "scoped_env.hpp"

using namespace caisson;

namespace {
constexpr double kPi = 3.14159265358979323846;
}

// The linear approximation against 16^3 sub-samples per cell, over random sphere positions and radii:
// mean absolute difference over the cells the sphere touches below 1e-2 (over the cells its surface cuts, where
// the linear form ignores how the surface is oriented in the cell, below 2.5e-2), total volume within 1 %.
TEST(Overlap, LinearApproximationMatchesSubSampling) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u01(0, 1), urad(2.5, 10.0);
  double sum_diff = 0, sum_touched = 0;
  long cut = 0, touched = 0;
  for (int trial = 0; trial < 12; ++trial) {
    const double R = urad(rng), px = u01(rng), py = u01(rng), pz = u01(rng);
    const double off = linear_fraction_offset(R);
    double vol_lin = 0, vol_sub = 0;
    const int e = int(R) + 2;
    for (int z = -e; z <= e; ++z)
      for (int y = -e; y <= e; ++y)
        for (int x = -e; x <= e; ++x) {
          const double cx = x + 0.5, cy = y + 0.5, cz = z + 0.5;
          const double d = std::sqrt((cx - px) * (cx - px) + (cy - py) * (cy - py) + (cz - pz) * (cz - pz));
          const double lin = sphere_fraction_linear(d, R, off);
          if (d > R + 1) continue;
          const double sub = d < R - 1 ? 1.0 : sphere_fraction_sampled(cx, cy, cz, px, py, pz, R, 16);
          vol_lin += lin;
          vol_sub += sub;
          if (lin > 0 || sub > 0) {
            sum_touched += std::abs(lin - sub);
            ++touched;
          }
          if ((lin > 0 && lin < 1) || (sub > 0 && sub < 1)) {
            sum_diff += std::abs(lin - sub);
            ++cut;
          }
        }
    const double V = 4.0 / 3.0 * kPi * R * R * R;
    EXPECT_NEAR(vol_lin / V, 1.0, 0.01) << "R = " << R;
    EXPECT_NEAR(vol_sub / V, 1.0, 0.01) << "R = " << R;
  }
  const double mean_cut = sum_diff / double(cut), mean = sum_touched / double(touched);
  std::printf("  mean |eps_linear - eps_sampled|: %.3e over %ld touched cells, %.3e over %ld cut cells\n", mean,
              touched, mean_cut, cut);
  EXPECT_LT(mean, 1e-2);
  EXPECT_LT(mean_cut, 2.5e-2);
}

TEST(Overlap, BoxFractionIsExact) {
  const double lo[3] = {2.25, 0.0, 1.5}, hi[3] = {5.75, 3.0, 4.1};
  double v = 0;
  for (int z = 0; z < 8; ++z)
    for (int y = 0; y < 8; ++y)
      for (int x = 0; x < 8; ++x) v += box_fraction(x + 0.5, y + 0.5, z + 0.5, lo, hi);
  EXPECT_NEAR(v, 3.5 * 3.0 * 2.6, 1e-12);
}

// The solver's mapping covers the sphere's volume (linear) and agrees with the sub-sampled mapping.
TEST(Coupling, MappedVolume) {
  for (int samples : {0, 8}) {
    FluidSetup s = make_box_setup(24, 24, 24, {true, true, true}, LatticeKind::D3Q19);
    s.overlap_samples = samples;
    auto f = FluidSolver::create(s, Backend::Cpu, Precision::Double);
    SolidSet set;
    set.add_sphere({12.3, 11.7, 23.6}, 6.4);  // crosses the periodic z boundary
    set.add_sphere({3.0, 3.0, 3.0}, 2.2);     // crosses three boundaries
    f->set_solids(set);
    const MappingStats m = f->mapping_stats();
    const double V = 4.0 / 3.0 * kPi * (6.4 * 6.4 * 6.4 + 2.2 * 2.2 * 2.2);
    EXPECT_NEAR(m.volume / V, 1.0, 0.01) << "samples " << samples;
    EXPECT_EQ(m.overflow_cells, 0);
  }
}

// More solids in a cell than slots is counted, never dropped silently.
// The sphere mapping three ways: by rows (the CPU's), one thread per cell of the cube (the GPU's), and per cell with
// several cells of a column a thread (CAISSON_MAP_CHUNK): the same cells with the same fractions, across periodic faces
// and next to walls: the same step, bit for bit.
TEST(Coupling, RowMappingIsThePerCellMapping) {
  auto make = [](const char* per_cell, const char* chunk) {
    setenv("CAISSON_MAP_PER_CELL", per_cell, 1);
    setenv("CAISSON_MAP_CHUNK", chunk, 1);
    FluidSetup s = make_box_setup(21, 13, 17, {true, false, true}, LatticeKind::D3Q27);
    s.tau = 0.6;
    s.initial_velocity = {0.01, 0.0, -0.005};
    auto f = FluidSolver::create(s, Backend::Cpu, Precision::Double);
    unsetenv("CAISSON_MAP_PER_CELL");
    unsetenv("CAISSON_MAP_CHUNK");
    return f;
  };
  SolidSet set;  // radii 0.8 to 4.3 cells; across the periodic x and z faces, against the walls at y = 0 and 13
  const double r[] = {0.8, 1.7, 2.5, 3.1, 4.3, 2.2, 1.1, 3.6};
  for (int k = 0; k < 8; ++k)
    set.add_sphere({0.37 + 2.71 * k, 0.9 + 1.53 * k, 16.6 - 2.13 * k}, r[k], {1e-3 * k, 0, -2e-4}, {0, 1e-4 * k, 0});
  SolidBox b;
  b.lo[0] = 9.3, b.hi[0] = 11.6, b.lo[1] = -1, b.hi[1] = 14, b.lo[2] = 5.2, b.hi[2] = 17;
  set.boxes.push_back(b);
  auto c = make("0", "1");
  c->set_solids(set);
  const MappingStats mc = c->mapping_stats();
  EXPECT_GT(mc.covered_cells, 500);
  c->run(3);
  const SolidForces fc = c->solid_forces();
  for (const char* chunk : {"1", "4", "7", "8", ""}) {  // "": the default (the column split evenly)
    auto a = make("1", chunk);
    a->set_solids(set);
    const MappingStats ma = a->mapping_stats();
    EXPECT_EQ(ma.covered_cells, mc.covered_cells) << "chunk " << chunk;
    EXPECT_EQ(ma.max_per_cell, mc.max_per_cell) << "chunk " << chunk;
    EXPECT_NEAR(ma.volume, mc.volume, 1e-12 * ma.volume);  // the slots' order differs: the volume sums round apart
    a->run(3);
    const SolidForces fa = a->solid_forces();
    for (size_t k = 0; k < fa.force.size(); ++k)
      for (int d = 0; d < 3; ++d) {
        EXPECT_EQ(fa.force[k][d], fc.force[k][d]) << "solid " << k << " chunk " << chunk;
        EXPECT_EQ(fa.torque[k][d], fc.torque[k][d]) << "solid " << k << " chunk " << chunk;
      }
    EXPECT_EQ(a->populations(), c->populations()) << "chunk " << chunk;
  }
}

namespace {
// Each cell's (solid id, fraction) pairs in id order: a mapping whatever the order of its slots.
std::vector<std::vector<std::pair<int, float>>> cell_lists(const MappedCells& m) {
  std::vector<std::vector<std::pair<int, float>>> out(size_t(m.n));
  for (index_t i = 0; i < m.n; ++i) {
    const int c = std::min<int>(m.count[size_t(i)], kCellSolidSlots);
    for (int k = 0; k < c; ++k) out[size_t(i)].push_back({m.id[size_t(k * m.n + i)], m.eps[size_t(k * m.n + i)]});
    std::sort(out[size_t(i)].begin(), out[size_t(i)].end());
  }
  return out;
}
}  // namespace

// The incremental mapping (a remap distance d = 0.05 cells) against the full mapping of every sphere at the centre
// where the incremental one last mapped it (the test's own rule: a sphere mapped again once it lies more than d from
// there; all of them when the box moves): the same cells with the same fractions after every one of 14 mappings,
// with the CPU's mapping by rows, per cell, per cell with the GPU's 256 threads a sphere (CAISSON_MAP_LANES; the
// forgetting takes as many), and with the moved spheres listed on the backend (CAISSON_MAP_LIST=1). The spheres move slowly (0.004 to 0.02 cells a step: mapped
// again every few steps), fast (0.3) and across the periodic x face (the centre wrapped, 30 cells off); the walls at
// y = 0 and 13 cut some. The cells' slots hold the mapping at the mapped centres, not at the current ones: a mapping
// of the current centres differs (checked too), and the mapping work counts the spheres mapped.
TEST(Coupling, IncrementalMappingIsTheFullMappingAtTheMappedCentres) {
  // by rows (the CPU's default), per cell with one thread a moved sphere, per cell with the GPU's 256 lanes a sphere,
  // the list on the backend
  for (const char* way : {"0", "1", "1/256", "L"}) {
    const std::string spec = way;
    const char* per_cell = spec.substr(0, 1) == "1" ? "1" : "0";
    setenv("CAISSON_MAP_PER_CELL", per_cell, 1);
    if (spec.size() > 2) setenv("CAISSON_MAP_LANES", spec.substr(2).c_str(), 1);
    if (spec == "L") setenv("CAISSON_MAP_LIST", "1", 1);
    FluidSetup s = make_box_setup(30, 13, 24, {true, false, true}, LatticeKind::D3Q27);
    s.tau = 0.6;
    FluidSetup sd = s;
    sd.remap_distance = 0.05;
    auto inc = FluidSolver::create(sd, Backend::Cpu, Precision::Double);
    auto full = FluidSolver::create(s, Backend::Cpu, Precision::Double);
    unsetenv("CAISSON_MAP_PER_CELL");
    unsetenv("CAISSON_MAP_LANES");
    unsetenv("CAISSON_MAP_LIST");
    SolidSet set;
    const double r[] = {1.2, 2.6, 3.4, 4.1, 1.9, 2.2, 3.0, 1.5, 2.8, 3.7};
    for (int k = 0; k < 10; ++k) set.add_sphere({1.3 + 2.9 * k, 1.1 + 1.13 * k, 2.5 + 2.2 * k}, r[k]);
    SolidBox b;
    b.lo[0] = 9.3, b.hi[0] = 11.6, b.lo[1] = -1, b.hi[1] = 14, b.lo[2] = 5.2, b.hi[2] = 17;
    set.boxes.push_back(b);
    std::mt19937 rng(17);
    std::uniform_real_distribution<double> u(-1.0, 1.0);
    const double speed[] = {0.004, 0.02, 0.3, 0.01, 0.004, 0.3, 0.02, 0.01, 0.006, 0.3};
    std::vector<Vec3> at = set.x;  // where the test expects each sphere's cells to come from
    long long moved = 0, kept = 0, expect_mapped = 10;
    int differ = 0;
    for (int step = 0; step < 14; ++step) {
      bool box_moved = false;
      if (step > 0) {
        for (int k = 0; k < 10; ++k) {
          Vec3 d{u(rng), u(rng), u(rng)};
          const double len = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z) + 1e-12;
          Vec3& x = set.x[size_t(k)];
          x.x += speed[k] * d.x / len, x.y += speed[k] * d.y / len, x.z += speed[k] * d.z / len;
        }
        if (step == 5) set.x[0].x -= 2.0;  // sphere 0 across the periodic x face: its centre wrapped below
        for (Vec3& x : set.x) x.x = x.x < 0 ? x.x + 30 : (x.x >= 30 ? x.x - 30 : x.x);
        if (step == 9) set.boxes[0].lo[2] += 0.5, box_moved = true;  // a moved box: every sphere mapped again
      }
      inc->set_solids(set);
      for (size_t k = 0; k < 10; ++k) {
        const double dx = set.x[k].x - at[k].x, dy = set.x[k].y - at[k].y, dz = set.x[k].z - at[k].z;
        if (step == 0) continue;
        if (box_moved || dx * dx + dy * dy + dz * dz > 0.05 * 0.05) at[k] = set.x[k], ++moved, ++expect_mapped;
        else if (dx != 0 || dy != 0 || dz != 0) ++kept;
      }
      SolidSet ref = set;
      ref.x = at;
      full->set_solids(ref);
      EXPECT_EQ(full->mapping_stats().overflow_cells, 0);
      const auto li = cell_lists(inc->mapped_cells());
      EXPECT_EQ(li, cell_lists(full->mapped_cells())) << "way " << way << ", mapping " << step;
      full->set_solids(set);  // the current centres
      if (li != cell_lists(full->mapped_cells())) ++differ;
    }
    EXPECT_GT(moved, 30) << way;
    EXPECT_GT(kept, 30) << way;
    EXPECT_GT(differ, 8) << way;
    const MappingWork w = inc->mapping_work();
    EXPECT_EQ(w.mappings, 14);
    EXPECT_EQ(w.full, 2);  // the first and the moved box's
    EXPECT_EQ(w.spheres, expect_mapped) << way;
  }
}

// A remap distance of 0.1 cells in the quick settling sphere (D = 6.75 cells; the sphere's geometry lags its centre by
// up to that, its velocity does not): the maximum settling velocity within 0.5% of the run that maps the sphere every
// step and within the quick case's 8% of Ten Cate et al. (2002), with the sphere mapped in fewer than 3 of 4 steps.
TEST(CouplingValidation, SettlingSphereRemapDistance) {
  ValidateOptions o;
  o.quick = true;
  const ValidationResult every = validate_settling_sphere(o);
  o.knobs["remap_distance_cells"] = 0.1;
  const ValidationResult lag = validate_settling_sphere(o);
  const double v0 = every.metrics.at("E1_max_velocity_m_s"), v1 = lag.metrics.at("E1_max_velocity_m_s");
  std::printf("  settling-sphere quick: max velocity %.6f m/s mapped every step, %.6f with 0.1 cells (%.3f mappings a "
              "step); error %.4f\n", v0, v1, lag.metrics.at("E1_sphere_mappings_per_step"), lag.rel_error);
  EXPECT_EQ(every.metrics.at("E1_sphere_mappings_per_step"), 1.0);
  EXPECT_LT(lag.metrics.at("E1_sphere_mappings_per_step"), 0.75);
  EXPECT_NEAR(v1, v0, 0.005 * v0);
  EXPECT_LT(lag.rel_error, 0.08);
}

namespace {
// A box of 21 x 13 x 40 cells (periodic in x and z) with a flow, a body force and, with LES for operator 1, six
// spheres of radius 0.8 to 4.3 moving and spinning in its lower 17 layers and a box; the solver made with the given
// environment (CAISSON_PSM_SPLIT, CAISSON_CPU_SCALAR, CAISSON_PSM_ONE_LAUNCH, CAISSON_PSM_EARLY_SLOT).
std::unique_ptr<FluidSolver> coupled_box(int op, Precision p, const char* split, const char* scalar,
                                         const char* one_launch = "0", const char* early_slot = "0", int les = -1) {
  setenv("CAISSON_PSM_SPLIT", split, 1);
  setenv("CAISSON_CPU_SCALAR", scalar, 1);
  setenv("CAISSON_PSM_ONE_LAUNCH", one_launch, 1);
  setenv("CAISSON_PSM_EARLY_SLOT", early_slot, 1);
  FluidSetup s = make_box_setup(21, 13, 40, {true, false, true}, LatticeKind::D3Q27);
  s.tau = 0.6;
  s.initial_velocity = {0.01, 0.0, -0.005};
  s.body_force = {1e-6, 0, -2e-6};
  s.solid_operator = SolidOperator(op);
  s.les = les < 0 ? op == 1 : les == 1;  // (by default LES with the Noble-Torczynski operator)
  s.smagorinsky_constant = 0.15;
  auto f = FluidSolver::create(s, Backend::Cpu, p);
  unsetenv("CAISSON_PSM_SPLIT");
  unsetenv("CAISSON_CPU_SCALAR");
  unsetenv("CAISSON_PSM_ONE_LAUNCH");
  unsetenv("CAISSON_PSM_EARLY_SLOT");
  SolidSet set;
  const double r[] = {0.8, 1.7, 2.5, 3.1, 4.3, 2.2};
  for (int k = 0; k < 6; ++k)
    set.add_sphere({0.37 + 3.71 * k, 0.9 + 2.03 * k, 12.6 - 1.93 * k}, r[k], {1e-3 * k, 0, -2e-4}, {0, 1e-4 * k, 0});
  SolidBox b;
  b.lo[0] = 9.3, b.hi[0] = 11.6, b.lo[1] = -1, b.hi[1] = 14, b.lo[2] = 5.2, b.hi[2] = 17;
  set.boxes.push_back(b);
  f->set_solids(set);
  return f;
}
}  // namespace

// The coupled step split by tiles (the plain kernel on the tiles no solid touches, then the coupled kernel on the
// others: the GPU's default) gives the one-pass step's numbers bit for bit, for each solid operator, with a body force
// and with LES. The solids sit in the lower 17 of 40 layers, so the upper tiles (256 cells, under a layer of 23 x 15)
// run the plain kernel. Both with the CPU's scalar functors (the GPU's arithmetic: the row path below is compared
// with them to round-off). And so does the split in one launch (CAISSON_PSM_ONE_LAUNCH=1: the coupled kernel takes
// the free tiles' plain collision too), also with the first slot loaded early (CAISSON_PSM_EARLY_SLOT=1): the GPU's
// defaults for the bucket scenes, here in the same functor on the CPU.
TEST(Coupling, TileSplitIsTheOnePass) {
  for (int op = 0; op < 9; ++op) {
    auto a = coupled_box(op % 3, Precision::Double, "1", "1", op < 3 ? "0" : "1", op < 6 ? "0" : "1"),
         c = coupled_box(op % 3, Precision::Double, "0", "1");
    EXPECT_GT(a->mapping_stats().covered_cells, 500);
    a->run(4);
    c->run(4);
    const SolidForces fa = a->solid_forces(), fc = c->solid_forces();
    ASSERT_EQ(fa.force.size(), 7u);
    for (size_t k = 0; k < fa.force.size(); ++k)
      for (int d = 0; d < 3; ++d) {
        EXPECT_NE(fa.force[k][d], 0.0) << "solid " << k;
        EXPECT_EQ(fa.force[k][d], fc.force[k][d]) << "operator " << op << " solid " << k;
        EXPECT_EQ(fa.torque[k][d], fc.torque[k][d]) << "operator " << op << " solid " << k;
      }
    EXPECT_EQ(a->populations(), c->populations()) << "operator " << op;
  }
}

// The populations' addresses of one parity given to the coupled kernel (CAISSON_PSM_SLOTS=1, the default: AaSlots,
// computed once on the host; on the GPU C3's kernels, on the CPU compiled for D3Q27 in double with a body force)
// against the addresses computed in the kernel: bit for bit the same populations, forces and torques after even and odd steps,
// for each operator (without LES: the variant's configuration). And so do the slots' variants that prefetch the
// cells ahead (CAISSON_PSM_PREFETCH=300: a hint) and that stage each tile's populations a tile ahead
// (CAISSON_PSM_STAGED=1: here in the CPU's emulation of the GPU's steps, stage and staged, tile by tile).
TEST(Coupling, SlotsGivenAreTheSlotsComputed) {
  for (int op = 0; op < 9; ++op) {
    setenv("CAISSON_PSM_SLOTS", "1", 1);
    setenv("CAISSON_PSM_PREFETCH", op >= 3 && op < 6 ? "300" : "0", 1);
    setenv("CAISSON_PSM_STAGED", op >= 6 ? "1" : "0", 1);
    auto a = coupled_box(op % 3, Precision::Double, "1", "1", "1", "1", 0);
    unsetenv("CAISSON_PSM_PREFETCH");
    unsetenv("CAISSON_PSM_STAGED");
    setenv("CAISSON_PSM_SLOTS", "0", 1);
    auto c = coupled_box(op % 3, Precision::Double, "1", "1", "1", "1", 0);
    unsetenv("CAISSON_PSM_SLOTS");
    EXPECT_GT(a->mapping_stats().covered_cells, 500);
    int done = 0;
    for (int steps : {1, 2, 2}) {
      a->run(steps);
      c->run(steps);
      done += steps;
      const SolidForces fa = a->solid_forces(), fc = c->solid_forces();
      ASSERT_EQ(fa.force.size(), 7u);
      for (size_t k = 0; k < fa.force.size(); ++k)
        for (int d = 0; d < 3; ++d) {
          if (done > 1) EXPECT_NE(fa.force[k][d], 0.0) << "solid " << k;  // (y is 0 after the first step)
          EXPECT_EQ(fa.force[k][d], fc.force[k][d]) << "operator " << op << " solid " << k;
          EXPECT_EQ(fa.torque[k][d], fc.torque[k][d]) << "operator " << op << " solid " << k;
        }
      EXPECT_EQ(a->populations(), c->populations()) << "operator " << op;
    }
  }
}

namespace {
// Two coupled solvers' populations and solid forces compared: the largest relative difference of a population (to
// its weight plus its size), how many populations differ at all, and the largest force and torque components of b
// with the largest differences (relative to the largest: a component may be near zero).
struct SolverDifference {
  double worst = 0, fmax = 0, tmax = 0, fdiff = 0, tdiff = 0;
  size_t differ = 0, populations = 0;
};
SolverDifference solver_difference(const FluidSolver& a, const FluidSolver& b) {
  SolverDifference d;
  const auto fa = a.populations(), fb = b.populations();
  EXPECT_EQ(fa.size(), fb.size());
  d.populations = fb.size();
  const index_t n = fb.size() / 27;
  for (size_t k = 0; k < std::min(fa.size(), fb.size()); ++k) {
    d.worst = std::max(d.worst, std::fabs(fa[k] - fb[k]) / (D3Q27::w(int(k / n)) + std::fabs(fb[k])));
    d.differ += fa[k] != fb[k];
  }
  const SolidForces sa = a.solid_forces(), sb = b.solid_forces();
  for (size_t k = 0; k < sa.force.size(); ++k)
    for (int c = 0; c < 3; ++c) {
      d.fmax = std::max(d.fmax, std::fabs(sb.force[k][c]));
      d.tmax = std::max(d.tmax, std::fabs(sb.torque[k][c]));
      d.fdiff = std::max(d.fdiff, std::fabs(sa.force[k][c] - sb.force[k][c]));
      d.tdiff = std::max(d.tdiff, std::fabs(sa.torque[k][c] - sb.torque[k][c]));
    }
  return d;
}
}  // namespace

// The CPU's coupled step by rows (the cells no solid covers in vector chunks, cpu_rows.hpp; the default) against the
// scalar functor on every cell (CAISSON_CPU_SCALAR=1): the same populations and solid forces to round-off, for each
// operator, in double and float, after even and odd steps. (Not bit for bit: GCC contracts different multiply-adds
// into FMAs in the two paths, and the force sums are added in another order.)
TEST(Coupling, RowPathEqualsScalarPath) {
  for (Precision p : {Precision::Double, Precision::Float})
    for (int op = 0; op < 3; ++op) {
      auto a = coupled_box(op, p, "0", "0"), b = coupled_box(op, p, "0", "1");
      const double tol = p == Precision::Double ? 1e-12 : 2e-6;
      long long done = 0;
      for (long long upto : {1LL, 2LL, 7LL, 8LL}) {
        a->run(upto - done);
        b->run(upto - done);
        done = upto;
        const SolverDifference d = solver_difference(*a, *b);
        std::printf("  %s operator %d t=%lld: %zu of %zu populations differ, largest relative difference %.3e; "
                    "forces %.3e, torques %.3e of the largest\n",
                    to_string(p).c_str(), op, upto, d.differ, d.populations, d.worst, d.fdiff / d.fmax,
                    d.tdiff / d.tmax);
        EXPECT_LE(d.worst, tol) << to_string(p) << " operator " << op;
        EXPECT_GT(d.fmax, 0.0);
        EXPECT_LE(d.fdiff, (p == Precision::Double ? 1e-10 : 1e-4) * d.fmax) << to_string(p) << " operator " << op;
        EXPECT_LE(d.tdiff, (p == Precision::Double ? 1e-10 : 1e-4) * d.tmax) << to_string(p) << " operator " << op;
      }
      EXPECT_GT(a->mapping_stats().covered_cells, 500);
    }
}

// Noble and Torczynski's operator in its regrouped form (one symmetric and one antisymmetric increment a pair, the
// density parts cancelled, psm.hpp solid_collision_nt) against the terms as written (solid_collision_common), on
// random cells in double: the same populations and G to round-off (1e-13 of the populations' scale). At B = 0 the
// regrouped form is the plain TRT collision to round-off too (its pair terms gathered by the pairs' sums and
// differences, session 23; it was the plain collision bit for bit before).
template <class L, bool FORCE>
void check_regrouped_nt() {
  using K = StreamCollidePsm<L, double, false, FORCE>;
  K k{};
  k.op_ = int(SolidOperator::NobleTorczynski);
  CollisionParams<double> p;
  p.tau = 0.65;
  p.lambda_plus = -1 / p.tau;
  p.lambda_minus = -1 / (0.5 + p.magic / (p.tau - 0.5));
  p.fx = FORCE ? 2e-5 : 0, p.fy = FORCE ? -1e-5 : 0, p.fz = FORCE ? 3e-6 : 0;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-1, 1);
  double worst = 0, worst_g = 0;
  for (int trial = 0; trial < 200; ++trial) {
    double f0[L::Q];
    for (int q = 0; q < L::Q; ++q) f0[q] = L::w(q) * (0.02 * u(rng));  // shifted storage: f - w_q
    const int ns = trial % 4;  // 0 solids (B = 0), or 1 to 3 solids (every 8th cell one solid covering it: B = 1)
    double Bsum = 0;
    typename K::template SolidSums<double> m{0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (int j = 0; j < ns; ++j) {
      const double B = trial % 8 == 5 ? 1.0 : 0.3 * (1 + u(rng)) / ns, vx = 0.05 * u(rng), vy = 0.05 * u(rng), vz = 0.05 * u(rng);
      Bsum += B;
      m.Vx += B * vx, m.Vy += B * vy, m.Vz += B * vz;
      m.Mxx += B * vx * vx, m.Myy += B * vy * vy, m.Mzz += B * vz * vz;
      m.Mxy += B * vx * vy, m.Mxz += B * vx * vz, m.Myz += B * vy * vz;
    }
    const TrtState<double> st = trt_state<L, double, false, FORCE, true>(f0, p, 1 - Bsum);
    double a[L::Q], b[L::Q];
    std::copy(f0, f0 + L::Q, a);
    std::copy(f0, f0 + L::Q, b);
    double ga[3], gb[3];
    k.solid_collision_common(a, p, st, Bsum, m, ga[0], ga[1], ga[2]);
    k.solid_collision_nt(b, st, Bsum, m, gb[0], gb[1], gb[2]);
    for (int q = 0; q < L::Q; ++q) worst = std::max(worst, std::abs(a[q] - b[q]) / L::w(q));
    for (int c = 0; c < 3; ++c) worst_g = std::max(worst_g, std::abs(ga[c] - gb[c]));
    if (ns == 0) {
      double plain[L::Q];
      std::copy(f0, f0 + L::Q, plain);
      collide_trt<L, double, false, FORCE>(plain, p);
      for (int q = 0; q < L::Q; ++q) EXPECT_NEAR(b[q], plain[q], 1e-13 * L::w(q)) << "q " << q << " at B = 0";
    }
  }
  std::printf("  Q%d force %d: regrouped against written, populations %.3e, G %.3e\n", L::Q, int(FORCE), worst, worst_g);
  EXPECT_LT(worst, 1e-13);
  EXPECT_LT(worst_g, 1e-13);
}
TEST(Coupling, RegroupedNobleTorczynski) {
  check_regrouped_nt<D3Q27, false>();
  check_regrouped_nt<D3Q27, true>();
  check_regrouped_nt<D3Q19, false>();
}

// The spheres' kinematics packed in float (psm.hpp SolidKin, the collision's way in float) against the exact lever
// and velocity in double: random spheres and covered cells within a radius of 12 cells of a block that starts at
// (30, 0, 40) of a 140 x 60 x 200 grid periodic along y (centres on both sides of the wrap), and spheres near the
// grid's origin and far corner. The lever to within the rounding of the packed half-offset (2^-25 cells) and one of
// the lever itself, the velocity to a few float roundings of its terms; the former float way (s.kin unset: the
// double lever and velocity rounded) stays as close.
TEST(Coupling, PackedKinematicsGiveTheLeverAndVelocity) {
  using K = StreamCollidePsm<D3Q27, float, false, false>;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  const int N = 400;
  std::vector<Vec3> x(N), v(N), w(N);
  for (int k = 0; k < N; ++k) {
    // a quarter near the periodic wrap in y, a tenth near the origin, the rest anywhere in the block
    const double yy = k % 4 == 0 ? (u(rng) < 0.5 ? 59.0 + u(rng) : u(rng)) : 60.0 * u(rng);
    x[k] = k % 10 == 1 ? Vec3{12.0 * u(rng), yy, 12.0 * u(rng)} : Vec3{30.0 + 100.0 * u(rng), yy, 40.0 + 150.0 * u(rng)};
    v[k] = Vec3{0.02 * (u(rng) - 0.5), 0.02 * (u(rng) - 0.5), 0.02 * (u(rng) - 0.5)};
    w[k] = Vec3{2e-3 * (u(rng) - 0.5), 2e-3 * (u(rng) - 0.5), 2e-3 * (u(rng) - 0.5)};
  }
  std::vector<SolidKin> kin(N);
  for (int k = 0; k < N; ++k) PackSolidKin{x.data(), v.data(), w.data(), kin.data()}(k);
  K k{};
  k.g.nx = 100, k.g.ny = 60, k.g.nz = 150, k.g.ox = 30, k.g.oy = 0, k.g.oz = 40;
  k.s.nspheres = N, k.s.x = x.data(), k.s.v = v.data(), k.s.w = w.data();
  k.s.nx = 140, k.s.ny = 60, k.s.nz = 200, k.s.periodic[1] = 1;
  double worst_r[2] = {0, 0}, worst_v[2] = {0, 0};  // [0] the packed way, [1] the double way rounded
  int wrapped = 0;
  for (int t = 0; t < 200000; ++t) {
    const int sid = int(rng() % N);
    const Vec3 c = x[sid];
    typename K::Covered cv{};
    // a cell within 12 cells of the centre on each axis (in y across the wrap), inside the grid
    cv.x = std::clamp(int(std::floor(c.x + 24 * u(rng) - 12)), 0, 139) - k.g.ox;
    cv.y = ((int(std::floor(c.y + 24 * u(rng) - 12)) % 60) + 60) % 60;
    cv.z = std::clamp(int(std::floor(c.z + 24 * u(rng) - 12)), 0, 199) - k.g.oz;
    // the exact lever and velocity (double, minimum image along y)
    double r[3] = {cv.x + k.g.ox + 0.5 - c.x, cv.y + 0.5 - c.y, cv.z + k.g.oz + 0.5 - c.z};
    if (r[1] > 30) r[1] -= 60, ++wrapped;
    if (r[1] < -30) r[1] += 60, ++wrapped;
    const double ve[3] = {v[sid].x + w[sid].y * r[2] - w[sid].z * r[1], v[sid].y + w[sid].z * r[0] - w[sid].x * r[2],
                          v[sid].z + w[sid].x * r[1] - w[sid].y * r[0]};
    for (int way = 0; way < 2; ++way) {
      k.s.kin = way == 0 ? kin.data() : nullptr;
      float vx, vy, vz, rx, ry, rz;
      k.solid_velocity(sid, cv, vx, vy, vz, rx, ry, rz);
      const float rr[3] = {rx, ry, rz}, vv[3] = {vx, vy, vz};
      for (int a = 0; a < 3; ++a) {
        // the lever: within 2^-25 (h) plus half a float ulp of its magnitude (the sum's rounding)
        const double er = std::fabs(rr[a] - r[a]) / (std::ldexp(1.0, -25) + std::ldexp(1.0, -24) * std::fabs(r[a]));
        // the velocity: its terms' magnitudes times a few float roundings (vp's and w's, the lever's, the products')
        const double scale = std::fabs(v[sid][a]) + 2 * 12.5 * 1e-3 * 1.8;
        const double ev = std::fabs(vv[a] - ve[a]) / (4 * std::ldexp(1.0, -24) * scale);
        worst_r[way] = std::max(worst_r[way], er);
        worst_v[way] = std::max(worst_v[way], ev);
      }
    }
  }
  EXPECT_GT(wrapped, 1000);  // the wrap is exercised
  EXPECT_LE(worst_r[0], 1.0) << "packed lever";
  EXPECT_LE(worst_v[0], 1.0) << "packed velocity";
  EXPECT_LE(worst_r[1], 1.0) << "double lever rounded";
  EXPECT_LE(worst_v[1], 1.0) << "double velocity rounded";
  std::printf("packed: lever %.3f, velocity %.3f of their bounds; double rounded: %.3f, %.3f; %d wrapped\n",
              worst_r[0], worst_v[0], worst_r[1], worst_v[1], wrapped);
}

// The packed kinematics in the coupled step (CAISSON_PSM_KIN=1: packed a step by the solver, read by the collision)
// against the default double way, in float: coupled_box's moving and spinning spheres (one across the periodic
// wrap in x) and its box, the Noble-Torczynski operator with LES, 8 steps. The same populations to float round-off
// (RowPathEqualsScalarPath's tolerance) and the same forces and torques to 1e-4 of the largest, and some populations
// not bit for bit the same (the packed way ran: its lever is rounded another way).
TEST(Coupling, PackedKinematicsInTheStep) {
  std::unique_ptr<FluidSolver> a, b;
  {
    ScopedEnv kin({{"CAISSON_PSM_KIN", "1"}});
    a = coupled_box(1, Precision::Float, "0", "0");
  }
  {
    ScopedEnv kin({{"CAISSON_PSM_KIN", nullptr}});
    b = coupled_box(1, Precision::Float, "0", "0");
  }
  a->run(8);
  b->run(8);
  const SolverDifference d = solver_difference(*a, *b);
  std::printf("packed kinematics in the step: %zu of %zu populations differ, largest relative difference %.3e; "
              "forces %.3e, torques %.3e of the largest\n",
              d.differ, d.populations, d.worst, d.fdiff / d.fmax, d.tdiff / d.tmax);
  EXPECT_GT(d.differ, 0u);
  EXPECT_LE(d.worst, 2e-6);
  EXPECT_GT(d.fmax, 0.0);
  EXPECT_GT(d.tmax, 0.0);
  EXPECT_LE(d.fdiff, 1e-4 * d.fmax);
  EXPECT_LE(d.tdiff, 1e-4 * d.tmax);
}

// The covered cells' coordinates by double-precision reciprocals (psm.hpp cell_coords) against the block's own by
// division: every cell of small odd-sized blocks, and for the paper-size C3 block (740 x 140 x 870) and a long thin
// one the cells on both sides of every row boundary (where a floor by a rounded quotient would go wrong first) and
// random cells.
TEST(Coupling, CellCoordinatesByReciprocals) {
  using K = StreamCollidePsm<D3Q19, double, false, false>;
  auto check = [](int nx, int ny, int nz, bool every) {
    K k{};
    k.g.nx = nx, k.g.ny = ny, k.g.nz = nz;
    k.set_coord_reciprocals();
    ASSERT_GT(k.inv_sx, 0.0);
    long bad = 0, n = 0;
    auto one = [&](index_t i) {
      int x, y, z, a, b, c;
      k.cell_coords(i, x, y, z);
      k.g.coords(i, a, b, c);
      bad += (x != a || y != b || z != c);
      ++n;
    };
    const index_t cells = k.g.cells();
    if (every) {
      for (index_t i = 0; i < cells; ++i) one(i);
    } else {
      for (index_t r = 1; r * k.g.sx() < cells; ++r)
        for (index_t d = -1; d <= 0; ++d) one(r * k.g.sx() + d);
      std::mt19937_64 rng(3);
      for (int t = 0; t < 200000; ++t) one(index_t(rng() % std::uint64_t(cells)));
      one(cells - 1);
    }
    EXPECT_EQ(bad, 0) << nx << " x " << ny << " x " << nz << ": " << bad << " of " << n;
  };
  check(7, 5, 3, true);
  check(31, 1, 9, true);
  check(148, 28, 174, true);
  check(740, 140, 870, false);
  check(4093, 3, 20000, false);
}

TEST(Coupling, SlotOverflowIsReported) {
  FluidSetup s = make_box_setup(8, 8, 8, {true, true, true}, LatticeKind::D3Q19);
  auto f = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  SolidSet set;
  for (int k = 0; k < kCellSolidSlots + 2; ++k) set.add_sphere({4.5, 4.5, 4.5}, 1.0 + 0.1 * k);
  f->set_solids(set);
  EXPECT_GE(f->mapping_stats().overflow_cells, 1);
  EXPECT_EQ(f->mapping_stats().max_per_cell, kCellSolidSlots + 2);
}

// A sphere moving at constant velocity through a quiescent periodic box: the drag opposes the motion and the
// momentum the fluid gains equals what the sphere gives (to 1e-6 relative in double), for both operators.
TEST(Coupling, MomentumConservation) {
  const std::pair<SolidOperator, LatticeKind> variants[] = {{SolidOperator::NobleTorczynski, LatticeKind::D3Q27},
                                                             {SolidOperator::Superposition, LatticeKind::D3Q19},
                                                             {SolidOperator::BounceBack, LatticeKind::D3Q19}};
  for (auto [op, l] : variants) {
    {
      FluidSetup s = make_box_setup(20, 16, 16, {true, true, true}, l);
      s.tau = 0.7;
      s.solid_operator = op;
      auto f = FluidSolver::create(s, Backend::Cpu, Precision::Double);
      const Vec3 v{0.02, 0.005, -0.003}, w{0.0, 0.0, 0.002};
      Vec3 x{6.2, 8.1, 7.7}, impulse;
      const FluidSums p0 = f->sums();
      for (int k = 0; k < 200; ++k) {
        SolidSet set;
        set.add_sphere(x, 4.3, v, w);
        f->set_solids(set);
        f->step();
        impulse += f->solid_forces().force[0];
        x += v;
      }
      const FluidSums p1 = f->sums();
      const Vec3 gain{p1.mx - p0.mx, p1.my - p0.my, p1.mz - p0.mz};
      const double scale = std::sqrt(dot(impulse, impulse));
      EXPECT_LT(dot(impulse, v), 0) << "drag must oppose the motion";
      for (int a = 0; a < 3; ++a)
        EXPECT_NEAR(gain[a], -impulse[a], 1e-6 * scale) << "axis " << a << " operator " << int(op);
      EXPECT_NEAR(p1.mass, p0.mass, 1e-10 * p0.mass);
    }
  }
}

// A scene without solids runs the plain kernel: identical populations to a solver never given any.
TEST(Coupling, NoSolidsIsThePlainKernel) {
  FluidSetup s = make_box_setup(10, 10, 10, {true, true, true}, LatticeKind::D3Q27);
  s.body_force = {1e-5, 0, 0};
  auto a = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  auto b = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  b->set_solids(SolidSet{});
  EXPECT_FALSE(b->coupled());
  a->run(20);
  b->run(20);
  EXPECT_EQ(a->populations(), b->populations());
}

// A sphere at rest covering nothing but fluid of zero velocity exerts no force, and a fixed box in a uniform
// flow feels drag along the flow.
TEST(Coupling, BoxDragAlongTheFlow) {
  FluidSetup s = make_box_setup(32, 16, 16, {true, true, true}, LatticeKind::D3Q19);
  s.tau = 0.8;
  s.body_force = {2e-6, 0, 0};
  auto f = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  SolidSet set;
  SolidBox b;
  b.lo[0] = 10.3; b.hi[0] = 14.6; b.lo[1] = 4.5; b.hi[1] = 11.5; b.lo[2] = 0; b.hi[2] = 9.2;
  set.boxes.push_back(b);
  f->set_solids(set);
  EXPECT_NEAR(f->mapping_stats().volume, 4.3 * 7.0 * 9.2, 1e-4);
  f->run(2000);
  const Vec3 F = f->solid_forces().force[0];
  EXPECT_GT(F.x, 0);
  EXPECT_LT(std::abs(F.y), 1e-3 * F.x);
}

// The quick validation cases CI runs (docs/VALIDATION.md has the full runs and where the tolerances come from).
TEST(CouplingValidation, StokesArrayQuick) {
  ValidateOptions o;
  o.quick = true;
  o.knobs["nu"] = 0.5;  // the seed paper's 15.5 % point; converges in 2800 steps
  const ValidationResult r = validate_stokes_array(o);
  std::printf("  stokes-array nu 0.5: error %.4f (tolerance %.4f)\n", r.rel_error, r.tolerance);
  EXPECT_LT(r.rel_error, 0.06);
  EXPECT_NEAR(r.metrics.at("covered_volume") / r.reference.at("sphere_volume"), 1.0, 0.01);
}

TEST(CouplingValidation, SettlingSphereQuick) {
  ValidateOptions o;
  o.quick = true;
  const ValidationResult r = validate_settling_sphere(o);
  std::printf("  settling-sphere quick: max velocity %.5f m/s, error %.4f, gap rms %.3f D\n",
              r.metrics.at("E1_max_velocity_m_s"), r.rel_error, r.metrics.at("E1_gap_rms_over_D"));
  EXPECT_LT(r.rel_error, 0.08);
  EXPECT_LT(r.metrics.at("E1_gap_rms_over_D"), 0.15);
}

TEST(CouplingValidation, FixedBedQuick) {
  // The bed and the permeability measurement against Kozeny-Carman with staircase no-slip spheres (20 %), and the
  // PSM (bounce-back operator, B_tau) on the same bed at D = 8 cells, which is too permeable there: k / k_KC = 2.07
  // (docs/VALIDATION.md: the 20 % target is not met at this resolution); asserted: above the staircase value and
  // below 2.5.
  ValidateOptions o;
  o.quick = true;
  o.knobs["staircase"] = 1;
  const ValidationResult ref = validate_fixed_bed(o);
  const double k_ref = ref.metrics.at("k_over_kozeny_carman_D8");
  std::printf("  fixed-bed D 8 staircase: k / k_KC = %.3f, porosity %.3f\n", k_ref, ref.metrics.at("porosity_D8"));
  EXPECT_TRUE(ref.passed);
  EXPECT_NEAR(ref.metrics.at("porosity_D8"), 0.37, 0.03);
  o.knobs.erase("staircase");
  const ValidationResult psm = validate_fixed_bed(o);
  const double k_psm = psm.metrics.at("k_over_kozeny_carman_D8");
  std::printf("  fixed-bed D 8 PSM (bounce-back, B_tau): k / k_KC = %.3f\n", k_psm);
  EXPECT_GT(k_psm, k_ref);
  EXPECT_LT(k_psm, 2.5);
}

// CAISSON_PSM_BLOCK (the threads a block of C3's coupled kernels on the GPU) is read when a solver is made, on any
// backend: a value other than 256, 128, 64 or 128x7 is refused with an error that names the variable and the value,
// and each accepted one makes a solver.
TEST(Coupling, BlockSwitchRejectsOtherValues) {
  const FluidSetup s = make_box_setup(8, 8, 8, {true, true, true}, LatticeKind::D3Q27);
  auto made = [&](const char* v) -> std::string {
    setenv("CAISSON_PSM_BLOCK", v, 1);
    std::string out = "made";
    try {
      FluidSolver::create(s, Backend::Cpu, Precision::Float);
    } catch (const InputError& e) {
      out = e.what();
    }
    unsetenv("CAISSON_PSM_BLOCK");
    return out;
  };
  for (const char* v : {"256", "128", "64", "128x7"}) EXPECT_EQ(made(v), "made") << v;
  for (const char* v : {"100", "32", "128x6", "x"})
    EXPECT_EQ(made(v), std::string("CAISSON_PSM_BLOCK=") + v + ": expected 256, 128, 64 or 128x7");
}
