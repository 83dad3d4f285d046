// `caisson bench coupled`: the whole coupled step of a bucket scene (fluid, coupling, grains, wall, monitors at
// their cadence) timed on one backend. Reports its MLUPS against a plain fluid step of the same box, the bytes
// the fluid kernel must move against the copy bandwidth measured in the same run, and the projected wall time of
// the paper's full C3 (740 x 140 x 870 cells, 1.5e6 steps) at the measured rate.
#include <algorithm>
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
#include "coupling/coupled.hpp"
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
  const MappingWork w0 = sim.fluid().mapping_work();
  auto t0 = Clock::now();
  sim.run(steps);
  sim.fluid().synchronize();
  const double wall = seconds_since(t0);
  const MappingWork w1 = sim.fluid().mapping_work();
  // the grains the timed steps' mappings mapped (all of them every step without a remap distance)
  const double mapped_per_step = double(w1.spheres - w0.spheres) / double(steps);
  const long long full_mappings = w1.full - w0.full;
  const double mlups = cells * steps / wall / 1e6;

  // where the step goes: a profiled pass (every part ends with a synchronisation) of half as many steps, at most 200
  // (a long measurement, such as 2e4 steps of the paper's scene, needs no second long pass for its parts)
  CoupledSystem::Profile prof;
  double prof_step_ms = 0;
  CoupledSystem* cs = sim.coupling();
  if (cs) {
    const long long n = std::max<long long>(4, std::min<long long>(steps / 2, 200));
    cs->reset_profile();
    cs->set_profiling(true);
    auto tp = Clock::now();
    sim.run(n);
    sim.fluid().synchronize();
    prof_step_ms = seconds_since(tp) / n * 1e3;
    cs->set_profiling(false);
    prof = cs->profile();
  }
  auto ms = [&](double s) { return prof.steps > 0 ? s / prof.steps * 1e3 : 0.0; };
  const double rest_ms = prof_step_ms - ms(prof.map) - ms(prof.fluid) - ms(prof.forces) - ms(prof.dem);
  const double dev_bytes = double(sim.fluid().device_bytes());  // the run's memory (before the export's buffers)
  // in-situ output: the fields a Catalyst pipeline asks for most (velocity and pressure), exported to host memory
  double export_ms = 0;
  {
    FieldExport fe;
    fe.velocity = fe.pressure = true;
    sim.fluid().export_fields(fe);  // first call allocates
    sim.fluid().synchronize();
    constexpr int calls = 3;
    auto te = Clock::now();
    for (int k = 0; k < calls; ++k) sim.fluid().export_fields(fe);
    sim.fluid().synchronize();
    export_ms = seconds_since(te) / calls * 1e3;
  }
  const double export_share = export_ms / (1000.0 * wall / steps * 1e3);  // at one call per 1000 steps

  // a plain fluid step of the same box, lattice, collision and precision (no solids, periodic): the floor
  FluidSetup fs = make_box_setup(L.nx, L.ny, L.nz, {true, true, true}, scene.fluid.lattice);
  fs.tau = L.tau;
  fs.collision = scene.fluid.collision;
  fs.les = scene.fluid.les;
  fs.initial_velocity = {0.005, 0.0, 0.0};
  double plain_mlups = 0, bpc = 0;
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
  if (particles > 0)
    fmt::print("  grains mapped a step: {:.1f} of {} ({}; {} of the {} mappings mapped every grain)\n", mapped_per_step,
               particles, describe_remap(scene.coupling.remap_distance_cells),
               full_mappings, w1.mappings - w0.mappings);
  if (cs)
    fmt::print("  parts of a step ({} profiled steps, {:.3f} ms each with the synchronisations): mapping {:.3f} ms, "
               "fluid with the coupled collision and force sums {:.3f} ms, forces to the grains {:.3f} ms, DEM {:.3f} "
               "ms, the rest (monitors, watchdog) {:.3f} ms; grains and forces stay on the backend: {}\n",
               prof.steps, prof_step_ms, ms(prof.map), ms(prof.fluid), ms(prof.forces), ms(prof.dem), rest_ms,
               cs->on_backend() ? "yes" : "no");
  fmt::print("  in-situ export of velocity and pressure ({:.2f} GB{}): {:.2f} ms per call, {:.3f}% of the run at one "
             "call per 1000 steps (before the pipeline's own time)\n", 32.0 * cells / 1e9,
             o.backend == Backend::Cuda ? " into pinned host memory" : "", export_ms,
             100.0 * export_share);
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
  r.insert("remap_distance_cells", scene.coupling.remap_distance_cells);
  r.insert("grains_mapped_per_step", mapped_per_step);
  r.insert("full_mappings", full_mappings);
  r.insert("projected_full_c3_hours", projected_h);
  if (cs) {
    toml::table pt;
    pt.insert("profiled_steps", prof.steps);
    pt.insert("step_ms", prof_step_ms);
    pt.insert("map_ms", ms(prof.map));
    pt.insert("fluid_ms", ms(prof.fluid));
    pt.insert("forces_ms", ms(prof.forces));
    pt.insert("dem_ms", ms(prof.dem));
    pt.insert("rest_ms", rest_ms);
    pt.insert("on_backend", cs->on_backend());
    r.insert("parts", pt);
  }
  r.insert("export_velocity_pressure_ms", export_ms);
  r.insert("export_share_per_1000_steps", export_share);
  return json_string(r);
}

}  // namespace caisson
