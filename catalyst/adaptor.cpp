// The Catalyst adaptor: one vtkCPProcessor, one vtkCPPythonScriptV2Pipeline per script, one data
// description with an input per channel. Under mpirun every rank makes one (the calls are collective): Catalyst
// runs on MPI_COMM_WORLD (ParaView's vtkMPIController, which finds MPI initialised by caisson), every rank runs the
// scripts on its own piece of each channel (channels.hpp), and the writers and views gather or composite the pieces
// (rank 0 writes the images and the .pvti/.pvtp files). Each call asks the pipelines what they need at this step
// (their triggers and RequestDataDescription), prepares only those channels and fields, and runs them.
#include "catalyst/adaptor.hpp"
#include <vtkCPDataDescription.h>
#include <vtkCPInputDataDescription.h>
#include <vtkCPProcessor.h>
#include <vtkCPPythonScriptV2Pipeline.h>
#include <vtkMultiProcessController.h>
#include <vtkNew.h>
#include <vtkObjectFactory.h>
#include <vtkOutputWindow.h>
#include <vtkSmartPointer.h>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <fmt/format.h>
#include "catalyst/channels.hpp"
#include "parallel/communicator.hpp"
#include "sim/simulation.hpp"

namespace caisson::catalyst {

const std::vector<ChannelFactory>& channel_registry() {
  static const std::vector<ChannelFactory> r = {make_fluid_channel, make_bucket_channel,
                                                       make_particles_channel, make_contacts_channel};
  return r;
}

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// A Python exception makes CoProcess return 0, but VTK errors inside a pipeline (a PNG that cannot be
// written, a filter that fails) only reach the output window. This window takes the place of the one
// ParaView installed (same display mode, so messages look as before) and counts the errors, so that any
// failure inside a pipeline stops the run.
class ErrorTrackingWindow : public vtkOutputWindow {
 public:
  static ErrorTrackingWindow* New();
  vtkTypeMacro(ErrorTrackingWindow, vtkOutputWindow);
  void DisplayErrorText(const char* t) override {
    errors++;
    vtkOutputWindow::DisplayErrorText(t);
  }
  long long errors = 0;
};
vtkStandardNewMacro(ErrorTrackingWindow);

}  // namespace

struct Adaptor::Impl {
  vtkNew<vtkCPProcessor> processor;
  vtkNew<vtkCPDataDescription> description;
  vtkSmartPointer<ErrorTrackingWindow> window;
  std::vector<std::unique_ptr<Channel>> channels;
  std::vector<std::string> scripts;
  AdaptorStats stats;
  bool finalized = false;
  bool called = false;
  Clock::time_point last_end;  // when the last call returned, at step last_step
  long long last_step = 0;

  void check(const std::string& what, long long errors_before, int ok) {
    if (ok && window->errors == errors_before) return;
    std::string names;
    for (const std::string& s : scripts) names += (names.empty() ? "" : ", ") + std::filesystem::path(s).filename().string();
    throw PipelineError(fmt::format("catalyst: {} failed (pipelines: {}; the error is shown above)", what, names));
  }
};

Adaptor::Adaptor(const AdaptorOptions& o, const Simulation& sim) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  for (const std::string& s : o.scripts)
    if (!std::filesystem::is_regular_file(s)) throw InputError(fmt::format("--catalyst {}: no such file", s));
  // The scripts find the run directory here (they write images/ and extracts/ under it).
  setenv("CAISSON_RUN_DIR", std::filesystem::absolute(o.run_dir).c_str(), 1);
  // Catalyst's default communicator is MPI_COMM_WORLD, the solver's too (parallel/communicator.hpp): checked.
  m.processor->Initialize(o.run_dir.c_str());
  const Communicator& comm = sim.communicator();
  vtkMultiProcessController* pc = vtkMultiProcessController::GetGlobalController();
  const int pv_ranks = pc ? pc->GetNumberOfProcesses() : 1, pv_rank = pc ? pc->GetLocalProcessId() : 0;
  if (pv_ranks != comm.size() || pv_rank != comm.rank())
    throw CapabilityError(fmt::format("--catalyst: this run has {} ranks but ParaView's Catalyst sees {} (rank {} as {}): "
                                      "ParaView was built without MPI or on another MPI", comm.size(), pv_ranks,
                                      comm.rank(), pv_rank));
  m.window = vtkSmartPointer<ErrorTrackingWindow>::New();  // after ParaView installed its own
  m.window->SetDisplayMode(vtkOutputWindow::GetInstance()->GetDisplayMode());
  vtkOutputWindow::SetInstance(m.window);
  for (const std::string& rel : o.scripts) {
    const std::string s = std::filesystem::absolute(rel).string();  // Catalyst resolves from the run dir
    vtkNew<vtkCPPythonScriptV2Pipeline> p;
    const long long e0 = m.window->errors;
    m.scripts.push_back(s);
    m.check(fmt::format("loading pipeline {}", s), e0, p->Initialize(s.c_str()));
    m.processor->AddPipeline(p);
  }
  for (const ChannelFactory& make : channel_registry()) {
    m.channels.push_back(make(sim));
    const std::string name = m.channels.back()->name();
    m.description->AddInput(name.c_str());
    ChannelStats& cs = m.stats.channels[name];
    for (const FieldSpec& f : m.channels.back()->fields()) cs.fields[f.name] = 0;
  }
  // ParaView imports the scripts on their first CoProcess, and until then asks for every field. So the
  // initial state is co-processed now: a script that does not load stops the run before it starts, and
  // from the next call on each script's RequestDataDescription says what it needs.
  auto t0 = Clock::now();
  coprocess(sim);
  m.stats.seconds_first = since(t0);
  m.stats.seconds_request = m.stats.seconds_prepare = m.stats.seconds_execute = 0;
}

