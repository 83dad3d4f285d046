#pragma once
// Triple buffering between one writer (the solver thread) and one reader (the interface thread): the writer
// fills its back buffer without a lock and publishes it; the reader takes the newest published buffer. Neither
// ever waits for the other longer than an index swap, so the interface keeps its frame rate whatever the solver
// does, and the solver never waits for a frame.
#include <mutex>
#include <utility>

namespace caisson::gui {

template <class T>
class TripleBuffer {
 public:
  T& back() { return buf_[back_]; }  // writer only
  void publish() {
    std::lock_guard<std::mutex> l(m_);
    std::swap(back_, ready_);
    fresh_ = true;
  }
  // Reader: makes the newest published buffer the front one; false when nothing new was published.
  bool acquire() {
    std::lock_guard<std::mutex> l(m_);
    if (!fresh_) return false;
    std::swap(front_, ready_);
    fresh_ = false;
    return true;
  }
  const T& front() const { return buf_[front_]; }  // reader only

 private:
  T buf_[3];
  int back_ = 0, ready_ = 1, front_ = 2;
  bool fresh_ = false;
  std::mutex m_;
};

}  // namespace caisson::gui
