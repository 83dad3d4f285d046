// Checkpoint and restart (io/checkpoint.hpp): 2N steps straight and N steps + checkpoint + restart + N steps give
// the same populations and monitor rows bit for bit (double and float, with steering during the run); a fault
// while writing leaves the previous checkpoint loadable; a checkpoint of another scene or a truncated file is
// refused with an InputError (exit 2) that names the file and the mismatch.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <fmt/format.h>
#include "core/error.hpp"
#include "io/checkpoint.hpp"
#include "sim/simulation.hpp"
#include "scoped_env.hpp"

using namespace caisson;
namespace fs = std::filesystem;

namespace {
// "bucket_small_free": bucket_small with the wall free (loaded with 0.05 N); "bucket_small_remap": with a remap
// distance of 0.02 cells (the grains mapped again only once they moved that far); under the name of the variant.
Scene scene(const char* name) {
  const std::string n = name;
  const bool free_wall = n == "bucket_small_free", remap = n == "bucket_small_remap";
  std::vector<std::string> sets;
  if (free_wall) sets = {"wall.mode=free", "wall.force_N=0.05"};
  if (remap) sets = {"coupling.remap_distance_cells=0.02"};
  Scene s = load_scene(fmt::format("{}/data/scenes/{}.toml", CAISSON_SOURCE_DIR, free_wall || remap ? "bucket_small" : name),
                       sets);
  if (free_wall || remap) s.name = n;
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
  } else if (scene_name == "bucket_small" || scene_name == "bucket_small_free") {
    if (s == 15) sim.control().request("suction.velocity_m_s", 0.003);
    if (s == 40 && scene_name == "bucket_small_free") sim.control().request("wall.force_N", 0.3);
    if (s == 47) sim.control().request("output.every_steps", 4);
  } else {
    if (s == 12) sim.control().request("fluid.body_acceleration_m_s2.x", 5e-4);
    if (s == 50) sim.control().request("fluid.body_acceleration_m_s2.y", 1e-5);
  }
}

struct Outcome {
  std::vector<double> f;
  std::vector<std::string> rows;
  SimState end;           // the whole state at the end (grains, coupling, piping)
  MappingWork work;       // the fluid's mappings (of the run's last part)
  std::string particles;  // particles.csv at the end
};
void finish(Outcome& o, const Simulation& sim) {
  o.f = sim.fluid().populations();
  o.end = sim.export_state();
  o.work = sim.fluid().mapping_work();
  o.particles = sim.particles_csv();
}

Outcome straight(const Scene& sc, Precision p, long long steps) {
  Simulation sim(sc, Backend::Cpu, p);
  Outcome o;
  sim.add_observer(0, [&](const StepView& v) { o.rows.push_back(monitor_csv(v.sim.monitors())); });
  while (sim.step_count() < steps) steer(sim, sc.name), sim.step();
  finish(o, sim);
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
  finish(o, sim);
  return o;
}

