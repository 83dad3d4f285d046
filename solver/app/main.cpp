// The `caisson` command: puts the solver (and, when built, the Catalyst adaptor) together.
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include "backend/backend.hpp"
#include "bench/bench.hpp"
#include "bench/dem_bench.hpp"
#include "grains/bed.hpp"
#include "io/checkpoint.hpp"
#include "parallel/communicator.hpp"
#include "core/error.hpp"
#include "core/scene.hpp"
#include "sim/replay.hpp"
#include "sim/simulation.hpp"
#include "validate/cases.hpp"
#ifdef CAISSON_HAVE_CATALYST
#include "catalyst/loader.hpp"
#endif

namespace fs = std::filesystem;
using namespace caisson;

int caisson_main(int argc, char** argv, const Communicator& comm);

namespace {

// Set where every rank stops at the same point with the same exit code (the watchdog, a failed pipeline): they then
// return and finalise together, and no rank aborts the others before their last lines (a traceback) are out.
bool g_ranks_stopped_together = false;

// How long a rank whose pipeline failed waits for the others to learn of it before it ends them all (they may be
// held in a collective of ParaView's that it left). CAISSON_MPI_FAILURE_WAIT_S (seconds) overrides it for tests.
const double kFailureWait = [] {
  const char* v = std::getenv("CAISSON_MPI_FAILURE_WAIT_S");
  return v && *v ? std::atof(v) : 60.0;
}();

struct RunArgs {
  std::string scene, backend = "cpu", precision = "double", out;
  long long steps = 0;
  double time = 0;
  std::vector<std::string> sets;
  bool force = false;
  std::vector<std::string> catalyst;  // Catalyst pipeline scripts
  long long catalyst_every = 0;       // 0: output.every_steps
  long long checkpoint_every = 0;     // write RUN_DIR/checkpoints/step_<N>.h5 every N steps (0: never)
  std::string restart;                // continue from this checkpoint
};

LatticeKind parse_lattice_option(const std::string& s) {
  if (s == "D3Q19") return LatticeKind::D3Q19;
  if (s == "D3Q27") return LatticeKind::D3Q27;
  throw InputError(fmt::format("--lattice {}: expected D3Q19 or D3Q27", s));
}
CollisionKind parse_collision_option(const std::string& s) {
  if (s == "TRT") return CollisionKind::TRT;
  if (s == "SRT") return CollisionKind::SRT;
  throw InputError(fmt::format("--collision {}: expected TRT or SRT", s));
}

std::string read_text(const fs::path& p) {
  std::ifstream i(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(i), std::istreambuf_iterator<char>());
}

// Writes RUN_DIR/checkpoints/step_<N>.h5 and keeps the last two; logs size and write time in checkpoints.log.
// Distributed, every rank writes its own file: rank 0 step_<N>.h5 (with the run's monitors and steering so far),
// rank r step_<N>.rank<r>.h5 (checkpoint_rank_path); a restart reads them with the same rank count.
void write_run_checkpoint(const Simulation& sim, const fs::path& run_dir) {
  const Communicator& comm = sim.communicator();
  const fs::path dir = run_dir / "checkpoints";
  if (comm.root()) fs::create_directories(dir);
  comm.barrier();
  Checkpoint c = make_checkpoint(sim);
  if (comm.root()) {
    c.monitors_csv = read_text(run_dir / "monitors.csv");
    c.steering_csv = read_text(run_dir / "steering.csv");
  }
  const fs::path main_file = dir / fmt::format("step_{}.h5", sim.step_count());
  const fs::path file = checkpoint_rank_path(main_file.string(), comm.rank());
  const auto t0 = std::chrono::steady_clock::now();
  write_checkpoint(file.string(), c);
  comm.barrier();
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string suffix = comm.rank() > 0 ? fmt::format(".rank{}.h5", comm.rank()) : ".h5";
  if (comm.root())
    std::ofstream(dir / "checkpoints.log", std::ios::app)
        << fmt::format("step {} bytes {} write_s {:.4f}{}\n", sim.step_count(), fs::file_size(file), s,
                       comm.size() > 1 ? fmt::format(" ranks {}", comm.size()) : std::string());
  std::vector<std::pair<long long, fs::path>> all;  // this rank's files
  for (auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (n.rfind("step_", 0) != 0 || n.size() <= suffix.size() || n.compare(n.size() - suffix.size(), suffix.size(), suffix))
      continue;
    const std::string mid = n.substr(5, n.size() - 5 - suffix.size());
    if (mid.empty() || mid.find_first_not_of("0123456789") != std::string::npos) continue;
    all.push_back({std::atoll(mid.c_str()), e.path()});
  }
  std::sort(all.begin(), all.end());
  for (size_t k = 0; k + 2 < all.size(); ++k) fs::remove(all[k].second);
}

void write_file(const fs::path& p, const std::string& text) {
  std::ofstream o(p);
  if (!o) throw InputError(fmt::format("{}: cannot write", p.string()));
  o << text;
}

// The x-z plane through block row y of the fields (SI units), for diagnosing an instability.
// The bucket's end-of-run outputs: per-particle state (particles.csv) and summary.toml (piping, the wall).
// Collective (the wall's force is a sum over the ranks); rank 0 writes.
void write_bucket_outputs(const Simulation& sim, const fs::path& dir) {
  const Simulation::WallNow w = sim.wall();
  const bool grains = sim.grains() && sim.grains()->size() > 0;
  const std::string particles = grains ? sim.particles_csv() : std::string();  // collective (gathered)
  if (!sim.communicator().root()) return;
  if (grains) write_file(dir / "particles.csv", particles);
  if (!sim.scene().wall.present) return;
  std::string o = fmt::format("# end of the run (written by caisson run)\n[run]\nstep = {}\ntime_s = {:.17g}\n\n"
                              "[wall]\ntip_m = {:.17g}\nembedment_m = {:.17g}\nvelocity_m_s = {:.17g}\n\n",
                              sim.step_count(), sim.time_s(), w.lo.z, sim.bed_surface_m() - w.lo.z, w.velocity_m_s);
  if (sim.has_particles()) {
    const PipingDetector& p = sim.piping();
    o += fmt::format("[piping]\ndetected = {}\npeak_dP_Pa = {:.17g}\nmobilised_grains = {}\npath_grains = {}\n",
                     p.detected(), p.peak_Pa(), p.mobilised_count(), p.path_length());
    if (p.detected())
      o += fmt::format("onset_time_s = {:.17g}\ndetection_time_s = {:.17g}\n", p.onset_time_s(), p.detection_time_s());
  }
  write_file(dir / "summary.toml", o);
}

// Collective: every rank's part of the plane (its x-slab), written by rank 0 in rank order.
void write_diagnosis_slice(const Simulation& sim, int y, const fs::path& file) {
  const MacroFields m = sim.fluid().macroscopic();
  const LatticeScene& L = sim.scene().lattice;
  std::string rows;
  for (int z = 0; z < m.g.nz; ++z)
    for (int x = 0; x < m.g.nx; ++x) {
      index_t i = m.g.index(x, y - m.g.oy, z);
      rows += fmt::format("{:.6g},{:.6g},{:.6g},{:.6g},{:.6g},{:.6g}\n", (x + m.g.ox + 0.5) * L.dx_m,
                          (z + m.g.oz + 0.5) * L.dx_m, (m.rho[i] - 1.0) / 3.0 * L.pressure_scale(),
                          m.ux[i] * L.velocity_scale(), m.uy[i] * L.velocity_scale(), m.uz[i] * L.velocity_scale());
    }
  const std::vector<std::string> parts = sim.communicator().gather(rows, 0);
  if (!sim.communicator().root()) return;
  std::ofstream o(file);
  o << "# fields at step " << sim.step_count() << " in the x-z plane y = " << y << " (cell row), SI units\n";
  o << "x_m,z_m,pressure_Pa,ux_m_s,uy_m_s,uz_m_s\n";
  for (const std::string& p : parts) o << p;
}

class Progress {
 public:
  Progress(long long total, double cells) : total_(total), cells_(cells), tty_(isatty(fileno(stderr))) {}
  void update(long long done, bool final = false) {
    auto now = std::chrono::steady_clock::now();
    double since = std::chrono::duration<double>(now - last_).count();
    if (!final && since < (tty_ ? 0.25 : 10.0)) return;
    last_ = now;
    double el = std::chrono::duration<double>(now - t0_).count();
    double mlups = el > 0 ? cells_ * done / el / 1e6 : 0;
    double eta = done > 0 ? el * (total_ - done) / done : 0;
    int width = 30, fill = total_ ? int(width * done / total_) : width;
    std::string bar(fill, '#');
    bar.resize(width, '.');
    fmt::print(stderr, "{}[{}] {:3.0f}%  step {}/{}  {:.1f} MLUPS  ETA {:.0f} s{}", tty_ ? "\r" : "", bar,
               total_ ? 100.0 * done / total_ : 100.0, done, total_, mlups, eta, tty_ && !final ? "" : "\n");
    std::fflush(stderr);
  }
  double elapsed() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count(); }

