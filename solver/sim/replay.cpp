#include "sim/replay.hpp"
#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

namespace {
namespace fs = std::filesystem;

double parse_double(const std::string& s, const std::string& where) {
  errno = 0;
  char* end = nullptr;
  double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || errno == ERANGE)
    throw InputError(fmt::format("{}: '{}' is not a number", where, s));
  return v;
}
long long parse_step(const std::string& s, const std::string& where) {
  errno = 0;
  char* end = nullptr;
  long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || end != s.c_str() + s.size() || errno == ERANGE || v < 0)
    throw InputError(fmt::format("{}: '{}' is not a step (a whole number >= 0)", where, s));
  return v;
}
std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::string cur;
  std::istringstream in(s);
  while (std::getline(in, cur, sep)) out.push_back(cur);
  if (!s.empty() && s.back() == sep) out.emplace_back();
  return out;
}
std::string read_text(const fs::path& p) {
  std::ifstream in(p);
  if (!in) throw InputError(fmt::format("{}: cannot read", p.string()));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string l;
  while (std::getline(in, l)) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    if (!l.empty()) out.push_back(l);
  }
  return out;
}
// run_info.toml is flat `key = "value"` lines; read the two we need without a TOML dependency here.
std::string info_value(const std::string& text, const std::string& key) {
  for (auto& l : lines_of(text)) {
    auto eq = l.find('=');
    if (eq == std::string::npos) continue;
    std::string k = l.substr(0, eq);
    k.erase(k.find_last_not_of(" \t") + 1);
    if (k != key) continue;
    std::string v = l.substr(eq + 1);
    auto a = v.find('"'), b = v.rfind('"');
    if (a != std::string::npos && b > a) return v.substr(a + 1, b - a - 1);
  }
  return {};
}
}  // namespace

SteeringEntry parse_set_spec(const std::string& spec) {
  auto eq = spec.find('='), at = spec.rfind('@');
  if (eq == std::string::npos || at == std::string::npos || at < eq || eq == 0)
    throw InputError(fmt::format("--set {}: expected KEY=VALUE@STEP", spec));
  SteeringEntry e;
  e.key = spec.substr(0, eq);
  e.value = parse_double(spec.substr(eq + 1, at - eq - 1), fmt::format("--set {}", spec));
  e.step = parse_step(spec.substr(at + 1), fmt::format("--set {}", spec));
  return e;
}

std::string steering_csv_header() { return "step,key,value"; }
std::string steering_csv_row(const AppliedChange& c) { return fmt::format("{},{},{:.17g}", c.step, c.key, c.value); }

std::vector<SteeringEntry> read_steering_csv(const std::string& path) {
  auto lines = lines_of(read_text(path));
  if (lines.empty() || lines[0] != steering_csv_header())
    throw InputError(fmt::format("{}: expected the header '{}'", path, steering_csv_header()));
  std::vector<SteeringEntry> out;
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::string where = fmt::format("{}:{}", path, i + 1);
    auto f = split(lines[i], ',');
    if (f.size() != 3) throw InputError(fmt::format("{}: expected step,key,value", where));
    out.push_back({parse_step(f[0], where), f[1], parse_double(f[2], where)});
    if (out.size() > 1 && out.back().step < out[out.size() - 2].step)
      throw InputError(fmt::format("{}: steps must not decrease", where));
  }
  return out;
}

SteeringSchedule::SteeringSchedule(std::vector<SteeringEntry> entries) : entries_(std::move(entries)) {
  std::stable_sort(entries_.begin(), entries_.end(),
                   [](const SteeringEntry& a, const SteeringEntry& b) { return a.step < b.step; });
}

void SteeringSchedule::request_due(Simulation& sim) {
  const long long s = sim.step_count();
  while (next_ < entries_.size() && entries_[next_].step <= s) {
    const SteeringEntry& e = entries_[next_++];
    if (e.step < s)
      throw InputError(fmt::format("steering {}={} at step {}: the simulation is already at step {}", e.key,
                                   e.value, e.step, s));
    sim.control().request(e.key, e.value);
  }
}

RunRecorder::RunRecorder(Simulation& sim, Sink monitors, Sink steering)
    : sim_(sim), monitors_(std::move(monitors)), steering_(std::move(steering)) {
  last_row_step_ = sim_.step_count();
  monitors_(monitor_header());
  monitors_(monitor_csv(sim_.monitors()));
  steering_(steering_csv_header());
  sim_.add_observer(0, [this](const StepView& v) {
    monitors_(monitor_csv(v.sim.monitors()));
    last_row_step_ = v.step;
  });
}

