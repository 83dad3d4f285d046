#pragma once
// Copy bandwidth of a backend (bytes read + written per second), measured with the same launcher the
// physics kernels use: the yardstick every benchmark divides by.
#include "backend/backend.hpp"
#include "backend/hd.hpp"

namespace caisson {

struct CopyKernel {
  const double* src;
  double* dst;
  CAISSON_HD void operator()(index_t i) const { dst[i] = src[i]; }
};

struct FillKernel {
  double* dst;
  CAISSON_HD void operator()(index_t i) const { dst[i] = double(i & 1023); }
};

double measure_copy_bandwidth(Backend b, double bytes_per_array = 512e6);
double measure_copy_bandwidth_cpu(double bytes_per_array);
double measure_copy_bandwidth_cuda(double bytes_per_array);

}  // namespace caisson