 private:
  long long total_;
  double cells_;
  bool tty_;
  std::chrono::steady_clock::time_point t0_ = std::chrono::steady_clock::now(), last_{};
};

// Distributed (mpirun): every rank runs its slab of the grid; rank 0 alone owns the run directory and the
// terminal, the others write only their checkpoint files. Every Simulation call below is collective.
int cmd_run(const RunArgs& a, const Communicator& comm) {
  const bool root = comm.root();
  Scene scene = load_scene(a.scene, a.sets);
  if (a.steps > 0) scene.steps = a.steps, scene.time_s = 0;
  if (a.time > 0) scene.time_s = a.time, scene.steps = 0;
  if (scene.total_steps() <= 0) throw InputError(fmt::format("{}: run: give run.steps or run.time_s (or --steps)", a.scene));
  Backend backend = parse_backend(a.backend);
  Precision precision = parse_precision(a.precision);
  require_backend(backend);
  if (a.checkpoint_every < 0) throw InputError("--checkpoint-every: must be 0 (never) or more");
  if ((a.checkpoint_every > 0 || !a.restart.empty()) && !checkpoint_available())
    throw CapabilityError("--checkpoint-every/--restart: this caisson was built without HDF5 (install libhdf5-dev "
                          "and reconfigure)");
  Checkpoint restart;  // read before anything is written: a bad checkpoint leaves no run directory behind
  if (!a.restart.empty()) {
    restart = read_checkpoint(checkpoint_rank_path(a.restart, comm.rank()), scene, precision);
    if (restart.ranks != comm.size() || restart.rank != comm.rank())
      throw InputError(fmt::format("{}: the checkpoint is rank {} of {} ranks; this run has {} rank{} (restart with "
                                   "mpirun -np {})", a.restart, restart.rank, restart.ranks, comm.size(),
                                   comm.size() == 1 ? "" : "s", restart.ranks));
    if (restart.state.time_step >= scene.total_steps())
      throw InputError(fmt::format("{}: the checkpoint is at step {}; --steps names the end step and must be "
                                   "larger", a.restart, restart.state.time_step));
  }

  // The run directory is written under a temporary name and moved into place at the end, so an existing
  // run is never overwritten without --force and a failed start leaves nothing half-written.
  char stamp[32];
  std::time_t now = std::time(nullptr);
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::localtime(&now));
  fs::path out = a.out.empty() ? fs::path("runs") / fmt::format("{}-{}", scene.name, stamp) : fs::path(a.out);
  if (fs::exists(out) && !a.force)
    throw InputError(fmt::format("{}: the run directory exists; pass --force to replace it", out.string()));
  std::string tmp_name = out.string() + fmt::format(".partial-{}", getpid());  // rank 0's
  comm.broadcast(tmp_name, 0);
  fs::path tmp = tmp_name;
  if (root) fs::create_directories(tmp);
  // Only rank 0 writes the run directory's files; the others' streams go nowhere.
  auto sink = [&](const fs::path& p) { return root ? std::ofstream(p) : std::ofstream(); };
  try {
    Simulation sim(scene, backend, precision, comm);
    if (!a.restart.empty()) sim.import_state(restart.state);
    if (root) {
      write_file(tmp / "scene.toml", scene_to_toml(scene));
      write_file(tmp / "run_info.toml",
                 fmt::format("# how this run was made (read by caisson replay)\nprogram = \"caisson run\"\n"
                             "backend = \"{}\"\nprecision = \"{}\"\ndevice = \"{}\"\n{}",
                             to_string(backend), to_string(precision), device_name(backend),
                             comm.size() > 1 ? fmt::format("ranks = {}\n", comm.size()) : std::string()));
    }
    std::ofstream mon = sink(tmp / "monitors.csv");
    if (!a.restart.empty()) mon << restart.monitors_csv;  // the rows so far, continued below
    else {
      const MonitorRow first = sim.monitors();
      mon << monitor_header() << "\n" << monitor_csv(first) << "\n";
    }
    std::ofstream steer = sink(tmp / "steering.csv");
    steer << (a.restart.empty() ? std::string("step,key,value\n") : restart.steering_csv);
    size_t logged = sim.applied_changes().size();
    sim.add_observer(0, [&](const StepView& v) {
      const MonitorRow row = v.sim.monitors();  // collective
      mon << monitor_csv(row) << "\n";
      mon.flush();
      (void)v;
    });
    std::string insitu_error;  // set when a Catalyst pipeline fails: the run stops, its outputs are kept
#ifdef CAISSON_HAVE_CATALYST
    std::unique_ptr<catalyst::Adaptor> insitu;
    if (!a.catalyst.empty()) {
      // Under mpirun a pipeline may fail on some ranks only: after each call the ranks agree, so that every rank
      // stops at the same point (`error`: this rank's, or now the word of another rank's).
      auto agree = [&comm](std::string& error, const std::string& note) {
        const bool here = !error.empty();
        if (comm.size() > 1 && comm.any_failed(here, kFailureWait, 2, note) && !here)
          error = "catalyst: a pipeline failed on another rank (its error is shown above)";
      };
      // The scripts load and run on the initial state on every rank; if they fail on any, every rank stops here.
      std::string load_error;
      try {
        insitu = catalyst::load_adaptor(catalyst::AdaptorOptions{a.catalyst, tmp.string()}, sim);
      } catch (const catalyst::PipelineError& e) {
        load_error = e.what();
      }
      agree(load_error, "");
      if (!load_error.empty()) {
        g_ranks_stopped_together = true;
        throw catalyst::PipelineError(load_error);
      }
      const std::string outputs_note = "the outputs so far are in " + tmp.string();
      sim.add_observer(a.catalyst_every, [&, agree, outputs_note](const StepView& v) {
        if (!insitu_error.empty()) return;
        try {
          insitu->coprocess(v.sim);
        } catch (const catalyst::PipelineError& e) {
          insitu_error = e.what();
        }
        agree(insitu_error, outputs_note);
      });
    }
    auto finish_insitu = [&] {
      if (!insitu) return;
      try {
        insitu->finalize();
      } catch (const catalyst::PipelineError& e) {
        if (insitu_error.empty()) insitu_error = e.what();
      }
      if (root) fmt::print(stderr, "{}", insitu->summary());  // rank 0's calls (every rank makes the same ones)
      insitu.reset();
    };
#else
    auto finish_insitu = [] {};
#endif
    const long long total = scene.total_steps();
    const double cells = double(scene.lattice.nx) * scene.lattice.ny * scene.lattice.nz;
    if (root)
      fmt::print(stderr, "{}: {} x {} x {} cells, {} steps on {} ({}), {}{}\n", scene.name, scene.lattice.nx,
                 scene.lattice.ny, scene.lattice.nz, total, to_string(backend), device_name(backend),
                 to_string(precision), comm.size() > 1 ? ", " + comm.describe() + ", x-slabs" : std::string());
    if (root && sim.grains() && sim.grains()->size() > 0) {  // the DEM's way to its contacts (CAISSON_DEM_LIST)
      const int slots = sim.grains()->list_slots();
      fmt::print(stderr, "grains: {}, contacts by {}\n", sim.grains()->size(),
                 slots > 0 ? fmt::format("a neighbour list ({} slots a grain)", slots)
                           : std::string("the cell walk (no neighbour list)"));
    }
    Progress bar(total, cells);
    while (sim.step_count() < total && insitu_error.empty()) {
      try {
        sim.step();
      } catch (const InstabilityError& e) {
        // The watchdog fired: keep every output so far (and the checkpoints), add a slice of the fields through
        // the offending cell for diagnosis, and exit 3.
        const auto& al = sim.alarm();
        fs::path snap = tmp / fmt::format("diagnosis_step{}.csv", al.step);
        write_diagnosis_slice(sim, al.y, snap);
        try {
          write_bucket_outputs(sim, tmp);
        } catch (const std::exception&) {  // the state may be broken: the monitors and the slice are what counts
        }
        mon.close();
        steer.close();
        finish_insitu();
        comm.barrier();
        g_ranks_stopped_together = true;
        if (!root) return 3;
        if (fs::exists(out)) fs::remove_all(out);
        fs::rename(tmp, out);
        fmt::print(stderr, "caisson: {}\ncaisson: the run stopped; its outputs so far and {} are in {}\n", e.what(),
                   snap.filename().string(), out.string());
        return 3;
      }
      for (; logged < sim.applied_changes().size(); ++logged) {
        auto& c = sim.applied_changes()[logged];
        steer << fmt::format("{},{},{:.17g}\n", c.step, c.key, c.value);
      }
      if (a.checkpoint_every > 0 && sim.step_count() % a.checkpoint_every == 0) {
        mon.flush();
        steer.flush();
        write_run_checkpoint(sim, tmp);
      }
      if (root) bar.update(sim.step_count());
    }
    sim.fluid().synchronize();
    if (root) bar.update(sim.step_count(), true);
    finish_insitu();
    if (!insitu_error.empty()) {  // keep what the run wrote up to here (monitors, images), exit 2
      mon.close();
      steer.close();
      comm.barrier();
      g_ranks_stopped_together = true;
      if (!root) return 2;
      if (fs::exists(out)) fs::remove_all(out);
      fs::rename(tmp, out);
      fmt::print(stderr, "caisson: {}\ncaisson: the run stopped at step {}; its outputs so far are in {}\n",
                 insitu_error, sim.step_count(), out.string());
      return 2;
    }
    if (sim.step_count() % sim.output_every() != 0) {
      const MonitorRow row = sim.monitors();
      mon << monitor_csv(row) << "\n";
    }
    mon.close();
    steer.close();
    write_bucket_outputs(sim, tmp);
    MonitorRow last = sim.monitors();
    if (!std::isfinite(last.mass_kg) || !std::isfinite(last.max_velocity_m_s))
      throw InstabilityError(fmt::format("step {}: the fluid state is no longer finite", sim.step_count()));
    comm.barrier();  // every rank's checkpoint files are in tmp
    if (!root) return 0;
    if (fs::exists(out)) fs::remove_all(out);
    fs::rename(tmp, out);
    fmt::print("run directory: {}  ({:.2f} s, {:.1f} MLUPS)\n", out.string(), bar.elapsed(),
               cells * total / bar.elapsed() / 1e6);
    if (sim.has_particles() && sim.scene().wall.present) {
      const PipingDetector& p = sim.piping();
      if (p.detected())
        fmt::print("piping: detected at {:.4g} s, onset {:.4g} s (dP peak {:.4g} Pa, a path of {} mobilised grains)\n",
                   p.detection_time_s(), p.onset_time_s(), p.peak_Pa(), p.path_length());
      else
        fmt::print("piping: not detected (dP peak {:.4g} Pa, {} mobilised grains)\n", p.peak_Pa(), p.mobilised_count());
    }
  } catch (...) {
    std::error_code ec;
    if (root) fs::remove_all(tmp, ec);
    throw;
  }
  return 0;
}

