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

struct CoupledBenchOptions {
  Backend backend = Backend::Cpu;
  Precision precision = Precision::Float;
  std::string scene;              // a bucket scene (TOML), e.g. data/scenes/c3.toml
  std::vector<std::string> sets;  // KEY=VALUE overrides (resolution.particle_diameter_cells=4.4, ...)
  long long steps = 0;            // 0: about three seconds of stepping
};
// The whole coupled step of a scene (bench/coupled_bench.cpp); JSON text, a table on stdout.
std::string bench_coupled(const CoupledBenchOptions& o);

}  // namespace caisson
