// Fluid core against closed-form solutions (CPU backend). Tolerances from issue 2; each test also prints
// the measured figure so that the log shows how far inside the tolerance it lands.
#include <cmath>
#include <cstring>
#include <gtest/gtest.h>
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "fluid/fluid_solver.hpp"
#include "validate/cases.hpp"

using namespace caisson;

namespace {
ValidateOptions opts(LatticeKind l, Precision p, CollisionKind c = CollisionKind::TRT) {
  ValidateOptions o;
  o.lattice = l;
  o.precision = p;
  o.collision = c;
  return o;
}
void expect_pass(const ValidationResult& r) {
  std::printf("  %s %s %s: rel_error %.3e (tolerance %.3e)\n", r.case_name.c_str(), r.lattice.c_str(),
              r.precision.c_str(), r.rel_error, r.tolerance);
  for (auto& [k, v] : r.metrics) std::printf("    %s = %.6g\n", k.c_str(), v);
  EXPECT_TRUE(r.passed) << r.case_name << " rel_error " << r.rel_error << " > " << r.tolerance;
  EXPECT_LE(r.rel_error, r.tolerance);
}
struct Combo { LatticeKind l; Precision p; };
class FluidCombos : public ::testing::TestWithParam<Combo> {};
std::string combo_name(const ::testing::TestParamInfo<Combo>& i) {
  return to_string(i.param.l) + "_" + to_string(i.param.p);
}
}  // namespace

TEST_P(FluidCombos, PoiseuilleTRTExact) { expect_pass(validate_poiseuille(opts(GetParam().l, GetParam().p))); }
TEST_P(FluidCombos, CouetteExact) { expect_pass(validate_couette(opts(GetParam().l, GetParam().p))); }
TEST_P(FluidCombos, PeriodicMassConserved) { expect_pass(validate_mass_conservation(opts(GetParam().l, GetParam().p))); }

INSTANTIATE_TEST_SUITE_P(All, FluidCombos,
                         ::testing::Values(Combo{LatticeKind::D3Q19, Precision::Double},
                                           Combo{LatticeKind::D3Q27, Precision::Double},
                                           Combo{LatticeKind::D3Q19, Precision::Float},
                                           Combo{LatticeKind::D3Q27, Precision::Float}),
                         combo_name);

TEST(Fluid, PoiseuilleSRTSecondOrderD3Q19) {
  auto r = validate_poiseuille(opts(LatticeKind::D3Q19, Precision::Double, CollisionKind::SRT));
  expect_pass(r);
  EXPECT_GT(r.metrics["order_16_32"], 1.9);
}
TEST(Fluid, PoiseuilleSRTSecondOrderD3Q27) {
  expect_pass(validate_poiseuille(opts(LatticeKind::D3Q27, Precision::Double, CollisionKind::SRT)));
}
TEST(Fluid, SRTIsNotExactOnPoiseuille) {
  // The TRT exactness is a property of the magic number, not of the test: SRT at tau = 0.8 misses by far more.
  ValidateOptions o = opts(LatticeKind::D3Q19, Precision::Double, CollisionKind::SRT);
  auto r = validate_poiseuille(o);
  EXPECT_GT(r.metrics["error_H16"], 1e-4);
}

TEST(Fluid, TaylorGreenD3Q27) { expect_pass(validate_taylor_green(opts(LatticeKind::D3Q27, Precision::Double))); }
// The pressure channel converges slowly (acoustic modes of a 256-cell channel): one combination here, all four
// under the `long` label (test_fluid_long).
TEST(Fluid, PressureChannelFlowRateD3Q27) {
  expect_pass(validate_pressure_channel(opts(LatticeKind::D3Q27, Precision::Double)));
}

TEST(Fluid, LesEffectiveViscosityInUniformShearD3Q27) {
  expect_pass(validate_les_shear(opts(LatticeKind::D3Q27, Precision::Double)));
}
TEST(Fluid, LesEffectiveViscosityInUniformShearD3Q19) {
  expect_pass(validate_les_shear(opts(LatticeKind::D3Q19, Precision::Double)));
}

// Smagorinsky with C_S = 0 must be plain TRT bit for bit.
template <class F>
void les_zero_equals_trt(LatticeKind l, Precision p, F setup_fn) {
  FluidSetup a = setup_fn(l);
  FluidSetup b = a;
  b.les = true;
  b.smagorinsky_constant = 0.0;
  auto sa = FluidSolver::create(a, Backend::Cpu, p);
  auto sb = FluidSolver::create(b, Backend::Cpu, p);
  MacroFields m;
  m.g = a.geometry;
  const index_t n = m.g.cells();
  m.rho.assign(n, 1.0); m.ux.assign(n, 0.0); m.uy.assign(n, 0.0); m.uz.assign(n, 0.0);
  for (index_t i = 0; i < n; ++i) {
    m.ux[i] = 0.02 * std::sin(0.37 * double(i));
    m.uy[i] = 0.01 * std::cos(0.11 * double(i));
  }
  sa->set_equilibrium(m);
  sb->set_equilibrium(m);
  sa->run(201);
  sb->run(201);
  auto fa = sa->populations(), fb = sb->populations();
  ASSERT_EQ(fa.size(), fb.size());
  EXPECT_EQ(0, std::memcmp(fa.data(), fb.data(), fa.size() * sizeof(double)));
}
TEST(Fluid, LesWithZeroConstantIsTRTBitForBit) {
  auto box = [](LatticeKind l) {
    FluidSetup s = make_box_setup(12, 10, 8, {true, false, true}, l);
    s.tau = 0.57;
    s.body_force = {1e-5, 0, 0};
    return s;
  };
  for (auto l : {LatticeKind::D3Q19, LatticeKind::D3Q27})
    for (auto p : {Precision::Double, Precision::Float}) les_zero_equals_trt(l, p, box);
}

