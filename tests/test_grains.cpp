// Grains (DEM) on the CPU: contact coefficients of the seed, analytic impacts, the incline, conservation,
// a poured bed, the scene keys and the bed file.
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <set>
#include <utility>
#include <gtest/gtest.h>
#include <fmt/format.h>
#include "core/error.hpp"
#include "core/scene.hpp"
#include "grains/bed.hpp"
#include "grain_pour.hpp"
#include "scoped_env.hpp"
#include "grains/dem_system.hpp"
#include "grains/kernels.hpp"
#include "validate/cases.hpp"

using namespace caisson;

namespace {
constexpr double kPi = 3.14159265358979323846;
void expect_pass(const ValidationResult& r) {
  std::printf("  %s: rel_error %.3e (tolerance %.3e), %.2f s\n", r.case_name.c_str(), r.rel_error, r.tolerance,
              r.wall_seconds);
  for (auto& [k, v] : r.metrics) std::printf("    %s = %.6g\n", k.c_str(), v);
  EXPECT_TRUE(r.passed) << r.case_name << " rel_error " << r.rel_error << " > " << r.tolerance;
}
std::string tmp_path(const std::string& name) { return ::testing::TempDir() + name; }
}  // namespace

// CASES.md: the seed's parameters give these stiffnesses (largest sphere, D = 3.3 mm, rho 2650, T_C = 88 x 1e-5 s).
TEST(GrainsLaw, SeedCoefficients) {
  const ContactLaw L = make_contact_law(88e-5, 0.926, 0.16, 0.245);
  const double r = 1.65e-3, m = 2650 * 4.0 / 3.0 * kPi * r * r * r;
  const ContactCoefficients pp = contact_coefficients(L, pair_mass(m, m));
  const ContactCoefficients pw = contact_coefficients(L, m);
  EXPECT_NEAR(pp.kn, 318, 0.5);
  EXPECT_NEAR(pw.kn, 636, 1.0);
  EXPECT_NEAR(pp.kt, 273, 1.0);
  EXPECT_NEAR(pw.kt, 547, 1.0);
  EXPECT_NEAR(pp.dn, 4.35e-3, 0.01e-3);
  EXPECT_NEAR(pw.dn, 8.71e-3, 0.01e-3);
  EXPECT_NEAR(pp.dt, 4.04e-3, 0.01e-3);
  EXPECT_NEAR(pw.dt, 8.08e-3, 0.01e-3);
  EXPECT_NEAR(L.kappa, 2 * (1 - 0.245) / (2 - 0.245), 1e-15);
}

TEST(GrainsValidation, HeadOnImpact) { expect_pass(validate_dem_impact(ValidateOptions{})); }
TEST(GrainsValidation, ObliqueImpact) {
  ValidateOptions o;
  o.quick = true;
  expect_pass(validate_dem_oblique(o));
}
TEST(GrainsValidation, Incline) { expect_pass(validate_dem_incline(ValidateOptions{})); }

TEST(Grains, TimeStepAboveTenthOfCollisionTimeIsAnError) {
  DemConfig c;
  c.collision_time = 1e-3;
  c.dt = 1.01e-4;
  c.lo = {0, 0, 0};
  c.hi = {1, 1, 1};
  Spheres s;
  s.add({0.5, 0.5, 0.5}, 0.01, 1000);
  EXPECT_THROW(DemSystem::create(c, s, Backend::Cpu), InputError);
  c.dt = 1e-4;
  EXPECT_NO_THROW(DemSystem::create(c, s, Backend::Cpu));
}

// A dense gas in a periodic box without gravity, with friction and damping: total momentum (linear and,
// spin included, angular) stays at its initial value to round-off.
namespace {
Spheres random_gas(int n, double side, double r, unsigned seed, double speed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  Spheres s;
  const int per = int(std::ceil(std::cbrt(double(n))));
  const double a = side / per;
  for (int k = 0; k < n; ++k) {
    Vec3 x{(k % per + 0.5) * a, (k / per % per + 0.5) * a, (k / per / per + 0.5) * a};
    s.add(x, r * (0.9 + 0.2 * u(rng)), 2650, speed * Vec3{u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5},
          (speed / r) * Vec3{u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5});
  }
  return s;
}
DemConfig periodic_box(double side, double e, double mu) {
  DemConfig c;
  c.collision_time = 1e-3;
  c.restitution = e;
  c.friction = mu;
  c.poisson = 0.245;
  c.dt = 1e-3 / 40;
  c.lo = {0, 0, 0};
  c.hi = {side, side, side};
  c.periodic = {true, true, true};
  return c;
}
}  // namespace

TEST(Grains, MomentumConservedInPeriodicBox) {
  const double side = 0.03, r = 1.5e-3;
  Spheres s = random_gas(343, side, r, 3, 0.5);
  auto dem = DemSystem::create(periodic_box(side, 0.8, 0.3), s, Backend::Cpu);
  const DemSums s0 = dem->sums();
  double pscale = 0;
  for (size_t i = 0; i < s.size(); ++i)
    pscale += 2650 * 4.0 / 3.0 * kPi * std::pow(s.radius[i], 3) * length(s.velocity[i]);
  dem->advance(4000);
  const DemSums s1 = dem->sums();
  const auto contacts = dem->contacts();
  std::printf("  momentum drift %.3e of sum |p| = %.3e; %zu contacts now\n", length(s1.momentum - s0.momentum) / pscale,
              pscale, contacts.size());
  EXPECT_LT(length(s1.momentum - s0.momentum), 1e-13 * pscale);
  EXPECT_LT(s1.kinetic(), 0.5 * s0.kinetic());  // many inelastic, frictional collisions: it cools
  EXPECT_GT(contacts.size(), 0u);
}

