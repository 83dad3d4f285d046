#pragma once
// The steering session behind caisson-gui (no ImGui or GL here): the simulation on its own thread, the run
// directory it writes (the same files as `caisson run`), snapshots for the interface by triple buffering, and
// the interface's requests, which go through the simulation's control block and take effect at a step boundary.
#include <atomic>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>
#include "gui/triple_buffer.hpp"
#include "sim/replay.hpp"
#include "sim/simulation.hpp"

namespace caisson::gui {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct Options {
  std::string scene;
  bool headless = false;
  long long steps = 0;            // end at this total step (0: the scene's run.steps / run.time_s)
  std::vector<std::string> sets;  // KEY=VALUE@STEP
  std::string screenshot, out, backend = "cpu", precision = "double";
  bool force = false;
  int width = 1280, height = 800;
  double fps = 60;          // the interface's frame cap (headless; the window follows vsync)
  int probe_latency = 0;    // headless: the interface makes this many steering requests and times them
  std::string layout;       // headless: write the panel rectangles here (JSON) for tests
  std::string view = "speed";  // the slice's field: speed, pressure or solid
  bool fps_guard = false;   // throttle the solver when frames get slow (always on in a window with --backend cpu)
  int min_frames = 0;       // headless: render at least this many frames (frame time with the solver idle)
  std::string grains = "displacement";  // the grains in the slice coloured by: displacement, contact_force, speed, none
  std::vector<std::string> overrides;   // scene overrides KEY=VALUE (as `caisson run --set`), before the run starts
};
// Parses caisson-gui's command line; returns -1 to go on, else the exit code (help, bad arguments).
int parse_options(int argc, char** argv, Options& o);

// The suction of a scene: the velocity boundaries on the top face, driven by suction.velocity_m_s
// (equivalently suction.flow_rate_l_min: u = Q / A_bucket * alpha, CASES.md).
struct SuctionInfo {
  bool present = false;
  int slot = -1;        // boundary slot of the (first) suction patch
  CellBox layer;        // the fluid cells next to the patch (where the outflow is measured)
  int axis = 2, sign = 1;  // outward normal of the patch
  double area_m2 = 0;   // patch area
  double alpha = 0.63;
  double bucket_area_m2 = M_PI * 0.05 * 0.05;
  double q_l_min(double u_m_s) const { return u_m_s * bucket_area_m2 / alpha * 60000.0; }
  double u_m_s(double q_l_min) const { return q_l_min / 60000.0 / bucket_area_m2 * alpha; }
};

struct Series {  // monitor history at the output cadence (float: what ImGui plots take)
  std::vector<float> t_s, dP_Pa, embedment_m, contact_N, particle_speed_m_s, kinetic_J, max_velocity_m_s;
  std::vector<float> wall_velocity_m_s;  // vertical, up positive (NaN without a [wall])
  std::vector<float> outflow_l_min;   // measured through the suction patch
  std::vector<float> suction_m_s;     // applied suction at the sample
};

enum CellKind : unsigned char { kFluidCell = 0, kWallCell, kSuctionCell, kVelocityCell, kPressureCell, kOtherCell };

struct Slice {  // x-z plane at one y, including the halo ring (boundaries), rows bottom (z = -1) first
  int w = 0, h = 0, y = 0;
  std::vector<float> speed_m_s, pressure_Pa, solid;
  std::vector<unsigned char> kind;
};

// The grains that the slice plane cuts (|dy| < r, periodic y by the nearest image), copied on the solver thread:
// the centre's x and z, the radius of the intersection circle sqrt(r^2 - dy^2), and the three quantities the
// interface colours them by. SI units.
enum GrainQuantity { kGrainDisplacement = 0, kGrainContactForce, kGrainSpeed, kGrainQuantities };
struct GrainSlice {
  size_t total = 0;      // grains in the scene (0: the scene has none, nothing is copied)
  double plane_y_m = 0;  // where the slice plane is (the centre of its cells)
  std::vector<float> x_m, z_m, r_m;
  std::vector<float> value[kGrainQuantities];  // displacement [m], contact-force sum [N], speed [m/s]
  size_t size() const { return x_m.size(); }
};

struct WallState {  // the [wall] at the snapshot (Simulation::wall()); a free wall moves
  bool present = false, free = false;
  Vec3 lo, hi;                  // m
  double velocity_m_s = 0;      // vertical, up positive
  double fluid_force_N = 0, grain_force_N = 0;  // vertical forces on it, up positive
  double force_N = 0;           // free: the applied F_segment, downward positive (wall.force_N)
};

struct Snapshot {
  long long serial = 0, step = 0, target_steps = 0, output_every = 0;
  double time_s = 0, dt_s = 0, mlups = 0, build_ms = 0, yield_ms = 0;
  bool paused = false, finished = false;
  std::string backend, precision, device, error;
  int error_code = 0;  // the exit code of the error (2 bad steering input, 3 instability)
  double suction_m_s = kNaN, suction_target_m_s = kNaN, outflow_m3_s = kNaN;
  Vec3 body_acceleration;
  Series series;
  Slice slice;
  GrainSlice grains;
  WallState wall;
  bool piping = false;
  double piping_onset_s = kNaN;
  std::vector<AppliedChange> changes;
  std::chrono::steady_clock::time_point published;
};

struct LatencyStats {  // interface request -> the step boundary that applied it
  std::vector<double> apply_ms, publish_ms;  // ... and -> the first snapshot that shows it
};

class Session {
 public:
  explicit Session(const Options& o);
  ~Session();
  void start();
  // Stops the solver thread, writes the last monitor row and moves the run directory into place.
  std::string finish();

