// Fluid core against closed-form solutions (CPU backend). Tolerances from issue 2; each test also prints
// the measured figure so that the log shows how far inside the tolerance it lands.
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <random>
#include <gtest/gtest.h>
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "fluid/fluid_solver.hpp"
#include "fluid/half.hpp"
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
                                           Combo{LatticeKind::D3Q27, Precision::Float},
                                           Combo{LatticeKind::D3Q19, Precision::Half},
                                           Combo{LatticeKind::D3Q27, Precision::Half}),
                         combo_name);

// Half storage: the CPU's conversion to binary16 (fluid/half.hpp) rounds as IEEE 754 does, to nearest with ties to
// even, like the GPU's hardware conversion: every binary16 value decodes as GCC's _Float16 decodes it and encodes back
// to itself, every midpoint between two neighbours rounds to the even one, and 2e6 random floats over the whole range
// (subnormals, overflow, infinities) round as _Float16 rounds them.
TEST(Half, ConversionIsIeeeRoundToNearestEven) {
  auto bits_of = [](float v) { std::uint32_t b; std::memcpy(&b, &v, 4); return b; };
  auto gcc_half = [](float v) { const _Float16 h = static_cast<_Float16>(v); std::uint16_t b; std::memcpy(&b, &h, 2); return b; };
  int checked = 0;
  for (std::uint32_t b = 0; b < 65536; ++b) {
    const std::uint16_t h = std::uint16_t(b);
    _Float16 g;
    std::memcpy(&g, &h, 2);
    const float v = half_bits_to_float(h);
    if (std::isnan(v)) {  // a NaN decodes to a NaN (quiet)
      ASSERT_TRUE(std::isnan(static_cast<float>(g))) << "decode of " << b;
      continue;
    }
    ASSERT_EQ(bits_of(v), bits_of(static_cast<float>(g))) << "decode of " << b;
    ASSERT_EQ(float_to_half_bits(v), h) << "encode of " << b;
    if ((b & 0x7fffu) < 0x7bffu) {  // the midpoint to the next value away from zero (exact in float): ties to even
      const float mid = 0.5f * (v + half_bits_to_float(std::uint16_t(b + 1)));
      ASSERT_EQ(float_to_half_bits(mid), gcc_half(mid)) << "midpoint after " << b;
      ASSERT_EQ(float_to_half_bits(mid) & 1u, 0u) << "midpoint after " << b;
    }
    ++checked;
  }
  EXPECT_EQ(checked, 65536 - 2 * 1023);  // every value but the NaNs (two infinities included)
  std::mt19937 rng(7);
  for (int k = 0; k < 2000000; ++k) {
    std::uint32_t b = rng();
    if (k % 2) b = (b & 0x87ffffffu) | 0x30000000u;  // half of them near the binary16 range (2^-31 .. 2^+32)
    float v;
    std::memcpy(&v, &b, 4);
    if (std::isnan(v)) continue;
    ASSERT_EQ(float_to_half_bits(v), gcc_half(v)) << "float bits " << b;
  }
  // Stochastic rounding (what the collision writes): one of the two neighbours of v, up with the probability of v's
  // distance from the lower one, so that the mean over many keys is v (within 4 standard errors); the same key gives
  // the same result.
  for (float v : {0.33371f, -5.0567f, 1234.567f, 7.1e-4f}) {
    const std::uint16_t nearest = float_to_half_bits(v);
    const float a = half_bits_to_float(nearest);
    const float other = half_bits_to_float(std::uint16_t(std::abs(a) < std::abs(v) ? nearest + 1 : nearest - 1));
    const float lo = std::min(std::abs(a), std::abs(other)), hi = std::max(std::abs(a), std::abs(other));
    const int N = 1 << 16;
    double sum = 0;
    for (int k = 0; k < N; ++k) {
      const float r = half_bits_to_float(float_to_half_bits_stochastic(v, mix32(std::uint32_t(k))));
      ASSERT_TRUE(std::abs(r) == lo || std::abs(r) == hi) << v << " -> " << r;
      sum += r;
    }
    const double p = (std::abs(v) - lo) / (hi - lo), se = (hi - lo) * std::sqrt(p * (1 - p) / N);
    EXPECT_NEAR(sum / N, v, 4 * se + 1e-12) << v;
    EXPECT_EQ(float_to_half_bits_stochastic(v, 12345u), float_to_half_bits_stochastic(v, 12345u));
  }
  // The storage's scale: a population's value survives a store and a load to the binary16 rounding (2^-11 relative)
  for (double x : {1e-7, -3.3e-5, 2.5e-3, -0.11, 7.9}) EXPECT_NEAR(double(float(Half(x))), x, std::abs(x) * 4.9e-4);
}

