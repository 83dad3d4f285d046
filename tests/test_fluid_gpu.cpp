// The CUDA backend gives the CPU's numbers: same setups, 1000 steps, fields compared (label gpu).
#include <cmath>
#include <memory>
#include <gtest/gtest.h>
#include "fluid/fluid_solver.hpp"
#include "validate/cases.hpp"
#include "scalar_path.hpp"

using namespace caisson;

namespace {

FluidSetup mixed_box(LatticeKind l, bool les) {
  // Walls, a moving lid, a pressure patch, a free-slip face, periodic z, an obstacle and a body force:
  // every boundary branch of the kernel is exercised at once.
  FluidSetup s = make_box_setup(20, 14, 10, {false, false, true}, l);
  const BlockGeometry& g = s.geometry;
  for (int z = -1; z <= 10; ++z) {
    for (int x = 0; x < 20; ++x) s.flags[g.index(x, 14, z)] = cell::make(cell::Velocity, 1);
    for (int y = 0; y < 14; ++y) s.flags[g.index(-1, y, z)] = cell::make(cell::Pressure, 2);
    for (int y = 0; y < 14; ++y) s.flags[g.index(20, y, z)] = cell::make(cell::Pressure, 3);
    for (int x = 0; x < 20; ++x) s.flags[g.index(x, -1, z)] = cell::make(cell::FreeSlip, 4);
  }
  for (int z = 0; z < 10; ++z)
    for (int y = 4; y < 8; ++y)
      for (int x = 8; x < 11; ++x) s.flags[g.index(x, y, z)] = cell::make(cell::Wall, kObstacleSlot);
  s.boundaries.slot[1].ux = 0.03f;
  s.boundaries.slot[1].uz = 0.01f;
  s.boundaries.slot[2].rho = 1.002f;
  s.boundaries.slot[3].rho = 0.999f;
  s.boundaries.slot[4].normal_axis = 1;
  s.tau = 0.56;
  s.body_force = {2e-6, 0, 1e-6};
  s.les = les;
  s.smagorinsky_constant = 0.17;
  finalize_setup(s);
  return s;
}

double rel_diff(const std::vector<double>& a, const std::vector<double>& b) {
  double num = 0, den = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    num = std::max(num, std::abs(a[i] - b[i]));
    den = std::max(den, std::abs(b[i]));
  }
  return num / den;
}

// The CPU reference runs the kernels' own source, the scalar path (ScalarCpuPath), as the GPU does: the comparison
// is of the two backends of one kernel. The CPU's row path (GCC vector types) contracts other multiply-adds into FMAs
// and is held to the scalar path by Fluid.RowPathEqualsScalarPath; against the GPU it differs by its own round-off on
// top (D3Q27 float, session 9, H200: scalar path 9.0e-6, the row path as built for AVX2 1.09e-5, for AVX-512 9.5e-6).

void compare(const FluidSetup& s, Precision p, double tol) {
  std::unique_ptr<FluidSolver> cpu;
  {
    ScalarCpuPath scalar;
    cpu = FluidSolver::create(s, Backend::Cpu, p);
  }
  auto gpu = FluidSolver::create(s, Backend::Cuda, p);
  cpu->run(1000);
  gpu->run(1000);
  auto a = gpu->macroscopic(), b = cpu->macroscopic();
  double du = std::max({rel_diff(a.ux, b.ux), rel_diff(a.uy, b.uy), rel_diff(a.uz, b.uz)});
  double dr = rel_diff(a.rho, b.rho);
  std::printf("  %s %s les=%d: max rel diff velocity %.3e, density %.3e\n", to_string(s.lattice).c_str(),
              to_string(p).c_str(), int(s.les), du, dr);
  EXPECT_LT(du, tol);
  EXPECT_LT(dr, tol);
  FluidSums sa = gpu->sums(), sb = cpu->sums();
  EXPECT_NEAR(sa.mass / sb.mass, 1.0, 1e-6);
}

}  // namespace