TEST(Fluid, FreeSlipChannelKeepsPlugFlow) {
  // Free-slip walls exert no shear: a uniform flow along the walls stays uniform and keeps its momentum.
  FluidSetup s = make_box_setup(6, 8, 4, {true, false, true}, LatticeKind::D3Q27);
  const BlockGeometry& g = s.geometry;
  for (int z = -1; z <= 4; ++z)
    for (int x = -1; x <= 6; ++x) {
      s.flags[g.index(x, -1, z)] = cell::make(cell::FreeSlip, 1);
      s.flags[g.index(x, 8, z)] = cell::make(cell::FreeSlip, 1);
    }
  s.boundaries.slot[1].normal_axis = 1;
  s.tau = 0.7;
  s.initial_velocity = {0.02, 0, 0.01};
  finalize_setup(s);
  auto solver = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  FluidSums s0 = solver->sums();
  solver->run(500);
  FluidSums s1 = solver->sums();
  EXPECT_NEAR(s1.mx / s0.mx, 1.0, 1e-12);
  EXPECT_NEAR(s1.mz / s0.mz, 1.0, 1e-12);
  EXPECT_NEAR(s1.mass / s0.mass, 1.0, 1e-12);
  // and a no-slip channel does lose momentum, so the check above can fail
  FluidSetup w = make_box_setup(6, 8, 4, {true, false, true}, LatticeKind::D3Q27);
  w.tau = 0.7;
  w.initial_velocity = {0.02, 0, 0.01};
  auto ws = FluidSolver::create(w, Backend::Cpu, Precision::Double);
  ws->run(500);
  EXPECT_LT(ws->sums().mx / s0.mx, 0.9);
}

TEST(Fluid, CudaBackendOnlyWhereItExists) {
  FluidSetup s = make_box_setup(4, 4, 4, {true, true, true}, LatticeKind::D3Q19);
  if (cuda_device_available()) {
    auto solver = FluidSolver::create(s, Backend::Cuda, Precision::Float);
    EXPECT_EQ(solver->backend(), Backend::Cuda);
    return;
  }
  try {
    FluidSolver::create(s, Backend::Cuda, Precision::Float);
    FAIL() << "expected a capability error";
  } catch (const CapabilityError& e) {
    EXPECT_NE(std::string(e.what()).find("cuda"), std::string::npos);
    EXPECT_EQ(e.exit_code(), 4);
  }
}

// The stability map's cavity (caisson bench stability): a lid-driven 16^3 cube started impulsively. At tau = 0.5005
// and lid velocity 0.1 (Re 9600 on 16 cells) plain TRT blows up within three lid passages; the Smagorinsky model
// raises the local relaxation time where the shear is strong and keeps it bounded (speed below 1.05 lid
// velocities); at tau = 0.55 (Re 96) plain TRT is stable.
TEST(Fluid, StabilityMapCavityUnstableWithoutLesAndStableWithIt) {
  StabilityBenchOptions o;
  const int n = 16;
  const long long steps = 3 * n * 10;  // three passages of the lid at 0.1
  const StabilityOutcome plain = stability_run(o, n, 0.5005, 0.1, false, steps);
  const StabilityOutcome les = stability_run(o, n, 0.5005, 0.1, true, steps);
  const StabilityOutcome viscous = stability_run(o, n, 0.55, 0.1, false, steps);
  std::printf("tau 0.5005, u 0.1: TRT %s at step %lld (%s); with LES max speed %.4f; tau 0.55: max speed %.4f\n",
              plain.stable ? "stable" : "failed", plain.failed_step, plain.reason.c_str(), les.max_speed,
              viscous.max_speed);
  EXPECT_FALSE(plain.stable);
  EXPECT_GT(plain.failed_step, 0);
  EXPECT_TRUE(les.stable) << les.reason;
  EXPECT_LT(les.max_speed, 0.105);
  EXPECT_TRUE(viscous.stable) << viscous.reason;
  EXPECT_LT(viscous.max_speed, 0.105);
  EXPECT_GT(viscous.rho_min, 0.95);
  EXPECT_LT(viscous.rho_max, 1.05);
}
