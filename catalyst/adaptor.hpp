#pragma once
// In-situ visualisation through ParaView Catalyst (legacy API of ParaView 5.11).
// The simulation sees three calls: construct (initialise), coprocess (every k steps), finalize; no VTK
// type appears here, so the solver and main.cpp stay free of VTK. Channels (fluid, bucket, ...) live in
// channels.hpp; each active call prepares only the channels and fields the pipelines asked for.
#include <map>
#include <memory>
#include <string>
#include <vector>
#include "core/error.hpp"

namespace caisson {
class Simulation;
}

namespace caisson::catalyst {

// A pipeline script failed (at load or while it ran): exit code 2, the Python error is on stderr.
class PipelineError : public InputError {
 public:
  using InputError::InputError;
};

struct AdaptorOptions {
  std::vector<std::string> scripts;  // Catalyst v2 Python scripts, one pipeline each
  std::string run_dir;               // passed to the scripts as CAISSON_RUN_DIR (images/, extracts/)
};

struct ChannelStats {
  long long prepared = 0;                      // active calls that built this channel
  std::map<std::string, long long> fields;     // field name -> times prepared (0: never asked for)
  double seconds = 0;                          // time spent preparing it
};

struct AdaptorStats {
  long long calls = 0;          // coprocess() calls
  long long active_calls = 0;   // calls on which some pipeline wanted to run
  // Times of the calls after the first (the running cost) ...
  double seconds_request = 0;   // asking the pipelines what they need
  double seconds_prepare = 0;   // building channels (including the solver's host copies)
  double seconds_execute = 0;   // the pipelines themselves (vtkCPProcessor::CoProcess)
  // ... and all of the first one (at construction: ParaView imports the scripts, which build their pipelines).
  double seconds_first = 0;
  // The run outside the adaptor between its calls (the solver's steps and whatever else the program does
  // there), from the end of one call to the start of the next: the per-step time the overhead compares with.
  double seconds_between = 0;
  long long steps_between = 0;
  std::map<std::string, ChannelStats> channels;
};

// The adaptor lives in a shared library (libcaisson_catalyst.so) that `caisson` loads only for a run with
// --catalyst (loader.hpp): linking ParaView into the executable would add seconds to every start. So the
// members are virtual (called through the vtable, no link-time symbols) and the library exports
// caisson_catalyst_new(); tests may link the library and construct an Adaptor directly.
class Adaptor {
 public:
  explicit Adaptor(const AdaptorOptions& options, const Simulation& sim);  // throws PipelineError
  virtual ~Adaptor();  // finalises if finalize() was not called
  Adaptor(const Adaptor&) = delete;
  Adaptor& operator=(const Adaptor&) = delete;

  // One co-processing call at the simulation's current step; throws PipelineError when a script fails.
  virtual void coprocess(const Simulation& sim);
  virtual void finalize();
  virtual const AdaptorStats& stats() const;
  virtual std::string summary() const;  // a few lines: calls, cost per call, what each channel prepared

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Rendering needs an X display in Debian's ParaView. Without DISPLAY this re-executes the program under
// `xvfb-run -a` (once; CAISSON_UNDER_XVFB marks the second start) and does not return; it throws
// CapabilityError (exit 4) when there is neither a display nor xvfb-run. Returns when a display exists.
void ensure_display(int argc, char** argv);

// The virtual X server's options, for this program's own xvfb-run and for the command it suggests under mpirun.
// -noreset matters with several clients: an X server resets when its last client disconnects and refuses
// connections meanwhile. Without it 28 of 50 two-rank runs failed: VTK aborted with "bad X server connection", or
// the run hung in ParaView's image capture, one rank gathering its geometry to rank 0 as if remote rendering were
// unavailable (presumably its check of the display fell into a reset) while rank 0 composited.
inline constexpr const char* kXvfbServerArgs = "-ac -noreset -screen 0 1280x1024x24";

}  // namespace caisson::catalyst

// The library's entry point (what loader.hpp looks up): a new Adaptor, or a thrown PipelineError.
extern "C" caisson::catalyst::Adaptor* caisson_catalyst_new(const caisson::catalyst::AdaptorOptions& options,
                                                             const caisson::Simulation& sim);
