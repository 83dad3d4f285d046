// Slow fluid checks (label long): every lattice/precision combination of the pressure channel, and the
// Taylor-Green vortex on D3Q19 (the default suite runs it on D3Q27).
#include <gtest/gtest.h>
#include "validate/cases.hpp"

using namespace caisson;

namespace {
void check(const ValidationResult& r) {
  std::printf("  %s %s %s: rel_error %.3e (tolerance %.3e)\n", r.case_name.c_str(), r.lattice.c_str(),
              r.precision.c_str(), r.rel_error, r.tolerance);
  EXPECT_TRUE(r.passed);
  EXPECT_LE(r.rel_error, r.tolerance);
}
ValidateOptions opts(LatticeKind l, Precision p) {
  ValidateOptions o;
  o.lattice = l;
  o.precision = p;
  return o;
}
}  // namespace

TEST(FluidLong, PressureChannelAllCombinations) {
  for (auto l : {LatticeKind::D3Q19, LatticeKind::D3Q27})
    for (auto p : {Precision::Double, Precision::Float}) check(validate_pressure_channel(opts(l, p)));
}
TEST(FluidLong, TaylorGreenD3Q19) { check(validate_taylor_green(opts(LatticeKind::D3Q19, Precision::Double))); }
