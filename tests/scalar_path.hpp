#pragma once
// For a test's scope, the CPU backend's solvers created run the scalar path, the kernels' own source, cell by cell
// (CAISSON_CPU_SCALAR=1, read when a solver is created) instead of the row path's vector chunks.
#include <cstdlib>

struct ScalarCpuPath {
  ScalarCpuPath() { setenv("CAISSON_CPU_SCALAR", "1", 1); }
  ~ScalarCpuPath() { unsetenv("CAISSON_CPU_SCALAR"); }
  ScalarCpuPath(const ScalarCpuPath&) = delete;
  ScalarCpuPath& operator=(const ScalarCpuPath&) = delete;
};
