#include <cstdlib>
#include <string>
#include <cuda_runtime.h>

namespace caisson {

namespace {
// One GPU per rank: the rank's place among the ranks of its host (set by the launcher before main runs, so no MPI
// call is needed here), modulo the devices it sees. A plain process is local rank 0.
int local_rank_from_launcher() {
  for (const char* v : {"OMPI_COMM_WORLD_LOCAL_RANK", "MPI_LOCALRANKID", "SLURM_LOCALID"})
    if (const char* e = std::getenv(v)) return std::atoi(e);
  return 0;
}
// The device of this rank, chosen once on the first CUDA call of the backend (before any allocation).
int select_device() {
  static const int device = [] {
    int n = 0;
    if (cudaGetDeviceCount(&n) != cudaSuccess || n == 0) { cudaGetLastError(); return -1; }
    const int d = local_rank_from_launcher() % n;
    if (cudaSetDevice(d) != cudaSuccess) { cudaGetLastError(); return -1; }
    return d;
  }();
  return device;
}
}  // namespace

bool cuda_device_present() { return select_device() >= 0; }
std::string cuda_device_name() {
  const int d = select_device();
  cudaDeviceProp p{};
  if (d < 0 || cudaGetDeviceProperties(&p, d) != cudaSuccess) return "unknown CUDA device";
  return p.name;
}
}  // namespace caisson