// --catalyst needs a build with the adaptor and, to render, an X display or xvfb-run (catalyst/README.md).
void check_catalyst(const RunArgs& a, int argc, char** argv, const Communicator& comm) {
  if (a.catalyst.empty()) return;
  if (a.catalyst_every < 0) throw InputError("--catalyst-every: must be 0 (output.every_steps) or more");
#ifdef CAISSON_HAVE_CATALYST
  // A rank of mpirun cannot start itself again under xvfb-run (MPI is initialised): the ranks need a display given.
  const char* display = std::getenv("DISPLAY");
  if (comm.size() > 1 && comm.any(!display || !*display))
    throw InputError(fmt::format("--catalyst under mpirun ({} ranks): rendering needs an X display on every rank and "
                                 "DISPLAY is not set; run the ranks under one virtual server: xvfb-run -a -s "
                                 "\"{}\" mpirun -np {} caisson run ...", comm.size(), catalyst::kXvfbServerArgs,
                                 comm.size()));
  catalyst::ensure_display(argc, argv);  // may re-execute this program under xvfb-run
#else
  (void)argc, (void)argv, (void)comm;
  throw CapabilityError("--catalyst: this caisson was built without the Catalyst adaptor "
                        "(ParaView was not found when it was configured)");
#endif
}

