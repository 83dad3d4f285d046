// CUDA instantiation of the same DEM kernels; the cell sort is CUB's stable radix sort (pairs).
// The only translation unit of the grains that includes CUB. The contact kernel: contact_groups.cuh (a group of
// lanes per particle, opt-in with CAISSON_DEM_WARP=32|16|8 until it has run on a GPU), or by default the functor,
// one thread per particle.
#include <cub/device/device_radix_sort.cuh>
#include "backend/exec_cuda.cuh"
#include "grains/contact_groups.cuh"
#include "grains/dem_types.hpp"

namespace caisson {
template <class Exec>
struct CellSort;
template <>
struct CellSort<CudaExec> {
  static void sort(const int* keys, const int* ids, int* keys_out, int* ids_out, int n, int bits) {
    static void* temp = nullptr;  // grown on demand, kept for the life of the process
    static size_t temp_bytes = 0;
    size_t need = 0;
    CAISSON_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, need, keys, keys_out, ids, ids_out, n, 0, bits));
    if (need > temp_bytes) {
      if (temp) cudaFree(temp);
      CAISSON_CUDA_CHECK(cudaMalloc(&temp, need));
      temp_bytes = need;
    }
    CAISSON_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp, temp_bytes, keys, keys_out, ids, ids_out, n, 0, bits));
  }
};
template <class Exec>
struct ContactLaunch;
template <>
struct ContactLaunch<CudaExec> {
  static void run(const ContactForces& k, index_t n, int lanes) { launch_contact_groups(k, n, lanes); }
};
}  // namespace caisson

#include "grains/dem_impl.hpp"

namespace caisson {
std::unique_ptr<DemSystem> make_dem_cuda(const DemConfig& c, const Spheres& s) {
  return std::make_unique<DemSystemT<CudaExec>>(c, s);
}
}  // namespace caisson
