#pragma once
// CUDA launcher: the same CAISSON_HD functors as CpuExec, one thread per index.
#include <vector>
#include "backend/cuda_check.hpp"
#include "backend/hd.hpp"
#include "backend/backend.hpp"

namespace caisson {

template <class F>
__global__ void caisson_for_each_kernel(F f, index_t n) {
  index_t i = blockIdx.x * static_cast<index_t>(blockDim.x) + threadIdx.x;
  if (i < n) f(i);
}

// The same with the registers capped so that MIN_BLOCKS blocks of BLOCK threads fit on a multiprocessor (occupancy
// against spills: the coupled kernel, fluid_solver_impl.hpp; the DEM's per-particle contacts, grains_cuda.cu).
template <class F, int BLOCK, int MIN_BLOCKS>
__global__ void __launch_bounds__(BLOCK, MIN_BLOCKS) caisson_for_each_bounded_kernel(F f, index_t n) {
  index_t i = blockIdx.x * static_cast<index_t>(blockDim.x) + threadIdx.x;
  if (i < n) f(i);
}

// Tiles of BLOCK cells with their Q values a cell staged through shared memory (the coupled kernel's populations,
// fluid_solver_impl.hpp): each block takes tiles b, b + gridDim, ... and, while it computes one, has the next one's
// values copied into the other half of its buffer by cp.async, so that the loads are in flight during the arithmetic
// instead of before it. F::stage(i, dst, stride) issues cell i's copies to dst[q * stride]; F::staged(i, src, stride)
// is the cell's step from them. A thread reads only the values it staged itself: no barrier.
template <class F, class T, int Q, int BLOCK, int MIN_BLOCKS>
__global__ void __launch_bounds__(BLOCK, MIN_BLOCKS) caisson_staged_tiles_kernel(F f, index_t n, index_t tiles) {
  extern __shared__ __align__(16) unsigned char caisson_staged_smem[];
  T* buf = reinterpret_cast<T*>(caisson_staged_smem) + threadIdx.x;
  index_t t = blockIdx.x;
  int half = 0;
  if (t < tiles) f.stage(t * BLOCK + threadIdx.x, buf, BLOCK);
  copy_async_commit();
  for (; t < tiles; t += gridDim.x, half ^= 1) {
    const index_t next = t + gridDim.x;
    if (next < tiles) f.stage(next * BLOCK + threadIdx.x, buf + (half ^ 1) * (Q * BLOCK), BLOCK);
    copy_async_commit();
    copy_async_wait<1>();  // this tile's copies have landed (the next tile's may still be in flight)
    const index_t i = t * BLOCK + threadIdx.x;
    if (i < n) f.staged(i, buf + half * (Q * BLOCK), BLOCK);
  }
  copy_async_wait<0>();
}

// Two-stage reduction: each block reduces a grid-stride share in shared memory and writes one partial;
// the partials are summed on the host in block order, so the result is deterministic for a given size.
// (Hand-written instead of thrust::transform_reduce, whose headers cost ~17 s of nvcc time per use.)
template <class R, class F, int kThreads>
__global__ void caisson_reduce_kernel(F f, index_t n, R* partial) {
  __shared__ alignas(R) unsigned char raw[kThreads * sizeof(R)];
  R* s = reinterpret_cast<R*>(raw);
  R acc{};
  for (index_t i = blockIdx.x * static_cast<index_t>(kThreads) + threadIdx.x; i < n;
       i += static_cast<index_t>(gridDim.x) * kThreads)
    acc += f(i);
  s[threadIdx.x] = acc;
  __syncthreads();
  for (int stride = kThreads / 2; stride > 0; stride >>= 1) {
    if (threadIdx.x < stride) s[threadIdx.x] += s[threadIdx.x + stride];
    __syncthreads();
  }
  if (threadIdx.x == 0) partial[blockIdx.x] = s[0];
}

struct CudaExec {
  static constexpr Backend backend = Backend::Cuda;
  static constexpr int block_size = 256;

  // The stream every launch of for_each and reduce goes to (and the DEM's CUB calls and contact kernel): one per
  // host thread, 0 (the legacy default stream, what all the code used before) unless a StreamScope has set another
  // for a scope, e.g. while the DEM captures its steps into a CUDA graph (dem_impl.hpp: StepGraph).
  static cudaStream_t stream() { return current_stream(); }
  class StreamScope {
   public:
    explicit StreamScope(cudaStream_t s) : prev_(current_stream()) { current_stream() = s; }
    ~StreamScope() { current_stream() = prev_; }
    StreamScope(const StreamScope&) = delete;
    StreamScope& operator=(const StreamScope&) = delete;

   private:
    cudaStream_t prev_;
  };