int cmd_validate(const std::string& name, bool list, bool quick, const std::string& backend,
                 const std::string& lattice, const std::string& precision, const std::string& collision,
                 const std::string& json, const std::string& plot, const std::vector<std::string>& knobs) {
  if (list || name.empty()) {
    for (auto& c : validation_cases()) fmt::print("{:<18} {}\n", c.name, c.summary);
    return list ? 0 : 2;
  }
  const ValidationCase* c = find_validation_case(name);
  if (!c) throw InputError(fmt::format("validate {}: unknown case (caisson validate --list names them)", name));
  ValidateOptions o;
  o.backend = parse_backend(backend);
  require_backend(o.backend);
  o.precision = parse_precision(precision);
  o.lattice = parse_lattice_option(lattice);
  o.collision = parse_collision_option(collision);
  o.quick = quick;
  for (const std::string& k : knobs) {
    const auto eq = k.find('=');
    char* end = nullptr;
    const double v = eq == std::string::npos ? 0 : std::strtod(k.c_str() + eq + 1, &end);
    if (eq == std::string::npos || eq == 0 || end == k.c_str() + eq + 1 || *end)
      throw InputError(fmt::format("--knob {}: expected NAME=NUMBER", k));
    o.knobs[k.substr(0, eq)] = v;
  }
  ValidationResult r = c->run(o);
  std::string text = to_json(r);
  if (!json.empty()) write_file(json, text);
  else fmt::print("{}", text);
  if (!plot.empty()) write_plot(r, plot);
  fmt::print(stderr, "{}: rel. error {:.3g} (tolerance {:.3g}) {}\n", r.case_name, r.rel_error, r.tolerance,
             r.passed ? "passed" : "FAILED");
  return r.passed ? 0 : 1;
}

