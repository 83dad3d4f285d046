// CUDA instantiation of the same DEM kernels; the cell sort is a counting sort (kernels.hpp, CUB's scan) or CUB's
// stable radix sort (pairs, CAISSON_DEM_SORT=radix). The only translation unit of the grains that includes CUB. The
// contact kernel: contact_groups.cuh (a group of lanes per particle: 16 by default below 2e5 particles) or the
// functor, one thread per particle (dem_impl.hpp: contact_lanes_from_env). StepGraph: the steps replayed as a CUDA graph
// (dem_impl.hpp: CAISSON_DEM_GRAPH).
#include <atomic>
#include <cstring>
#include <stdexcept>
#include <vector>
#include <cub/device/device_radix_sort.cuh>
#include <cub/device/device_scan.cuh>
#include "backend/exec_cuda.cuh"
#include "grains/contact_groups.cuh"
#include "grains/dem_types.hpp"

namespace caisson {
template <class Exec>
struct CellSort;
template <>
struct CellSort<CudaExec> {
  // CUB's temporary storage is the caller's (dem_impl.hpp: the backend's device scratch, grown on demand and kept;
  // nothing else uses it while a sort runs: the reductions that share it run in the same stream order, and a
  // replayed step graph holds the pointer it was captured with, which DemSystemT compares before each replay).
  // Every call goes to CudaExec's current stream.
  static size_t sort_temp_bytes(const int* keys, const int* ids, int* keys_out, int* ids_out, int n, int bits) {
    size_t need = 0;
    CAISSON_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, need, keys, keys_out, ids, ids_out, n, 0, bits,
                                                       CudaExec::stream()));
    return need;
  }
  // temp: never null (a null CUB takes for a size query), temp_bytes >= sort_temp_bytes(...).
  static void sort(const int* keys, const int* ids, int* keys_out, int* ids_out, int n, int bits, void* temp,
                   size_t temp_bytes) {
    CAISSON_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp, temp_bytes, keys, keys_out, ids, ids_out, n, 0, bits,
                                                       CudaExec::stream()));
  }
  static size_t count_sort_temp_bytes(const int* count, int* cell_start, int cells) {
    size_t need = 0;
    CAISSON_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, need, count, cell_start, cells + 1, CudaExec::stream()));
    return need;
  }
  // The counting sort (kernels.hpp: CountCells, ScatterByCell, SortCellIds): count holds cells + 1 zeros on entry
  // and on return; cell_start gets cells + 1 entries, keys_out the sorted keys, ids_out the ids sorted stably.
  // temp as for sort, temp_bytes >= count_sort_temp_bytes(...). request (or null: always): a device flag, the sort
  // done only where it is set (its kernels return at once otherwise, and cell_start is then zero).
  static void count_sort(const int* keys, int* count, int* keys_out, int* ids_out, int* cell_start, int n, int cells,
                         int block, void* temp, size_t temp_bytes, const int* request) {
    for_each_requested<CudaExec>(n, CountCells{keys, count}, block, request);
    CAISSON_CUDA_CHECK(
        cub::DeviceScan::ExclusiveSum(temp, temp_bytes, count, cell_start, cells + 1, CudaExec::stream()));
    for_each_requested<CudaExec>(n, ScatterByCell{keys, cell_start, count, ids_out}, block, request);
    for_each_requested<CudaExec>(cells, SortCellIds{cell_start, ids_out, keys_out}, block, request);
  }
};
template <class Exec>
struct ContactLaunch;
template <>
struct ContactLaunch<CudaExec> {
  static void run(const ContactForces& k, index_t n, int lanes, int min_blocks) {
    if (lanes > 0) launch_contact_groups(k, n, lanes, CudaExec::stream());
    else launch_contact_functor_bounded(k, n, min_blocks);
  }
};

struct DemGraphCounts {  // test_grains_gpu: how often graphs were captured and launched (this process, all systems)
  long long captures = 0, launches = 0;
};
namespace {
std::atomic<long long> graph_captures{0}, graph_launches{0};
}  // namespace
DemGraphCounts dem_graph_counts() { return DemGraphCounts{graph_captures.load(), graph_launches.load()}; }

