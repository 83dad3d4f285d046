#include "backend/bandwidth_impl.hpp"
#include "backend/exec_cuda.cuh"

namespace caisson {
double measure_copy_bandwidth_cuda(double bytes) { return measure_copy_bandwidth_with<CudaExec>(bytes); }
}  // namespace caisson
