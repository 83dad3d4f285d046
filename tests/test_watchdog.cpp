// The instability watchdog's grain checks (Simulation::check_stability, DemSystem::watch): a grain given a huge
// velocity leaves the domain and the watchdog names the step and the grain; a too soft spring pushed hard (the bed
// under 50 g) lets the grains overlap beyond watchdog.max_overlap_fraction and the watchdog names the step, the grain,
// its partner and the overlap, which equals the contact's own; the small bucket runs a few hundred steps without an
// alarm; the scene key is checked and written back.
#include <gtest/gtest.h>
#include <algorithm>
#include <cstdlib>
#include <string>
#include <fmt/format.h>
#include "core/error.hpp"
#include "sim/simulation.hpp"

using namespace caisson;

namespace {
Scene bucket(const std::vector<std::string>& sets = {}) {
  return load_scene(fmt::format("{}/data/scenes/bucket_small.toml", CAISSON_SOURCE_DIR), sets);
}
// Steps until the watchdog fires (InstabilityError) or `steps` are done; the alarm's message, or "" when none.
std::string run_until_alarm(Simulation& sim, long long steps) {
  try {
    while (sim.step_count() < steps) sim.step();
  } catch (const InstabilityError& e) {
    EXPECT_EQ(e.exit_code(), 3);
    return e.what();
  }
  return "";
}
}  // namespace

TEST(GrainWatchdog, NamesTheGrainGivenAHugeVelocity) {
  Scene sc = bucket({"watchdog.every_steps=1"});
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  sim.run(5);
  SimState s = sim.export_state();
  const std::vector<Vec3>& x = s.dem.position;
  const int g = int(std::max_element(x.begin(), x.end(), [](const Vec3& a, const Vec3& b) { return a.z < b.z; }) -
                    x.begin());
  s.dem.velocity[size_t(g)] = Vec3{0, 0, 1000};  // m/s, upward: out of the open top within the next step
  sim.import_state(s);
  const std::string m = run_until_alarm(sim, 20);
  ASSERT_FALSE(m.empty()) << "the watchdog did not fire";
  fmt::print("{}\n", m);
  EXPECT_EQ(sim.alarm().step, 6) << m;
  EXPECT_EQ(sim.alarm().grain, g) << m;
  EXPECT_NE(m.find(fmt::format("numerical instability: step 6: grain {} at (", g)), std::string::npos) << m;
  EXPECT_TRUE(m.find("left the domain: z = ") != std::string::npos || m.find("not finite") != std::string::npos) << m;
  const Vec3 c = sim.grains()->state().position[size_t(g)];
  EXPECT_TRUE(!(c.z <= sc.size_m.z)) << "grain " << g << " at z = " << c.z;  // outside, or NaN
}

TEST(GrainWatchdog, NamesTheOverlapOfATooSoftSpringPushedHard) {
  // T_C = 5 ms instead of 0.88 ms (springs 32 times softer) under 50 g: the bed's weight presses the lower grains
  // into each other by more than a tenth of a diameter within about 50 steps.
  Scene sc = bucket({"dem.collision_time_s=0.005", "dem.gravity_m_s2=[0, 0, -500]", "watchdog.every_steps=10"});
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  const std::string m = run_until_alarm(sim, 400);
  ASSERT_FALSE(m.empty()) << "the watchdog did not fire";
  fmt::print("{}\n", m);
  const Simulation::Alarm& a = sim.alarm();
  EXPECT_EQ(a.step % 10, 0) << m;
  EXPECT_GT(a.step, 0);
  ASSERT_GE(a.grain, 0) << m;
  EXPECT_NE(m.find(fmt::format("step {}: grain {} at (", a.step, a.grain)), std::string::npos) << m;
  const size_t at = m.find(": overlap ");
  ASSERT_NE(at, std::string::npos) << m;
  const double reported = std::strtod(m.c_str() + at + 10, nullptr);
  EXPECT_GT(reported, 0.1) << m;
  EXPECT_NE(m.find("above 0.1 (watchdog.max_overlap_fraction)"), std::string::npos) << m;
  // The value is the grain's largest contact overlap over the smaller diameter, to the 4 digits printed.
  const Spheres st = sim.grains()->state();
  double worst = 0;
  for (const ContactRecord& r : sim.grains()->contacts()) {
    if (r.i != a.grain && r.j != a.grain) continue;
    const int o = r.i == a.grain ? r.j : r.i;
    const double ri = st.radius[size_t(a.grain)], d = o >= 0 ? 2 * std::min(ri, st.radius[size_t(o)]) : 2 * ri;
    worst = std::max(worst, r.overlap / d);
  }
  EXPECT_NEAR(reported, worst, 5e-4 * worst) << m;
}

TEST(GrainWatchdog, QuietOnTheSmallBucket) {
  Scene sc = bucket({"watchdog.every_steps=10"});
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  const std::string m = run_until_alarm(sim, 300);
  EXPECT_EQ(m, "");
  EXPECT_EQ(sim.step_count(), 300);
  const DemWatch w = sim.grains()->watch();
  EXPECT_EQ(w.nonfinite, 0);
  EXPECT_EQ(w.outside, 0);
  EXPECT_LT(w.max_overlap, 0.1);
  EXPECT_GT(w.max_overlap, 0.0);  // the bed is in contact
  fmt::print("bucket_small after 300 steps: largest overlap {:.4g} of the smaller diameter (grain {})\n",
             w.max_overlap, w.max_overlap_id);
}

TEST(GrainWatchdog, SceneKeyIsCheckedAndWrittenBack) {
  EXPECT_EQ(bucket().watchdog.max_overlap_fraction, 0.1);
  for (const char* bad : {"watchdog.max_overlap_fraction=0", "watchdog.max_overlap_fraction=1.5",
                          "watchdog.max_overlap_fraction=-0.1"}) {
    try {
      bucket({bad});
      ADD_FAILURE() << bad << " was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("watchdog.max_overlap_fraction"), std::string::npos) << e.what();
    }
  }
  Scene a = bucket({"watchdog.max_overlap_fraction=0.07", "watchdog.every_steps=5"});
  Scene b = parse_scene(scene_to_toml(a), a.file);
  EXPECT_EQ(b.watchdog.max_overlap_fraction, 0.07);
  EXPECT_EQ(b.watchdog.every_steps, 5);
  EXPECT_EQ(b.watchdog.max_mach, a.watchdog.max_mach);
}
