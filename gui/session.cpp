#include "gui/session.hpp"
#include <unistd.h>
#include <algorithm>
#include <ctime>
#include <filesystem>
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include "core/error.hpp"

namespace caisson::gui {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {
double ms_between(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}
}  // namespace

int parse_options(int argc, char** argv, Options& o) {
  CLI::App app{"caisson-gui: watch and steer a Caisson run (GLFW window, or --headless with OSMesa)"};
  app.add_option("scene", o.scene, "scene file (TOML, SI units)")->required();
  app.add_flag("--headless", o.headless, "render off-screen (OSMesa) without a window");
  app.add_option("--steps", o.steps, "end at this total step (default: the scene's run length)");
  app.add_option("--set", o.sets, "steering change KEY=VALUE@STEP (several allowed)")->take_all();
  app.add_option("--screenshot", o.screenshot, "write the last frame to this PNG");
  app.add_option("--out", o.out, "run directory (default runs/<scene>-<timestamp>)");
  app.add_flag("--force", o.force, "replace an existing run directory");
  app.add_option("--backend", o.backend, "cpu or cuda");
  app.add_option("--precision", o.precision, "double or float");
  app.add_option("--size", o.width, "window width in pixels (height follows at 5:8)");
  app.add_option("--fps", o.fps, "frame-rate cap of the headless interface");
  app.add_option("--probe-latency", o.probe_latency,
                 "headless: the interface makes N steering requests (output.every_steps, unchanged) and times them");
  app.add_option("--layout", o.layout, "write the panel rectangles (JSON) here with the last frame (for tests)");
  app.add_flag("--fps-guard", o.fps_guard, "headless: keep the frame interval under 30 ms by throttling the solver");
  app.add_option("--view", o.view, "the slice shows: speed, pressure or solid")
      ->check(CLI::IsMember({"speed", "pressure", "solid"}));
  app.add_option("--min-frames", o.min_frames, "headless: render at least this many frames");
  app.add_option("--grains", o.grains, "the grains in the slice coloured by: displacement, contact_force, speed, none")
      ->check(CLI::IsMember({"displacement", "contact_force", "speed", "none"}));
  app.add_option("--override", o.overrides, "scene override KEY=VALUE (as caisson run --set; several allowed)")
      ->take_all();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  o.height = o.width * 5 / 8;
  return -1;
}

Session::Session(const Options& o) : opt_(o) {
  scene_ = load_scene(o.scene, o.overrides);
  backend_ = parse_backend(o.backend);
  precision_ = parse_precision(o.precision);
  require_backend(backend_);
  const long long target = o.steps > 0 ? o.steps : scene_.total_steps();
  if (target <= 0) throw InputError(fmt::format("{}: give run.steps or run.time_s (or --steps)", o.scene));
  target_ = target;

  std::vector<SteeringEntry> script;
  for (auto& s : o.sets) script.push_back(parse_set_spec(s.find('@') == std::string::npos ? s + "@0" : s));
  schedule_ = SteeringSchedule(script);

  char stamp[32];
  std::time_t now = std::time(nullptr);
  std::strftime(stamp, sizeof stamp, "%Y%m%d-%H%M%S", std::localtime(&now));
  out_ = o.out.empty() ? (fs::path("runs") / fmt::format("{}-{}", scene_.name, stamp)).string() : o.out;
  if (fs::exists(out_) && !o.force)
    throw InputError(fmt::format("{}: the run directory exists; pass --force to replace it", out_));
  tmp_ = out_ + fmt::format(".partial-{}", getpid());
  fs::create_directories(tmp_);

  sim_ = std::make_unique<Simulation>(scene_, backend_, precision_);
  {
    std::ofstream s(fs::path(tmp_) / "scene.toml");
    s << scene_to_toml(scene_);
  }
  mon_.open(fs::path(tmp_) / "monitors.csv");
  steer_.open(fs::path(tmp_) / "steering.csv");
  recorder_ = std::make_unique<RunRecorder>(
      *sim_, [this](const std::string& l) { mon_ << l << '\n'; mon_.flush(); },
      [this](const std::string& l) { steer_ << l << '\n'; steer_.flush(); });

  // The suction patch: a velocity boundary on the top face (slot 1 + k for scene.boundaries[k]).
  const FluidSolver& f = sim_->fluid();
  const BlockGeometry& g = f.geometry();
  for (size_t k = 0; k < scene_.boundaries.size() && !suction_.present; ++k) {
    const BoundarySpec& b = scene_.boundaries[k];
    if (b.type != BcType::Velocity || !b.suction) continue;
    const int slot = int(k) + 1;
    // the fluid cells next to the patch: one layer inside the face, where the patch's halo cells are
    const int face = int(b.face), axis = face / 2, sign = (face & 1) ? 1 : -1;
    const int n[3] = {g.nx, g.ny, g.nz};
    CellBox box{g.nx, g.ny, g.nz, -1, -1, -1};
    int lo[3] = {g.nx, g.ny, g.nz}, hi[3] = {-1, -1, -1};
    for (int z = 0; z < g.nz; ++z)
      for (int y = 0; y < g.ny; ++y)
        for (int x = 0; x < g.nx; ++x) {
          int c[3] = {x, y, z};
          if (c[axis] != (sign > 0 ? n[axis] - 1 : 0)) continue;
          int h[3] = {x, y, z};
          h[axis] += sign;
          const std::uint8_t fl = f.setup().flags[g.index(h[0], h[1], h[2])];
          if (cell::type(fl) != cell::Velocity || cell::slot(fl) != slot) continue;
          for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], c[a]), hi[a] = std::max(hi[a], c[a] + 1);
        }
    if (hi[0] <= lo[0]) continue;
    box = CellBox{lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]};
    suction_.present = true;
    suction_.slot = slot;
    suction_.layer = box;
    suction_.axis = axis, suction_.sign = sign;
    suction_.area_m2 = double(box.count()) * scene_.lattice.dx_m * scene_.lattice.dx_m;
    suction_.alpha = scene_.suction.alpha;
    suction_.bucket_area_m2 = M_PI * scene_.suction.bucket_radius_m * scene_.suction.bucket_radius_m;
  }
  sim_->add_observer(0, [this](const StepView& v) { sample(v); });
  StepView v0{*sim_, sim_->step_count(), sim_->time_s()};
  sample(v0);
  publish();
}

