// `caisson bench dem`: DEM throughput on a dense packing (every sphere with ~12 neighbours within reach).
#include "bench/dem_bench.hpp"
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "backend/bandwidth.hpp"
#include "grains/dem_system.hpp"
#include "io/json.hpp"

namespace caisson {

namespace {
// FCC packing of n spheres (D = 3 mm +- 1%, the nearest-neighbour distance 3 mm), periodic in x and y.
void fcc(long long n, Spheres& s, DemConfig& c) {
  const double D = 3e-3, a = D * std::sqrt(2.0);  // cubic cell edge, 4 spheres per cell
  const int nxy = std::max(3, int(std::round(std::cbrt(n / 4.0 * 2))));  // a slab about half as tall as wide
  const long long per_layer = 4LL * nxy * nxy;
  const int nz = int((n + per_layer - 1) / per_layer);
  const double off[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  long long k = 0;
  for (int z = 0; z < nz && k < n; ++z)
    for (int y = 0; y < nxy && k < n; ++y)
      for (int x = 0; x < nxy && k < n; ++x)
        for (int b = 0; b < 4 && k < n; ++b, ++k) {
          const double r = 0.5 * D * (0.99 + 0.02 * ((k * 7919) % 1000) / 1000.0);
          s.add({(x + off[b][0] + 0.25) * a, (y + off[b][1] + 0.25) * a, (z + off[b][2]) * a + 0.5 * D}, r, 2650);
        }
  c.collision_time = 8.8e-4;
  c.restitution = 0.926;
  c.friction = 0.16;
  c.poisson = 0.245;
  c.dt = 1e-5;
  c.gravity = {0, 0, -9.81};
  c.lo = {0, 0, 0};
  c.hi = {nxy * a, nxy * a, nz * a + D};
  c.periodic = {true, true, false};
  add_domain_planes(c, false);
}
}  // namespace

std::string bench_dem(const BenchOptions& o) {
  require_backend(o.backend);
  const std::string device = device_name(o.backend);
  std::vector<long long> sizes = o.size > 0 ? std::vector<long long>{o.size}
                                            : std::vector<long long>{10000, 100000, 1000000};
  fmt::print("device {}: DEM, FCC packing of 3 mm spheres, periodic x y, gravity, T_C = 88 dt, double precision\n",
             device);
  fmt::print("{:>10} {:>8} {:>12} {:>14} {:>10}\n", "spheres", "steps", "us/step", "particle-st/s", "contacts");
  toml::array runs;
  toml::table head;
  for (long long n : sizes) {
    Spheres s;
    DemConfig c;
    fcc(n, s, c);
    auto dem = DemSystem::create(c, s, o.backend);
    dem->advance(2);
    long long steps = o.steps;
    auto now = [] { return std::chrono::steady_clock::now(); };
    if (steps <= 0) {  // about one second
      auto t0 = now();
      dem->advance(5);
      dem->sums();
      const double per = std::chrono::duration<double>(now() - t0).count() / 5;
      steps = std::max<long long>(5, (long long)(1.0 / per));
    }
    dem->sums();  // synchronises
    const long long builds0 = dem->neighbour_list_builds();
    const auto t0 = now();
    dem->advance(int(steps));
    const DemSums sums = dem->sums();
    const double wall = std::chrono::duration<double>(now() - t0).count();
    const double pps = double(n) * steps / wall;
    const double coord = sums.coordination_sum / double(n);
    fmt::print("{:>10} {:>8} {:>12.2f} {:>14.4g} {:>10.2f}\n", n, steps, wall / steps * 1e6, pps, coord);
    // The neighbour list (CAISSON_DEM_LIST): its builds during the timed steps.
    const long long builds = dem->neighbour_list_builds() - builds0;
    if (builds0 > 0)
      fmt::print("{:>10} neighbour list: {} builds in {} steps ({:.3g} a step), {} slots a grain\n", "", builds, steps,
                 double(builds) / steps, dem->list_slots());
    toml::table r;
    r.insert("case", "dem");
    r.insert("backend", to_string(o.backend));
    r.insert("device", device);
    r.insert("precision", "double");
    r.insert("lattice", "none");
    r.insert("cells", 0);
    r.insert("particles", n);
    r.insert("steps", steps);
    r.insert("wall_seconds", wall);
    r.insert("mlups", 0);
    r.insert("bytes_per_cell", 0);
    r.insert("achieved_gbps", 0);
    r.insert("copy_gbps", 0);
    r.insert("bandwidth_fraction", 0);
    r.insert("particle_steps_per_s", pps);
    r.insert("seconds_per_step", wall / steps);
    r.insert("mean_coordination", coord);
    if (builds0 > 0) r.insert("list_builds_per_step", double(builds) / steps);
    r.insert("packing", "FCC, 3 mm +-1%, touching; periodic x y, floor, gravity");
    if (head.empty()) head = r;
    runs.push_back(r);
  }
  head.insert("runs", runs);
  return json_string(head);
}

}  // namespace caisson