// Conditional graph nodes came with CUDA 12.4's runtime; an older toolkit builds without them (conditional_nodes()
// false: the list's sort and build as strided kernels in the graphs).
#define CAISSON_GRAPH_CONDITIONALS (CUDART_VERSION >= 12040)
#if CAISSON_GRAPH_CONDITIONALS
// The IF condition of a step graph's conditional node (StepGraph::capture_if): the device flag's value, read once
// the kernels before it in the graph have finished.
__global__ void set_if_condition(cudaGraphConditionalHandle h, const int* flag) {
  cudaGraphSetConditional(h, *flag ? 1u : 0u);
}
#endif

template <class Exec>
struct StepGraph;
// Captures and replays the DEM's step pairs (dem_impl.hpp: DemSystemT::replay_pairs decides when, and what the key
// holds). Two slots, one per history index at the start of the pair (the history buffers swap each step, so a pair
// starting on the other one launches other pointers); each slot keeps its instantiated graph and the key bytes of
// what it was captured with.
template <>
struct StepGraph<CudaExec> {
  StepGraph() = default;
  StepGraph(const StepGraph&) = delete;
  StepGraph& operator=(const StepGraph&) = delete;
  // Not checked: a destructor must not throw (as Buffer's cudaFree). An executable graph still running is freed
  // when it completes (cudaGraphExecDestroy), the stream likewise (cudaStreamDestroy).
  ~StepGraph() {
    for (auto& s : slot_)
      if (s.exec) (void)cudaGraphExecDestroy(s.exec);
    if (capture_) (void)cudaStreamDestroy(capture_);
    if (body_) (void)cudaStreamDestroy(body_);
  }

