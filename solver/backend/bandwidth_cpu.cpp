#include "backend/bandwidth_impl.hpp"
#include "backend/exec_cpu.hpp"

namespace caisson {
double measure_copy_bandwidth_cpu(double bytes) { return measure_copy_bandwidth_with<CpuExec>(bytes); }
double measure_copy_bandwidth(Backend b, double bytes) {
  if (b == Backend::Cuda) {
    require_backend(b);  // throws on a build without CUDA
#ifdef CAISSON_HAVE_CUDA
    return measure_copy_bandwidth_cuda(bytes);
#endif
  }
  return measure_copy_bandwidth_cpu(bytes);
}
}  // namespace caisson