// The contact kernel's ways through the candidates (CAISSON_DEM_FILTER: a float test in cell order first;
// CAISSON_DEM_BATCH: the touching ones listed, then evaluated) give the same state bit for bit: the same contacts in
// the same order. A dense frictional gas (512 spheres, 10 cells a side, periodic: the float test applies), 3000 steps.
// The cell walk's ways (CAISSON_DEM_LIST=0; the list's: NeighbourListWaysGiveTheSameStateBitForBit).
namespace {
// Positions, velocities and spins whose components differ in any bit between two states of the same spheres.
int differing_components(const Spheres& a, const Spheres& b) {
  int differ = 0;
  for (size_t i = 0; i < a.size(); ++i)
    for (int k = 0; k < 3; ++k)
      differ += a.position[i][k] != b.position[i][k] || a.velocity[i][k] != b.velocity[i][k] ||
                a.angular_velocity[i][k] != b.angular_velocity[i][k];
  return differ;
}
}  // namespace

TEST(Grains, ContactVariantsGiveTheSameStateBitForBit) {
  const double side = 0.03, r = 1.5e-3;
  const Spheres s = random_gas(512, side, r, 5, 0.5);
  auto run = [&](const char* filter, const char* batch) {
    auto dem = [&] {
      ScopedEnv env{{"CAISSON_DEM_FILTER", filter}, {"CAISSON_DEM_BATCH", batch}, {"CAISSON_DEM_LIST", "0"}};
      return DemSystem::create(periodic_box(side, 0.8, 0.3), s, Backend::Cpu);
    }();
    EXPECT_EQ(dem->neighbour_list_builds(), 0);
    dem->advance(3000);
    return std::make_pair(dem->state(), dem->contacts().size());
  };
  const auto [ref, contacts] = run("0", "0");
  std::printf("  %zu contacts at the end\n", contacts);
  EXPECT_GT(contacts, 20u);
  for (auto [f, b] : {std::pair{"1", "0"}, std::pair{"0", "1"}, std::pair{"1", "1"}}) {
    const auto [st, nc] = run(f, b);
    EXPECT_EQ(nc, contacts) << "filter " << f << " batch " << b;
    EXPECT_EQ(differing_components(st, ref), 0) << "filter " << f << " batch " << b;
  }
}

// The float test keeps every contact, also across a wide periodic axis, where a partner's coordinates are a period
// larger than the particle's: pairs 1e-9 m inside contact (spheres of 1.35 to 1.65 mm) across the periodic x face of a
// 1.2 m box, and inside it, far from the corner, all pass; pairs 1e-5 m apart do not.
TEST(Grains, FloatCandidateTestKeepsEveryContact) {
  ContactForces k{};
  k.g.lo = {-0.2, 0, 0};
  k.g.n[0] = 360, k.g.n[1] = 10, k.g.n[2] = 10;
  k.g.inv_cell[0] = k.g.inv_cell[1] = k.g.inv_cell[2] = 300;
  k.g.periodic[0] = 1, k.g.period[0] = 1.2;
  k.period_f[0] = 1.2f;
  k.max_radius = 1.65e-3;
  k.wrapped = 1;
  ASSERT_TRUE(k.filter_allowed());
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0, 1);
  int kept = 0, apart = 0;
  const int pairs = 20000;
  for (int t = 0; t < pairs; ++t) {
    const double ri = 1.35e-3 + 3e-4 * u(rng), rj = 1.35e-3 + 3e-4 * u(rng);
    const bool across = t % 2 == 0;  // i just inside the lower x face, j across it (near x = lo + 1.2)
    const Vec3 xi{across ? -0.2 + 1e-3 * u(rng) : 0.3 + 0.5 * u(rng), 0.01 + 0.01 * u(rng), 0.01 + 0.01 * u(rng)};
    const double th = kPi * u(rng), ph = 2 * kPi * u(rng);
    const Vec3 n{-std::fabs(std::sin(th) * std::cos(ph)), std::sin(th) * std::sin(ph), std::cos(th)};
    for (double gap : {-1e-9, 1e-5}) {  // centre distance ri + rj + gap
      Vec3 xj = xi + (ri + rj + gap) * n;
      if (across && xj.x < -0.2) xj.x += 1.2;
      const Vec3 dj = xj - k.g.lo;
      const PosRadius o{float(dj.x), float(dj.y), float(dj.z), float(rj)};
      k.sorted_xr = &o;
      const ContactForces::Self si{xi, {}, {}, ri, 1.0};
      const bool near = k.near_in_float(k.self_float(si), 0);
      if (gap < 0) kept += near;
      else apart += near;
    }
  }
  EXPECT_EQ(kept, pairs);
  EXPECT_EQ(apart, 0);
}