TEST(Gpu, DeviceIsPresent) { ASSERT_TRUE(cuda_device_available()) << "gpu tests need a CUDA device"; }

TEST(Gpu, MatchesCpuFloatD3Q27) { compare(mixed_box(LatticeKind::D3Q27, false), Precision::Float, 1e-5); }
TEST(Gpu, MatchesCpuFloatD3Q19) { compare(mixed_box(LatticeKind::D3Q19, false), Precision::Float, 1e-5); }
TEST(Gpu, MatchesCpuFloatLesD3Q27) { compare(mixed_box(LatticeKind::D3Q27, true), Precision::Float, 1e-5); }
// Half storage: float arithmetic rounds apart between the backends (fused multiply-adds), and a stochastic rounding
// decision flips where a value moved across its threshold, so the fields agree to a few binary16 units, not to float's.
TEST(Gpu, MatchesCpuHalfD3Q27) { compare(mixed_box(LatticeKind::D3Q27, false), Precision::Half, 5e-3); }
TEST(Gpu, MatchesCpuDoubleD3Q27) { compare(mixed_box(LatticeKind::D3Q27, true), Precision::Double, 1e-10); }
TEST(Gpu, MatchesCpuPeriodicD3Q27) {
  FluidSetup s = make_box_setup(24, 16, 12, {true, true, true}, LatticeKind::D3Q27);
  s.tau = 0.6;
  s.initial_velocity = {0.02, -0.01, 0.005};
  s.body_force = {1e-6, 0, 0};
  compare(s, Precision::Float, 1e-5);
}

TEST(Gpu, ExportFieldsMatchTheCpu) {
  // The in-situ export (computed on the device, copied into pinned host memory) against the CPU's.
  const FluidSetup s = mixed_box(LatticeKind::D3Q27, false);
  auto cpu = FluidSolver::create(s, Backend::Cpu, Precision::Float);
  auto gpu = FluidSolver::create(s, Backend::Cuda, Precision::Float);
  cpu->run(1000);
  gpu->run(1000);
  FieldExport e;
  e.velocity = e.density = e.pressure = true;
  e.velocity_scale = 3.0, e.density_scale = 1000.0, e.pressure_scale = 2.0e5;
  const ExportedFields a = gpu->export_fields(e), b = cpu->export_fields(e);
  ASSERT_EQ(a.cells, b.cells);
  const size_t n = a.cells;
  std::vector<double> av(a.velocity, a.velocity + 3 * n), bv(b.velocity, b.velocity + 3 * n);
  std::vector<double> ar(a.density, a.density + n), br(b.density, b.density + n);
  std::vector<double> ap(a.pressure, a.pressure + n), bp(b.pressure, b.pressure + n);
  std::printf("  export: max rel diff velocity %.3e, density %.3e, pressure %.3e\n", rel_diff(av, bv),
              rel_diff(ar, br), rel_diff(ap, bp));
  EXPECT_LT(rel_diff(av, bv), 1e-5);
  EXPECT_LT(rel_diff(ar, br), 1e-5);
  EXPECT_LT(rel_diff(ap, bp), 1e-3);  // a difference of densities near 1: float round-off relative to dP
}

TEST(Gpu, ValidationCasesPassOnCuda) {
  ValidateOptions o;
  o.backend = Backend::Cuda;
  for (auto p : {Precision::Double, Precision::Float}) {
    o.precision = p;
    for (auto* f : {&validate_poiseuille, &validate_couette, &validate_pressure_channel, &validate_mass_conservation}) {
      auto r = (*f)(o);
      std::printf("  cuda %s %s: rel_error %.3e (tol %.3e)\n", r.case_name.c_str(), r.precision.c_str(), r.rel_error,
                  r.tolerance);
      EXPECT_TRUE(r.passed) << r.case_name << " " << r.precision;
    }
  }
  o.precision = Precision::Double;
  auto r = validate_taylor_green(o);
  EXPECT_TRUE(r.passed) << "taylor-green rel_error " << r.rel_error;
}
