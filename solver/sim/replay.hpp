#pragma once
// Steering schedules, the recording of a run directory's monitors.csv / steering.csv, and replay.
//
// A steered run is reproducible because every change is applied at a step boundary and logged with its step
// (steering.csv). Replaying it means: the same resolved scene (scene.toml), the same backend and precision,
// and each logged change requested again just before the step it was applied at. The monitors of the replay
// must then equal the recording bit for bit (as text: monitors.csv is what was recorded).
#include <functional>
#include <string>
#include <vector>
#include "backend/backend.hpp"
#include "core/scene.hpp"
#include "sim/simulation.hpp"

namespace caisson {

struct SteeringEntry {  // one change: applied at the boundary before step `step` + 1 runs
  long long step = 0;
  std::string key;
  double value = 0;
};

// "KEY=VALUE@STEP" (as given to caisson-gui --set); throws InputError.
SteeringEntry parse_set_spec(const std::string& spec);
// steering.csv: header "step,key,value", then one row per applied change; throws InputError.
std::vector<SteeringEntry> read_steering_csv(const std::string& path);
std::string steering_csv_header();
std::string steering_csv_row(const AppliedChange& c);  // full precision (%.17g), so a replay reads it back exactly

// Changes due at given steps, requested through the simulation's control block.
class SteeringSchedule {
 public:
  SteeringSchedule() = default;
  explicit SteeringSchedule(std::vector<SteeringEntry> entries);  // kept in step order (stable)
  // Call at a step boundary, before sim.step(): requests every entry whose step is the current one.
  // Throws InputError for entries left behind (their step is already past).
  void request_due(Simulation& sim);
  bool done() const { return next_ >= entries_.size(); }
  const std::vector<SteeringEntry>& entries() const { return entries_; }

 private:
  std::vector<SteeringEntry> entries_;
  size_t next_ = 0;
};

// Writes monitor rows and steering rows as a run goes, by the rules of `caisson run`: a monitor row at step 0,
// at every output step (output.every_steps, steerable) and at the last step when that is not an output step;
// a steering row for every applied change.
class RunRecorder {
 public:
  using Sink = std::function<void(const std::string& line)>;  // one line, without the newline
  // Installs an observer on sim (keep the recorder alive as long as the simulation steps).
  RunRecorder(Simulation& sim, Sink monitors, Sink steering);
  void after_step();  // call after every sim.step(): writes the newly applied changes
  void finish();      // the final monitor row (if the last step was not an output step)

 private:
  Simulation& sim_;
  Sink monitors_, steering_;
  size_t logged_ = 0;
  long long last_row_step_ = 0;
};

// A recorded run directory.
struct RunRecord {
  std::string dir;
  Scene scene;                          // from scene.toml
  std::vector<SteeringEntry> steering;  // from steering.csv
  std::string monitor_header;
  std::vector<std::string> monitor_rows;  // monitors.csv without the header
  long long steps = 0;                    // the step of the last monitor row
  std::string backend, precision;         // from run_info.toml when present (else empty)
};
RunRecord load_run_dir(const std::string& dir);  // throws InputError

struct ReplayResult {
  bool identical = false;
  size_t rows_compared = 0;
  long long first_difference_step = -1;
  std::vector<std::string> differences;  // "step 300, kinetic_energy_J: recorded 1.2e-05, replayed 1.3e-05"
  std::vector<std::string> replayed_rows;
};
// Re-runs the record on the given backend and precision; compares every monitor row field by field.
ReplayResult replay_run(const RunRecord& record, Backend backend, Precision precision, size_t max_reported = 20);

}  // namespace caisson