// The stochastic rounding's two ways (half.hpp): the GPU's (random bits added to the dropped ones, which are then
// cleared, and a conversion to nearest) and the CPU's (the binary16 bits assembled from the sum) give the same bits:
// every binary16 boundary's neighbourhood (the values just below, at and above each of the 63488 finite binary16
// values and the midpoints, signed), every 97th float of all 2^32, and random floats, each with random bits and with
// the 13 bits' extremes. (All 2^32 floats agreed when checked once, session 19: 20 s on two cores.)
TEST(Half, StochasticRoundingTwoWaysAgree) {
  auto bits_of = [](float v) { std::uint32_t b; std::memcpy(&b, &v, 4); return b; };
  std::mt19937 rng(11);
  long long checked = 0, differ = 0;
  std::uint32_t first_b = 0, first_r = 0;
  auto both = [&](std::uint32_t b) {
    float v;
    std::memcpy(&v, &b, 4);
    for (std::uint32_t r : {0u, 0x1fffu, 0x1000u, std::uint32_t(rng()), population_bits(rng(), int(b % 27))}) {
      if (float_to_half_bits_dithered(v, r) != float_to_half_bits_stochastic(v, r) && differ++ == 0)
        first_b = b, first_r = r;
      ++checked;
    }
  };
  for (std::uint32_t h = 0; h < 0x7c00u; ++h) {  // around every finite binary16 value and its midpoints, both signs
    const std::uint32_t f = bits_of(half_bits_to_float(std::uint16_t(h)));
    for (std::uint32_t s : {0u, 0x80000000u})
      for (std::uint32_t d : {0u, 1u, 0xfffu, 0x1000u, 0x1001u, 0x1fffu}) {
        both((f + d) | s);
        if (f >= d) both((f - d) | s);
      }
  }
  for (std::uint64_t b = 0; b < (1ull << 32); b += 97) both(std::uint32_t(b));
  for (int k = 0; k < 1000000; ++k) both(rng());
  for (std::uint32_t b : {0x7f800000u, 0xff800000u, 0x7fffffffu, 0xffffffffu, 0x7fc00000u, 0x477fe000u, 0x477fffffu,
                          0x47800000u, 0x38800000u, 0x387fffffu, 0u, 0x80000000u})
    both(b);
  EXPECT_EQ(differ, 0) << "first at float bits " << std::hex << first_b << ", random bits " << first_r;
  EXPECT_GT(checked, 5 * 44000000LL);
}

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

// The CPU's row-vectorised step (fluid/cpu_rows.hpp, with its halo copies done row by row) against the scalar
// functor (CAISSON_CPU_SCALAR=1): a box with every boundary kind, ghosts along two axes, an obstacle cutting rows
// into runs of every length (chunks of V and V/2 and scalar tails), a non-uniform start; TRT with a body force, SRT
// and LES; both AA parities. Same formulas in the same order: the populations (halo included) must agree to
// round-off; the test prints how many differ at all.
namespace {
FluidSetup row_path_box(LatticeKind l) {
  const int nx = 37, ny = 9, nz = 8;
  FluidSetup s = make_box_setup(nx, ny, nz, {true, true, false}, l);
  const BlockGeometry& g = s.geometry;
  for (int y = -1; y <= ny; ++y)
    for (int x = -1; x <= nx; ++x) {
      // bottom: a density boundary on one half, a free-slip floor on the other; top: a moving lid and a wall
      s.flags[g.index(x, y, -1)] = x < nx / 2 ? cell::make(cell::Pressure, 1) : cell::make(cell::FreeSlip, 2);
      s.flags[g.index(x, y, nz)] = x < 2 * nx / 3 ? cell::make(cell::Velocity, 3) : cell::make(cell::Wall, 0);
    }
  for (int z = 2; z < 5; ++z)  // an obstacle: wall cells inside the block
    for (int y = 3; y < 6; ++y)
      for (int x = 19; x < 22; ++x) s.flags[g.index(x, y, z)] = cell::make(cell::Wall, kObstacleSlot);
  s.flags[g.index(7, 1, 4)] = cell::make(cell::Pressure, 4);  // and single boundary cells in interior rows
  s.flags[g.index(30, 7, 3)] = cell::make(cell::Velocity, 3);
  s.boundaries.slot[1].rho = 1.002f;
  s.boundaries.slot[2].normal_axis = 2;
  s.boundaries.slot[3].ux = 0.03f;
  s.boundaries.slot[3].uy = -0.01f;
  s.boundaries.slot[4].rho = 0.999f;
  finalize_setup(s);
  s.tau = 0.62;
  return s;
}
MacroFields row_path_start(const BlockGeometry& g) {
  MacroFields m;
  m.g = g;
  const index_t n = g.cells();
  m.rho.resize(n); m.ux.resize(n); m.uy.resize(n); m.uz.resize(n);
  for (index_t i = 0; i < n; ++i) {
    m.rho[i] = 1.0 + 0.01 * std::sin(0.71 * double(i));
    m.ux[i] = 0.03 * std::sin(0.37 * double(i));
    m.uy[i] = 0.02 * std::cos(0.11 * double(i));
    m.uz[i] = 0.015 * std::sin(0.23 * double(i) + 1.0);
  }
  return m;
}
std::unique_ptr<FluidSolver> make_solver(const FluidSetup& s, Precision p, bool scalar) {
  if (scalar) setenv("CAISSON_CPU_SCALAR", "1", 1);
  else unsetenv("CAISSON_CPU_SCALAR");
  auto solver = FluidSolver::create(s, Backend::Cpu, p);
  unsetenv("CAISSON_CPU_SCALAR");
  solver->set_equilibrium(row_path_start(s.geometry));
  return solver;
}
// Steps a and b side by side and calls check(t) after t = 1, 2, 7 and 8 steps (after even and odd steps).
template <class F>
void step_side_by_side(FluidSolver& a, FluidSolver& b, F&& check) {
  long long done = 0;
  for (long long upto : {1LL, 2LL, 7LL, 8LL}) {
    a.run(upto - done);
    b.run(upto - done);
    done = upto;
    check(upto);
  }
}
}  // namespace