// Re-runs a recorded run directory with its steering.csv and compares the monitors with monitors.csv.
int cmd_replay(const std::string& dir, std::string backend, std::string precision) {
  RunRecord rec = load_run_dir(dir);
  if (backend.empty()) backend = rec.backend.empty() ? "cpu" : rec.backend;
  if (precision.empty()) precision = rec.precision.empty() ? "double" : rec.precision;
  Backend b = parse_backend(backend);
  require_backend(b);
  fmt::print("replay {}: {} steps, {} steering changes, {} monitor rows, on {} ({})\n", dir, rec.steps,
             rec.steering.size(), rec.monitor_rows.size(), backend, precision);
  ReplayResult r = replay_run(rec, b, parse_precision(precision));
  if (r.identical) {
    fmt::print("identical: {} monitor rows equal the recording bit for bit (as recorded in monitors.csv)\n",
               r.rows_compared);
    return 0;
  }
  fmt::print("DIFFERENT from step {} on:\n", r.first_difference_step);
  for (auto& d : r.differences) fmt::print("  {}\n", d);
  if (!rec.backend.empty() && (rec.backend != backend || rec.precision != precision))
    fmt::print("  (recorded on {} ({}); bit-for-bit equality holds only on the same backend and build)\n",
               rec.backend, rec.precision);
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  // Under mpirun: MPI_COMM_WORLD (MPI is initialised here and finalised when main returns); else one rank.
  const Communicator& comm = world_communicator(&argc, &argv);
  struct Finalize { ~Finalize() { finalize_world(); } } finalize_at_exit;
  const int rc = caisson_main(argc, argv, comm);
  // A rank that failed alone would leave the others waiting; ranks that stopped together finalise instead (an abort
  // by the first of them could kill the others before their messages reach mpirun's output).
  if (rc != 0 && !g_ranks_stopped_together && comm.size() > 1) comm.abort(rc);
  return rc;
}

