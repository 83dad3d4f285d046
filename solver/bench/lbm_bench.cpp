// `caisson bench lbm`: MLUPS, bytes per cell, achieved bandwidth and its fraction of the copy bandwidth
// measured in the same run, for each lattice and precision.
#include <chrono>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "backend/bandwidth.hpp"
#include "bench/bench.hpp"
#include "fluid/fluid_solver.hpp"
#include "io/json.hpp"

namespace caisson {

std::string bench_lbm(const BenchOptions& o) {
  require_backend(o.backend);
  const double copy = measure_copy_bandwidth(o.backend, o.backend == Backend::Cuda ? 2e9 : 256e6);
  const std::string device = device_name(o.backend);
  const int N = o.size > 0 ? o.size : (o.backend == Backend::Cuda ? 256 : 96);
  std::vector<LatticeKind> lats = o.lattice_given ? std::vector<LatticeKind>{o.lattice}
                                                  : std::vector<LatticeKind>{LatticeKind::D3Q27, LatticeKind::D3Q19};
  std::vector<Precision> precs = o.precision_given ? std::vector<Precision>{o.precision}
                                                   : std::vector<Precision>{Precision::Float, Precision::Double, Precision::Half};
  fmt::print("device {}  copy bandwidth {:.1f} GB/s (read + write), cube {}^3, periodic, TRT\n", device, copy / 1e9, N);
  fmt::print("{:<7} {:<7} {:>10} {:>10} {:>10} {:>10} {:>9}\n", "lattice", "prec", "MLUPS", "B/cell", "GB/s",
             "fraction", "dev MB");
  toml::array runs;
  toml::table head;
  for (LatticeKind lk : lats)
    for (Precision p : precs) {
      FluidSetup s = make_box_setup(N, N, N, {true, true, true}, lk);
      s.tau = 0.6;
      s.initial_velocity = {0.01, 0.005, 0.0};
      auto solver = FluidSolver::create(s, o.backend, p);
      const double cells = double(N) * N * N;
      solver->run(4);
      solver->synchronize();
      long long steps = o.steps;
      if (steps <= 0) {  // calibrate to about one second, even number of steps (both parities)
        auto t0 = std::chrono::steady_clock::now();
        solver->run(4);
        solver->synchronize();
        double per = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 4;
        steps = std::max<long long>(10, (long long)(1.0 / per)) & ~1LL;
      }
      auto t0 = std::chrono::steady_clock::now();
      solver->run(steps);
      solver->synchronize();
      double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      double mlups = cells * steps / wall / 1e6;
      double bpc = solver->bytes_per_cell_step();
      double gbps = mlups * 1e6 * bpc / 1e9;
      double frac = gbps * 1e9 / copy;
      fmt::print("{:<7} {:<7} {:>10.1f} {:>10.0f} {:>10.1f} {:>10.3f} {:>9.0f}\n", to_string(lk), to_string(p), mlups, bpc,
                 gbps, frac, solver->device_bytes() / 1e6);
      toml::table r;
      r.insert("case", "lbm");
      r.insert("backend", to_string(o.backend));
      r.insert("device", device);
      r.insert("precision", to_string(p));
      r.insert("lattice", to_string(lk));
      r.insert("cells", cells);
      r.insert("particles", 0);
      r.insert("steps", steps);
      r.insert("wall_seconds", wall);
      r.insert("mlups", mlups);
      r.insert("bytes_per_cell", bpc);
      r.insert("achieved_gbps", gbps);
      r.insert("copy_gbps", copy / 1e9);
      r.insert("bandwidth_fraction", frac);
      r.insert("device_bytes_per_cell", solver->device_bytes() / double(s.geometry.cells()));
      r.insert("streaming", "AA pattern (in place)");
      if (head.empty()) head = r;
      runs.push_back(r);
    }
  head.insert("runs", runs);
  return json_string(head);
}

}  // namespace caisson
