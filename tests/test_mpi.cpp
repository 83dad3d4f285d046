// The distributed run against the single-process run, under mpirun -np N (tests/CMakeLists.txt: N = 1, 2, 4,
// oversubscribed). Every rank also runs the whole scene alone (the scenes are small), so each compares its own
// block with the same cells of the single block, and the monitors with the single run's.
//   fluid: every population of every interior cell equal bit for bit (the halo exchange moves values, it adds
//          nothing), after odd and after even step counts;
//   monitors: equal within 1e-12 relative (sums over the cells are added per rank, then over the ranks: another
//          order of the same terms than the single block's; bit for bit with one rank);
//   grains (owned by the rank of their slab, ghosts near the faces, migrating with their state: DistributedDem):
//          without a fluid the distributed DEM equals the single DemSystem bit for bit (the same contacts in the same
//          order); coupled, the hydrodynamic force on each grain is the ranks' partial sums added at its owner, so
//          the forces, hence the grains, agree within round-off of the single run.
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
#include "grains/dem_distributed.hpp"
#include "parallel/communicator.hpp"
#include "sim/simulation.hpp"
#include "scoped_env.hpp"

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
// differently from the scalar cell (FMA contraction, fluid/cpu_rows.hpp). The same for the coupled step's cells that
// no solid covers. Read when a solver is made.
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
  ScalarPath scalar;  // bit for bit: the scalar functor on every cell (above)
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

// The single run of a scene whose grains a distributed run on these ranks holds: on several ranks with the cell walk
// (CAISSON_DEM_LIST=0), as the distributed DEM's (the same contacts in the same order, so the same history slots), on
// one with the defaults, as the distributed run's own DemSystem then.
Simulation single_run(const Scene& s) {
  ScopedEnv env{{"CAISSON_DEM_LIST", world().size() > 1 ? "0" : nullptr}};
  return Simulation(s, Backend::Cpu, Precision::Double, serial_communicator());
}

