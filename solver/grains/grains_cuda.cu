// CUDA instantiation of the same DEM kernels; the cell sort is a counting sort (kernels.hpp, CUB's scan) or CUB's
// stable radix sort (pairs, CAISSON_DEM_SORT=radix). The only translation unit of the grains that includes CUB. The
// contact kernel: contact_groups.cuh (a group of lanes per particle: 16 by default below 2e5 particles) or the
// functor, one thread per particle (dem_impl.hpp: contact_lanes_from_env).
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
  // CUB's temporary storage is the backend's device scratch (grown on demand and kept; nothing else uses it while
  // a sort runs: the reductions that share it finish before they return).
  static void sort(const int* keys, const int* ids, int* keys_out, int* ids_out, int n, int bits) {
    size_t need = 0;
    CAISSON_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(nullptr, need, keys, keys_out, ids, ids_out, n, 0, bits));
    void* temp = CudaExec::scratch(need > 0 ? need : 1);  // never null: a null CUB takes for a size query
    CAISSON_CUDA_CHECK(cub::DeviceRadixSort::SortPairs(temp, need, keys, keys_out, ids, ids_out, n, 0, bits));
  }
  // The counting sort (kernels.hpp: CountCells, ScatterByCell, SortCellIds): count holds cells + 1 zeros on entry
  // and on return; cell_start gets cells + 1 entries, keys_out the sorted keys, ids_out the ids sorted stably.
  static void count_sort(const int* keys, int* count, int* keys_out, int* ids_out, int* cell_start, int n, int cells,
                         int block) {
    size_t need = 0;
    CAISSON_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(nullptr, need, count, cell_start, cells + 1));
    void* temp = CudaExec::scratch(need > 0 ? need : 1);  // never null: a null CUB takes for a size query
    CudaExec::for_each(n, CountCells{keys, count}, block);
    CAISSON_CUDA_CHECK(cub::DeviceScan::ExclusiveSum(temp, need, count, cell_start, cells + 1));
    CudaExec::for_each(n, ScatterByCell{keys, cell_start, count, ids_out}, block);
    CudaExec::for_each(cells, SortCellIds{cell_start, ids_out, keys_out}, block);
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