  // --- interface thread ---
  bool acquire() { return snapshots_.acquire(); }  // true when a newer snapshot is in front()
  const Snapshot& front() const { return snapshots_.front(); }
  void request(const std::string& key, double value);
  void pause() { sim_->control().pause(); }
  void resume() { sim_->control().resume(); }
  void step_once() { sim_->control().step_once(); }
  // A linear ramp of one setting from `from` to `to` over `steps` steps, requested every `every` steps.
  void ramp(const std::string& key, double from, double to, long long steps, long long every = 10);
  void set_target_steps(long long s) { target_ = s; }
  long long target_steps() const { return target_; }
  void set_slice_y(int y) { slice_y_ = y; }
  // The solver thread sleeps this long after every step, so that a CPU solver sharing the cores with the
  // interface leaves it enough time for its frame rate (set by the interface's frame-rate guard).
  void set_yield_ms(double ms) { yield_ms_ = ms; }
  double yield_ms() const { return yield_ms_; }
  LatencyStats latency() const;

  const Scene& scene() const { return scene_; }
  const SuctionInfo& suction() const { return suction_; }
  const Options& options() const { return opt_; }
  const std::string& run_dir() const { return out_; }

 private:
  void loop();
  void publish();
  void copy_grains(GrainSlice& g, int y) const;
  void sample(const StepView& v);
  void apply_ramp();
  double measure_outflow() const;  // m^3/s out through the suction patch

  Options opt_;
  Scene scene_;
  Backend backend_;
  Precision precision_;
  std::unique_ptr<Simulation> sim_;
  SuctionInfo suction_;
  std::string out_, tmp_;
  std::ofstream mon_, steer_;
  std::unique_ptr<RunRecorder> recorder_;
  SteeringSchedule schedule_;
  Series series_;  // solver thread
  TripleBuffer<Snapshot> snapshots_;
  long long serial_ = 0;
  std::string error_;
  int error_code_ = 0;

  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<long long> target_{0};
  std::atomic<int> slice_y_{-1};
  std::atomic<double> yield_ms_{0};
  bool finished_ = false;

  struct Ramp { bool active = false; std::string key; double from = 0, to = 0; long long start = -1, steps = 0, every = 10; };
  std::mutex ramp_m_;
  Ramp ramp_pending_, ramp_;

  struct Pending { std::string key; double value; std::chrono::steady_clock::time_point t; };
  mutable std::mutex lat_m_;
  std::vector<Pending> pending_;                       // requests not yet applied
  std::vector<std::chrono::steady_clock::time_point> unpublished_;  // applied, not yet in a snapshot
  LatencyStats lat_;

  // speed: steps and stepping seconds since the last snapshot
  long long speed_steps_ = 0;
  double speed_s_ = 0, mlups_ = 0;
  std::chrono::steady_clock::time_point last_publish_{};
  double snapshot_cost_s_ = 0;
};

}  // namespace caisson::gui