int caisson_main(int argc, char** argv, const Communicator& comm) {
  CLI::App app{"Caisson: grain-scale piping erosion around suction buckets (LBM-DEM)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "caisson 0.1.0");

  RunArgs ra;
  auto* run = app.add_subcommand("run", "run a scene and write its run directory");
  run->add_option("scene", ra.scene, "scene file (TOML, SI units)")->required();
  run->add_option("--steps", ra.steps, "end at this total step");
  run->add_option("--time", ra.time, "end at this simulated time [s]");
  run->add_option("--backend", ra.backend, "cpu or cuda");
  run->add_option("--precision", ra.precision, "double, float or half (binary16 storage, float arithmetic)");
  run->add_option("--set", ra.sets, "override a scene key: section.key=value")->take_all();
  run->add_option("--out", ra.out, "run directory (default runs/<scene>-<timestamp>)");
  run->add_flag("--force", ra.force, "replace an existing run directory");
  run->add_option("--catalyst", ra.catalyst, "ParaView Catalyst pipeline script (repeatable)")
      ->allow_extra_args(false);
  run->add_option("--catalyst-every", ra.catalyst_every, "call the pipelines every N steps (default output.every_steps)");
  run->add_option("--checkpoint-every", ra.checkpoint_every,
                  "write RUN_DIR/checkpoints/step_<N>.h5 every N steps, keeping the last two (HDF5)");
  run->add_option("--restart", ra.restart, "continue from this checkpoint to --steps (the end step)");

  std::string info_scene, info_backend = "cpu", info_precision = "double";
  std::vector<std::string> info_sets;
  auto* info = app.add_subcommand("info", "print the validated scene in SI and lattice units");
  info->add_option("scene", info_scene)->required();
  info->add_option("--backend", info_backend);
  info->add_option("--precision", info_precision);
  info->add_option("--set", info_sets)->take_all();

  std::string vname, vbackend = "cpu", vlattice = "D3Q27", vprecision = "double", vcollision = "TRT", vjson, vplot;
  bool vlist = false, vquick = false;
  std::vector<std::string> vknobs;
  auto* val = app.add_subcommand("validate", "run one validation case and compare with its reference");
  val->add_option("name", vname);
  val->add_flag("--list", vlist);
  val->add_flag("--quick", vquick, "the reduced variant CI runs");
  val->add_option("--backend", vbackend);
  val->add_option("--lattice", vlattice);
  val->add_option("--precision", vprecision);
  val->add_option("--collision", vcollision, "TRT or SRT");
  val->add_option("--json", vjson, "write the result JSON here (default: stdout)");
  val->add_option("--plot", vplot, "write a PNG plot here");
  val->add_option("--knob", vknobs, "case parameter NAME=NUMBER (e.g. nu=0.05, diameter_cells=10; see docs/VALIDATION.md)");

  std::string bname, bbackend = "cpu", blattice, bprecision, bjson;
  int bsize = 0;
  long long bsteps = 0;
  bool blist = false;
  auto* bench = app.add_subcommand("bench", "run one benchmark and print its figures");
  bench->add_option("name", bname);
  bench->add_flag("--list", blist);
  bench->add_option("--backend", bbackend);
  bench->add_option("--lattice", blattice);
  bench->add_option("--precision", bprecision);
  bench->add_option("--size", bsize, "cells per edge");
  bench->add_option("--steps", bsteps);
  bench->add_option("--json", bjson);
  std::string bscene = "data/scenes/c3.toml";
  std::vector<std::string> bsets;
  CLI::Option* bscene_given =
      bench->add_option("--scene", bscene, "coupled: the bucket scene (default data/scenes/c3.toml); mpi: a scene with "
                        "grains instead of the periodic box");
  bench->add_option("--set", bsets, "coupled: KEY=VALUE scene override (several allowed)");
  std::string bcsv, bplot, bcollision;
  bench->add_option("--csv", bcsv, "stability, accuracy: one row per run");
  bench->add_option("--plot", bplot, "stability, accuracy: PNG (needs --csv)");
  bench->add_option("--collision", bcollision, "stability: TRT or SRT");
  std::vector<double> btaus, blids, bres;
  std::vector<std::string> bcases;
  double btarget = 0.05;
  bench->add_option("--case", bcases, "accuracy: stokes-array and/or settling-sphere");
  bench->add_option("--resolution", bres, "accuracy: particle diameters in cells (several allowed)");
  bench->add_option("--target-error", btarget, "accuracy: the recommendation's relative error");
  bench->add_option("--tau", btaus, "stability: relaxation times to map (several allowed)");
  bench->add_option("--lid", blids, "stability: lid velocities (lattice) to map (several allowed)");

  std::string rdir, rbackend, rprecision;
  std::string bed_scene, bed_out, bed_backend = "cpu";
  std::vector<std::string> bed_sets;
  auto* bed = app.add_subcommand("bed", "generate and settle the particle bed of a scene, report its porosity");
  bed->add_option("scene", bed_scene, "scene file with [particles] and [dem]")->required();
  bed->add_option("--out", bed_out, "bed file to write (default <scene name>_bed.csv)");
  bed->add_option("--backend", bed_backend, "cpu or cuda");
  bed->add_option("--set", bed_sets, "override a scene key: section.key=value")->take_all();

  auto* replay = app.add_subcommand("replay", "re-run a recorded run with its steering.csv and compare the monitors");
  replay->add_option("run_dir", rdir, "run directory (scene.toml, monitors.csv, steering.csv)")->required();
  replay->add_option("--backend", rbackend, "cpu or cuda (default: run_info.toml, else cpu)");
  replay->add_option("--precision", rprecision, "double, float or half (default: run_info.toml, else double)");

  try {
    try {
      app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
      int rc = app.exit(e);
      return rc == 0 ? 0 : 2;
    }
    if (*run) return check_catalyst(ra, argc, argv, comm), cmd_run(ra, comm);
    if (*replay) return cmd_replay(rdir, rbackend, rprecision);
    if (*info) {
      Scene s = load_scene(info_scene, info_sets);
      parse_precision(info_precision);
      fmt::print("{}", describe_scene(s, info_backend, info_precision));
      return 0;
    }
    if (*bed) return run_bed_command(bed_scene, bed_out, bed_backend, bed_sets);
    if (*val) return cmd_validate(vname, vlist, vquick, vbackend, vlattice, vprecision, vcollision, vjson, vplot, vknobs);
    if (*bench) {
      if (blist || bname.empty()) {
        fmt::print("lbm   fluid stream-collide: MLUPS and fraction of copy bandwidth\n");
        fmt::print("dem   grains: particle-steps per second on a dense packing of 1e4, 1e5, 1e6 spheres\n");
        fmt::print("accuracy  time to solution against error over resolution, precision, lattice, collision "
                   "(Stokes array, settling sphere; --csv, --plot)\n");
        fmt::print("stability  stable or not over tau, lid velocity (Mach) and LES on a lid-driven cube (--csv, "
                   "--plot)\n");
        fmt::print("coupled  the whole coupled step of a bucket scene (--scene, --set): GLUPS, share of the coupling, "
                   "projected full C3\n");
        fmt::print("mpi   under mpirun -np N: weak and strong scaling of the fluid in x-slabs, the halo's time and "
                   "bytes per step; with --scene, the coupled step of a scene with grains and the grains' ghost "
                   "exchange, migration and force return per step\n");
        return blist ? 0 : 2;
      }
      std::string text;  // the benchmark's JSON
      if (bname == "dem") {
        BenchOptions o;
        o.backend = parse_backend(bbackend);
        o.size = bsize;  // spheres (0: 1e4, 1e5 and 1e6)
        o.steps = bsteps;
        text = bench_dem(o);
      } else if (bname == "accuracy") {
        AccuracyBenchOptions o;
        o.backend = parse_backend(bbackend);
        o.cases = bcases;
        o.resolutions = bres;
        o.target_error = btarget;
        if (!bprecision.empty()) o.precisions = {parse_precision(bprecision)};
        if (!blattice.empty()) o.lattices = {parse_lattice_option(blattice)};
        if (!bcollision.empty()) o.collisions = {parse_collision_option(bcollision)};
        o.csv = bcsv;
        o.plot = bplot;
        text = bench_accuracy(o);
      } else if (bname == "stability") {
        StabilityBenchOptions o;
        o.backend = parse_backend(bbackend);
        if (!bprecision.empty()) o.precision = parse_precision(bprecision);
        if (!blattice.empty()) o.lattice = parse_lattice_option(blattice);
        if (!bcollision.empty()) o.collision = parse_collision_option(bcollision);
        o.size = bsize;
        o.csv = bcsv;
        o.plot = bplot;
        o.taus = btaus;
        o.lids = blids;
        text = bench_stability(o);
      } else if (bname == "coupled") {
        CoupledBenchOptions o;
        o.backend = parse_backend(bbackend);
        if (!bprecision.empty()) o.precision = parse_precision(bprecision);
        if (!blattice.empty()) bsets.push_back("fluid.lattice=" + blattice);
        o.scene = bscene;
        o.sets = bsets;
        o.steps = bsteps;
        text = bench_coupled(o);
      } else if (bname == "mpi") {
        MpiBenchOptions o;
        o.backend = parse_backend(bbackend);
        if (!bprecision.empty()) o.precision = parse_precision(bprecision);
        if (!blattice.empty()) o.lattice = parse_lattice_option(blattice);
        o.size = bsize;
        o.steps = bsteps;
        if (bscene_given->count() > 0) o.scene = bscene, o.sets = bsets;
        text = bench_mpi(o, comm);
        if (!comm.root()) return 0;
      } else {
        if (bname != "lbm") throw InputError(fmt::format("bench {}: unknown benchmark (caisson bench --list)", bname));
        BenchOptions o;
        o.backend = parse_backend(bbackend);
        if (!blattice.empty()) {
          o.lattice_given = true;
          o.lattice = parse_lattice_option(blattice);
        }
        if (!bprecision.empty()) o.precision_given = true, o.precision = parse_precision(bprecision);
        o.size = bsize;
        o.steps = bsteps;
        text = bench_lbm(o);
      }
      if (!bjson.empty()) write_file(bjson, text);
      return 0;
    }
  } catch (const CaissonError& e) {
    // Bad input is the same on every rank: rank 0 says it once. Anything else may be one rank's own.
    if (comm.root() || !dynamic_cast<const InputError*>(&e))
      fmt::print(stderr, "caisson: {}{}\n", comm.size() > 1 && !comm.root() ? fmt::format("rank {}: ", comm.rank()) : "",
                 e.what());
    return e.exit_code();
  } catch (const std::exception& e) {
    fmt::print(stderr, "caisson: {}error: {}\n", comm.size() > 1 ? fmt::format("rank {}: ", comm.rank()) : "", e.what());
    return 1;
  }
  return 0;
}
