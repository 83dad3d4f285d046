// The distributed run against the single-process run, under mpirun -np N (tests/CMakeLists.txt: N = 1, 2, 4,
// oversubscribed). Every rank also runs the whole scene alone (the scenes are small), so each compares its own
// block with the same cells of the single block, and the monitors with the single run's.
//   fluid: every population of every interior cell equal bit for bit (the halo exchange moves values, it adds
//          nothing), after odd and after even step counts;
//   monitors: equal within 1e-12 relative (sums over the cells are added per rank, then over the ranks: another
//          order of the same terms than the single block's; bit for bit with one rank);
//   grains (replicated on every rank): the hydrodynamic force on each grain is each rank's partial sum, added over
//          the ranks, so the forces, hence the grains, agree within round-off of the single run; between the ranks
//          the DEM state is identical bit for bit (the all-reduce gives every rank the same sum).
#include <gtest/gtest.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <fmt/format.h>
#include "core/error.hpp"
#include "core/scene.hpp"
#include "domain/decomposition.hpp"
#include "domain/setup.hpp"
#include "parallel/communicator.hpp"
#include "sim/simulation.hpp"

using namespace caisson;

namespace {

const std::string kScenes = std::string(CAISSON_SOURCE_DIR) + "/data/scenes/";
const Communicator* g_world = nullptr;
const Communicator& world() { return *g_world; }

// Interior cells of this rank's block whose populations differ (bitwise) from the single block's.
long long differing_cells(const FluidSolver& mine, const FluidSolver& whole) {
  const BlockGeometry& g = mine.geometry();
  const BlockGeometry& G = whole.geometry();
  const std::vector<double> a = mine.populations(), b = whole.populations();
  const index_t n = g.cells(), N = G.cells();
  long long bad = 0;
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        const index_t i = g.index(x, y, z), I = G.index(x + g.ox, y + g.oy, z + g.oz);
        for (int q = 0; q < mine.q(); ++q)
          if (std::memcmp(&a[size_t(q * n + i)], &b[size_t(q * N + I)], sizeof(double)) != 0) {
            ++bad;
            break;
          }
      }
  return bad;
}

double rel(double a, double b) {
  if (std::isnan(a) && std::isnan(b)) return 0;
  const double s = std::max(std::abs(a), std::abs(b));
  return s == 0 ? 0 : std::abs(a - b) / s;
}

// The worst relative difference of the monitors (every column of monitors.csv but step and piping).
double monitor_difference(const MonitorRow& a, const MonitorRow& b) {
  const double va[] = {a.time_s, a.dP_Pa, a.embedment_m, a.mean_contact_force_N, a.mean_particle_speed_m_s,
                       a.mean_hydro_force_N, a.max_displacement_m, a.mass_kg, a.kinetic_energy_J, a.max_velocity_m_s,
                       a.inflow_m3_s, a.outflow_m3_s, a.wall_velocity_m_s, a.wall_fluid_force_N, a.wall_grain_force_N};
  const double vb[] = {b.time_s, b.dP_Pa, b.embedment_m, b.mean_contact_force_N, b.mean_particle_speed_m_s,
                       b.mean_hydro_force_N, b.max_displacement_m, b.mass_kg, b.kinetic_energy_J, b.max_velocity_m_s,
                       b.inflow_m3_s, b.outflow_m3_s, b.wall_velocity_m_s, b.wall_fluid_force_N, b.wall_grain_force_N};
  double w = 0;
  for (size_t k = 0; k < sizeof(va) / sizeof(va[0]); ++k) {
    w = std::max(w, rel(va[k], vb[k]));
  }
  return w;
}

// The CPU's fluid step per cell (the scalar functor, as the GPU's threads do), not by rows: the row path's vector
// chunks start where a run of plain fluid cells starts, which a face between blocks moves, and a chunk rounds
// differently from the scalar cell (FMA contraction, fluid/cpu_rows.hpp). Read when a solver is made.
struct ScalarPath {
  ScalarPath() { setenv("CAISSON_CPU_SCALAR", "1", 1); }
  ~ScalarPath() { unsetenv("CAISSON_CPU_SCALAR"); }
};