// An elastic (e = 1) frictionless gas: no energy gained over 1e5 steps beyond 1e-3 relative. The energy is
// kinetic plus the springs' 1/2 k_n delta^2 (from the contact list), T_C = 88 steps as in the seed.
namespace {
double total_energy(const DemSystem& dem) {
  double e = dem.sums().kinetic();
  for (auto& c : dem.contacts()) e += 0.5 * length(c.normal_force) * c.overlap;
  return e;
}
}  // namespace
TEST(Grains, ElasticGasGainsNoEnergy) {
  const double side = 0.012, r = 1.2e-3;
  Spheres s = random_gas(27, side, r, 5, 0.2);
  DemConfig c = periodic_box(side, 1.0, 0.0);
  c.dt = c.collision_time / 88;
  auto dem = DemSystem::create(c, s, Backend::Cpu);
  const double e0 = total_energy(*dem);
  double emax = e0;
  for (int k = 0; k < 100; ++k) {
    dem->advance(1000);
    emax = std::max(emax, total_energy(*dem));
  }
  const double e1 = total_energy(*dem);
  std::printf("  E0 %.6e, E(1e5 steps) %.6e, largest sample %.6e (rel %.3e)\n", e0, e1, emax, (emax - e0) / e0);
  EXPECT_EQ(dem->step_count(), 100000);
  EXPECT_LT((emax - e0) / e0, 1e-3);
  EXPECT_GT(e1 / e0, 0.99);  // and none lost either
}

TEST(Grains, HistoryOverflowIsReported) {
  // 20 tiny spheres piled onto one big one with large overlaps: more contacts than history slots.
  DemConfig c;
  c.collision_time = 1e-3;
  c.dt = 1e-4;
  c.lo = {-0.1, -0.1, -0.1};
  c.hi = {0.1, 0.1, 0.1};
  Spheres s;
  s.add({0, 0, 0}, 0.01, 1000);
  for (int k = 0; k < 20; ++k) {
    const double a = 2 * kPi * k / 20;
    s.add({0.0105 * std::cos(a), 0.0105 * std::sin(a), 0}, 0.001, 1000);
  }
  try {
    DemSystem::create(c, s, Backend::Cpu);
    FAIL() << "no overflow reported";
  } catch (const InstabilityError& e) {
    EXPECT_NE(std::string(e.what()).find("history slots"), std::string::npos);
  }
}

TEST(Grains, BoxWallStopsSphereAndFreeBoxIsPushed) {
  DemConfig c;
  c.collision_time = 1e-3;
  c.restitution = 0.5;
  c.dt = 2e-5;
  c.lo = {-0.02, -0.02, -0.02};
  c.hi = {0.02, 0.02, 0.02};
  c.cell_size = 0.01;  // few cells: one sphere
  BoxWall b;
  b.lo = {0.0, -0.01, -0.01};
  b.hi = {0.01, 0.01, 0.01};
  b.free_z = false;
  c.boxes.push_back(b);
  Spheres s;
  s.add({-0.002, 0, 0}, 0.001, 1000, {0.1, 0, 0});  // hits the x- face of the box
  auto dem = DemSystem::create(c, s, Backend::Cpu);
  dem->advance(2000);
  const Spheres st = dem->state();
  EXPECT_NEAR(st.velocity[0].x, -0.05, 0.0015);  // rebound with e = 0.5
  // A free box under an upward applied force lifts off a sphere resting below it... here: a box with mass is
  // pushed along z by a sphere hitting its bottom face; momentum is exchanged.
  DemConfig c2 = c;
  c2.restitution = 1.0;
  c2.boxes[0].free_z = true;
  c2.boxes[0].mass = 2650 * 4.0 / 3.0 * kPi * 1e-9;  // the sphere's own mass
  Spheres s2;
  s2.add({0.005, 0, -0.012}, 0.001, 2650, {0, 0, 0.1});
  auto dem2 = DemSystem::create(c2, s2, Backend::Cpu);
  dem2->advance(2000);
  // Equal masses, elastic: the sphere stops and the box takes its velocity.
  EXPECT_NEAR(dem2->box(0).velocity_z, 0.1, 0.002);
  EXPECT_NEAR(dem2->state().velocity[0].z, 0.0, 0.002);
}

TEST(Grains, SubCyclingHoldsHydrodynamicForce) {
  // A force held over sub-steps acts like any body force: a free sphere accelerates at F/m.
  DemConfig c;
  c.collision_time = 1e-3;
  c.dt = 1e-4;
  c.lo = {-1, -1, -1};
  c.hi = {1, 1, 1};
  c.cell_size = 0.5;
  Spheres s;
  s.add({0, 0, 0}, 0.01, 1000);
  auto dem = DemSystem::create(c, s, Backend::Cpu);
  const double m = 1000 * 4.0 / 3.0 * kPi * 1e-6;
  dem->set_hydrodynamic({Vec3{m * 2.0, 0, 0}}, {Vec3{0, 0, 0}});
  for (int k = 0; k < 10; ++k) dem->advance(10);  // 10 fluid steps of 10 DEM steps
  EXPECT_NEAR(dem->state().velocity[0].x, 2.0 * 0.01, 1e-12);
  EXPECT_NEAR(dem->state().position[0].x, 0.5 * 2.0 * 0.01 * 0.01, 1e-12);
}