Session::~Session() {
  if (thread_.joinable()) {
    stop_ = true;
    thread_.join();
  }
}

void Session::start() { thread_ = std::thread([this] { loop(); }); }

std::string Session::finish() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  sim_->fluid().synchronize();
  recorder_->finish();
  mon_.close();
  steer_.close();
  {
    std::ofstream i(fs::path(tmp_) / "run_info.toml");
    i << fmt::format("# how this run was made (read by caisson replay)\nprogram = \"caisson-gui\"\n"
                     "backend = \"{}\"\nprecision = \"{}\"\ndevice = \"{}\"\nsteps = {}\n",
                     to_string(backend_), to_string(precision_), device_name(backend_), sim_->step_count());
  }
  if (fs::exists(out_)) fs::remove_all(out_);
  fs::rename(tmp_, out_);
  return out_;
}

void Session::request(const std::string& key, double value) {
  {
    std::lock_guard<std::mutex> l(lat_m_);
    pending_.push_back({key, value, Clock::now()});
  }
  sim_->control().request(key, value);
}

void Session::ramp(const std::string& key, double from, double to, long long steps, long long every) {
  std::lock_guard<std::mutex> l(ramp_m_);
  ramp_pending_ = Ramp{true, key, from, to, -1, std::max(1LL, steps), std::max(1LL, every)};
}

LatencyStats Session::latency() const {
  std::lock_guard<std::mutex> l(lat_m_);
  return lat_;
}

void Session::apply_ramp() {
  {
    std::lock_guard<std::mutex> l(ramp_m_);
    if (ramp_pending_.active) {
      ramp_ = ramp_pending_;
      ramp_pending_.active = false;
      ramp_.start = sim_->step_count();
    }
  }
  if (!ramp_.active) return;
  const long long k = sim_->step_count() - ramp_.start;
  if (k % ramp_.every != 0 && k < ramp_.steps) return;
  const double w = std::min(1.0, double(k) / double(ramp_.steps));
  sim_->control().request(ramp_.key, ramp_.from + (ramp_.to - ramp_.from) * w);
  if (k >= ramp_.steps) ramp_.active = false;
}

double Session::measure_outflow() const {
  if (!suction_.present) return kNaN;
  const FluidSums s = sim_->fluid().sums(suction_.layer);
  const double m = suction_.axis == 0 ? s.mx : suction_.axis == 1 ? s.my : s.mz;
  const LatticeScene& L = scene_.lattice;
  // sum of rho u_n over one layer of cells / mean rho = volume flux in cells^2 * (dx/dt)
  return suction_.sign * m / (s.mass / s.cells) * L.dx_m * L.dx_m * L.velocity_scale();
}

