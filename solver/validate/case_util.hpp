#pragma once
// Small pieces every validation case uses: a wall clock and the result's header fields.
#include <chrono>
#include <cmath>
#include <string>
#include "validate/cases.hpp"

namespace caisson {

constexpr double kPi = 3.14159265358979323846;

struct Timer {
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  double seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); }
};

// A figure that depends on the storage precision (steady-state criteria, tolerances): double, float, half.
inline double by_precision(Precision p, double d, double f, double h) {
  return p == Precision::Double ? d : p == Precision::Float ? f : h;
}

inline ValidationResult begin_result(const std::string& name, const ValidateOptions& o) {
  ValidationResult r;
  r.case_name = name;
  r.backend = to_string(o.backend);
  r.precision = to_string(o.precision);
  r.lattice = to_string(o.lattice);
  r.quick = o.quick;
  return r;
}

// Closes a result: totals, throughput of the fluid part (fluid_seconds of the wall time), pass or fail.
inline void finish_result(ValidationResult& r, double steps, double cells, double wall_seconds,
                          double fluid_seconds) {
  r.steps = steps;
  r.cells = cells;
  r.wall_seconds = wall_seconds;
  r.mlups = fluid_seconds > 0 ? cells * steps / fluid_seconds / 1e6 : 0;
  r.passed = std::isfinite(r.rel_error) && r.rel_error <= r.tolerance;
}

}  // namespace caisson
