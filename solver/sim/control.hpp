#pragma once
// Thread-safe control block: the front-ends (GUI, scripts) write to it at any time; the simulation
// applies what is pending at the next step boundary, and records every applied change (steering log).
#include <atomic>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace caisson {

struct AppliedChange {
  long long step;
  std::string key;
  double value;
};

class ControlBlock {
 public:
  void request(const std::string& key, double value) {
    std::lock_guard<std::mutex> l(m_);
    pending_.emplace_back(key, value);
  }
  void pause() { paused_ = true; }
  void resume() { paused_ = false; }
  void step_once() { single_steps_++; }
  bool paused() const { return paused_; }
  // Called by the simulation at a step boundary: true when a step may run now.
  bool may_step() {
    if (!paused_) return true;
    int s = single_steps_.load();
    while (s > 0)
      if (single_steps_.compare_exchange_weak(s, s - 1)) return true;
    return false;
  }
  std::vector<std::pair<std::string, double>> take_pending() {
    std::lock_guard<std::mutex> l(m_);
    std::vector<std::pair<std::string, double>> p;
    p.swap(pending_);
    return p;
  }

 private:
  std::mutex m_;
  std::vector<std::pair<std::string, double>> pending_;
  std::atomic<bool> paused_{false};
  std::atomic<int> single_steps_{0};
};

}  // namespace caisson
