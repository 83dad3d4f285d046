#pragma once
// Host/device qualifiers: physics kernels are written once as CAISSON_HD functions and functors,
// then launched on the CPU (OpenMP) by exec_cpu.hpp or on the GPU by exec_cuda.cuh.
#include <cstdint>

// CAISSON_UNROLL: fully unroll the loop that follows (lattice loops: every index becomes a constant).
#if defined(__CUDACC__)
#define CAISSON_UNROLL _Pragma("unroll")
#define CAISSON_HD __host__ __device__
#define CAISSON_FORCEINLINE __forceinline__
#else
#define CAISSON_UNROLL _Pragma("GCC unroll 32")
#define CAISSON_HD
#define CAISSON_FORCEINLINE inline __attribute__((always_inline))
#endif

namespace caisson {
using index_t = std::int64_t;
}
