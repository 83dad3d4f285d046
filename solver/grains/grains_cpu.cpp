// CPU (OpenMP) instantiation of the DEM. The cell sort is a counting sort by cell key: cells are small integers,
// and scattering the particles in id order gives exactly the order of the GPU's stable radix sort (by cell, then
// id), with the cells' first indices (cell_start) as its prefix sum, in O(n + cells) and no allocation per step.
#include <omp.h>
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include "backend/exec_cpu.hpp"
#include "grains/dem_types.hpp"

namespace caisson {
template <class Exec>
struct CellSort;
template <>
struct CellSort<CpuExec> {
  // Stable counting sort of the particles by keys[i] in [0, cells): ids_out = particle ids by cell, ascending
  // within a cell (ids are 0..n-1, as KickDrift and CellKeys write them); cell_start[c] = first position of
  // cell c in ids_out, for c = 0..cells (the particles of c are ids_out[cell_start[c] .. cell_start[c+1])).
  static void sort_cells(const int* keys, int* ids_out, int* cell_start, int n, int cells) {
    for (int c = 0; c <= cells; ++c) cell_start[c] = 0;
    for (int i = 0; i < n; ++i) {
      const int k = keys[i];
      if (unsigned(k) >= unsigned(cells))  // cell_of clamps to the grid: never, unless memory is corrupt
        throw std::logic_error("dem: cell key " + std::to_string(k) + " outside the grid");
      ++cell_start[k + 1];
    }
    for (int c = 0; c < cells; ++c) cell_start[c + 1] += cell_start[c];
    // Scatter in id order, using cell_start[c] as the cursor of cell c: afterwards it holds the end of c, which
    // is the start of c + 1; shift back by one.
    for (int i = 0; i < n; ++i) ids_out[cell_start[keys[i]]++] = i;
    for (int c = cells; c > 0; --c) cell_start[c] = cell_start[c - 1];
    cell_start[0] = 0;
  }
};

// The DEM's parallel loops on the CPU. advance() runs its steps on one thread (the driver) of an OpenMP team; the
// other threads wait for the driver's kernels and take chunks of indices from a shared counter. The driver takes
// chunks too and waits only for the chunks others have started, never for a thread to arrive: on a machine shared
// with other work a thread that has lost its core delays nothing it has not begun. Idle threads spin briefly,
// then sleep (a plain `omp parallel for` per kernel waits at two barriers a step, spinning, for every thread: on
// the loaded 2-core development machine that made two threads four times slower than one).
class DemTeam {
 public:
  using Run = void (*)(const void* fn, index_t begin, index_t end);

  // Driver: f(i) for i in [0, n) over the team, in chunks of `grain`; returns when every index is done.
  void run(index_t n, index_t grain, Run run, const void* fn) {
    if (n <= 0) return;
    if (n > index_t(kIndexMask)) throw std::length_error("dem: too many indices for one kernel");
    const std::uint64_t gen = (state_.load(std::memory_order_relaxed) >> 32) + 1;
    // Release, read with acquire: a thread that reads one of these has seen the close of the last generation,
    // so its claim on that generation fails.
    job_run_.store(run, std::memory_order_release);
    job_fn_.store(fn, std::memory_order_release);
    job_n_.store(n, std::memory_order_release);
    job_grain_.store(grain < 1 ? 1 : grain, std::memory_order_release);
    done_.store(0, std::memory_order_relaxed);
    publish(gen << 32);
    work(gen);
    for (int spin = 0; done_.load(std::memory_order_acquire) < n; ++spin)
      if (spin < kSpin) pause(); else std::this_thread::yield();  // a chunk still runs on another thread
    // Close the generation before the next job's fields change: a late thread's claim then fails.
    state_.store((gen << 32) | kIndexMask, std::memory_order_release);
  }
  // Driver, at the end: the helpers leave.
  void finish() {
    const std::uint64_t gen = (state_.load(std::memory_order_relaxed) >> 32) + 1;
    quit_.store(true, std::memory_order_relaxed);
    publish((gen << 32) | kIndexMask);
  }
  // Every other thread of the team.
  void help() {
    std::uint64_t seen = 0;
    for (;;) {
      const std::uint64_t gen = wait_beyond(seen);
      seen = gen;
      if (quit_.load(std::memory_order_relaxed)) return;  // written before the generation that announced it
      work(gen);
    }
  }

 private:
  static constexpr std::uint64_t kIndexMask = 0xffffffffu;
  static constexpr int kSpin = 4000;  // about 10-50 us of pause before a waiting thread sleeps or yields

