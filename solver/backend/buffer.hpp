#pragma once
// Owning array in the memory of one backend (host memory for CpuExec, device memory for CudaExec).
#include <utility>
#include <vector>
#include "backend/hd.hpp"

namespace caisson {

template <class T, class Exec>
class Buffer {
 public:
  Buffer() = default;
  explicit Buffer(index_t n) : n_(n), p_(Exec::template alloc<T>(n)) {}
  Buffer(const Buffer&) = delete;
  Buffer& operator=(const Buffer&) = delete;
  Buffer(Buffer&& o) noexcept : n_(o.n_), p_(o.p_) { o.n_ = 0; o.p_ = nullptr; }
  Buffer& operator=(Buffer&& o) noexcept { std::swap(n_, o.n_); std::swap(p_, o.p_); return *this; }
  ~Buffer() { Exec::free(p_); }

  T* data() { return p_; }
  const T* data() const { return p_; }
  index_t size() const { return n_; }

  void upload(const std::vector<T>& h) { resize(static_cast<index_t>(h.size())); Exec::to_device(p_, h.data(), n_); }
  void download(std::vector<T>& h) const { h.resize(n_); Exec::to_host(h.data(), p_, n_); }
  std::vector<T> download() const { std::vector<T> h; download(h); return h; }
  void resize(index_t n) { if (n != n_) { Buffer b(n); *this = std::move(b); } }

 private:
  index_t n_ = 0;
  T* p_ = nullptr;
};

// Owning array in host memory that the backend copies into fast (pinned on CUDA, plain host memory on the CPU).
template <class T, class Exec>
class PinnedBuffer {
 public:
  PinnedBuffer() = default;
  PinnedBuffer(const PinnedBuffer&) = delete;
  PinnedBuffer& operator=(const PinnedBuffer&) = delete;
  ~PinnedBuffer() { Exec::free_pinned(p_); }
  T* data() { return p_; }
  const T* data() const { return p_; }
  index_t size() const { return n_; }
  void resize(index_t n) {
    if (n == n_) return;
    Exec::free_pinned(p_);
    p_ = nullptr, n_ = 0;
    p_ = Exec::template alloc_pinned<T>(n);
    n_ = n;
  }

 private:
  index_t n_ = 0;
  T* p_ = nullptr;
};

}  // namespace caisson