// Runs the scene on all ranks and alone for each step count in `checks`, comparing fluid and monitors.
void compare_fluid(const Scene& scene, std::vector<long long> checks) {
  ScalarPath scalar;
  Simulation dist(scene, Backend::Cpu, Precision::Double, world());
  Simulation alone(scene, Backend::Cpu, Precision::Double, serial_communicator());
  for (long long end : checks) {
    while (dist.step_count() < end) dist.step(), alone.step();
    const long long bad = (long long)world().sum(double(differing_cells(dist.fluid(), alone.fluid())));
    EXPECT_EQ(bad, 0) << scene.name << ": cells differing from the single block after " << end << " steps on "
                      << world().size() << " ranks";
    const MonitorRow a = dist.monitors(), b = alone.monitors();
    const double d = world().max(monitor_difference(a, b));
    EXPECT_LE(d, 1e-12) << scene.name << " monitors at step " << end;
    if (world().size() == 1) EXPECT_EQ(d, 0.0) << "one rank: the same sums in the same order";
    if (world().root()) fmt::print("  {} on {} ranks, step {}: {} differing cells, monitors within {:.3g}\n",
                                   scene.name, world().size(), end, bad, d);
  }
}

}  // namespace

TEST(MpiDecomposition, SlabsCoverTheGrid) {
  const Decomposition d = decompose({{10, 3, 4}}, 4, 0);
  EXPECT_EQ(d.start, (std::vector<int>{0, 3, 6, 8, 10}));
  EXPECT_EQ(d.owner(-1), 0);
  EXPECT_EQ(d.owner(5), 1);
  EXPECT_EQ(d.owner(6), 2);
  EXPECT_EQ(d.owner(10), 3);
  EXPECT_EQ(d.block(2).ox, 6);
  EXPECT_EQ(d.block(2).nx, 2);
  try {
    decompose({{3, 8, 8}}, 4, 0);
    FAIL() << "4 ranks over 3 cells must be refused";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("4 ranks but only 3 cells along x"), std::string::npos) << e.what();
  }
}

// Periodic along x (the split axis: the wrap crosses from the last rank to the first) and z, walls in y.
TEST(MpiFluid, PoiseuilleBitForBit) {
  Scene s = load_scene(kScenes + "poiseuille.toml", {"domain.size_m=[0.008, 0.016, 0.003]"});
  compare_fluid(s, {1, 2, 51, 80});
}

// The bucket geometry: the wall (an obstacle) mid-x, so on 2 and 4 ranks on or next to a face between blocks;
// velocity and pressure patches on z+ split between the ranks; periodic y.
TEST(MpiFluid, BucketFluidBitForBit) {
  Scene s = load_scene(kScenes + "bucket_fluid.toml", {"suction.ramp_s=0.01"});
  compare_fluid(s, {1, 30, 61});
}

// Free-slip faces (y-, x-) met by the faces between blocks (the reflections read ghosts of the neighbour rank), a
// moving lid (y+), a pressure patch on half of x+, periodic z, a body force; D3Q27 in double, D3Q19 in float.
const char* kFreeSlipBox = R"(
[scene]
name = "free_slip_box"
[domain]
size_m = [0.012, 0.006, 0.005]
periodic = [false, false, true]
[resolution]
dx_m = 1e-3
tau = 0.8
[fluid]
density_kg_m3 = 1000.0
kinematic_viscosity_m2_s = 1e-6
body_acceleration_m_s2 = [0, 2e-6, 0]
[[boundary]]
face = "y-"
type = "free_slip"
[[boundary]]
face = "x-"
type = "free_slip"
[[boundary]]
face = "y+"
type = "velocity"
velocity_m_s = [1e-4, 0, 0]
[[boundary]]
face = "x+"
type = "pressure"
pressure_Pa = 0.0
from_m = [0.012, 0.0, 0.0]
to_m = [0.012, 0.003, 0.005]
[run]
steps = 10
)";