  static void pause() {
#if defined(__x86_64__) || defined(__i386__)
    __builtin_ia32_pause();
#endif
  }
  void publish(std::uint64_t s) {
    state_.store(s, std::memory_order_seq_cst);
    if (sleepers_.load(std::memory_order_seq_cst) > 0) {
      { std::lock_guard<std::mutex> lock(mutex_); }
      wake_.notify_all();
    }
  }
  std::uint64_t wait_beyond(std::uint64_t seen) {
    for (int spin = 0; spin < kSpin; ++spin) {
      const std::uint64_t g = state_.load(std::memory_order_acquire) >> 32;
      if (g != seen) return g;
      pause();
    }
    std::unique_lock<std::mutex> lock(mutex_);
    sleepers_.fetch_add(1, std::memory_order_seq_cst);
    std::uint64_t g;
    while ((g = state_.load(std::memory_order_seq_cst) >> 32) == seen) wake_.wait(lock);
    sleepers_.fetch_sub(1, std::memory_order_relaxed);
    return g;
  }
  // Claims chunks of generation gen until none is left. A successful claim proves the job of gen is unfinished,
  // so its fields (written before gen was published, changed only after all of its indices are done) are valid.
  void work(std::uint64_t gen) {
    std::uint64_t s = state_.load(std::memory_order_acquire);
    for (;;) {
      if ((s >> 32) != gen) return;
      const index_t begin = index_t(s & kIndexMask), n = job_n_.load(std::memory_order_acquire),
                    grain = job_grain_.load(std::memory_order_acquire);
      if (begin >= n) return;
      const index_t end = begin + grain < n ? begin + grain : n;
      if (!state_.compare_exchange_weak(s, (gen << 32) | std::uint64_t(end), std::memory_order_acq_rel,
                                        std::memory_order_acquire))
        continue;
      job_run_.load(std::memory_order_acquire)(job_fn_.load(std::memory_order_acquire), begin, end);
      done_.fetch_add(end - begin, std::memory_order_release);
      s = state_.load(std::memory_order_acquire);
    }
  }

  alignas(64) std::atomic<std::uint64_t> state_{0};  // generation << 32 | next unclaimed index
  alignas(64) std::atomic<index_t> done_{0};         // indices finished in this generation (own cache line)
  alignas(64) std::atomic<int> sleepers_{0};
  std::mutex mutex_;
  std::condition_variable wake_;
  // The job of the current generation: atomics, since a late thread may read the next job's fields while they
  // are written (its claim then fails, and it uses nothing it read).
  std::atomic<Run> job_run_{nullptr};
  std::atomic<const void*> job_fn_{nullptr};
  std::atomic<index_t> job_n_{0}, job_grain_{1};
  std::atomic<bool> quit_{false};
};

template <class Exec>
struct BalancedLoop;
template <>
struct BalancedLoop<CpuExec> {
  // Runs body (the steps of one advance()) as the driver of a DemTeam of the OpenMP threads; for_each calls made
  // by body on this thread use the team. Exceptions leave after the team has ended.
  template <class F>
  static void session(const F& body) {
    if (omp_get_max_threads() == 1 || omp_in_parallel() || team()) {
      body();
      return;
    }
    DemTeam t;
    std::exception_ptr error;
#pragma omp parallel
    {
      if (omp_get_thread_num() == 0) {
        team() = &t;
        try {
          body();
        } catch (...) {
          error = std::current_exception();
        }
        team() = nullptr;
        t.finish();
      } else {
        t.help();
      }
    }
    if (error) std::rethrow_exception(error);
  }

  // f(i) for i in [0, n), in chunks of `grain`: on the team inside session(), else a dynamically scheduled loop.
  // Every index writes only its own entries, so neither the schedule nor the number of threads changes a result.
  template <class F>
  static void for_each(index_t n, index_t grain, const F& f) {
    if (DemTeam* t = team()) {
      t->run(n, grain, [](const void* fn, index_t b, index_t e) {
        const F& g = *static_cast<const F*>(fn);
        for (index_t i = b; i < e; ++i) g(i);
      }, &f);
    } else if (omp_get_max_threads() == 1) {
      for (index_t i = 0; i < n; ++i) f(i);
    } else {
      const F* fp = &f;
#pragma omp parallel for schedule(dynamic, grain) firstprivate(fp)
      for (index_t i = 0; i < n; ++i) (*fp)(i);
    }
  }

 private:
  static DemTeam*& team() {
    static thread_local DemTeam* t = nullptr;
    return t;
  }
};

}  // namespace caisson

#include "grains/dem_impl.hpp"

namespace caisson {
std::unique_ptr<DemSystem> make_dem_cpu(const DemConfig& c, const Spheres& s) {
  return std::make_unique<DemSystemT<CpuExec>>(c, s);
}
}  // namespace caisson