  // Whether slot's graph was captured with exactly these key bytes.
  bool matches(int slot, const void* key, size_t bytes) const {
    const Slot& s = slot_[slot];
    return s.exec && s.key.size() == bytes && std::memcmp(s.key.data(), key, bytes) == 0;
  }
  // Captures steps() into slot's graph (destroying the one it held) and instantiates it; steps() runs with
  // CudaExec's current stream set to a capturing stream of this object's, and fills the `bytes` bytes at `key` with
  // the key of what it launched, which the slot then keeps. The steps' kernels run only when launch(slot) is called.
  template <class Steps>
  void capture(int slot, const void* key, size_t bytes, const Steps& steps) {
    Slot& s = slot_[slot];
    if (s.exec) {
      CAISSON_CUDA_CHECK(cudaGraphExecDestroy(s.exec));
      s.exec = nullptr;
      s.key.clear();
    }
    // Capture may not use the legacy stream, and a capturing blocking stream leaves the legacy stream unusable
    // until the capture ends (cudaStreamIsCapturing): a non-blocking stream of our own. Thread-local mode: a call
    // of this thread that is unsafe during capture (cudaMalloc, a synchronising copy) fails the capture, and other
    // threads are not affected.
    if (!capture_) CAISSON_CUDA_CHECK(cudaStreamCreateWithFlags(&capture_, cudaStreamNonBlocking));
    CAISSON_CUDA_CHECK(cudaStreamBeginCapture(capture_, cudaStreamCaptureModeThreadLocal));
    cudaGraph_t graph = nullptr;
    try {
      CudaExec::StreamScope on(capture_);
      steps();
    } catch (...) {
      (void)cudaStreamEndCapture(capture_, &graph);  // ends the capture; the partial graph is dropped
      if (graph) (void)cudaGraphDestroy(graph);
      throw;
    }
    CAISSON_CUDA_CHECK(cudaStreamEndCapture(capture_, &graph));
    const cudaError_t made = cudaGraphInstantiate(&s.exec, graph, 0);
    const cudaError_t gone = cudaGraphDestroy(graph);  // the executable graph does not need it
    if (made != cudaSuccess) s.exec = nullptr;
    CAISSON_CUDA_CHECK(made);
    CAISSON_CUDA_CHECK(gone);
    const auto* k = static_cast<const unsigned char*>(key);
    s.key.assign(k, k + bytes);
    ++graph_captures;
  }
  // Whether this process's driver takes conditional nodes in a captured graph (capture_if): CUDA 12.4 or later.
  static bool conditional_nodes() {
    int v = 0;
    return CAISSON_GRAPH_CONDITIONALS && cudaDriverGetVersion(&v) == cudaSuccess && v >= 12040;
  }
  // While capture() runs its steps (CudaExec's stream capturing): body() captured as the body of an IF node whose
  // condition is *flag when the graph reaches it, after a one-thread kernel that reads the flag (set_if_condition):
  // a replay runs the body's kernels only where the flag is set, instead of launching kernels that return at once.
  // The body runs with CudaExec's stream set to a second stream capturing into the node's body graph; what the steps
  // launch after it depends on the node. Only where conditional_nodes().
  template <class Body>
  void capture_if(const int* flag, const Body& body) {
#if !CAISSON_GRAPH_CONDITIONALS
    (void)flag, (void)body;
    throw std::logic_error("StepGraph::capture_if: this CUDA runtime has no conditional nodes");
#else
    const cudaStream_t st = CudaExec::stream();
    cudaStreamCaptureStatus status = cudaStreamCaptureStatusNone;
    cudaGraph_t graph = nullptr;
    CAISSON_CUDA_CHECK(cudaStreamGetCaptureInfo(st, &status, nullptr, &graph, nullptr, nullptr, nullptr));
    if (status != cudaStreamCaptureStatusActive) throw std::logic_error("StepGraph::capture_if: not capturing");
    cudaGraphConditionalHandle handle;
    CAISSON_CUDA_CHECK(cudaGraphConditionalHandleCreate(&handle, graph, 0, 0));
    set_if_condition<<<1, 1, 0, st>>>(handle, flag);
    CAISSON_CUDA_CHECK(cudaGetLastError());
    const cudaGraphNode_t* deps = nullptr;
    size_t ndeps = 0;
    CAISSON_CUDA_CHECK(cudaStreamGetCaptureInfo(st, &status, nullptr, &graph, &deps, nullptr, &ndeps));
    cudaGraphNodeParams params{};
    params.type = cudaGraphNodeTypeConditional;
    params.conditional.handle = handle;
    params.conditional.type = cudaGraphCondTypeIf;
    params.conditional.size = 1;
    cudaGraphNode_t node = nullptr;
    CAISSON_CUDA_CHECK(cudaGraphAddNode(&node, graph, deps, nullptr, ndeps, &params));
    const cudaGraph_t inner = params.conditional.phGraph_out[0];
    if (!body_) CAISSON_CUDA_CHECK(cudaStreamCreateWithFlags(&body_, cudaStreamNonBlocking));
    CAISSON_CUDA_CHECK(cudaStreamBeginCaptureToGraph(body_, inner, nullptr, nullptr, 0, cudaStreamCaptureModeThreadLocal));
    try {
      CudaExec::StreamScope on(body_);
      body();
    } catch (...) {
      cudaGraph_t g = nullptr;
      (void)cudaStreamEndCapture(body_, &g);  // the node's body graph belongs to the node (capture() drops it all)
      throw;
    }
    cudaGraph_t captured = nullptr;
    CAISSON_CUDA_CHECK(cudaStreamEndCapture(body_, &captured));
    CAISSON_CUDA_CHECK(cudaStreamUpdateCaptureDependencies(st, &node, nullptr, 1, cudaStreamSetCaptureDependencies));
#endif
  }
  // One replay of slot's graph into CudaExec's current stream (0: the legacy stream), ordered behind the work
  // already in it, and the work issued to it afterwards behind the replay (cudaGraphLaunch).
  void launch(int slot) {
    CAISSON_CUDA_CHECK(cudaGraphLaunch(slot_[slot].exec, CudaExec::stream()));
    ++graph_launches;
  }

 private:
  struct Slot {
    cudaGraphExec_t exec = nullptr;
    std::vector<unsigned char> key;
  };
  Slot slot_[2];
  cudaStream_t capture_ = nullptr, body_ = nullptr;  // capture()'s stream, capture_if()'s body's
};
}  // namespace caisson

#include "grains/dem_impl.hpp"

namespace caisson {
std::unique_ptr<DemSystem> make_dem_cuda(const DemConfig& c, const Spheres& s) {
  return std::make_unique<DemSystemT<CudaExec>>(c, s);
}
}  // namespace caisson
