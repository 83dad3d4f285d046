#pragma once
#include <string>
#include "bench/bench.hpp"

namespace caisson {
// `caisson bench dem`: spheres in a dense packing (FCC, touching) under gravity, periodic in x and y:
// particle-steps per second and time per step, for 1e4, 1e5 and 1e6 spheres (or o.size spheres).
std::string bench_dem(const BenchOptions& o);
}  // namespace caisson
