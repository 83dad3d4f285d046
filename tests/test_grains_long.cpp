// The full poured bed of the issue (2000 spheres): label long (minutes on one loaded core).
#include <cstdio>
#include <gtest/gtest.h>
#include "validate/cases.hpp"

using namespace caisson;

TEST(GrainsLong, Pour2000) {
  ValidationResult r = validate_dem_pour(ValidateOptions{});
  std::printf("  %s: rel_error %.3e, %.1f s\n", r.case_name.c_str(), r.rel_error, r.wall_seconds);
  for (auto& [k, v] : r.metrics) std::printf("    %s = %.6g\n", k.c_str(), v);
  EXPECT_GE(r.params["spheres"], 2000);
  EXPECT_TRUE(r.passed);
}