TEST(Fluid, RowPathEqualsScalarPath) {
  enum Kind { TrtForce, Srt, Les };
  for (auto l : {LatticeKind::D3Q19, LatticeKind::D3Q27})
    for (auto p : {Precision::Double, Precision::Float})
      for (Kind kind : {TrtForce, Srt, Les}) {
        FluidSetup s = row_path_box(l);
        if (kind != Srt) s.body_force = {2e-5, -1e-5, 5e-6};
        if (kind == Srt) s.collision = CollisionKind::SRT;
        if (kind == Les) { s.les = true; s.smagorinsky_constant = 0.17; s.tau = 0.505; }
        auto vec = make_solver(s, p, false), ref = make_solver(s, p, true);
        const double tol = p == Precision::Double ? 1e-13 : 1e-6;
        const index_t n = s.geometry.cells();
        step_side_by_side(*vec, *ref, [&](long long upto) {
          const auto a = vec->populations(), b = ref->populations();
          ASSERT_EQ(a.size(), b.size());
          double worst = 0;
          size_t differ = 0;
          for (size_t k = 0; k < a.size(); ++k) {
            // relative to the population itself (stored shifted by its weight w_q)
            const double w = l == LatticeKind::D3Q27 ? D3Q27::w(int(k / n)) : D3Q19::w(int(k / n));
            worst = std::max(worst, std::fabs(a[k] - b[k]) / (w + std::fabs(b[k])));
            differ += a[k] != b[k];
          }
          const char* name = kind == TrtForce ? "TRT+force" : (kind == Srt ? "SRT" : "LES");
          std::printf("  %s %s %s t=%lld: %zu of %zu populations differ, largest relative difference %.3e\n",
                      to_string(l).c_str(), to_string(p).c_str(), name, upto, differ, a.size(), worst);
          EXPECT_LE(worst, tol);
        });
        // the flow is not at rest: the comparison sees real work
        EXPECT_GT(ref->sums().kinetic, 1e-6);
      }
}

// The halo fill of one block copies into each ghost only the populations that the next odd step can read
// (domain/setup.cpp: fill_mask, as the messages between ranks always did): the same step, bit for bit, as a fill of
// every population of every ghost (the list as it was before), on the row path and the scalar path, with ghosts along
// two axes next to free-slip, density and moving-wall faces (row_path_box), and in a box periodic along all three.
namespace {
std::vector<HaloCopy> fill_of_every_population(const FluidSetup& s) {
  const BlockGeometry& g = s.geometry;
  const int n[3] = {g.nx, g.ny, g.nz};
  std::vector<HaloCopy> out;
  for (int z = -1; z <= g.nz; ++z)
    for (int y = -1; y <= g.ny; ++y)
      for (int x = -1; x <= g.nx; ++x) {
        const int c[3] = {x, y, z};
        int w[3];
        bool ghost = false, wall = false;
        for (int a = 0; a < 3; ++a) {
          w[a] = c[a];
          if (c[a] >= 0 && c[a] < n[a]) continue;
          if (s.periodic[size_t(a)]) ghost = true, w[a] = (c[a] + n[a]) % n[a];
          else wall = true;
        }
        if (ghost && !wall) out.push_back({g.index(x, y, z), g.index(w[0], w[1], w[2]), 0x7ffffffu});
      }
  return out;
}
size_t copied_values(const std::vector<HaloCopy>& list, int Q) {
  size_t v = 0;
  for (const HaloCopy& c : list) v += size_t(__builtin_popcount(c.mask & ((1u << Q) - 1u)));
  return v;
}
}  // namespace

