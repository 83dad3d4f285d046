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

// p[i] = 0 over an array (any backend's for_each).
template <class T>
struct ZeroFill {
  T* p;
  CAISSON_HD void operator()(index_t i) const { p[i] = T(0); }
};
}  // namespace caisson

// Atomics for the few scatter kernels (particle-to-cell mapping, force sums of the coupling).
namespace caisson {
CAISSON_HD inline int atomic_increment(int* p) {
#if defined(__CUDA_ARCH__)
  return atomicAdd(p, 1);
#else
  return __atomic_fetch_add(p, 1, __ATOMIC_RELAXED);
#endif
}
// A byte counter (the coupling's per-cell counts): the old value. On the GPU an add to the aligned 32-bit word that
// holds the byte (the word must lie in the allocation: round its size up to 4 bytes); a count never reaches 255
// there (it would carry into the next byte): a cell holds far fewer solids (psm.hpp, CellSolids).
CAISSON_HD inline int atomic_increment(std::uint8_t* p) {
#if defined(__CUDA_ARCH__)
  const auto a = reinterpret_cast<std::uintptr_t>(p);
  const unsigned shift = unsigned(a & 3u) * 8u;
  return int((atomicAdd(reinterpret_cast<unsigned*>(a & ~std::uintptr_t(3)), 1u << shift) >> shift) & 0xffu);
#else
  return __atomic_fetch_add(p, std::uint8_t(1), __ATOMIC_RELAXED);
#endif
}
// An integer's atomic add (int, unsigned long long: CUDA's atomicAdd has both): returns the old value.
template <class I>
CAISSON_HD inline I atomic_add_integer(I* p, I v) {
#if defined(__CUDA_ARCH__)
  return atomicAdd(p, v);
#else
  return __atomic_fetch_add(p, v, __ATOMIC_RELAXED);
#endif
}
// A hint that the line holding p will be read soon: into the GPU's L2 (no register, no fault for an address the
// caller keeps inside an allocation), or the CPU's caches. No effect on any value.
CAISSON_HD CAISSON_FORCEINLINE void prefetch_l2(const void* p) {
#if defined(__CUDA_ARCH__)
  asm volatile("prefetch.global.L2 [%0];" ::"l"(p));
#else
  __builtin_prefetch(p);
#endif
}
// The same into the GPU's L1 (and L2) of this multiprocessor; the CPU's caches.
CAISSON_HD CAISSON_FORCEINLINE void prefetch_l1(const void* p) {
#if defined(__CUDA_ARCH__)
  asm volatile("prefetch.global.L1 [%0];" ::"l"(p));
#else
  __builtin_prefetch(p);
#endif
}
// A copy of a value of 4 or 8 bytes from global into shared memory that does not hold up the thread (the GPU's
// cp.async, in the group that copy_async_commit closes; copy_async_wait<N> waits until at most N groups are left in
// flight), or a plain copy.
template <class T>
CAISSON_HD CAISSON_FORCEINLINE void copy_async(T* dst_shared, const T* src) {
#if defined(__CUDA_ARCH__)
  static_assert(sizeof(T) == 4 || sizeof(T) == 8, "cp.async of 4 or 8 bytes");
  const unsigned d = static_cast<unsigned>(__cvta_generic_to_shared(dst_shared));
  asm volatile("cp.async.ca.shared.global [%0], [%1], %2;" ::"r"(d), "l"(src), "n"(int(sizeof(T))) : "memory");
#else
  *dst_shared = *src;
#endif
}
CAISSON_HD CAISSON_FORCEINLINE void copy_async_commit() {
#if defined(__CUDA_ARCH__)
  asm volatile("cp.async.commit_group;" ::: "memory");
#endif
}
template <int N>
CAISSON_HD CAISSON_FORCEINLINE void copy_async_wait() {
#if defined(__CUDA_ARCH__)
  asm volatile("cp.async.wait_group %0;" ::"n"(N) : "memory");
#endif
}
CAISSON_HD inline void atomic_or(unsigned* p, unsigned v) {
#if defined(__CUDA_ARCH__)
  atomicOr(p, v);
#else
  __atomic_fetch_or(p, v, __ATOMIC_RELAXED);
#endif
}
CAISSON_HD CAISSON_FORCEINLINE void atomic_add(double* p, double v) {
#if defined(__CUDA_ARCH__)
  atomicAdd(p, v);
#else
  // GCC builtins rather than `omp atomic`, so that every translation unit gets the same (atomic) body.
  double old, want;
  __atomic_load(p, &old, __ATOMIC_RELAXED);
  do {
    want = old + v;
  } while (!__atomic_compare_exchange(p, &old, &want, true, __ATOMIC_RELAXED, __ATOMIC_RELAXED));
#endif
}
}  // namespace caisson