void Session::sample(const StepView& v) {
  const MonitorRow r = v.sim.monitors();
  Series& s = series_;
  s.t_s.push_back(float(r.time_s));
  s.dP_Pa.push_back(float(r.dP_Pa));
  s.embedment_m.push_back(float(r.embedment_m));
  s.contact_N.push_back(float(r.mean_contact_force_N));
  s.particle_speed_m_s.push_back(float(r.mean_particle_speed_m_s));
  s.kinetic_J.push_back(float(r.kinetic_energy_J));
  s.max_velocity_m_s.push_back(float(r.max_velocity_m_s));
  s.outflow_l_min.push_back(float(measure_outflow() * 60000.0));
  double u = kNaN;
  if (suction_.present) {
    const BoundarySlot& b = v.sim.fluid().boundary(suction_.slot);
    const float c = suction_.axis == 0 ? b.ux : suction_.axis == 1 ? b.uy : b.uz;
    u = suction_.sign * double(c) * scene_.lattice.velocity_scale();
  }
  s.suction_m_s.push_back(float(u));
  s.wall_velocity_m_s.push_back(float(r.wall_velocity_m_s));
  if (!std::isfinite(r.kinetic_energy_J) || !std::isfinite(r.mass_kg)) {
    error_ = fmt::format("step {}: the fluid state is no longer finite (paused)", v.step);
    error_code_ = 3;
    sim_->control().pause();
  }
}

// Only the grains the plane y = (y + 1/2) dx cuts: the interface draws their intersection circles.
void Session::copy_grains(GrainSlice& g, int y) const {
  const DemSystem* dem = sim_->grains();
  g.total = dem ? dem->size() : 0;
  g.x_m.clear(), g.z_m.clear(), g.r_m.clear();
  for (auto& v : g.value) v.clear();
  g.plane_y_m = (y + 0.5) * scene_.lattice.dx_m;
  if (g.total == 0) return;
  const Spheres st = dem->state();
  const std::vector<Vec3> d = dem->displacements();
  const std::vector<double> fc = dem->contact_force_sums();
  const double period = scene_.periodic[1] ? scene_.size_m.y : 0.0;
  for (size_t i = 0; i < st.size(); ++i) {
    double dy = st.position[i].y - g.plane_y_m;
    if (period > 0) dy -= period * std::round(dy / period);  // the nearest periodic image
    const double r = st.radius[i];
    if (std::abs(dy) >= r) continue;
    g.x_m.push_back(float(st.position[i].x));
    g.z_m.push_back(float(st.position[i].z));
    g.r_m.push_back(float(std::sqrt(r * r - dy * dy)));
    g.value[kGrainDisplacement].push_back(float(norm(d[i])));
    g.value[kGrainContactForce].push_back(float(fc[i]));
    g.value[kGrainSpeed].push_back(float(norm(st.velocity[i])));
  }
}

void Session::publish() {
  const auto t0 = Clock::now();
  Snapshot& s = snapshots_.back();
  const FluidSolver& f = sim_->fluid();
  const LatticeScene& L = scene_.lattice;
  s.serial = ++serial_;
  s.step = sim_->step_count();
  s.target_steps = target_;
  s.output_every = sim_->output_every();
  s.time_s = sim_->time_s();
  s.dt_s = L.dt_s;
  s.mlups = mlups_;
  s.yield_ms = yield_ms_;
  s.paused = sim_->control().paused();
  s.finished = finished_;
  s.backend = to_string(backend_);
  s.precision = to_string(precision_);
  if (s.device.empty()) s.device = device_name(backend_);
  s.error = error_;
  s.error_code = error_code_;
  s.body_acceleration = sim_->scene().fluid.body_acceleration_m_s2;
  s.series = series_;
  s.changes = sim_->applied_changes();
  s.outflow_m3_s = series_.outflow_l_min.empty() ? kNaN : measure_outflow();
  s.suction_m_s = series_.suction_m_s.empty() ? kNaN : series_.suction_m_s.back();
  if (suction_.present) {
    s.suction_target_m_s = sim_->suction_target();
    const BoundarySlot& b = f.boundary(suction_.slot);
    s.suction_m_s = suction_.sign * double(suction_.axis == 2 ? b.uz : suction_.axis == 1 ? b.uy : b.ux) *
                    L.velocity_scale();
  }

  WallState& w = s.wall;
  w.present = scene_.wall.present, w.free = scene_.wall.present && scene_.wall.free;
  if (w.present) {
    const Simulation::WallNow now = sim_->wall();
    w.lo = now.lo, w.hi = now.hi, w.velocity_m_s = now.velocity_m_s;
    w.fluid_force_N = now.fluid_force_N, w.grain_force_N = now.grain_force_N;
    w.force_N = sim_->scene().wall.force_N;  // as steered (apply_setting keeps it there)
  }
  s.piping = sim_->piping().detected();
  s.piping_onset_s = sim_->piping().onset_time_s();

  // The x-z slice at mid-depth (or the chosen y), halo ring included so that the boundaries show.
  const MacroFields m = f.macroscopic();
  const BlockGeometry& g = m.g;
  int y = slice_y_.load();
  if (y < 0 || y >= g.ny) y = g.ny / 2;
  Slice& sl = s.slice;
  sl.w = g.nx + 2, sl.h = g.nz + 2, sl.y = y;
  const size_t n = size_t(sl.w) * sl.h;
  sl.speed_m_s.assign(n, 0.f), sl.pressure_Pa.assign(n, 0.f), sl.solid.assign(n, 0.f), sl.kind.assign(n, kFluidCell);
  const auto& flags = f.setup().flags;
  for (int z = -1; z <= g.nz; ++z)
    for (int x = -1; x <= g.nx; ++x) {
      const index_t i = g.index(x, y, z);
      const size_t k = size_t(z + 1) * sl.w + (x + 1);
      const std::uint8_t fl = flags[i];
      const int t = cell::type(fl);
      if (t == cell::Fluid || (t == cell::Ghost && g.interior(x, y, z))) {
        sl.speed_m_s[k] = float(std::sqrt(m.ux[i] * m.ux[i] + m.uy[i] * m.uy[i] + m.uz[i] * m.uz[i]) * L.velocity_scale());
        sl.pressure_Pa[k] = float((m.rho[i] - 1.0) / 3.0 * L.pressure_scale());
        sl.kind[k] = kFluidCell;
      } else {
        sl.solid[k] = 1.f;
        sl.kind[k] = t == cell::Wall ? kWallCell
                     : t == cell::Velocity ? (cell::slot(fl) == suction_.slot ? kSuctionCell : kVelocityCell)
                     : t == cell::Pressure ? kPressureCell
                     : t == cell::Ghost ? kOtherCell : kWallCell;
        if (t == cell::Ghost) sl.solid[k] = 0.f;
      }
    }
  copy_grains(s.grains, y);
  const auto t1 = Clock::now();
  s.build_ms = ms_between(t0, t1);
  snapshot_cost_s_ = s.build_ms / 1000.0;
  s.published = t1;
  {
    std::lock_guard<std::mutex> l(lat_m_);
    for (auto& t : unpublished_) lat_.publish_ms.push_back(ms_between(t, t1));
    unpublished_.clear();
  }
  snapshots_.publish();
  last_publish_ = t1;
}

