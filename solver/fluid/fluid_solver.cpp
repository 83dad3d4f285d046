#include "fluid/fluid_solver.hpp"
#include "core/error.hpp"

namespace caisson {

std::unique_ptr<FluidSolver> FluidSolver::create(const FluidSetup& setup, Backend backend, Precision precision) {
  if (setup.tau <= 0.5) throw InputError("fluid: tau must be above 0.5");
  if (backend == Backend::Cuda) {
    require_backend(Backend::Cuda);  // throws on a build without CUDA
#ifdef CAISSON_HAVE_CUDA
    return make_fluid_solver_cuda(setup, precision);
#endif
  }
  return make_fluid_solver_cpu(setup, precision);
}

}  // namespace caisson
