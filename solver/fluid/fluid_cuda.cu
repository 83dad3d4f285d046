// CUDA instantiation of the same fluid kernels.
#include "backend/exec_cuda.cuh"
#include "fluid/fluid_solver_impl.hpp"

namespace caisson {
std::unique_ptr<FluidSolver> make_fluid_solver_cuda(const FluidSetup& s, Precision p) {
  return make_fluid_solver_for<CudaExec>(s, p);
}
}  // namespace caisson