TEST(GrainsValidation, PourQuick) {  // 1000 spheres; the full 2000-sphere pour is test_grains_long
  ValidateOptions o;
  o.quick = true;
  expect_pass(validate_dem_pour(o));
}

// ---- The neighbour list (CAISSON_DEM_LIST) against the cell walk ----
namespace {
// A system made with CAISSON_DEM_LIST=list (nullptr: unset, the default; "0": the cell walk).
std::unique_ptr<DemSystem> dem_with_list(const DemConfig& c, const Spheres& s, const char* list) {
  ScopedEnv env{{"CAISSON_DEM_LIST", list}};
  return DemSystem::create(c, s, Backend::Cpu);
}
std::set<std::pair<int, int>> contact_pairs(const DemSystem& dem) {  // walls included (j < 0)
  std::set<std::pair<int, int>> p;
  for (auto& c : dem.contacts()) p.insert({c.i, c.j});
  return p;
}
// `calls` advances of `steps` steps each with the list (skin `skin`) and without; after each, the coordination of
// every particle and the set of contact pairs compared. The largest differences at the end relative to the largest
// displacement, speed and spin.
struct ListAgreement {
  int calls_differ = 0;  // calls after which the contacts differed
  long long contacts = 0, builds = 0;
  double dx = 0, dv = 0, dw = 0;
};
ListAgreement compare_with_list(const DemConfig& c, const Spheres& s, const char* skin, int calls, int steps) {
  auto walk = dem_with_list(c, s, "0"), listed = dem_with_list(c, s, skin);
  EXPECT_EQ(walk->neighbour_list_builds(), 0);
  EXPECT_EQ(listed->neighbour_list_builds(), 1);  // the first force evaluation's
  ListAgreement a;
  for (int k = 0; k < calls; ++k) {
    walk->advance(steps);
    listed->advance(steps);
    const auto pairs = contact_pairs(*walk);
    a.contacts += (long long)pairs.size();
    a.calls_differ += walk->coordination() != listed->coordination() || pairs != contact_pairs(*listed);
  }
  a.builds = listed->neighbour_list_builds();
  const StateDifference d = state_difference(*walk, *listed);
  a.dx = d.dx / d.xs, a.dv = d.dv / d.vs, a.dw = d.dw / d.ws;
  std::printf("  skin %s: %d x %d steps, %lld contacts sampled, %lld list builds; differences at the end: "
              "|dx| %.3e of the largest displacement, |dv| %.3e of the largest speed, |dw| %.3e of the largest spin\n",
              skin, calls, steps, a.contacts, a.builds, a.dx, a.dv, a.dw);
  return a;
}
}  // namespace

// With the list the contacts are the cell walk's after every call, and the trajectories agree to round-off: the
// contacts of a particle come in another order (the list's is the cell walk's at its build, and the list's grid has
// cells wider by the skin), so its sums differ in the last bits, and in a dense, colliding bed such differences grow
// over the steps. Two beds: the dense frictional gas of the periodic box (512 spheres moving at up to 0.5 m/s, many
// crossing cells and the periodic faces), compared after every step, and the 1000-sphere pour (gravity, floor and
// walls, periodic x), every 10 steps. Tolerances: the differences relative to the largest displacement, speed and spin
// at most 1e-10 (seen: 1e-13 and below; an error in the contacts, a missed or a spurious one, gives 1e-3 or more).
// The list is built again now and then, not every step.
TEST(Grains, NeighbourListGivesTheCellWalksContacts) {
  {
    const double side = 0.03, r = 1.5e-3;
    const Spheres s = random_gas(512, side, r, 5, 0.5);
    const ListAgreement a = compare_with_list(periodic_box(side, 0.8, 0.3), s, "0.1", 400, 1);
    EXPECT_EQ(a.calls_differ, 0);
    EXPECT_GT(a.contacts, 400 * 20);
    EXPECT_GT(a.builds, 5);
    EXPECT_LT(a.builds, 400 / 4);
    EXPECT_LT(a.dx, 1e-10);
    EXPECT_LT(a.dv, 1e-10);
    EXPECT_LT(a.dw, 1e-10);
  }
  {
    DemConfig c;
    Spheres s;
    pour_bed(1000, c, s);
    const ListAgreement a = compare_with_list(c, s, "0.1", 100, 10);
    EXPECT_EQ(a.calls_differ, 0);
    EXPECT_GT(a.contacts, 100 * 100);
    EXPECT_GT(a.builds, 5);
    EXPECT_LT(a.builds, 1000 / 4);
    EXPECT_LT(a.dx, 1e-10);
    EXPECT_LT(a.dv, 1e-10);
    EXPECT_LT(a.dw, 1e-10);
  }
}