Adaptor::~Adaptor() {
  try {
    finalize();
  } catch (...) {
  }
}

void Adaptor::coprocess(const Simulation& sim) {
  Impl& m = *impl_;
  auto t0 = Clock::now();
  if (m.called && sim.step_count() > m.last_step) {
    m.stats.seconds_between += std::chrono::duration<double>(t0 - m.last_end).count();
    m.stats.steps_between += sim.step_count() - m.last_step;
  }
  m.stats.calls++;
  struct Stamp {  // however the call ends (a pipeline may throw)
    Impl& m;
    long long step;
    ~Stamp() { m.called = true, m.last_step = step, m.last_end = Clock::now(); }
  } stamp{m, sim.step_count()};
  m.description->SetTimeData(sim.time_s(), vtkIdType(sim.step_count()));
  long long e0 = m.window->errors;
  const int active = m.processor->RequestDataDescription(m.description);
  m.check("a pipeline's RequestDataDescription", e0, 1);
  m.stats.seconds_request += since(t0);
  if (!active) return;
  m.stats.active_calls++;

  auto t1 = Clock::now();
  for (auto& ch : m.channels) {
    vtkCPInputDataDescription* in = m.description->GetInputDescriptionByName(ch->name().c_str());
    if (!in || !in->GetIfGridIsNecessary()) continue;
    auto tc = Clock::now();
    std::vector<std::string> wanted;
    for (const FieldSpec& f : ch->fields())
      if (in->IsFieldNeeded(f.name.c_str(), f.association)) wanted.push_back(f.name);
    in->SetGrid(ch->prepare(sim, wanted));
    if (const int* ext = ch->whole_extent()) in->SetWholeExtent(const_cast<int*>(ext));
    ChannelStats& cs = m.stats.channels[ch->name()];
    cs.prepared++;
    for (const std::string& f : wanted) cs.fields[f]++;
    cs.seconds += since(tc);
  }
  m.stats.seconds_prepare += since(t1);

  auto t2 = Clock::now();
  e0 = m.window->errors;
  const int ok = m.processor->CoProcess(m.description);
  m.stats.seconds_execute += since(t2);
  m.check(m.stats.calls == 1 ? fmt::format("loading the pipelines or running them on the initial state (step {})",
                                         sim.step_count())
                             : fmt::format("a pipeline at step {}", sim.step_count()),
          e0, ok);
}

void Adaptor::finalize() {
  Impl& m = *impl_;
  if (m.finalized) return;
  m.finalized = true;
  const long long e0 = m.window->errors;
  const int ok = m.processor->Finalize();
  m.check("finalising the pipelines", e0, ok);
}

const AdaptorStats& Adaptor::stats() const { return impl_->stats; }

std::string Adaptor::summary() const {
  const AdaptorStats& s = impl_->stats;
  // The first call (at start-up) imports and builds the pipelines; the later ones are the running cost.
  const double later = std::max<double>(1.0, double(s.active_calls - 1));
  std::string out = fmt::format(
      "catalyst: {} calls, {} active; first call {:.0f} ms (imports the scripts); later active calls "
      "{:.2f} ms each (prepare {:.2f} ms, pipelines {:.2f} ms); asking {:.3f} ms per call\n",
      s.calls, s.active_calls, 1e3 * s.seconds_first,
      1e3 * (s.seconds_request + s.seconds_prepare + s.seconds_execute) / later, 1e3 * s.seconds_prepare / later,
      1e3 * s.seconds_execute / later, 1e3 * s.seconds_request / std::max<double>(1.0, double(s.calls - 1)));
  if (s.steps_between > 0 && s.active_calls > 1) {
    // The overhead of one output per 1000 steps: a later call against 1000 steps of the run between calls.
    const double step = s.seconds_between / double(s.steps_between);
    const double call = (s.seconds_request + s.seconds_prepare + s.seconds_execute) / later;
    out += fmt::format(
        "catalyst: the run between calls took {:.3f} ms per step ({} steps); one call per 1000 steps would add "
        "{:.2f}% to the run time ({:.1f} ms per call / {:.0f} ms per 1000 steps)\n",
        1e3 * step, s.steps_between, 100.0 * call / (call + 1000.0 * step), 1e3 * call, 1e6 * step);
  }
  for (auto& [name, cs] : s.channels) {
    out += fmt::format("catalyst: channel {} prepared {} times ({:.2f} ms each); fields:", name, cs.prepared,
                       cs.prepared ? 1e3 * cs.seconds / double(cs.prepared) : 0.0);
    for (auto& [f, n] : cs.fields) out += fmt::format(" {}={}", f, n);
    out += "\n";
  }
  return out;
}

}  // namespace caisson::catalyst

extern "C" caisson::catalyst::Adaptor* caisson_catalyst_new(const caisson::catalyst::AdaptorOptions& options,
                                                             const caisson::Simulation& sim) {
  return new caisson::catalyst::Adaptor(options, sim);
}
