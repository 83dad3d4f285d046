// Steering log and replay (solver/sim/replay.hpp): a steered run, recorded as `caisson run` and caisson-gui
// record it, replays to the same monitors bit for bit; a tampered recording and a dropped steering change are
// found, with the step where they first differ.
#include <gtest/gtest.h>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>
#include <fmt/format.h>
#include "core/error.hpp"
#include "sim/replay.hpp"

using namespace caisson;
namespace fs = std::filesystem;

namespace {
Scene demo() {
  Scene s = load_scene(std::string(CAISSON_SOURCE_DIR) + "/data/scenes/bucket_fluid.toml");
  s.output_every = 10;
  return s;
}

// Records a run directory: scene.toml, monitors.csv, steering.csv, with `script` requested at its steps.
void record(const fs::path& dir, const Scene& scene, long long steps, const std::vector<SteeringEntry>& script) {
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "scene.toml") << scene_to_toml(scene);
  std::ofstream mon(dir / "monitors.csv"), steer(dir / "steering.csv");
  Simulation sim(scene, Backend::Cpu, Precision::Double);
  RunRecorder rec(sim, [&](const std::string& l) { mon << l << '\n'; }, [&](const std::string& l) { steer << l << '\n'; });
  SteeringSchedule sched(script);
  while (sim.step_count() < steps) {
    sched.request_due(sim);
    sim.step();
    rec.after_step();
  }
  rec.finish();
}

std::vector<std::string> read_lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}
void write_lines(const fs::path& p, const std::vector<std::string>& lines) {
  std::ofstream o(p);
  for (auto& l : lines) o << l << '\n';
}

const std::vector<SteeringEntry> kScript = {{30, "fluid.body_acceleration_m_s2.x", 0.05},
                                            {30, "output.every_steps", 7},
                                            {64, "fluid.body_acceleration_m_s2.z", -0.02}};

class Replay : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = fs::temp_directory_path() / fmt::format("caisson-test-replay-{}", ::getpid());
    record(dir_ / "steered", demo(), 101, kScript);
  }
  static void TearDownTestSuite() { fs::remove_all(dir_); }
  static fs::path dir_;
};
fs::path Replay::dir_;
}  // namespace

TEST_F(Replay, RecorderFollowsTheRulesOfRun) {
  auto mon = read_lines(dir_ / "steered" / "monitors.csv");
  ASSERT_EQ(mon[0], monitor_header());
  // rows at 0, 10, 20, 30 (cadence 10), then at multiples of 7 from step 30 on: 35 .. 98, and the last step 101
  std::vector<long long> want = {0, 10, 20, 30};
  for (long long s = 35; s <= 101; s += 7) want.push_back(s);
  want.push_back(101);
  ASSERT_EQ(mon.size(), want.size() + 1);
  for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(std::stoll(mon[i + 1]), want[i]) << mon[i + 1];
  auto steer = read_lines(dir_ / "steered" / "steering.csv");
  ASSERT_EQ(steer.size(), 4u);
  EXPECT_EQ(steer[0], "step,key,value");
  EXPECT_EQ(steer[1], "30,fluid.body_acceleration_m_s2.x,0.050000000000000003");
  EXPECT_EQ(steer[2], "30,output.every_steps,7");
  EXPECT_EQ(steer[3], "64,fluid.body_acceleration_m_s2.z,-0.02");
  // read back exactly
  auto back = read_steering_csv((dir_ / "steered" / "steering.csv").string());
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back[0].value, 0.05);
  EXPECT_EQ(back[2].value, -0.02);
}

TEST_F(Replay, SteeredRunReplaysBitForBit) {
  RunRecord rec = load_run_dir((dir_ / "steered").string());
  EXPECT_EQ(rec.steps, 101);
  EXPECT_EQ(rec.steering.size(), 3u);
  ReplayResult r = replay_run(rec, Backend::Cpu, Precision::Double);
  for (auto& d : r.differences) ADD_FAILURE() << d;
  EXPECT_TRUE(r.identical);
  EXPECT_EQ(r.rows_compared, rec.monitor_rows.size());
  EXPECT_EQ(r.first_difference_step, -1);
}

TEST_F(Replay, TamperedMonitorsAreFound) {
  fs::copy(dir_ / "steered", dir_ / "tampered", fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  auto mon = read_lines(dir_ / "tampered" / "monitors.csv");
  // row of step 42: change the last digit of the kinetic energy's mantissa
  size_t row = 0;
  for (size_t i = 1; i < mon.size(); ++i)
    if (mon[i].rfind("42,", 0) == 0) row = i;
  ASSERT_GT(row, 0u);
  std::vector<std::string> f;
  std::stringstream ss(mon[row]);
  for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
  std::string& ke = f[10];
  const size_t e = ke.find('e');
  const size_t d = (e == std::string::npos ? ke.size() : e) - 1;
  ke[d] = ke[d] == '9' ? '8' : char(ke[d] + 1);
  std::string line;
  for (size_t i = 0; i < f.size(); ++i) line += (i ? "," : "") + f[i];
  mon[row] = line;
  write_lines(dir_ / "tampered" / "monitors.csv", mon);
  ReplayResult r = replay_run(load_run_dir((dir_ / "tampered").string()), Backend::Cpu, Precision::Double);
  EXPECT_FALSE(r.identical);
  EXPECT_EQ(r.first_difference_step, 42);
  ASSERT_EQ(r.differences.size(), 1u);
  EXPECT_NE(r.differences[0].find("step 42, kinetic_energy_J"), std::string::npos) << r.differences[0];
}

TEST_F(Replay, ReplayDependsOnTheSteeringLog) {
  // Without the change at step 64 the monitors differ from the first row after it (step 70) on.
  fs::copy(dir_ / "steered", dir_ / "dropped", fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  auto steer = read_lines(dir_ / "dropped" / "steering.csv");
  steer.pop_back();
  write_lines(dir_ / "dropped" / "steering.csv", steer);
  ReplayResult r = replay_run(load_run_dir((dir_ / "dropped").string()), Backend::Cpu, Precision::Double);
  EXPECT_FALSE(r.identical);
  EXPECT_EQ(r.first_difference_step, 70);
}

TEST(SetSpec, ParsesAndRejects) {
  SteeringEntry e = parse_set_spec("suction.velocity_m_s=5.61e-3@200");
  EXPECT_EQ(e.key, "suction.velocity_m_s");
  EXPECT_EQ(e.value, 5.61e-3);
  EXPECT_EQ(e.step, 200);
  EXPECT_THROW(parse_set_spec("suction.velocity_m_s=5.61e-3"), InputError);
  EXPECT_THROW(parse_set_spec("suction.velocity_m_s=fast@10"), InputError);
  EXPECT_THROW(parse_set_spec("suction.velocity_m_s=1@-3"), InputError);
  EXPECT_THROW(parse_set_spec("=1@3"), InputError);
}

TEST(Schedule, AChangeLeftBehindIsAnError) {
  Scene s = load_scene(std::string(CAISSON_SOURCE_DIR) + "/data/scenes/poiseuille.toml");
  Simulation sim(s, Backend::Cpu, Precision::Double);
  SteeringSchedule sched({{0, "output.every_steps", 5}, {1, "output.every_steps", 6}});
  sched.request_due(sim);
  sim.step();
  sim.step();  // step 1 passed without request_due
  EXPECT_THROW(sched.request_due(sim), InputError);
  ASSERT_EQ(sim.applied_changes().size(), 1u);
  EXPECT_EQ(sim.applied_changes()[0].step, 0);
}