// A sphere shot along x through a periodic face into a row of resting spheres at 0.006 of a diameter a step, with a
// skin of 0.02 diameters: it moves more than half the skin every two steps, so only the check's rebuilds within each
// call (no host in between) let the list follow it. Its contacts, and those down the row, are the cell walk's after
// every step; a missed rebuild misses the first impact.
TEST(Grains, NeighbourListFollowsAFastSphere) {
  const double D = 3e-3, L = 12 * D;
  DemConfig c;
  c.collision_time = 8.8e-4;
  c.restitution = 0.9;
  c.friction = 0.3;
  c.poisson = 0.245;
  c.dt = 8.8e-4 / 40;
  c.lo = {0, 0, 0};
  c.hi = {L, 4 * D, 4 * D};
  c.periodic = {true, false, false};
  add_domain_planes(c);
  Spheres s;
  const double speed = 0.006 * D / c.dt;
  s.add({L - 1.5 * D, 2 * D, 2 * D}, 0.5 * D, 2650, {speed, 0, 0});  // crosses x = L after 250 steps
  for (int k = 0; k < 6; ++k)  // at 1.3 diameters, slightly off the line
    s.add({(1 + 1.3 * k) * D, 2 * D + 0.05 * D * (k % 2 ? 1 : -1), 2 * D}, 0.5 * D, 2650);
  auto walk = dem_with_list(c, s, "0"), listed = dem_with_list(c, s, "0.02");
  int differ = 0, projectile = 0, row_end = 0;
  const int steps = 2000;
  for (int k = 0; k < steps; ++k) {
    walk->advance(1);
    listed->advance(1);
    const auto a = walk->coordination(), b = listed->coordination();
    differ += a != b || contact_pairs(*walk) != contact_pairs(*listed);
    projectile += a[0];
    row_end += a[6];
  }
  const long long builds = listed->neighbour_list_builds();
  std::printf("  %d steps: projectile in contact %d steps, the row's last sphere %d; %lld list builds\n", steps,
              projectile, row_end, builds);
  EXPECT_EQ(differ, 0);
  EXPECT_GT(projectile, 20);  // its impact, about a collision time (40 steps)
  EXPECT_GT(row_end, 10);     // the impulse went down the row
  EXPECT_GT(builds, 250);     // every two steps during the approach and on
}

// A lone sphere crossing a periodic face: the list is built again exactly when it has moved more than half the skin
// since the last build (every 4 steps: 3.5 of its steps make half the skin), neither at the wrap (its position jumps
// by a period) nor later.
TEST(Grains, NeighbourListRebuildsByDisplacementAcrossAPeriodicFace) {
  const double D = 3e-3, L = 10 * D, skin = 0.1 * D;
  DemConfig c = periodic_box(L, 0.9, 0.3);
  Spheres s;
  s.add({L - 0.42 * D, 0.5 * L, 0.5 * L}, 0.5 * D, 2650, {0.5 * skin / 3.5 / c.dt, 0, 0});  // wraps at step 30
  auto dem = dem_with_list(c, s, "0.1");
  ASSERT_EQ(dem->neighbour_list_builds(), 1);
  int wrapped_at = -1, wrong = 0;
  for (int k = 1; k <= 200; ++k) {
    dem->advance(1);
    if (wrapped_at < 0 && dem->state().position[0].x < 0.5 * L) wrapped_at = k;
    wrong += dem->neighbour_list_builds() != 1 + k / 4;
  }
  std::printf("  wrapped at step %d; %lld builds in 200 steps\n", wrapped_at, dem->neighbour_list_builds());
  EXPECT_GT(wrapped_at, 0);
  EXPECT_NE(wrapped_at % 4, 0);  // a wrap that rebuilt would show
  EXPECT_EQ(wrong, 0);
}

// More partners within the skin than list slots: 41 spheres on a sphere of 2.1 radii about an equal one (all within
// its skin of 0.1 diameters, none touching it; they overlap each other by about 0.4 of a diameter, far more than the
// slots allow for): reported, as the history's overflow is, naming the list and its remedy; the cell walk runs the
// same bed.
TEST(Grains, NeighbourListOverflowIsReported) {
  DemConfig c;
  c.collision_time = 1e-3;
  c.dt = 1e-4;
  c.lo = {-0.05, -0.05, -0.05};
  c.hi = {0.05, 0.05, 0.05};
  const double r = 0.002;
  Spheres s;
  s.add({0, 0, 0}, r, 1000);
  const int around = 41;
  ASSERT_EQ(neighbour_list_slots(r, r, 0.2 * r), 40);
  for (int k = 0; k < around; ++k) {  // a Fibonacci sphere
    const double z = 1 - (k + 0.5) * 2.0 / around, rho = std::sqrt(1 - z * z), a = k * kPi * (3 - std::sqrt(5.0));
    s.add(2.1 * r * Vec3{rho * std::cos(a), rho * std::sin(a), z}, r, 1000);
  }
  EXPECT_NO_THROW(dem_with_list(c, s, "0")->advance(2));
  for (const char* list : {(const char*)nullptr, "0.1"}) {  // the default, and the skin named
    try {
      dem_with_list(c, s, list);
      ADD_FAILURE() << "no overflow reported";
    } catch (const InstabilityError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("more than 40 partners within the neighbour list's skin"), std::string::npos) << m;
      EXPECT_NE(m.find("CAISSON_DEM_LIST=0"), std::string::npos) << m;
    }
  }
}