TEST(MpiFluid, FreeSlipLidAndPressurePatchBitForBit) {
  for (const char* lattice : {"D3Q27", "D3Q19"}) {
    const Precision p = std::string(lattice) == "D3Q27" ? Precision::Double : Precision::Float;
    const Scene s = parse_scene(kFreeSlipBox, "free_slip_box", {std::string("fluid.lattice=") + lattice});
    ScalarPath scalar;
    Simulation dist(s, Backend::Cpu, p, world());
    Simulation alone(s, Backend::Cpu, p, serial_communicator());
    for (long long end : {1, 2, 41, 70}) {
      while (dist.step_count() < end) dist.step(), alone.step();
      // float populations compared as the doubles they convert to (exactly)
      const long long bad = (long long)world().sum(double(differing_cells(dist.fluid(), alone.fluid())));
      EXPECT_EQ(bad, 0) << lattice << " " << to_string(p) << " after " << end << " steps";
    }
    const double d = world().max(monitor_difference(dist.monitors(), alone.monitors()));
    EXPECT_LE(d, p == Precision::Double ? 1e-12 : 1e-6) << "monitors";
    if (world().root())
      fmt::print("  free-slip box {} {} on {} ranks, 70 steps: identical cells, monitors within {:.3g}\n", lattice,
                 to_string(p), world().size(), d);
  }
}

// The CPU's default row path: within round-off of the single block (the chunks differ near the faces).
TEST(MpiFluid, BucketFluidRowPathWithinRoundOff) {
  Scene s = load_scene(kScenes + "bucket_fluid.toml", {"suction.ramp_s=0.01"});
  Simulation dist(s, Backend::Cpu, Precision::Double, world());
  Simulation alone(s, Backend::Cpu, Precision::Double, serial_communicator());
  dist.run(61), alone.run(61);
  const BlockGeometry& g = dist.fluid().geometry();
  const BlockGeometry& G = alone.fluid().geometry();
  const std::vector<double> a = dist.fluid().populations(), b = alone.fluid().populations();
  double worst = 0, scale = 0;  // populations are stored less their weight: compared against the largest
  for (double v : b) scale = std::max(scale, std::abs(v));
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x)
        for (int q = 0; q < dist.fluid().q(); ++q)
          worst = std::max(worst, std::abs(a[size_t(q * g.cells() + g.index(x, y, z))] -
                                           b[size_t(q * G.cells() + G.index(x + g.ox, y, z))]));
  worst = world().max(worst) / scale;
  EXPECT_LE(worst, 1e-12) << "populations, relative to the largest";
  const double d = world().max(monitor_difference(dist.monitors(), alone.monitors()));
  EXPECT_LE(d, 1e-12) << "monitors";
  if (world().root())
    fmt::print("  bucket_fluid (row path) on {} ranks, 61 steps: populations within {:.3g}, monitors within {:.3g}\n",
               world().size(), worst, d);
}

