#pragma once
#include <string>
#include <vector>
#include "backend/backend.hpp"
#include "core/scene.hpp"

namespace caisson {

struct BenchOptions {
  Backend backend = Backend::Cpu;
  bool lattice_given = false, precision_given = false;
  LatticeKind lattice = LatticeKind::D3Q27;
  Precision precision = Precision::Float;
  int size = 0;        // cells per edge of the cube (0: a default that suits the backend)
  long long steps = 0; // 0: chosen to run about a second
};

// Returns the JSON text (INTERFACES.md); prints a table to stdout.
std::string bench_lbm(const BenchOptions& o);

}  // namespace caisson
