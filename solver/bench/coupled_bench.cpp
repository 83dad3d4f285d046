// `caisson bench coupled`: the whole coupled step of a bucket scene (fluid, coupling, grains, wall, monitors at
// their cadence) timed on one backend. Reports its MLUPS against a plain fluid step of the same box, the bytes
// the fluid kernel must move against the copy bandwidth measured in the same run, and the projected wall time of
// the paper's full C3 (740 x 140 x 870 cells, 1.5e6 steps) at the measured rate.
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "backend/bandwidth.hpp"
#include "bench/bench.hpp"
#include "domain/setup.hpp"
#include "fluid/fluid_solver.hpp"
#include "grains/dem_system.hpp"
#include "io/json.hpp"
#include "sim/simulation.hpp"

namespace caisson {

namespace {
using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// Steps of `run` that take about `target` seconds (at least `floor`), from a short timed probe.
long long calibrate(const std::function<void(long long)>& run, double target, long long floor) {
  const auto t0 = Clock::now();
  run(2);
  const double per = seconds_since(t0) / 2;
  return std::max<long long>(floor, (long long)(target / std::max(per, 1e-9))) & ~1LL;
}
}  // namespace

std::string bench_coupled(const CoupledBenchOptions& o) {
  require_backend(o.backend);
  const auto ts = Clock::now();
  const Scene scene = load_scene(o.scene, o.sets);
  Simulation sim(scene, o.backend, o.precision);
  const double setup_s = seconds_since(ts);
  const LatticeScene& L = scene.lattice;
  const double cells = double(L.nx) * L.ny * L.nz;
  const size_t particles = sim.grains() ? sim.grains()->size() : 0;
  const std::string device = device_name(o.backend);

  // the coupled step
  sim.run(4);  // warm-up: first mapping, allocations, kernels loaded
  sim.fluid().synchronize();
  const long long steps = o.steps > 0 ? o.steps : calibrate([&](long long n) { sim.run(n); sim.fluid().synchronize(); }, 3.0, 10);
  auto t0 = Clock::now();
  sim.run(steps);
  sim.fluid().synchronize();
  const double wall = seconds_since(t0);
  const double mlups = cells * steps / wall / 1e6;

  // a plain fluid step of the same box, lattice, collision and precision (no solids, periodic): the floor
  FluidSetup fs = make_box_setup(L.nx, L.ny, L.nz, {true, true, true}, scene.fluid.lattice);
  fs.tau = L.tau;
  fs.collision = scene.fluid.collision;
  fs.les = scene.fluid.les;
  fs.initial_velocity = {0.005, 0.0, 0.0};
  double plain_mlups = 0, bpc = 0, dev_bytes = double(sim.fluid().device_bytes());
  {
    auto plain = FluidSolver::create(fs, o.backend, o.precision);
    plain->run(2);
    plain->synchronize();
    const long long ps = calibrate([&](long long n) { plain->run(n); plain->synchronize(); }, 1.0, 10);
    auto t1 = Clock::now();
    plain->run(ps);
    plain->synchronize();
    plain_mlups = cells * ps / seconds_since(t1) / 1e6;
    bpc = plain->bytes_per_cell_step();
  }
  const double copy = measure_copy_bandwidth(o.backend, o.backend == Backend::Cuda ? 2e9 : 256e6);
  const double gbps = mlups * 1e6 * bpc / 1e9, frac = gbps * 1e9 / copy;
  const double full_cells = 740.0 * 140.0 * 870.0, full_steps = 1.5e6;
  const double projected_h = full_cells * full_steps / (mlups * 1e6) / 3600.0;

  fmt::print("coupled step of {} on {} ({}, {}), {} x {} x {} cells = {:.3g}, {} grains, {} DEM sub-step(s)\n",
             scene.name, device, to_string(o.precision), to_string(scene.fluid.lattice), L.nx, L.ny, L.nz, cells,
             particles, scene.particles.present ? scene.particles.dem.substeps : 0);
  fmt::print("  setup {:.2f} s; {} steps in {:.3f} s: {:.1f} MLUPS ({:.3f} GLUPS), {:.3f} ms per step\n", setup_s, steps,
             wall, mlups, mlups / 1e3, wall / steps * 1e3);
  fmt::print("  plain fluid step of the same box: {:.1f} MLUPS; the coupling, grains and monitors take {:.1f}% of the "
             "coupled step\n", plain_mlups, 100.0 * (1.0 - mlups / plain_mlups));
  fmt::print("  fluid bytes {:.0f} per cell: {:.1f} GB/s, {:.3f} of the copy bandwidth ({:.1f} GB/s)\n", bpc, gbps, frac,
             copy / 1e9);
  fmt::print("  fluid memory {:.2f} GB; projected full C3 (740 x 140 x 870, 1.5e6 steps) at this rate: {:.1f} h\n",
             dev_bytes / 1e9, projected_h);

  toml::table r;
  r.insert("case", "coupled");
  r.insert("scene", scene.name);
  r.insert("backend", to_string(o.backend));
  r.insert("device", device);
  r.insert("precision", to_string(o.precision));
  r.insert("lattice", to_string(scene.fluid.lattice));
  r.insert("nx", L.nx);
  r.insert("ny", L.ny);
  r.insert("nz", L.nz);
  r.insert("cells", cells);
  r.insert("particles", (long long)particles);
  r.insert("steps", steps);
  r.insert("setup_seconds", setup_s);
  r.insert("wall_seconds", wall);
  r.insert("mlups", mlups);
  r.insert("glups", mlups / 1e3);
  r.insert("plain_fluid_mlups", plain_mlups);
  r.insert("coupling_share", 1.0 - mlups / plain_mlups);
  r.insert("bytes_per_cell", bpc);
  r.insert("achieved_gbps", gbps);
  r.insert("copy_gbps", copy / 1e9);
  r.insert("bandwidth_fraction", frac);
  r.insert("device_bytes", dev_bytes);
  r.insert("projected_full_c3_hours", projected_h);
  return json_string(r);
}

}  // namespace caisson
