// caisson-gui's steering session (no GL): the solver on its own thread, a scripted change of the suction
// velocity at step k, seen in the measured outflow through the suction patch from step k on (and not before),
// logged in steering.csv; interface requests are applied at a step boundary and their latency measured.
#include <gtest/gtest.h>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <thread>
#include <unistd.h>
#include <fmt/format.h>
#include "gui/session.hpp"

using namespace caisson;
namespace fs = std::filesystem;

namespace {
const std::string kDemo = std::string(CAISSON_SOURCE_DIR) + "/data/scenes/bucket_fluid.toml";
constexpr long long kStep = 40, kSteps = 140;
// the demo's suction (C3: Q = 4.2 L/min, alpha 0.63), then doubled
const double kU0 = load_scene(kDemo).suction.velocity_m_s, kU1 = 2 * kU0;

struct Outcome {
  gui::Series series;
  std::vector<AppliedChange> changes;
  std::string dir;
  gui::LatencyStats latency;
};

Outcome run(const std::vector<std::string>& sets, const std::string& name, int interface_requests = 0) {
  gui::Options o;
  o.scene = kDemo;
  // A run that makes interface requests goes on until all of them are applied (then the interface ends it):
  // on a loaded machine a fixed step count can end before the interface has seen enough snapshots.
  o.steps = interface_requests ? 1000000 : kSteps;
  o.sets = sets;
  o.out = (fs::temp_directory_path() / fmt::format("caisson-test-gui-{}-{}", name, ::getpid())).string();
  o.force = true;
  gui::Session s(o);
  s.start();
  int made = 0;
  long long last_serial = 0;
  for (;;) {  // this thread plays the interface: it only reads snapshots and makes requests
    if (s.acquire()) {
      const gui::Snapshot& f = s.front();
      if (f.finished) break;
      if (interface_requests && made == interface_requests && f.changes.size() >= size_t(interface_requests))
        s.set_target_steps(f.step);  // all applied: end the run at this step
      if (made < interface_requests && f.serial > last_serial + 1) {
        s.request("output.every_steps", double(f.output_every));
        made++, last_serial = f.serial;
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  Outcome out{s.front().series, s.front().changes, s.finish(), s.latency()};
  return out;
}
}  // namespace

TEST(GuiSession, ScriptedSuctionChangeShowsInTheOutflowFromStepK) {
  const std::string k = std::to_string(kStep);
  Outcome base = run({"output.every_steps=1@0"}, "base");
  Outcome steered = run({"output.every_steps=1@0", fmt::format("suction.velocity_m_s={:.17g}@{}", kU1, k)}, "steered");
  // one sample per step: index = step
  ASSERT_EQ(base.series.outflow_l_min.size(), size_t(kSteps + 1));
  ASSERT_EQ(steered.series.outflow_l_min.size(), size_t(kSteps + 1));
  const auto& qb = base.series.outflow_l_min;
  const auto& qs = steered.series.outflow_l_min;
  const auto& ub = base.series.suction_m_s;
  const auto& us = steered.series.suction_m_s;
  // (the demo ramps its suction up over 0.5 s: the steered target doubles the ramped value from step k on)
  for (long long s = 0; s <= kStep; ++s) {
    EXPECT_EQ(qs[s], qb[s]) << "the outflow changed before the change, at step " << s;
    EXPECT_EQ(us[s], ub[s]) << s;
  }
  for (long long s = kStep + 1; s <= kSteps; ++s) {
    EXPECT_GT(qs[s], qb[s] * 1.05) << "the outflow did not follow the doubled suction at step " << s;
    EXPECT_NEAR(us[s] / ub[s], kU1 / kU0, 1e-6) << s;
  }
  // Once the fluid has followed (100 steps on), the measured outflow is the prescribed one within 15 %.
  const double area = 33 * 4 * 1.5e-3 * 1.5e-3;  // the patch: 33 x 4 cells of 1.5 mm
  for (const auto* o : {&base, &steered}) {
    const double q = o->series.outflow_l_min[kSteps], q_set = o->series.suction_m_s[kSteps] * area * 60000.0;
    EXPECT_NEAR(q / q_set, 1.0, 0.15) << "measured " << q << " L/min, prescribed " << q_set;
    std::printf("%s: outflow at step %lld measured %.5g L/min, prescribed %.5g L/min (ratio %.4f)\n",
                o == &base ? "base" : "steered", kSteps, q, q_set, q / q_set);
  }
  std::printf("outflow at steps k, k+1, k+10 (k = %lld): base %.6g %.6g %.6g, steered %.6g %.6g %.6g L/min\n", kStep,
              qb[kStep], qb[kStep + 1], qb[kStep + 10], qs[kStep], qs[kStep + 1], qs[kStep + 10]);

  // steering.csv has the change at step k, in full precision
  std::ifstream in(fs::path(steered.dir) / "steering.csv");
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_EQ(lines[1], "0,output.every_steps,1");
  EXPECT_EQ(lines[2], fmt::format("{},suction.velocity_m_s,{:.17g}", kStep, kU1));
  fs::remove_all(base.dir);
  fs::remove_all(steered.dir);
}

TEST(GuiSession, InterfaceRequestsApplyAtStepBoundariesAndAreTimed) {
  Outcome o = run({}, "latency", 5);
  ASSERT_EQ(o.latency.apply_ms.size(), 5u);
  ASSERT_EQ(o.latency.publish_ms.size(), 5u);
  ASSERT_EQ(o.changes.size(), 5u);
  for (size_t i = 0; i < o.changes.size(); ++i) {
    EXPECT_EQ(o.changes[i].key, "output.every_steps");
    if (i) EXPECT_GT(o.changes[i].step, o.changes[i - 1].step);  // one request per snapshot, so distinct steps
  }
  const double worst = *std::max_element(o.latency.apply_ms.begin(), o.latency.apply_ms.end());
  const double shown = *std::max_element(o.latency.publish_ms.begin(), o.latency.publish_ms.end());
  std::printf("steering latency over 5 requests: to the applying step boundary max %.3f ms, to a snapshot max %.3f ms\n",
              worst, shown);
  EXPECT_LT(worst, 1000.0);  // a step of the demo takes milliseconds; a second means the request was stuck
  EXPECT_LT(shown, 2000.0);
  fs::remove_all(o.dir);
}

// The snapshot's grains are those the slice plane cuts, read here from the bed file itself: the session's first
// snapshot (step 0, before the solver thread starts) has exactly the spheres with |dy| < r (dy to the plane at the
// centre of the slice's cells, nearest periodic image), each at its x, z with radius sqrt(r^2 - dy^2); a scene
// without grains copies none. The wall is the scene's [wall] at the start.
TEST(GuiSession, SnapshotHasTheGrainsTheSlicePlaneCuts) {
  const std::string scene = std::string(CAISSON_SOURCE_DIR) + "/data/scenes/bucket_small.toml";
  const Scene sc = load_scene(scene);
  gui::Options o;
  o.scene = scene;
  o.steps = 1;
  o.out = (fs::temp_directory_path() / fmt::format("caisson-test-gui-grains-{}", ::getpid())).string();
  o.force = true;
  struct G { double x, z, r; };
  std::vector<G> want;
  size_t total = 0;
  double plane = 0;
  {
    gui::Session s(o);
    ASSERT_TRUE(s.acquire() || s.front().serial > 0);
    const gui::Snapshot& f = s.front();
    plane = (f.slice.y + 0.5) * sc.lattice.dx_m;
    EXPECT_EQ(f.slice.y, sc.lattice.ny / 2);
    EXPECT_NEAR(f.grains.plane_y_m, plane, 1e-12);
    std::ifstream in(std::string(CAISSON_SOURCE_DIR) + "/data/scenes/small_bed.csv");
    for (std::string l; std::getline(in, l);) {
      if (l.empty() || l[0] == '#' || l[0] == 'x') continue;
      double x, y, z, r, rho;
      ASSERT_EQ(std::sscanf(l.c_str(), "%lf,%lf,%lf,%lf,%lf", &x, &y, &z, &r, &rho), 5) << l;
      total++;
      double dy = y - plane;
      dy -= sc.size_m.y * std::round(dy / sc.size_m.y);
      if (std::abs(dy) < r) want.push_back({x, z, std::sqrt(r * r - dy * dy)});
    }
    ASSERT_EQ(f.grains.total, total);
    ASSERT_EQ(f.grains.size(), want.size());
    ASSERT_GT(want.size(), 40u);
    for (size_t i = 0; i < want.size(); ++i) {  // the DEM keeps the file's order
      EXPECT_NEAR(f.grains.x_m[i], want[i].x, 1e-7) << i;
      EXPECT_NEAR(f.grains.z_m[i], want[i].z, 1e-7) << i;
      EXPECT_NEAR(f.grains.r_m[i], want[i].r, 1e-7) << i;
      EXPECT_EQ(f.grains.value[gui::kGrainDisplacement][i], 0.f) << i;  // nothing has moved yet
      EXPECT_EQ(f.grains.value[gui::kGrainSpeed][i], 0.f) << i;
      EXPECT_GE(f.grains.value[gui::kGrainContactForce][i], 0.f) << i;
    }
    EXPECT_TRUE(f.wall.present);
    EXPECT_FALSE(f.wall.free);
    EXPECT_DOUBLE_EQ(f.wall.lo.z, sc.wall.min_m.z);
    EXPECT_DOUBLE_EQ(f.wall.hi.x, sc.wall.max_m.x);
    std::printf("slice plane y = %.4g m cuts %zu of %zu grains\n", plane, want.size(), total);
    fs::remove_all(s.finish());
  }
  o.scene = kDemo;  // no grains
  gui::Session s(o);
  s.acquire();
  EXPECT_EQ(s.front().grains.total, 0u);
  EXPECT_EQ(s.front().grains.size(), 0u);
  EXPECT_FALSE(s.front().wall.present);  // (its wall is an [[obstacle]])
  fs::remove_all(s.finish());
}

// The free wall's force from the interface (the steering panel's "Apply wall force" calls Session::request): applied
// at a step boundary k, logged in steering.csv with k, timed like every interface request, and from the step after
// k the wall accelerates by F / m (the fluid at rest: v = -F / m dt after one step), while up to k it was at rest.
TEST(GuiSession, InterfaceWallForceRequestIsAppliedLoggedAndMovesTheWall) {
  gui::Options o;
  o.scene = std::string(CAISSON_SOURCE_DIR) + "/tests/gui/free_wall.toml";
  o.steps = 1000000;  // ended by this test once the change shows
  o.out = (fs::temp_directory_path() / fmt::format("caisson-test-gui-wall-{}", ::getpid())).string();
  o.force = true;
  const Scene sc = load_scene(o.scene);
  const double F = 0.4, m = sc.wall.mass_kg, dt = sc.lattice.dt_s;
  gui::Session s(o);
  s.start();
  bool asked = false;
  long long end = -1;
  for (;;) {
    if (s.acquire()) {
      const gui::Snapshot& f = s.front();
      if (f.finished) break;
      ASSERT_TRUE(f.wall.free);
      if (!asked && f.step >= 10) s.request("wall.force_N", F), asked = true;
      if (asked && end < 0 && !f.changes.empty()) {
        end = f.step + 20;  // (the solver may be past this snapshot's step: then it ends where it is)
        s.set_target_steps(end);
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  const gui::Snapshot& f = s.front();
  ASSERT_EQ(f.changes.size(), 1u);
  const long long k = f.changes[0].step;
  EXPECT_EQ(f.changes[0].key, "wall.force_N");
  EXPECT_DOUBLE_EQ(f.wall.force_N, F);
  ASSERT_GE(f.step, std::max(end, k + 2));
  end = f.step;
  ASSERT_EQ(s.latency().apply_ms.size(), 1u);
  const auto& v = f.series.wall_velocity_m_s;  // one sample a step (the scene's output.every_steps = 1)
  ASSERT_EQ(v.size(), size_t(end + 1));
  for (long long i = 0; i <= k; ++i) EXPECT_EQ(v[i], 0.f) << "the wall moved before the change, at step " << i;
  EXPECT_NEAR(v[k + 1], -F / m * dt, 1e-6 * F / m * dt);  // (float series)
  for (long long i = k + 2; i <= end; ++i) EXPECT_LT(v[i], v[i - 1]) << i;
  EXPECT_LT(f.wall.lo.z, sc.wall.min_m.z);
  const std::string dir = s.finish();
  std::ifstream in(fs::path(dir) / "steering.csv");
  std::vector<std::string> lines;
  for (std::string l; std::getline(in, l);) lines.push_back(l);
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[1], fmt::format("{},wall.force_N,{:.17g}", k, F));
  std::printf("wall.force_N = %g N requested by the interface, applied at step %lld in %.3f ms; v = %.6g m/s one step "
              "later (F / m dt = %.6g)\n", F, k, s.latency().apply_ms[0], v[k + 1], -F / m * dt);
  fs::remove_all(dir);
}