  template <class F>
  static void for_each(index_t n, const F& f) { for_each(n, f, block_size); }
  // The same with another block size (small launches: more blocks spread over more multiprocessors).
  template <class F>
  static void for_each(index_t n, const F& f, int block) {
    if (n <= 0) return;
    index_t blocks = (n + block - 1) / block;
    caisson_for_each_kernel<<<static_cast<unsigned>(blocks), block, 0, stream()>>>(f, n);
    CAISSON_CUDA_CHECK(cudaGetLastError());
  }
  // BLOCK threads a block, the registers capped for MIN_BLOCKS blocks a multiprocessor (caisson_for_each_bounded_kernel).
  template <int MIN_BLOCKS, int BLOCK = 256, class F>
  static void for_each_bounded(index_t n, const F& f) {
    if (n <= 0) return;
    const index_t blocks = (n + BLOCK - 1) / BLOCK;
    caisson_for_each_bounded_kernel<F, BLOCK, MIN_BLOCKS><<<static_cast<unsigned>(blocks), BLOCK, 0, stream()>>>(f, n);
    CAISSON_CUDA_CHECK(cudaGetLastError());
  }
  // caisson_staged_tiles_kernel over n cells: as many blocks as fit the multiprocessors at once (MIN_BLOCKS each), each
  // with 2 Q BLOCK values of T in shared memory.
  template <class T, int Q, int MIN_BLOCKS, int BLOCK = 256, class F>
  static void for_each_staged(index_t n, const F& f) {
    if (n <= 0) return;
    auto kernel = caisson_staged_tiles_kernel<F, T, Q, BLOCK, MIN_BLOCKS>;
    constexpr int bytes = 2 * Q * BLOCK * int(sizeof(T));
    static const int resident = [&] {
      int dev = 0, sms = 0, per = 0;
      CAISSON_CUDA_CHECK(cudaGetDevice(&dev));
      CAISSON_CUDA_CHECK(cudaDeviceGetAttribute(&sms, cudaDevAttrMultiProcessorCount, dev));
      CAISSON_CUDA_CHECK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, bytes));
      CAISSON_CUDA_CHECK(cudaOccupancyMaxActiveBlocksPerMultiprocessor(&per, kernel, BLOCK, bytes));
      return sms * (per > 0 ? per : 1);
    }();
    const index_t tiles = (n + BLOCK - 1) / BLOCK;
    const index_t blocks = tiles < resident ? tiles : resident;
    kernel<<<static_cast<unsigned>(blocks), BLOCK, bytes, stream()>>>(f, n, tiles);
    CAISSON_CUDA_CHECK(cudaGetLastError());
  }
  // p[0..n) = 0 by the driver's memset in the launches' stream (wide stores: a ZeroFill kernel of one int a thread
  // wrote the paper-size C3's 3.7e8 bytes of counts in 0.22 ms on an H100, 1.7 TB/s).
  template <class T>
  static void zero(T* p, index_t n) {
    if (n <= 0) return;
    CAISSON_CUDA_CHECK(cudaMemsetAsync(p, 0, sizeof(T) * size_t(n), stream()));
  }
  template <class R, class F>
  static R reduce(index_t n, const F& f) {
    if (n <= 0) return R{};
    constexpr int threads = 256;
    index_t want = (n + threads - 1) / threads;
    const int blocks = static_cast<int>(want < 1024 ? want : 1024);
    R* partial = static_cast<R*>(scratch(sizeof(R) * blocks));
    const cudaStream_t st = stream();
    caisson_reduce_kernel<R, F, threads><<<blocks, threads, 0, st>>>(f, n, partial);
    cudaError_t launch = cudaGetLastError();
    std::vector<R> host(blocks);
    // On the legacy stream (st == 0) the plain copy, as before; on another stream the copy in that stream's order.
    cudaError_t copy = st == 0 ? cudaMemcpy(host.data(), partial, sizeof(R) * blocks, cudaMemcpyDeviceToHost)
                               : cudaMemcpyAsync(host.data(), partial, sizeof(R) * blocks, cudaMemcpyDeviceToHost, st);
    if (copy == cudaSuccess && st != 0) copy = cudaStreamSynchronize(st);
    CAISSON_CUDA_CHECK(launch);
    CAISSON_CUDA_CHECK(copy);
    R total{};
    for (auto& p : host) total += p;
    return total;
  }

  // Device scratch for the reductions' partials, grown on demand and kept: a cudaMalloc/cudaFree pair per
  // reduction cost more than the reduction itself on small inputs (the DEM's per-step box force), and cudaFree
  // synchronises the device. One per host thread; the memory lives as long as the thread.
  static void* scratch(size_t bytes) {
    struct Scratch {
      void* p = nullptr;
      size_t n = 0;
      ~Scratch() { if (p) cudaFree(p); }
    };
    thread_local Scratch s;
    if (bytes > s.n) {
      if (s.p) CAISSON_CUDA_CHECK(cudaFree(s.p));
      s.p = nullptr;
      s.n = 0;
      CAISSON_CUDA_CHECK(cudaMalloc(&s.p, bytes));
      s.n = bytes;
    }
    return s.p;
  }
  template <class T>
  static T* alloc(index_t n) {
    T* p = nullptr;
    if (n > 0) CAISSON_CUDA_CHECK(cudaMalloc(&p, sizeof(T) * n));
    return p;
  }
  template <class T>
  static void free(T* p) { if (p) cudaFree(p); }
  // Page-locked host memory: device-to-host copies into it run at the link's speed, with no staging copy.
  template <class T>
  static T* alloc_pinned(index_t n) {
    T* p = nullptr;
    if (n > 0) CAISSON_CUDA_CHECK(cudaMallocHost(&p, sizeof(T) * n));
    return p;
  }
  template <class T>
  static void free_pinned(T* p) { if (p) cudaFreeHost(p); }
  template <class T>
  static void to_host(T* host, const T* dev, index_t n) {
    CAISSON_CUDA_CHECK(cudaMemcpy(host, dev, sizeof(T) * n, cudaMemcpyDeviceToHost));
  }
  template <class T>
  static void to_device(T* dev, const T* host, index_t n) {
    CAISSON_CUDA_CHECK(cudaMemcpy(dev, host, sizeof(T) * n, cudaMemcpyHostToDevice));
  }
  static void synchronize() { CAISSON_CUDA_CHECK(cudaDeviceSynchronize()); }

 private:
  static cudaStream_t& current_stream() {
    thread_local cudaStream_t s = 0;
    return s;
  }
};

}  // namespace caisson