// bucket_small (24 x 8 x 40 cells, 345 grains, the wall fixed mid-x), grains distributed by slab: the monitors and
// the grains against the single run over 30 steps, and at every step the ownership: every grain owned by exactly
// one rank, the one whose slab holds its centre, and each rank's ghosts exactly the other ranks' grains within the
// halo distance of its slab.
TEST(MpiCoupled, BucketSmallMonitorsAgree) {
  Scene s = load_scene(kScenes + "bucket_small.toml", {"suction.ramp_s=0.001"});
  Simulation dist(s, Backend::Cpu, Precision::Double, world());
  Simulation alone = single_run(s);
  const auto* dd = dynamic_cast<const DistributedDem*>(dist.grains());
  ASSERT_EQ(dd != nullptr, world().size() > 1) << "the CPU backend distributes the grains on several ranks";
  const LatticeScene& L = s.lattice;
  const Decomposition d = decompose({{L.nx, L.ny, L.nz}}, world().size(), world().rank());
  double worst = 0, worst_x = 0;
  long long checked = 0, ghosts = 0;
  for (int k = 0; k < 30; ++k) {
    dist.step(), alone.step();
    if (k % 5 == 4) worst = std::max(worst, world().max(monitor_difference(dist.monitors(), alone.monitors())));
    const Spheres a = dist.grains()->state(), b = alone.grains()->state();
    for (size_t i = 0; i < a.size(); ++i)
      for (int c = 0; c < 3; ++c) worst_x = std::max(worst_x, std::abs(a.position[i][c] - b.position[i][c]));
    if (!dd) continue;
    // Ownership, recomputed here from the gathered positions and the decomposition.
    const double lo = d.start[size_t(world().rank())] * L.dx_m, hi = d.start[size_t(world().rank()) + 1] * L.dx_m;
    const double x_end = s.size_m.x;
    std::vector<int> own, near;
    for (size_t i = 0; i < a.size(); ++i) {
      const double x = a.position[i].x;
      int owner = 0;
      for (int r = 1; r < world().size(); ++r)
        if (x >= d.start[size_t(r)] * L.dx_m) owner = r;
      if (owner == world().rank()) own.push_back(int(i));
      else if (std::max({0.0, lo - x, x - (world().rank() + 1 == world().size() ? x_end : hi)}) < dd->halo())
        near.push_back(int(i));
    }
    EXPECT_EQ(world().sum(double(dd->owned_ids().size())), double(a.size())) << "grains owned over the ranks, step " << k;
    EXPECT_EQ(dd->owned_ids(), own) << "rank " << world().rank() << " owns other grains than its slab holds, step " << k;
    EXPECT_EQ(dd->ghost_ids(), near) << "rank " << world().rank() << ": ghosts other than the grains within the halo";
    ghosts += (long long)near.size();
    ++checked;
  }
  worst_x = world().max(worst_x);
  EXPECT_LE(worst, 1e-12) << "monitors, relative";
  EXPECT_LE(worst_x, 1e-15) << "grain positions, m";
  if (world().size() == 1) EXPECT_EQ(worst, 0.0);
  const double all_ghosts = world().sum(double(ghosts));
  if (dd) EXPECT_GT(all_ghosts, 0.0) << "no ghosts at all";
  if (dd) {  // a per-rank checkpoint holds this rank's grains, with their global ids
    const SimState cp = dist.export_state();
    EXPECT_EQ(cp.dem.id, dd->owned_ids());
    EXPECT_EQ(cp.dem.position.size(), cp.dem.id.size());
    EXPECT_EQ(world().sum(double(cp.dem.id.size())), double(dist.grains()->size()));
    EXPECT_EQ(cp.coupling.force.size(), 0u) << "bucket_small's wall is fixed: no coupled box";
  }
  if (world().root())
    fmt::print("  bucket_small on {} ranks, 30 steps: monitors within {:.3g}, positions within {:.3g} m; ownership and "
               "ghosts checked at {} steps ({:.0f} ghosts a step over the ranks)\n", world().size(), worst, worst_x,
               checked, checked ? all_ghosts / double(checked) : 0.0);
}