// The list's slots a particle (neighbour_list_slots) against the volume bound worked by hand: equal spheres with a
// skin of 0.1 diameters ((3.1^3 - 0.9^3) / 0.9^3 = 39.87: 40), C3's size ratio of 1.22 (50.3: 56), a ratio of 2
// (99.65: 104), a skin of 0.5 diameters ((3.9^3 - 0.9^3) / 0.9^3 = 80.4: 80); the scale does not
// matter; radii out of order refused. The default (CAISSON_DEM_LIST unset) takes the list up to 128 slots: a bed of
// radii 1 and 3 mm (200 slots) runs the cell walk, unless a skin is named.
TEST(Grains, NeighbourListSlotsFollowTheVolumeBound) {
  EXPECT_EQ(neighbour_list_slots(1, 1, 0.2), 40);
  EXPECT_EQ(neighbour_list_slots(1.5e-3, 1.5e-3, 0.3e-3), 40);
  EXPECT_EQ(neighbour_list_slots(1, 1.22, 0.244), 56);
  EXPECT_EQ(neighbour_list_slots(1, 2, 0.4), 104);
  EXPECT_EQ(neighbour_list_slots(1, 1, 1.0), 80);
  EXPECT_THROW(neighbour_list_slots(2, 1, 0.2), InputError);
  EXPECT_THROW(neighbour_list_slots(0, 1, 0.2), InputError);
  const DemConfig c = periodic_box(0.03, 0.9, 0.3);
  Spheres s;
  s.add({0.005, 0.005, 0.005}, 0.003, 2650);
  for (int k = 0; k < 8; ++k) s.add({0.012 + 0.0025 * k, 0.02, 0.02}, 0.001, 2650);
  EXPECT_EQ(dem_with_list(c, s, nullptr)->neighbour_list_builds(), 0);  // (5.5^3 - 2.9^3) / 0.9^3 = 194.8: 200 slots
  EXPECT_EQ(dem_with_list(c, s, "0.1")->neighbour_list_builds(), 1);
  Spheres equal;
  for (int k = 0; k < 8; ++k) equal.add({0.003 + 0.0035 * k, 0.02, 0.02}, 0.0015, 2650);
  EXPECT_EQ(dem_with_list(c, equal, nullptr)->neighbour_list_builds(), 1);
}

// As Grains.ContactVariantsGiveTheSameStateBitForBit, with the neighbour list (CAISSON_DEM_LIST=0.1): its two ways
// through the listed partners (the plain one loads each partner's position one partner ahead; CAISSON_DEM_BATCH=1
// tests them all first, each loaded where it is tested) give the same state bit for bit and the same contacts, also
// right after an input change (a forced build). That test's gas, 3000 steps, the list built again many times.
TEST(Grains, NeighbourListWaysGiveTheSameStateBitForBit) {
  const double side = 0.03, r = 1.5e-3;
  const Spheres s = random_gas(512, side, r, 5, 0.5);
  struct Run {
    Spheres state;
    std::set<std::pair<int, int>> first, last;
    long long builds;
  };
  auto run = [&](const char* batch) {
    ::setenv("CAISSON_DEM_LIST", "0.1", 1);
    ::setenv("CAISSON_DEM_BATCH", batch, 1);
    auto dem = DemSystem::create(periodic_box(side, 0.8, 0.3), s, Backend::Cpu);
    ::unsetenv("CAISSON_DEM_LIST");
    ::unsetenv("CAISSON_DEM_BATCH");
    Run out;
    dem->advance(1500);
    dem->set_gravity(dem->config().gravity);  // forces at rest and a forced build
    out.first = contact_pairs(*dem);
    dem->advance(1500);
    out.state = dem->state();
    out.last = contact_pairs(*dem);
    out.builds = dem->neighbour_list_builds();
    return out;
  };
  const Run ref = run("0");
  std::printf("  %zu contacts after the input change, %zu at the end, %lld list builds\n", ref.first.size(),
              ref.last.size(), ref.builds);
  EXPECT_GT(ref.first.size(), 20u);
  EXPECT_GT(ref.last.size(), 20u);
  EXPECT_GT(ref.builds, 20);
  const Run st = run("1");
  EXPECT_EQ(st.first, ref.first);
  EXPECT_EQ(st.last, ref.last);
  EXPECT_EQ(st.builds, ref.builds);
  EXPECT_EQ(differing_components(st.state, ref.state), 0);
}

