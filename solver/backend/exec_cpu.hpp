#pragma once
// CPU launcher: applies a CAISSON_HD functor to every index with OpenMP.
#include <omp.h>
#include <vector>
#include <cstring>
#include "backend/hd.hpp"
#include "backend/backend.hpp"

namespace caisson {

struct CpuExec {
  static constexpr Backend backend = Backend::Cpu;

  template <class F>
  static void for_each(index_t n, const F& f) {
#pragma omp parallel for schedule(static)
    for (index_t i = 0; i < n; ++i) f(i);
  }

  // The CUDA backend's staged tiles (exec_cuda.cuh, for_each_staged) in the same steps: each tile's values staged
  // into a buffer, then its cells' steps from them (for the tests of a functor's stage and staged).
  template <class T, int Q, int MIN_BLOCKS, int BLOCK = 256, class F>
  static void for_each_staged(index_t n, const F& f) {
    const index_t tiles = (n + BLOCK - 1) / BLOCK;
#pragma omp parallel
    {
      std::vector<T> buf(static_cast<std::size_t>(Q) * BLOCK);
#pragma omp for schedule(static)
      for (index_t t = 0; t < tiles; ++t) {
        for (int l = 0; l < BLOCK; ++l) f.stage(t * BLOCK + l, buf.data() + l, BLOCK);
        for (int l = 0; l < BLOCK && t * BLOCK + l < n; ++l) f.staged(t * BLOCK + l, buf.data() + l, BLOCK);
      }
    }
  }

  // p[0..n) = 0 (the CUDA backend's is a memset)
  template <class T>
  static void zero(T* p, index_t n) { for_each(n, ZeroFill<T>{p}); }

  // Sum of f(i) over i; R must support += and default-construct to zero.
  template <class R, class F>
  static R reduce(index_t n, const F& f) {
    int nt = omp_get_max_threads();
    std::vector<R> part(nt, R{});
#pragma omp parallel
    {
      R acc{};
      int t = omp_get_thread_num();
#pragma omp for schedule(static)
      for (index_t i = 0; i < n; ++i) acc += f(i);
      part[t] = acc;
    }
    R total{};
    for (auto& p : part) total += p;  // fixed order: deterministic for a fixed thread count
    return total;
  }

  template <class T>
  static T* alloc(index_t n) {
    void* p = nullptr;
    if (n > 0 && posix_memalign(&p, 64, sizeof(T) * n) != 0) throw std::bad_alloc();
    return static_cast<T*>(p);
  }
  template <class T>
  static void free(T* p) { std::free(p); }
  // Host memory a device copies into fast (pinned on CUDA); here plain host memory.
  template <class T>
  static T* alloc_pinned(index_t n) { return alloc<T>(n); }
  template <class T>
  static void free_pinned(T* p) { std::free(p); }
  template <class T>
  static void to_host(T* host, const T* dev, index_t n) { if (n > 0) std::memcpy(host, dev, sizeof(T) * size_t(n)); }
  template <class T>
  static void to_device(T* dev, const T* host, index_t n) { if (n > 0) std::memcpy(dev, host, sizeof(T) * size_t(n)); }
  static void synchronize() {}
};

}  // namespace caisson