// The distributed DEM alone against the single DemSystem (its cell walk, CAISSON_DEM_LIST=0): grains thrown
// sideways in a box periodic in x (the split axis: they migrate across the faces between slabs and across the wrap
// from the last rank to the first) and y, a fixed block on the floor and a free lid falling on them. Every 10 steps the whole state gathered in global id
// order equals the single system's bit for bit (positions, velocities, forces, the live history slots: partner
// and spring), and so do the contacts, the sums, the watchdog's reduction and the boxes; at every step the
// ownership and the ghosts are those of the slabs. Half-way, each rank's part is exported and imported into a new
// system, which continues bit for bit.
namespace {
Spheres thrown_grains(DemConfig& c) {
  c.collision_time = 1e-3, c.restitution = 0.5, c.friction = 0.5, c.poisson = 0.25;
  c.dt = 1e-4;
  c.gravity = {0, 0, -9.81};
  c.lo = {0, 0, 0}, c.hi = {0.024, 0.008, 0.03};
  c.periodic = {true, true, false};
  add_domain_planes(c);
  c.boxes.push_back(BoxWall{{0.010, 0.0, 0.0}, {0.0125, 0.008, 0.005}});
  BoxWall lid{{0.002, 0.0, 0.019}, {0.009, 0.008, 0.021}};
  lid.free_z = true, lid.mass = 1e-3, lid.applied_force_z = -0.02;
  c.boxes.push_back(lid);
  Spheres s;
  int k = 0;
  for (int iz = 0; iz < 6; ++iz)
    for (int iy = 0; iy < 3; ++iy)
      for (int ix = 0; ix < 9; ++ix, ++k) {
        const Vec3 x{(ix + 0.5) * 0.024 / 9, (iy + 0.5) * 0.008 / 3, 0.0015 + 0.0026 * iz};
        if (x.x > 0.0085 && x.x < 0.014 && x.z < 0.0065) continue;  // the block
        const double r = 0.0009 + 0.0003 * std::abs(std::sin(1.7 * k));
        s.add(x, r, 2650, {0.3 * std::sin(7.0 * k), 0.05 * std::cos(3.0 * k), -0.02}, {0, 10 * std::sin(5.0 * k), 0});
      }
  return s;
}
void same_vec3s(const Vec3& a, const Vec3& b, long long& bad) { bad += std::memcmp(&a, &b, sizeof(Vec3)) != 0; }
// Bitwise equality of the states that matter (the live history slots only: the springs left in empty slots are
// never read).
long long state_differences(const DemState& a, const DemState& b) {
  long long bad = 0;
  auto same = [&](const void* p, const void* q, size_t n) { bad += std::memcmp(p, q, n) != 0; };
  auto vec = [&](const std::vector<Vec3>& p, const std::vector<Vec3>& q) {
    if (p.size() != q.size()) ++bad;
    else same(p.data(), q.data(), p.size() * sizeof(Vec3));
  };
  for (auto m : {&DemState::position, &DemState::velocity, &DemState::angular_velocity, &DemState::force,
                 &DemState::torque, &DemState::displacement, &DemState::box_force})
    vec(a.*m, b.*m);
  bad += a.coordination != b.coordination;
  bad += a.contact_force_sum != b.contact_force_sum || a.max_overlap != b.max_overlap;
  bad += a.history_partner != b.history_partner;
  for (size_t h = 0; h < a.history_partner.size() && h < b.history_partner.size(); ++h)
    if (a.history_partner[h] != kNoPartner) same(&a.history_spring[h], &b.history_spring[h], sizeof(Vec3));
  bad += a.boxes.size() != b.boxes.size();
  for (size_t k = 0; k < a.boxes.size() && k < b.boxes.size(); ++k) {
    same(&a.boxes[k].lo, &b.boxes[k].lo, sizeof(Vec3));
    same(&a.boxes[k].velocity_z, &b.boxes[k].velocity_z, sizeof(double));
  }
  same(a.box_force_z.data(), b.box_force_z.data(), sizeof(double) * kMaxBoxes);
  bad += a.steps != b.steps || a.wrapped != b.wrapped;
  return bad;
}
}  // namespace