TEST(Halo, FillOfTheReadPopulationsEqualsFillOfAll) {
  for (auto l : {LatticeKind::D3Q19, LatticeKind::D3Q27})
    for (int box = 0; box < 2; ++box)
      for (bool scalar : {false, true}) {
        FluidSetup s = box == 0 ? row_path_box(l) : make_box_setup(13, 11, 9, {true, true, true}, l);
        if (box == 1) s.tau = 0.58;
        s.body_force = {2e-5, -1e-5, 5e-6};
        FluidSetup every = s;
        every.fill_ghosts = fill_of_every_population(s);
        const int Q = l == LatticeKind::D3Q27 ? 27 : 19;
        const size_t masked = copied_values(s.fill_ghosts, Q), all = copied_values(every.fill_ghosts, Q);
        EXPECT_LT(2 * masked, all);  // far fewer copies
        auto a = make_solver(s, Precision::Double, scalar), b = make_solver(every, Precision::Double, scalar);
        const BlockGeometry& g = s.geometry;
        const index_t n = g.cells();
        step_side_by_side(*a, *b, [&](long long upto) {
          const auto pa = a->populations(), pb = b->populations();
          size_t differ = 0;
          for (int z = 0; z < g.nz; ++z)
            for (int y = 0; y < g.ny; ++y)
              for (int x = 0; x < g.nx; ++x)
                for (int q = 0; q < Q; ++q) {
                  const size_t k = size_t(q) * size_t(n) + size_t(g.index(x, y, z));
                  differ += pa[k] != pb[k];
                }
          std::printf("  %s box %d %s t=%lld: %zu copied values a fill instead of %zu; interior populations that "
                      "differ: %zu\n", to_string(l).c_str(), box, scalar ? "scalar" : "rows", upto, masked, all, differ);
          EXPECT_EQ(differ, 0u);
        });
        EXPECT_GT(b->sums().kinetic, 1e-6);
      }
}

TEST(Fluid, ExportFieldsAreTheMacroscopicFieldsInImageOrderOnlyAsAsked) {
  // The in-situ export: interior cells x fastest, scaled, only the requested fields (the others null).
  FluidSetup s = make_box_setup(7, 5, 4, {true, false, true}, LatticeKind::D3Q27);
  const BlockGeometry& g = s.geometry;
  for (int z = 0; z < 4; ++z) s.flags[g.index(3, 2, z)] = cell::make(cell::Wall, kObstacleSlot);  // a solid column
  s.tau = 0.6;
  s.body_force = {1e-5, 0, 2e-6};
  finalize_setup(s);
  auto solver = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  solver->run(50);
  const MacroFields m = solver->macroscopic();
  FieldExport e;
  e.velocity = e.pressure = true;
  e.velocity_scale = 2.5, e.pressure_scale = 7.0;
  const ExportedFields x = solver->export_fields(e);
  ASSERT_EQ(x.cells, size_t(7 * 5 * 4));
  ASSERT_NE(x.velocity, nullptr);
  ASSERT_NE(x.pressure, nullptr);
  EXPECT_EQ(x.density, nullptr);
  double umax = 0;
  size_t k = 0;
  for (int z = 0; z < 4; ++z)
    for (int y = 0; y < 5; ++y)
      for (int xx = 0; xx < 7; ++xx, ++k) {
        const index_t i = g.index(xx, y, z);
        EXPECT_DOUBLE_EQ(x.velocity[3 * k], 2.5 * m.ux[i]);
        EXPECT_DOUBLE_EQ(x.velocity[3 * k + 1], 2.5 * m.uy[i]);
        EXPECT_DOUBLE_EQ(x.velocity[3 * k + 2], 2.5 * m.uz[i]);
        EXPECT_DOUBLE_EQ(x.pressure[k], 7.0 * (m.rho[i] - 1.0));
        umax = std::max(umax, std::abs(x.velocity[3 * k]));
      }
  EXPECT_GT(umax, 1e-5);  // the flow is there, so the comparison above means something
  EXPECT_EQ(x.velocity[3 * (2 * 7 + 3)], 0.0);  // the solid column's cell
  FieldExport none;
  const ExportedFields n = solver->export_fields(none);
  EXPECT_EQ(n.velocity, nullptr);
  EXPECT_EQ(n.density, nullptr);
  EXPECT_EQ(n.pressure, nullptr);
}