// Spheres on the faces between blocks and across the periodic wrap of the split axis (x), moving and spinning:
// each block maps only the spheres whose cube reaches it, in global coordinates; the coupled fluid stays bit for bit
// (the covered fractions and the solid velocities at the cells are the single block's), the per-sphere forces and
// torques summed over the ranks agree within round-off.
TEST(MpiCoupled, SpheresOnTheFacesAndAcrossThePeriodicWrap) {
  const std::array<int, 3> n{{24, 8, 10}};
  auto setup = [&](const Decomposition& d) {
    FluidSetup s = make_box_setup(d, {true, true, false}, LatticeKind::D3Q27);
    s.tau = 0.8;
    s.body_force = {2e-6, 0, 0};
    return s;
  };
  auto dist = FluidSolver::create(setup(decompose(n, world().size(), world().rank())), Backend::Cpu, Precision::Double);
  dist->set_communicator(world());
  auto alone = FluidSolver::create(setup(single_block(n)), Backend::Cpu, Precision::Double);
  SolidSet set;
  const double xs[] = {0.3, 23.6, 6.02, 12.0, 17.9, 18.2};  // faces at 12 (2 ranks), 6, 12, 18 (4 ranks), the wrap at 0
  for (int k = 0; k < 6; ++k)
    set.add_sphere({xs[k], 1.5 + 1.1 * k, 3.0 + 0.7 * k}, 2.2, {0.001 * (k - 2), 0.0005, -0.0003 * k},
                   {0.0002, -0.0001 * k, 0.0003});
  double worst = 0;
  for (int step = 0; step < 20; ++step) {
    for (size_t k = 0; k < set.spheres(); ++k) set.x[k].x += 0.05 * (k % 2 ? 1 : -1);  // crossing the faces
    for (auto& x : set.x) x.x = x.x < 0 ? x.x + n[0] : (x.x >= n[0] ? x.x - n[0] : x.x);
    dist->set_solids(set);
    alone->set_solids(set);
    dist->step();
    alone->step();
    SolidForces a = dist->solid_forces();
    const SolidForces b = alone->solid_forces();
    std::vector<double> v;
    for (size_t k = 0; k < a.force.size(); ++k)
      for (int c = 0; c < 3; ++c) v.push_back(a.force[k][c]), v.push_back(a.torque[k][c]);
    world().sum(v.data(), v.size());
    for (size_t k = 0; k < b.force.size(); ++k) {
      double fn = 0, tn = 0;
      for (int c = 0; c < 3; ++c) fn = std::max(fn, std::abs(b.force[k][c])), tn = std::max(tn, std::abs(b.torque[k][c]));
      for (int c = 0; c < 3; ++c) {
        worst = std::max(worst, std::abs(v[6 * k + 2 * size_t(c)] - b.force[k][c]) / fn);
        worst = std::max(worst, std::abs(v[6 * k + 2 * size_t(c) + 1] - b.torque[k][c]) / tn);
      }
    }
  }
  const long long bad = (long long)world().sum(double(differing_cells(*dist, *alone)));
  EXPECT_EQ(bad, 0) << "coupled fluid cells differing from the single block";
  worst = world().max(worst);
  EXPECT_LE(worst, 1e-12) << "force and torque per sphere, relative to the largest component";
  EXPECT_GT(std::abs(alone->solid_forces().force[0].x), 0.0);
  if (world().root())
    fmt::print("  6 spheres on the faces and across the wrap, {} ranks, 20 steps: identical cells, forces within "
               "{:.3g}\n", world().size(), worst);
}

// Grains replicated on every rank (bucket_small: 24 x 8 x 40 cells, ~350 grains, the wall fixed mid-x).
TEST(MpiCoupled, BucketSmallMonitorsAgree) {
  Scene s = load_scene(kScenes + "bucket_small.toml", {"suction.ramp_s=0.001"});
  Simulation dist(s, Backend::Cpu, Precision::Double, world());
  Simulation alone(s, Backend::Cpu, Precision::Double, serial_communicator());
  double worst = 0, worst_x = 0;
  for (int k = 0; k < 6; ++k) {
    dist.run(5), alone.run(5);
    worst = std::max(worst, world().max(monitor_difference(dist.monitors(), alone.monitors())));
    const Spheres a = dist.grains()->state(), b = alone.grains()->state();
    for (size_t i = 0; i < a.size(); ++i)
      for (int c = 0; c < 3; ++c) worst_x = std::max(worst_x, std::abs(a.position[i][c] - b.position[i][c]));
  }
  worst_x = world().max(worst_x);
  EXPECT_LE(worst, 1e-12) << "monitors, relative";
  EXPECT_LE(worst_x, 1e-15) << "grain positions, m";
  if (world().size() == 1) EXPECT_EQ(worst, 0.0);
  // Every rank holds the same grains bit for bit.
  const DemState st = dist.grains()->export_state();
  std::string bytes(reinterpret_cast<const char*>(st.position.data()), st.position.size() * sizeof(Vec3));
  bytes.append(reinterpret_cast<const char*>(st.history_spring.data()), st.history_spring.size() * sizeof(Vec3));
  std::string root = bytes;
  world().broadcast(root, 0);
  EXPECT_TRUE(world().sum(bytes == root ? 0.0 : 1.0) == 0.0) << "a rank's grains differ from rank 0's";
  if (world().root())
    fmt::print("  bucket_small on {} ranks, 30 steps: monitors within {:.3g}, positions within {:.3g} m\n",
               world().size(), worst, worst_x);
}