TEST(MpiGrains, DistributedDemEqualsTheSingleSystemBitForBit) {
  DemConfig c;
  const Spheres s = thrown_grains(c);
  const int R = world().size(), me = world().rank();
  std::vector<double> edges;
  for (int r = 0; r <= R; ++r) edges.push_back(c.lo.x + (c.hi.x - c.lo.x) * r / R);
  edges.back() = c.hi.x;
  auto dist = std::make_unique<DistributedDem>(c, s, world(), edges, 0.0);
  auto alone = [&] {  // the cell walk, as the distributed DEM's (the default list visits the contacts in another order)
    ScopedEnv env{{"CAISSON_DEM_LIST", "0"}};
    return make_dem_cpu(c, s);
  }();
  long long bad = 0, ownership = 0, ghost_sets = 0, ghosts = 0, contacts = 0;
  const double L = c.hi.x - c.lo.x;
  auto check_ownership = [&](const DemState& g) {
    std::vector<int> own, near;
    for (size_t i = 0; i < g.position.size(); ++i) {
      const double x = g.position[i].x - L * std::floor(g.position[i].x / L);
      int owner = 0;
      for (int r = 1; r < R; ++r)
        if (x >= edges[size_t(r)]) owner = r;
      double dmin = 1e300;
      for (double img : {x - L, x, x + L}) dmin = std::min(dmin, std::max({0.0, edges[size_t(me)] - img, img - edges[size_t(me) + 1]}));
      if (owner == me) own.push_back(int(i));
      else if (dmin < dist->halo()) near.push_back(int(i));
    }
    ownership += dist->owned_ids() != own;
    ownership += world().sum(double(dist->owned_ids().size())) != double(g.position.size());
    ghost_sets += dist->ghost_ids() != near;
    ghosts += (long long)near.size();
  };
  std::unique_ptr<DistributedDem> resumed;
  for (int step = 1; step <= 300; ++step) {
    const int sub = step % 3 == 0 ? 3 : 1;  // one advance() of several DEM steps too
    dist->advance(sub), alone->advance(sub);
    if (resumed) resumed->advance(sub);
    const DemState a = dist->export_state(), b = alone->export_state();
    check_ownership(a);
    if (step % 10 == 0 || step == 1) {
      bad += state_differences(a, b);
      if (resumed) bad += state_differences(resumed->export_state(), b);
      const std::vector<ContactRecord> ca = dist->contacts(), cb = alone->contacts();
      contacts += (long long)cb.size();
      bad += ca.size() != cb.size();
      for (size_t q = 0; q < ca.size() && q < cb.size(); ++q) {
        const ContactRecord &x = ca[q], &y = cb[q];
        bad += x.i != y.i || x.j != y.j || x.sliding != y.sliding || std::memcmp(&x.overlap, &y.overlap, sizeof(double));
        same_vec3s(x.point, y.point, bad), same_vec3s(x.normal_force, y.normal_force, bad);
        same_vec3s(x.tangential_force, y.tangential_force, bad);
      }
      const DemSums sa = dist->sums(), sb = alone->sums();
      bad += std::memcmp(&sa, &sb, sizeof(DemSums)) != 0;
      const DemWatch wa = dist->watch(), wb = alone->watch();
      bad += wa.max_overlap != wb.max_overlap || wa.max_overlap_id != wb.max_overlap_id;
      for (int k = 0; k < 2; ++k) {
        const Vec3 fa = dist->box_force(k), fb = alone->box_force(k);
        bad += std::memcmp(&fa, &fb, sizeof(Vec3)) != 0;
      }
      const Spheres pa = dist->state(), pb = alone->state();
      bad += pa.density != pb.density || pa.radius != pb.radius;
    }
    if (step == 150) {  // a per-rank checkpoint: each rank's part into a new system
      resumed = std::make_unique<DistributedDem>(c, s, world(), edges, 0.0);
      resumed->import_part(dist->export_part());
    }
  }
  const double migrated = world().sum(double(dist->traffic().migrated));
  const double all_bad = world().sum(double(bad));
  EXPECT_EQ(all_bad, 0.0) << "differences from the single system";
  EXPECT_EQ(world().sum(double(ownership)), 0.0) << "steps where a rank owned other grains than its slab holds";
  EXPECT_EQ(world().sum(double(ghost_sets)), 0.0) << "steps where a rank's ghosts were not the grains within the halo";
  EXPECT_GT(contacts, 1000) << "the grains hardly touch";
  const double all_ghosts = world().sum(double(ghosts));
  if (R > 1) {
    EXPECT_GT(migrated, 20.0) << "the test is meant to move grains between ranks";
    EXPECT_GT(all_ghosts, 0.0);
  }
  const DemState end = alone->export_state();
  EXPECT_LT(end.boxes[1].lo.z, 0.0185) << "the lid did not come down";
  if (world().root())
    fmt::print("  {} grains thrown sideways, {} ranks, 300 DEM steps: {:.0f} differences from the single system "
               "(checked every 10 steps, {} contacts; the part resumed at step 150 included), {:.0f} migrations, {:.1f} "
               "ghosts a step over the ranks\n", s.size(), R, all_bad, contacts, migrated, all_ghosts / 300.0);
}

