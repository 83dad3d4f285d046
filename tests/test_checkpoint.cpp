// Checkpoint and restart (io/checkpoint.hpp): 2N steps straight and N steps + checkpoint + restart + N steps give
// the same populations and monitor rows bit for bit (double and float, with steering during the run); a fault
// while writing leaves the previous checkpoint loadable; a checkpoint of another scene or a truncated file is
// refused with an InputError (exit 2) that names the file and the mismatch.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <fmt/format.h>
#include "core/error.hpp"
#include "io/checkpoint.hpp"
#include "sim/simulation.hpp"

using namespace caisson;
namespace fs = std::filesystem;

namespace {
Scene scene(const char* name) {
  Scene s = load_scene(fmt::format("{}/data/scenes/{}.toml", CAISSON_SOURCE_DIR, name));
  s.output_every = 10;
  return s;
}
fs::path tmpdir(const std::string& tag) {
  fs::path d = fs::temp_directory_path() / fmt::format("caisson-ckpt-{}-{}", tag, getpid());
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Steering requested at fixed steps, so the restarted part sees changes made before and after the checkpoint.
void steer(Simulation& sim, const std::string& scene_name) {
  const long long s = sim.step_count();
  if (scene_name == "bucket_fluid") {
    if (s == 15) sim.control().request("suction.velocity_m_s", 0.004);
    if (s == 45) sim.control().request("output.every_steps", 7);
  } else {
    if (s == 12) sim.control().request("fluid.body_acceleration_m_s2.x", 5e-4);
    if (s == 50) sim.control().request("fluid.body_acceleration_m_s2.y", 1e-5);
  }
}

struct Outcome {
  std::vector<double> f;
  std::vector<std::string> rows;
};

Outcome straight(const Scene& sc, Precision p, long long steps) {
  Simulation sim(sc, Backend::Cpu, p);
  Outcome o;
  sim.add_observer(0, [&](const StepView& v) { o.rows.push_back(monitor_csv(v.sim.monitors())); });
  while (sim.step_count() < steps) steer(sim, sc.name), sim.step();
  o.f = sim.fluid().populations();
  return o;
}

Outcome restarted(const Scene& sc, Precision p, long long n, long long steps, const fs::path& dir) {
  Outcome o;
  const std::string file = (dir / "step.h5").string();
  {
    Simulation sim(sc, Backend::Cpu, p);
    sim.add_observer(0, [&](const StepView& v) { o.rows.push_back(monitor_csv(v.sim.monitors())); });
    while (sim.step_count() < n) steer(sim, sc.name), sim.step();
    Checkpoint c = make_checkpoint(sim);
    for (auto& r : o.rows) c.monitors_csv += r + "\n";
    write_checkpoint(file, c);
  }
  Checkpoint c = read_checkpoint(file, sc, p);
  EXPECT_EQ(c.state.time_step, n);
  EXPECT_EQ(c.scene_name, sc.name);
  std::vector<std::string> rows;
  for (size_t a = 0, b; (b = c.monitors_csv.find('\n', a)) != std::string::npos; a = b + 1)
    rows.push_back(c.monitors_csv.substr(a, b - a));
  EXPECT_EQ(rows, o.rows);
  o.rows = rows;
  Simulation sim(sc, Backend::Cpu, p);  // a fresh simulation, as a new process would build it
  sim.import_state(c.state);
  EXPECT_EQ(sim.step_count(), n);
  sim.add_observer(0, [&](const StepView& v) { o.rows.push_back(monitor_csv(v.sim.monitors())); });
  while (sim.step_count() < steps) steer(sim, sc.name), sim.step();
  o.f = sim.fluid().populations();
  return o;
}

void expect_bitwise(const Outcome& a, const Outcome& b) {
  ASSERT_EQ(a.f.size(), b.f.size());
  EXPECT_EQ(std::memcmp(a.f.data(), b.f.data(), a.f.size() * sizeof(double)), 0) << "populations differ";
  EXPECT_EQ(a.rows, b.rows);
  EXPECT_GT(a.rows.size(), 5u);
}
}  // namespace

class Restart : public ::testing::TestWithParam<std::tuple<const char*, Precision>> {};

TEST_P(Restart, ContinuesBitForBit) {
  ASSERT_TRUE(checkpoint_available()) << "this test is built only with HDF5";
  auto [name, p] = GetParam();
  Scene sc = scene(name);
  fs::path dir = tmpdir(fmt::format("{}-{}", name, to_string(p)));
  const long long N = 30;  // the steering at 15/12 is before, at 45/50 after the checkpoint
  Outcome a = straight(sc, p, 2 * N), b = restarted(sc, p, N, 2 * N, dir);
  expect_bitwise(a, b);
  fs::remove_all(dir);
}
INSTANTIATE_TEST_SUITE_P(Scenes, Restart,
                         ::testing::Combine(::testing::Values("bucket_fluid", "poiseuille"),
                                            ::testing::Values(Precision::Double, Precision::Float)),
                         [](const auto& i) {
                           return std::string(std::get<0>(i.param)) + "_" + to_string(std::get<1>(i.param));
                         });

TEST(Checkpoint, FaultWhileWritingKeepsThePreviousOne) {
  ASSERT_TRUE(checkpoint_available()) << "this test is built only with HDF5";
  Scene sc = scene("bucket_fluid");
  fs::path dir = tmpdir("fault");
  const std::string file = (dir / "step.h5").string();
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  sim.run(10);
  write_checkpoint(file, make_checkpoint(sim));
  const auto f10 = sim.fluid().populations();
  sim.run(10);
  // An exception between the halves (before the rename): the previous file stays, the temporary is removed.
  set_checkpoint_fault(CheckpointFault::Throw);
  EXPECT_THROW(write_checkpoint(file, make_checkpoint(sim)), InputError);
  set_checkpoint_fault(CheckpointFault::None);
  // A process killed mid-write (abort in a forked child): the previous file stays loadable.
  pid_t pid = fork();
  if (pid == 0) {
    set_checkpoint_fault(CheckpointFault::Abort);
    try { write_checkpoint(file, make_checkpoint(sim)); } catch (...) {}
    _exit(0);
  }
  int status = 0;
  waitpid(pid, &status, 0);
  EXPECT_TRUE(WIFSIGNALED(status)) << "the child should have aborted mid-write";
  Checkpoint c = read_checkpoint(file, sc, Precision::Double);
  EXPECT_EQ(c.state.time_step, 10);
  ASSERT_EQ(c.state.populations.size(), f10.size());
  EXPECT_EQ(std::memcmp(c.state.populations.data(), f10.data(), f10.size() * sizeof(double)), 0);
  fs::remove_all(dir);
}

TEST(Checkpoint, RefusesAnotherSceneOrPrecisionOrATruncatedFile) {
  ASSERT_TRUE(checkpoint_available()) << "this test is built only with HDF5";
  Scene demo = scene("bucket_fluid"), pois = scene("poiseuille");
  fs::path dir = tmpdir("refuse");
  const std::string file = (dir / "step.h5").string();
  Simulation sim(pois, Backend::Cpu, Precision::Double);
  sim.run(5);
  write_checkpoint(file, make_checkpoint(sim));
  auto message = [](auto&& f) {
    try { f(); } catch (const InputError& e) { EXPECT_EQ(e.exit_code(), 2); return std::string(e.what()); }
    return std::string("no error");
  };
  std::string m = message([&] { read_checkpoint(file, demo, Precision::Double); });
  EXPECT_NE(m.find(file), std::string::npos) << m;
  EXPECT_NE(m.find("cells"), std::string::npos) << m;
  m = message([&] { read_checkpoint(file, pois, Precision::Float); });
  EXPECT_NE(m.find("precision"), std::string::npos) << m;
  // truncated to half its size
  const std::string cut = (dir / "cut.h5").string();
  fs::copy_file(file, cut);
  fs::resize_file(cut, fs::file_size(cut) / 2);
  m = message([&] { read_checkpoint(cut, pois, Precision::Double); });
  EXPECT_NE(m.find(cut), std::string::npos) << m;
  EXPECT_NE(m.find("truncated"), std::string::npos) << m;
  m = message([&] { read_checkpoint((dir / "none.h5").string(), pois, Precision::Double); });
  EXPECT_NE(m.find("no such checkpoint"), std::string::npos) << m;
  fs::remove_all(dir);
}
