#pragma once
#include <algorithm>
#include <chrono>
#include <vector>
#include "backend/bandwidth.hpp"
#include "backend/buffer.hpp"

namespace caisson {
template <class Exec>
double measure_copy_bandwidth_with(double bytes_per_array) {
  const index_t n = index_t(bytes_per_array / sizeof(double));
  Buffer<double, Exec> a(n), b(n);
  Exec::for_each(n, FillKernel{a.data()});
  Exec::for_each(n, CopyKernel{a.data(), b.data()});  // first touch and warm-up
  Exec::synchronize();
  std::vector<double> times;
  for (int rep = 0; rep < 7; ++rep) {
    auto t0 = std::chrono::steady_clock::now();
    Exec::for_each(n, CopyKernel{rep & 1 ? b.data() : a.data(), rep & 1 ? a.data() : b.data()});
    Exec::synchronize();
    times.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  std::sort(times.begin(), times.end());
  return 2.0 * n * sizeof(double) / times[times.size() / 2];
}
}  // namespace caisson