// A grain that crosses a face between two blocks while in contact keeps its contact history: it is driven at a
// constant speed across the face of rank 0's block (x = the start of block 1) and its tangential springs are
// followed through the crossing, against the single run's. On several ranks its owner changes during a step (the
// migration inside the DEM step moves the grain with its history to the rank of its new slab), and the springs of
// the contacts it keeps through the crossing still match the single run's: the history went with it (a lost history
// restarts a spring from zero, off by far more than the tolerance).
TEST(MpiCoupled, GrainCrossingAFaceKeepsItsContactHistory) {
  Scene s = load_scene(kScenes + "bucket_small.toml", {"suction.ramp_s=0.001"});
  const LatticeScene& L = s.lattice;
  const Decomposition d = decompose({{L.nx, L.ny, L.nz}}, std::max(2, world().size()), 0);
  const double face = d.start[1] * L.dx_m;  // (with one rank: where two ranks would meet)
  Simulation dist(s, Backend::Cpu, Precision::Double, world());
  Simulation alone = single_run(s);
  const auto* dd = dynamic_cast<const DistributedDem*>(dist.grains());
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
  // The rank owning the grain (every rank gets the answer).
  auto owner = [&]() -> int {
    if (!dd) return 0;
    const std::vector<int>& own = dd->owned_ids();
    const bool mine = std::binary_search(own.begin(), own.end(), pick);
    const double count = world().sum(mine ? 1.0 : 0.0), who = world().sum(mine ? double(world().rank()) : 0.0);
    return count == 1 ? int(who) : -1;
  };
  const std::vector<int> before = partners(st);
  // A partner whose spring the grain keeps through the crossing, and how it compares with the single run.
  std::vector<int> kept = before;
  double spring_diff = 0;
  bool crossed = false;
  int owner_changes = 0, owner0 = owner(), owner1 = owner0;
  for (int k = 0; k < steps; ++k) {
    for (Simulation* sim : {&dist, &alone}) {  // driven at v (its contacts would stop it)
      DemState now = sim->grains()->export_state();
      now.velocity[p].x = v;
      sim->grains()->import_state(now);
    }
    const int was = owner();
    ASSERT_GE(was, 0) << "the grain is owned by no rank or by several";
    dist.step(), alone.step();
    const int is = owner();  // the step's DEM steps moved it, if it changed (import_state above moved nothing)
    ASSERT_GE(is, 0) << "the grain is owned by no rank or by several";
    if (is != was) ++owner_changes, owner1 = is;
    const DemState a = dist.grains()->export_state(), b = alone.grains()->export_state();
    const std::vector<int> now = partners(a);
    std::vector<int> still;
    for (int j : kept)
      if (std::find(now.begin(), now.end(), j) != now.end()) still.push_back(j);
    kept = still;
    EXPECT_EQ(now, partners(b)) << "step " << k << ": the partners differ from the single run";
    for (int slot = 0; slot < kHistorySlots; ++slot) {
      const size_t h = p * kHistorySlots + size_t(slot);
      if (b.history_partner[h] == kNoPartner) continue;  // an empty slot (its spring is never read)
      for (int c = 0; c < 3; ++c) {
        const double sa = a.history_spring[h][c], sb = b.history_spring[h][c];
        spring_diff = std::max(spring_diff, std::abs(sa - sb) / std::max(1e-30, std::abs(sb)) * (sb != 0 || sa != 0));
      }
    }
    if ((a.position[p].x - face) * (x0 - face) < 0) crossed = true;
  }
  EXPECT_TRUE(crossed) << "the grain did not cross the face (x0 " << x0 << ", face " << face << ")";
  EXPECT_FALSE(kept.empty()) << "no contact lasted through the crossing";
  if (world().size() > 1) {
    EXPECT_EQ(owner_changes, 1) << "the grain should have moved from one rank to the next once";
    EXPECT_EQ(owner0, face > x0 ? 0 : 1);
    EXPECT_EQ(owner1, face > x0 ? 1 : 0);
  }
  spring_diff = world().max(spring_diff);
  EXPECT_LE(spring_diff, 1e-9) << "tangential springs against the single run, relative";
  if (world().root())
    fmt::print("  grain {} from x = {:.5g} m across the face at {:.5g} m ({:.3g} m/s): owner rank {} -> {}, {} of {} "
               "contacts kept, springs within {:.3g} of the single run\n", pick, x0, face, v, owner0, owner1,
               kept.size(), before.size(), spring_diff);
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
