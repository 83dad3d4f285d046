#include "backend/backend.hpp"
#include <fstream>
#include <omp.h>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

#ifdef CAISSON_HAVE_CUDA
bool cuda_device_present();     // backend_cuda.cu
std::string cuda_device_name();  // backend_cuda.cu
#endif

std::string to_string(Backend b) { return b == Backend::Cpu ? "cpu" : "cuda"; }
std::string to_string(Precision p) {
  return p == Precision::Double ? "double" : p == Precision::Float ? "float" : "half";
}

Backend parse_backend(const std::string& s) {
  if (s == "cpu") return Backend::Cpu;
  if (s == "cuda") return Backend::Cuda;
  throw InputError(fmt::format("--backend {}: expected cpu or cuda", s));
}
Precision parse_precision(const std::string& s) {
  if (s == "double") return Precision::Double;
  if (s == "float") return Precision::Float;
  if (s == "half") return Precision::Half;
  throw InputError(fmt::format("--precision {}: expected double, float or half", s));
}

bool cuda_compiled() {
#ifdef CAISSON_HAVE_CUDA
  return true;
#else
  return false;
#endif
}

bool cuda_device_available() {
#ifdef CAISSON_HAVE_CUDA
  return cuda_device_present();
#else
  return false;
#endif
}

std::string device_name(Backend b) {
  if (b == Backend::Cuda) {
#ifdef CAISSON_HAVE_CUDA
    return cuda_device_name();
#else
    return "none";
#endif
  }
  std::ifstream in("/proc/cpuinfo");
  std::string line, model = "CPU";
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  return fmt::format("{} ({} threads)", model, omp_get_max_threads());
}

void require_backend(Backend b) {
  if (b != Backend::Cuda) return;
  if (!cuda_compiled())
    throw CapabilityError("--backend cuda: this build has no CUDA backend (nvcc was not found at configure time)");
  if (!cuda_device_available())
    throw CapabilityError("--backend cuda: no CUDA device is visible on this machine");
}

}  // namespace caisson