// A grain that crosses a face between two blocks while in contact keeps its contact history: it is driven at a
// constant speed across the face of rank 0's block (x = the start of block 1) and its tangential springs are
// followed through the crossing, against the single run's.
TEST(MpiCoupled, GrainCrossingAFaceKeepsItsContactHistory) {
  Scene s = load_scene(kScenes + "bucket_small.toml", {"suction.ramp_s=0.001"});
  const LatticeScene& L = s.lattice;
  const Decomposition d = decompose({{L.nx, L.ny, L.nz}}, std::max(2, world().size()), 0);
  const double face = d.start[1] * L.dx_m;  // (with one rank: where two ranks would meet)
  Simulation dist(s, Backend::Cpu, Precision::Double, world());
  Simulation alone(s, Backend::Cpu, Precision::Double, serial_communicator());
  const int steps = 40;
  // The grain nearest the face among those with a contact, sent across it in `steps` steps.
  DemState st = dist.grains()->export_state();
  int pick = -1;
  for (size_t i = 0; i < st.position.size(); ++i) {
    if (st.history_partner[i * kHistorySlots] == kNoPartner) continue;
    if (pick < 0 || std::abs(st.position[i].x - face) < std::abs(st.position[size_t(pick)].x - face)) pick = int(i);
  }
  ASSERT_GE(pick, 0);
  const size_t p = size_t(pick);
  const double x0 = st.position[p].x;
  // the face at mid-run, or sooner (the grain's contacts brake it within a step)
  const double v = (face > x0 ? 1 : -1) * std::max(2.0 * std::abs(face - x0) / (steps * L.dt_s), 0.02);
  st.velocity[p].x = v;
  dist.grains()->import_state(st);
  alone.grains()->import_state(st);
  auto partners = [&](const DemState& a) {
    std::vector<int> o;
    for (int k = 0; k < kHistorySlots; ++k)
      if (a.history_partner[p * kHistorySlots + size_t(k)] != kNoPartner)
        o.push_back(a.history_partner[p * kHistorySlots + size_t(k)]);
    return o;
  };
  const std::vector<int> before = partners(st);
  // A partner whose spring the grain keeps through the crossing, and how it compares with the single run.
  std::vector<int> kept = before;
  double spring_diff = 0;
  bool crossed = false;
  for (int k = 0; k < steps; ++k) {
    for (Simulation* sim : {&dist, &alone}) {  // driven at v (its contacts would stop it)
      DemState now = sim->grains()->export_state();
      now.velocity[p].x = v;
      sim->grains()->import_state(now);
    }
    dist.step(), alone.step();
    const DemState a = dist.grains()->export_state(), b = alone.grains()->export_state();
    const std::vector<int> now = partners(a);
    std::vector<int> still;
    for (int j : kept)
      if (std::find(now.begin(), now.end(), j) != now.end()) still.push_back(j);
    kept = still;
    EXPECT_EQ(now, partners(b)) << "step " << k << ": the partners differ from the single run";
    for (int slot = 0; slot < kHistorySlots; ++slot) {
      const size_t h = p * kHistorySlots + size_t(slot);
      for (int c = 0; c < 3; ++c) {
        const double sa = a.history_spring[h][c], sb = b.history_spring[h][c];
        spring_diff = std::max(spring_diff, std::abs(sa - sb) / std::max(1e-30, std::abs(sb)) * (sb != 0 || sa != 0));
      }
    }
    if ((a.position[p].x - face) * (x0 - face) < 0) crossed = true;
  }
  EXPECT_TRUE(crossed) << "the grain did not cross the face (x0 " << x0 << ", face " << face << ")";
  EXPECT_FALSE(kept.empty()) << "no contact lasted through the crossing";
  spring_diff = world().max(spring_diff);
  EXPECT_LE(spring_diff, 1e-9) << "tangential springs against the single run, relative";
  if (world().root())
    fmt::print("  grain {} from x = {:.5g} m across the face at {:.5g} m ({:.3g} m/s): {} of {} contacts kept, "
               "springs within {:.3g} of the single run\n", pick, x0, face, v, kept.size(), before.size(),
               spring_diff);
}

int main(int argc, char** argv) {
  g_world = &world_communicator(&argc, &argv);
  ::testing::InitGoogleTest(&argc, argv);
  if (!g_world->root()) {  // one rank reports (every rank's failures still fail its exit code)
    auto& l = ::testing::UnitTest::GetInstance()->listeners();
    delete l.Release(l.default_result_printer());
  }
  const int rc = RUN_ALL_TESTS();
  const bool failed = g_world->any(rc != 0);
  finalize_world();
  return failed ? 1 : 0;
}