// A state's neighbour list (checkpoints carry it, so that a restart continues bit for bit: test_checkpoint's
// bucket_small_list) is taken only when it fits this system: another size, a count past the list's slots or a partner
// that is not another particle is refused, naming it; a state without a list makes the system build one.
TEST(Grains, NeighbourListOfAStateIsChecked) {
  const double side = 0.012, r = 1.2e-3;
  const Spheres s = random_gas(27, side, r, 5, 0.2);
  const DemConfig c = periodic_box(side, 0.9, 0.3);
  auto a = dem_with_list(c, s, "0.25");
  a->advance(20);
  const DemState good = a->export_state();
  ASSERT_EQ(good.neighbour_count.size(), 27u);
  double rmin = s.radius[0], rmax = s.radius[0];
  for (double q : s.radius) rmin = std::min(rmin, q), rmax = std::max(rmax, q);
  const int slots = neighbour_list_slots(rmin, rmax, 0.25 * 2 * rmax);
  ASSERT_EQ(good.neighbour_list.size(), 27u * size_t(slots));
  auto refused = [&](DemState st, const std::string& what) {
    auto b = dem_with_list(c, s, "0.25");
    try {
      b->import_state(st);
      ADD_FAILURE() << "accepted: " << what;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  DemState st = good;
  st.neighbour_reference.pop_back();
  refused(st, "a neighbour list of 27 counts, 26 positions");
  st = good;
  st.neighbour_count[3] = slots + 1;
  refused(st, fmt::format("particle 3 has {} listed neighbours (0 to {})", slots + 1, slots));
  st = good;
  st.neighbour_list.pop_back();
  refused(st, fmt::format("and {} partners, this system's has 27, 27 and a multiple of 27", 27 * slots - 1));
  st = good;
  st.neighbour_count[5] = 1, st.neighbour_list[size_t(5 * slots)] = 5;
  refused(st, "particle 5 lists neighbour 5, not another particle");
  auto b = dem_with_list(c, s, "0.25");
  const long long before = b->neighbour_list_builds();
  st = good;
  st.neighbour_list.clear(), st.neighbour_count.clear(), st.neighbour_reference.clear();
  b->import_state(st);
  EXPECT_EQ(b->neighbour_list_builds(), before + 1);  // built from the state's positions
  auto d = dem_with_list(c, s, "0.25");
  d->import_state(good);
  EXPECT_EQ(d->neighbour_list_builds(), before);  // taken as it is
  // A state of other slots a particle (32, as states before session 28 have them): restrided, the same run.
  int most = 0;
  for (int m : good.neighbour_count) most = std::max(most, m);
  ASSERT_LE(most, 32);
  st = good;
  st.neighbour_list.assign(27 * 32, -1);
  for (size_t i = 0; i < 27; ++i)
    for (int k = 0; k < good.neighbour_count[i]; ++k)
      st.neighbour_list[i * 32 + size_t(k)] = good.neighbour_list[i * size_t(slots) + size_t(k)];
  auto old = dem_with_list(c, s, "0.25");
  old->import_state(st);
  EXPECT_EQ(old->neighbour_list_builds(), before);  // taken, restrided
  EXPECT_EQ(old->export_state().neighbour_list, good.neighbour_list);
  d->advance(10), a->advance(10), old->advance(10);
  const DemState x = a->export_state(), y = d->export_state(), z = old->export_state();
  EXPECT_EQ(0, std::memcmp(x.position.data(), y.position.data(), x.position.size() * sizeof(Vec3)));
  EXPECT_EQ(0, std::memcmp(x.position.data(), z.position.data(), x.position.size() * sizeof(Vec3)));
}

TEST(Grains, NeighbourListSwitchRejectsOtherValues) {
  const double side = 0.012, r = 1.2e-3;
  const Spheres s = random_gas(27, side, r, 5, 0.2);
  const DemConfig c = periodic_box(side, 0.9, 0.3);
  EXPECT_EQ(dem_with_list(c, s, "0")->neighbour_list_builds(), 0);
  EXPECT_EQ(dem_with_list(c, s, "")->neighbour_list_builds(), 1);  // as unset: the default, 0.1
  EXPECT_EQ(dem_with_list(c, s, nullptr)->neighbour_list_builds(), 1);
  EXPECT_EQ(dem_with_list(c, s, "0.25")->neighbour_list_builds(), 1);
  for (const char* bad : {"yes", "-0.1", "0.1x", " 0.1", "+0.1", "1.5", "nan", "inf", "1e400"}) {
    try {
      dem_with_list(c, s, bad);
      ADD_FAILURE() << "CAISSON_DEM_LIST=" << bad << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(std::string("CAISSON_DEM_LIST=") + bad + ":"), std::string::npos)
          << e.what();
    }
  }
  EXPECT_EQ(::getenv("CAISSON_DEM_LIST"), nullptr);
}

// ---- scenes and bed files ----
namespace {
const char* kBedScene = R"(
[scene]
name = "t"
[domain]
size_m = [0.03, 0.012, 0.05]
periodic = [false, true, false]
[resolution]
dx_m = 1.5e-3
dt_s = 1e-4
[fluid]
density_kg_m3 = 1179.0
kinematic_viscosity_m2_s = 2.12e-5
[particles]
density_kg_m3 = 2650
diameter_min_m = 2.7e-3
diameter_max_m = 3.3e-3
count = 100
[dem]
friction = 0.16
restitution = 0.926
poisson_ratio = 0.245
collision_time_steps = 8.8
substeps = 4
[run]
steps = 10
)";
}

