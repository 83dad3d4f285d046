#pragma once
// Every CUDA runtime call and every launch is checked; a failure throws with file and line.
#include <cuda_runtime.h>
#include <stdexcept>
#include <string>

namespace caisson {
[[noreturn]] inline void cuda_fail(cudaError_t e, const char* what, const char* file, int line) {
  throw std::runtime_error(std::string("CUDA error at ") + file + ":" + std::to_string(line) + ": " + what +
                           ": " + cudaGetErrorString(e));
}
}  // namespace caisson

#define CAISSON_CUDA_CHECK(call)                                                   \
  do {                                                                             \
    cudaError_t caisson_err_ = (call);                                             \
    if (caisson_err_ != cudaSuccess) ::caisson::cuda_fail(caisson_err_, #call, __FILE__, __LINE__); \
  } while (0)
