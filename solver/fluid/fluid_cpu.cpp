// CPU (OpenMP) instantiation of the fluid kernels.
#include "backend/exec_cpu.hpp"
#include "fluid/fluid_solver_impl.hpp"

namespace caisson {
std::unique_ptr<FluidSolver> make_fluid_solver_cpu(const FluidSetup& s, Precision p) {
  return make_fluid_solver_for<CpuExec>(s, p);
}
}  // namespace caisson