void RunRecorder::after_step() {
  const auto& applied = sim_.applied_changes();
  for (; logged_ < applied.size(); ++logged_) steering_(steering_csv_row(applied[logged_]));
}

void RunRecorder::finish() {
  after_step();
  if (last_row_step_ != sim_.step_count()) {
    monitors_(monitor_csv(sim_.monitors()));
    last_row_step_ = sim_.step_count();
  }
}

RunRecord load_run_dir(const std::string& dir) {
  const fs::path d(dir);
  if (!fs::is_directory(d)) throw InputError(fmt::format("{}: not a run directory", dir));
  RunRecord r;
  r.dir = dir;
  r.scene = load_scene((d / "scene.toml").string());
  r.steering = read_steering_csv((d / "steering.csv").string());
  auto lines = lines_of(read_text(d / "monitors.csv"));
  if (lines.size() < 2) throw InputError(fmt::format("{}/monitors.csv: no monitor rows", dir));
  r.monitor_header = lines[0];
  r.monitor_rows.assign(lines.begin() + 1, lines.end());
  r.steps = parse_step(split(r.monitor_rows.back(), ',').at(0), fmt::format("{}/monitors.csv (last row)", dir));
  if (fs::exists(d / "run_info.toml")) {
    std::string info = read_text(d / "run_info.toml");
    r.backend = info_value(info, "backend");
    r.precision = info_value(info, "precision");
  }
  return r;
}

ReplayResult replay_run(const RunRecord& rec, Backend backend, Precision precision, size_t max_reported) {
  ReplayResult res;
  Simulation sim(rec.scene, backend, precision);
  std::vector<std::string> rows, steer;
  RunRecorder recorder(sim, [&](const std::string& l) { rows.push_back(l); },
                       [&](const std::string& l) { steer.push_back(l); });
  SteeringSchedule schedule(rec.steering);
  while (sim.step_count() < rec.steps) {
    schedule.request_due(sim);
    sim.step();
    recorder.after_step();
  }
  recorder.finish();
  rows.erase(rows.begin());  // the header

  auto note = [&](long long step, const std::string& what) {
    if (res.first_difference_step < 0 || step < res.first_difference_step) res.first_difference_step = step;
    if (res.differences.size() < max_reported) res.differences.push_back(what);
  };
  if (!schedule.done()) note(rec.steps, "steering.csv has changes after the last monitor row");
  const auto cols = split(rec.monitor_header, ',');
  if (rec.monitor_header != monitor_header())
    note(0, fmt::format("monitor header differs: recorded '{}', this build '{}'", rec.monitor_header,
                        monitor_header()));
  const size_t n = std::min(rows.size(), rec.monitor_rows.size());
  for (size_t i = 0; i < n; ++i) {
    const auto a = split(rec.monitor_rows[i], ','), b = split(rows[i], ',');
    const long long step = b.empty() ? -1 : std::atoll(b[0].c_str());
    for (size_t c = 0; c < std::max(a.size(), b.size()); ++c) {
      const std::string va = c < a.size() ? a[c] : "(none)", vb = c < b.size() ? b[c] : "(none)";
      if (va != vb)
        note(step, fmt::format("step {}, {}: recorded {}, replayed {}", step, c < cols.size() ? cols[c] : "?", va, vb));
    }
  }
  res.rows_compared = n;
  if (rows.size() != rec.monitor_rows.size())
    note(rec.steps, fmt::format("row count: recorded {}, replayed {}", rec.monitor_rows.size(), rows.size()));
  // The replay applied exactly the recorded changes (the log of the replay equals the recorded log).
  const size_t ns = std::min(steer.size() - 1, rec.steering.size());
  for (size_t i = 0; i < ns; ++i) {
    const auto& e = rec.steering[i];
    const std::string want = steering_csv_row({e.step, e.key, e.value});
    if (steer[i + 1] != want)
      note(e.step, fmt::format("steering row {}: recorded {}, replay applied {}", i + 1, want, steer[i + 1]));
  }
  if (steer.size() - 1 != rec.steering.size())
    note(rec.steps, fmt::format("steering: recorded {} changes, replay applied {}", rec.steering.size(),
                                steer.size() - 1));
  res.identical = res.differences.empty() && res.first_difference_step < 0;
  res.replayed_rows = std::move(rows);
  return res;
}

}  // namespace caisson