template <class T>
void expect_same(const std::vector<T>& a, const std::vector<T>& b, const char* what) {
  ASSERT_EQ(a.size(), b.size()) << what;
  EXPECT_TRUE(a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0) << what << " differ";
}
void expect_bitwise(const Outcome& a, const Outcome& b) {
  expect_same(a.f, b.f, "populations");
  EXPECT_EQ(a.rows, b.rows);
  EXPECT_GT(a.rows.size(), 5u);
  EXPECT_EQ(a.particles, b.particles);
  ASSERT_EQ(a.end.has_grains, b.end.has_grains);
  const DemState &x = a.end.dem, &y = b.end.dem;
  EXPECT_EQ(x.steps, y.steps);
  EXPECT_EQ(x.wrapped, y.wrapped);
  expect_same(x.position, y.position, "positions");
  expect_same(x.velocity, y.velocity, "velocities");
  expect_same(x.angular_velocity, y.angular_velocity, "angular velocities");
  expect_same(x.force, y.force, "forces");
  expect_same(x.torque, y.torque, "torques");
  expect_same(x.displacement, y.displacement, "displacements");
  expect_same(x.hydro_force, y.hydro_force, "hydrodynamic forces");
  expect_same(x.hydro_torque, y.hydro_torque, "hydrodynamic torques");
  expect_same(x.max_overlap, y.max_overlap, "largest overlaps");
  expect_same(x.box_force, y.box_force, "box forces");
  expect_same(x.history_partner, y.history_partner, "contact history partners");
  expect_same(x.history_spring, y.history_spring, "contact history springs");
  expect_same(x.neighbour_list, y.neighbour_list, "neighbour lists");
  expect_same(x.neighbour_count, y.neighbour_count, "neighbour counts");
  expect_same(x.neighbour_reference, y.neighbour_reference, "neighbour list positions");
  ASSERT_EQ(x.boxes.size(), y.boxes.size());
  for (size_t k = 0; k < x.boxes.size(); ++k) {
    EXPECT_EQ(std::memcmp(&x.boxes[k].lo, &y.boxes[k].lo, sizeof(Vec3)), 0) << "box " << k;
    EXPECT_EQ(std::memcmp(&x.boxes[k].velocity_z, &y.boxes[k].velocity_z, sizeof(double)), 0) << "box " << k;
    EXPECT_EQ(std::memcmp(&x.boxes[k].applied_force_z, &y.boxes[k].applied_force_z, sizeof(double)), 0);
  }
  expect_same(a.end.coupling.force, b.end.coupling.force, "coupling forces");
  expect_same(a.end.coupling.box_applied_z, b.end.coupling.box_applied_z, "coupled box loads");
  const PipingDetector::State &p = a.end.piping, &q = b.end.piping;
  EXPECT_EQ(std::memcmp(&p.peak_Pa, &q.peak_Pa, sizeof(double)), 0) << "piping peak";
  EXPECT_EQ(std::memcmp(&p.last_time_s, &q.last_time_s, sizeof(double)), 0) << "piping last sample";
  EXPECT_EQ(p.detected, q.detected);
  EXPECT_EQ(p.path, q.path);
  EXPECT_EQ(p.diagnostics.mobilised, q.diagnostics.mobilised);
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

// The small bucket with its bed of 345 grains (fixed wall, and the wall free and steered): grains, contact history,
// the wall, the coupling's held forces and the piping detector continue bit for bit. And so with the DEM's neighbour
// list (the default since session 28: the list and its build's positions in the checkpoint), and with the cell walk
// (bucket_small_walk: CAISSON_DEM_LIST=0, no list in the checkpoint).
class GrainRestart : public ::testing::TestWithParam<const char*> {};

TEST_P(GrainRestart, ContinuesBitForBit) {
  ASSERT_TRUE(checkpoint_available()) << "this test is built only with HDF5";
  const std::string param = GetParam(), suffix = "_walk";
  const bool list =
      !(param.size() > suffix.size() && param.compare(param.size() - suffix.size(), suffix.size(), suffix) == 0);
  const std::string name = list ? param : param.substr(0, param.size() - suffix.size());
  Scene sc = scene(name.c_str());
  fs::path dir = tmpdir(param);
  const long long N = 30;  // steering at 15 before, at 40 and 47 after the checkpoint
  ScopedEnv env{{"CAISSON_DEM_LIST", list ? nullptr : "0"}};
  Outcome a = straight(sc, Precision::Double, 2 * N), b = restarted(sc, Precision::Double, N, 2 * N, dir);
  expect_bitwise(a, b);
  EXPECT_EQ(a.end.dem.neighbour_count.size(), list ? 345u : 0u);
  ASSERT_TRUE(a.end.has_grains);
  EXPECT_EQ(a.end.dem.position.size(), 345u);
  EXPECT_EQ(a.end.dem.steps, 2 * N * sc.particles.dem.substeps);
  // The grains moved and touch (so the comparison covers a live contact history), and the piping detector sampled.
  size_t springs = 0;
  for (size_t k = 0; k < a.end.dem.history_partner.size(); ++k)
    springs += a.end.dem.history_partner[k] != kNoPartner && norm(a.end.dem.history_spring[k]) > 0;
  EXPECT_GT(springs, 100u);
  EXPECT_TRUE(std::isfinite(a.end.piping.peak_Pa));
  if (sc.wall.free) EXPECT_NE(a.end.dem.boxes.back().velocity_z, 0.0);
  // With a remap distance the state holds where each grain was last mapped, and most mappings left most grains
  // where they were (so that a restart which mapped them at their centres would not continue bit for bit).
  if (sc.coupling.remap_distance_cells > 0) {
    ASSERT_EQ(a.end.mapping.centres.size(), 345u);
    std::printf("  %s: %lld grains mapped in %lld mappings (%lld of every grain); the restarted part %lld in %lld\n",
                param.c_str(), a.work.spheres, a.work.mappings, a.work.full, b.work.spheres, b.work.mappings);
    EXPECT_LT(double(a.work.spheres), 0.5 * 345 * double(a.work.mappings));
    EXPECT_EQ(a.work.full, 1);
  } else {
    EXPECT_TRUE(a.end.mapping.centres.empty());
  }
  fs::remove_all(dir);
}
INSTANTIATE_TEST_SUITE_P(Bucket, GrainRestart, ::testing::Values("bucket_small", "bucket_small_free",
                                                                 "bucket_small_remap", "bucket_small_walk"));

TEST(Checkpoint, RefusesAnOlderFormatVersion) {
  ASSERT_TRUE(checkpoint_available()) << "this test is built only with HDF5";
  Scene sc = scene("poiseuille");
  fs::path dir = tmpdir("version");
  const std::string file = (dir / "old.h5").string();
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  sim.run(2);
  Checkpoint c = make_checkpoint(sim);
  c.version = 1;
  write_checkpoint(file, c);
  try {
    read_checkpoint(file, sc, Precision::Double);
    ADD_FAILURE() << "a version 1 checkpoint was read";
  } catch (const InputError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(file), std::string::npos) << m;
    EXPECT_NE(m.find("format version 1, written by an older caisson"), std::string::npos) << m;
    EXPECT_NE(m.find(fmt::format("reads version {}", kCheckpointVersion)), std::string::npos) << m;
  }
  fs::remove_all(dir);
}

TEST(Checkpoint, GrainStateOfAnotherBedIsRefused) {
  Scene sc = scene("bucket_small");
  Simulation sim(sc, Backend::Cpu, Precision::Double);
  sim.run(3);
  auto message = [&](const SimState& s) {
    Simulation fresh(sc, Backend::Cpu, Precision::Double);
    try { fresh.import_state(s); } catch (const InputError& e) { return std::string(e.what()); }
    return std::string("no error");
  };
  SimState s = sim.export_state();
  s.dem.radius[7] *= 1.01;
  std::string m = message(s);
  EXPECT_NE(m.find("particle 7 has radius"), std::string::npos) << m;
  s = sim.export_state();
  s.dem.position.pop_back();
  m = message(s);
  EXPECT_NE(m.find("position"), std::string::npos) << m;
  s = sim.export_state();
  s.has_grains = false;
  m = message(s);
  EXPECT_NE(m.find("holds no grains"), std::string::npos) << m;
}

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