TEST(GrainsScene, KeysAreReadAndChecked) {
  Scene s = parse_scene(kBedScene, "bed.toml");
  EXPECT_TRUE(s.particles.present);
  EXPECT_EQ(s.particles.count, 100);
  EXPECT_NEAR(s.particles.dem.collision_time_s, 8.8e-4, 1e-15);
  EXPECT_NEAR(s.particles.dem.dt_s, 2.5e-5, 1e-18);
  // dt / substeps above T_C / 10
  try {
    parse_scene(kBedScene, "bed.toml", {"dem.substeps=1"});
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("dem.substeps"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_scene(kBedScene, "bed.toml", {"dem.restitution=1.5"}), InputError);
  EXPECT_THROW(parse_scene(kBedScene, "bed.toml", {"particles.diameter_max_m=1e-3"}), InputError);
  EXPECT_THROW(parse_scene(kBedScene, "bed.toml", {"dem.frictoin=0.3"}), InputError);   // unknown key
  EXPECT_THROW(parse_scene(kBedScene, "bed.toml", {"particles.fill_height_m=0.01"}), InputError);  // two of three
}

TEST(GrainsBed, FileRoundTripAndErrors) {
  Spheres s;
  s.add({0.001, 0.002, 0.003}, 1.5e-3, 2650);
  s.add({0.00404, 0.002, 0.003}, 1.6e-3, 2650);  // overlap 0.6e-4 over D 3e-3: 2%
  const std::string f = tmp_path("bed_ok.csv");
  write_bed_file(f, s, {"test = 1"});
  Spheres back = read_bed_file(f, 0.03);
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back.position[1].x, 0.00404);
  EXPECT_EQ(back.radius[1], 1.6e-3);
  // Overlapping more than the tolerance: InputError naming the pair.
  try {
    read_bed_file(f, 0.01);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("overlap"), std::string::npos) << e.what();
  }
  // Malformed: wrong first line, bad header, a bad number, a missing column, a negative radius.
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(tmp_path(name)) << text;
    return tmp_path(name);
  };
  const std::string head = "# caisson-bed 1\nx_m,y_m,z_m,radius_m,density_kg_m3\n";
  const std::pair<std::string, std::string> bad[] = {
      {"b1.csv", "x_m,y_m,z_m,radius_m,density_kg_m3\n0,0,0,1,1\n"},
      {"b2.csv", "# caisson-bed 2\nx_m,y_m,z_m,radius_m,density_kg_m3\n"},
      {"b3.csv", "# caisson-bed 1\nx,y,z,r,rho\n0,0,0,1,1\n"},
      {"b4.csv", head + "0,0,abc,1e-3,2650\n"},
      {"b5.csv", head + "0,0,0,1e-3\n"},
      {"b6.csv", head + "0,0,0,-1e-3,2650\n"},
      {"b7.csv", head},
  };
  for (auto& [name, text] : bad) {
    const std::string p = write(name, text);
    try {
      read_bed_file(p, 0.02);
      ADD_FAILURE() << name << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(p + ":"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(read_bed_file(tmp_path("does_not_exist.csv"), 0.02), InputError);
  // Found by fuzzing (tests/fuzz): tiny spheres spread over 1e14 diameters once overflowed the overlap search's
  // cell index (undefined behaviour) and could ask for a grid of 2^30 cells. They load, none overlapping; and two
  // that do overlap among far-flung ones are still found.
  {
    const std::string p = write("spread.csv", head + "0,0,0,1e-9,2650\n0.2,0.3,0.1,1e-9,2650\n" +
                                                  "-1e5,2e5,1e5,1e-9,2650\n1e300,-1e300,0,1e-9,2650\n");
    const Spheres far = read_bed_file(p, 0.02);
    EXPECT_EQ(far.size(), 4u);
    EXPECT_EQ(max_pair_overlap(far, {0, 0, 0}), 0.0);
    const std::string q = write("spread2.csv", head + "0,0,0,1e-9,2650\n1.5e-9,0,0,1e-9,2650\n" +
                                                   "-1e5,2e5,1e5,1e-9,2650\n");
    int i = -1, j = -1;
    const double ov = max_pair_overlap(read_bed_file(q, 0.5), {0, 0, 0}, &i, &j);
    EXPECT_NEAR(ov, 0.25, 1e-9);  // 0.5e-9 of the 2e-9 diameter
    EXPECT_EQ(std::min(i, j), 0);
    EXPECT_EQ(std::max(i, j), 1);
  }
}

TEST(GrainsBed, SmallBedSettlesAroundTheWall) {
  Scene s = parse_scene(kBedScene, "bed.toml", {"particles.count=150", "bed.dt_s=4e-5"});
  s.obstacles.push_back(ObstacleBox{Vec3{0.012, 0, 0.006}, Vec3{0.018, 0.012, 0.05}});
  BedReport rep;
  Spheres bed = generate_bed(s, Backend::Cpu, rep);
  std::printf("  placed %lld, removed at the wall %lld, kept %lld, porosity %.3f, max overlap %.3g, %.1f s\n",
              rep.placed, rep.removed_at_wall, rep.spheres, rep.porosity, rep.max_overlap, rep.wall_seconds);
  EXPECT_TRUE(rep.first.settled);
  EXPECT_TRUE(rep.second.settled);
  EXPECT_GT(rep.removed_at_wall, 0);
  EXPECT_LT(rep.max_overlap, 0.01);
  for (size_t i = 0; i < bed.size(); ++i) {  // no sphere inside the wall box
    const Vec3& x = bed.position[i];
    Vec3 q{std::clamp(x.x, 0.012, 0.018), std::clamp(x.y, 0.0, 0.012), std::clamp(x.z, 0.006, 0.05)};
    EXPECT_GT(length(q - x), bed.radius[i] * 0.98) << "sphere " << i;
  }
}