void Session::loop() {
  long long last_step = -1;
  bool last_paused = false;
  while (!stop_) {
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - last_publish_).count();
    if (sim_->step_count() >= target_) {
      if (!finished_) {
        finished_ = true;
        publish();
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
      finished_ = sim_->step_count() >= target_;  // the interface may extend the run
      continue;
    }
    finished_ = false;
    try {
      schedule_.request_due(*sim_);
      apply_ramp();
      if (!sim_->control().may_step()) {
        const bool changed = sim_->step_count() != last_step || !last_paused;
        if (changed || since > 0.25) publish(), last_step = sim_->step_count(), last_paused = true;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        continue;
      }
      last_paused = false;
      const size_t n0 = sim_->applied_changes().size();
      const auto t0 = Clock::now();
      sim_->step();
      recorder_->after_step();
      if (const double y = yield_ms_; y > 0)
        std::this_thread::sleep_for(std::chrono::duration<double, std::milli>(y));
      const auto t1 = Clock::now();
      speed_steps_++;  // MLUPS over wall time while running, the guard's sleeps included
      speed_s_ += std::chrono::duration<double>(t1 - t0).count();
      const auto& applied = sim_->applied_changes();
      if (applied.size() > n0) {
        std::lock_guard<std::mutex> l(lat_m_);
        for (size_t i = n0; i < applied.size(); ++i) {
          auto it = std::find_if(pending_.begin(), pending_.end(), [&](const Pending& p) {
            return p.key == applied[i].key && p.value == applied[i].value;
          });
          if (it == pending_.end()) continue;  // scripted or ramped, not from the interface
          lat_.apply_ms.push_back(std::max(0.0, ms_between(it->t, t0)));
          unpublished_.push_back(it->t);
          pending_.erase(it);
        }
      }
    } catch (const CaissonError& e) {
      error_ = e.what();
      error_code_ = e.exit_code();
      spdlog::error("{}", e.what());
    }
    // Snapshots at up to 60 Hz, but never more than a fifth of the solver's time.
    const double interval = std::max(1.0 / 60.0, 4.0 * snapshot_cost_s_);
    if (std::chrono::duration<double>(Clock::now() - last_publish_).count() >= interval) {
      if (speed_s_ > 0) mlups_ = double(sim_->fluid().geometry().interior_cells()) * speed_steps_ / speed_s_ / 1e6;
      speed_steps_ = 0, speed_s_ = 0;
      publish();
      last_step = sim_->step_count();
    }
  }
}

}  // namespace caisson::gui
