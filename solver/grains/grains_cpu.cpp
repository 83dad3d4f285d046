// CPU (OpenMP) instantiation of the DEM; the cell sort is std::sort on (cell, id) pairs.
#include <algorithm>
#include <cstdint>
#include <vector>
#include "backend/exec_cpu.hpp"
#include "grains/dem_types.hpp"

namespace caisson {
template <class Exec>
struct CellSort;
template <>
struct CellSort<CpuExec> {
  static void sort(const int* keys, const int* ids, int* keys_out, int* ids_out, int n, int /*bits*/) {
    static thread_local std::vector<std::uint64_t> kv;
    kv.resize(size_t(n));
    for (int i = 0; i < n; ++i) kv[i] = (std::uint64_t(std::uint32_t(keys[i])) << 32) | std::uint32_t(ids[i]);
    std::sort(kv.begin(), kv.end());  // by cell, then by id: the same order as the GPU's stable radix sort
    for (int i = 0; i < n; ++i) keys_out[i] = int(kv[i] >> 32), ids_out[i] = int(kv[i] & 0xffffffffu);
  }
};
}  // namespace caisson

#include "grains/dem_impl.hpp"

namespace caisson {
std::unique_ptr<DemSystem> make_dem_cpu(const DemConfig& c, const Spheres& s) {
  return std::make_unique<DemSystemT<CpuExec>>(c, s);
}
}  // namespace caisson
