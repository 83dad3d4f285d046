// `caisson bench mpi` (run it under mpirun -np N): the fluid step of a periodic box split in x-slabs over the
// ranks, weak scaling (a cube of n^3 cells per rank) and strong scaling (one box of 4n x n x n cells whatever the
// rank count), with the halo's share: the time each rank spends in the exchange with the other ranks (packing,
// the messages, unpacking, and waiting for the slowest neighbour) and the bytes it sends per step.
// With --scene, a coupled scene with grains instead: the whole step, the fluid's halo, and the grains' own exchanges
// (grains/dem_distributed.hpp): the ghost copies before every DEM step and before the mapping, the migration after
// every drift, the return of the coupling's partial force sums to the owners.
#include <algorithm>
#include <chrono>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "bench/bench.hpp"
#include "core/scene.hpp"
#include "domain/decomposition.hpp"
#include "domain/setup.hpp"
#include "fluid/fluid_solver.hpp"
#include "grains/dem_distributed.hpp"
#include "sim/simulation.hpp"
#include "io/json.hpp"

namespace caisson {

namespace {

struct MpiRun {
  std::string mode;
  double cells = 0, cells_per_rank = 0, wall = 0, mlups = 0, halo_max = 0, halo_mean = 0, copy_max = 0, bytes = 0;
  long long steps = 0;
};

MpiRun run_box(const MpiBenchOptions& o, const Communicator& comm, const std::string& mode, std::array<int, 3> n) {
  const Decomposition d = decompose(n, comm.size(), comm.rank());
  FluidSetup s = make_box_setup(d, {true, true, true}, o.lattice);
  s.tau = 0.6;
  s.initial_velocity = {0.01, 0.005, 0.0};
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  solver->set_communicator(comm);
  const int q = solver->q();
  double bytes = 0;  // sent per step pair (a fill and a return), per rank
  for (const PeerHalo& p : s.send_fill) bytes += double(p.values(q));
  for (const PeerHalo& p : s.send_return) bytes += double(p.values(q));
  bytes *= o.precision == Precision::Double ? 8.0 : o.precision == Precision::Half ? 2.0 : 4.0;
  solver->run(4);
  solver->synchronize();
  long long steps = o.steps;
  if (steps <= 0) {  // about two seconds, the same on every rank (rank 0's calibration), both parities
    comm.barrier();
    auto t0 = std::chrono::steady_clock::now();
    solver->run(4);
    solver->synchronize();
    double per = comm.max(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / 4);
    steps = std::max<long long>(10, (long long)(2.0 / per)) & ~1LL;
  }
  const double halo0 = solver->halo_seconds(), copy0 = solver->halo_copy_seconds();
  comm.barrier();
  auto t0 = std::chrono::steady_clock::now();
  solver->run(steps);
  solver->synchronize();
  comm.barrier();
  MpiRun r;
  r.mode = mode;
  r.wall = comm.max(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  r.steps = steps;
  r.cells = double(n[0]) * n[1] * n[2];
  r.cells_per_rank = r.cells / comm.size();
  r.mlups = r.cells * double(steps) / r.wall / 1e6;
  const double halo = (solver->halo_seconds() - halo0) / double(steps);
  r.halo_max = comm.max(halo);
  r.halo_mean = comm.sum(halo) / comm.size();
  r.copy_max = comm.max((solver->halo_copy_seconds() - copy0) / double(steps));
  r.bytes = comm.max(bytes) / 2;  // per step
  return r;
}

// The coupled step of a scene with grains over the ranks: per step the whole step (slowest rank), the fluid's halo,
// and the grains' exchanges (each rank's time, the slowest; bytes sent, the largest), the ghosts a rank holds and
// the grains that change rank.
std::string bench_grains(const MpiBenchOptions& o, const Communicator& comm) {
  const Scene scene = load_scene(o.scene, o.sets);
  Simulation sim(scene, o.backend, o.precision, comm);
  const auto* dd = dynamic_cast<const DistributedDem*>(sim.grains());
  sim.run(2);  // the first steps (allocation, the first mapping)
  const long long steps = o.steps > 0 ? o.steps : 40;
  const DistributedDem::Traffic t0 = dd ? dd->traffic() : DistributedDem::Traffic{};
  const double h0 = sim.fluid().halo_seconds();
  comm.barrier();
  const auto c0 = std::chrono::steady_clock::now();
  sim.run(steps);
  sim.fluid().synchronize();
  comm.barrier();
  const double wall = comm.max(std::chrono::duration<double>(std::chrono::steady_clock::now() - c0).count());
  const DistributedDem::Traffic t1 = dd ? dd->traffic() : DistributedDem::Traffic{};
  const double S = double(steps);
  const double fluid_halo = comm.max((sim.fluid().halo_seconds() - h0) / S);
  const double ghost = comm.max((t1.ghost_s - t0.ghost_s) / S), migrate = comm.max((t1.migrate_s - t0.migrate_s) / S);
  const double partials = comm.max((t1.partials_s - t0.partials_s) / S);
  const double waiting = comm.max((t1.exchange_s - t0.exchange_s) / S);
  const double ghost_b = comm.max((t1.ghost_bytes - t0.ghost_bytes) / S);
  const double migrate_b = comm.max((t1.migrate_bytes - t0.migrate_bytes) / S);
  const double partials_b = comm.max((t1.partials_bytes - t0.partials_bytes) / S);
  const double exchanges = double(t1.ghost_exchanges - t0.ghost_exchanges);
  const double ghosts = comm.sum(exchanges > 0 ? double(t1.ghosts_sum - t0.ghosts_sum) / exchanges : 0.0) / comm.size();
  const double migrated = comm.sum(double(t1.migrated - t0.migrated)) / S;
  const double owned_min = comm.max(dd ? -double(dd->owned_ids().size()) : 0.0) * -1;
  const double owned_max = comm.max(dd ? double(dd->owned_ids().size()) : 0.0);
  toml::table t;
  if (!comm.root()) return json_string(t);
  const int R = comm.size();
  fmt::print("{}: {} ranks ({}), {} x {} x {} cells, {} grains ({}), {} steps of {} DEM steps\n", scene.name, R,
             comm.describe(), scene.lattice.nx, scene.lattice.ny, scene.lattice.nz, sim.grains() ? sim.grains()->size() : 0,
             dd ? fmt::format("owned by slab, {:.0f}..{:.0f} a rank", owned_min, owned_max) : "on every rank", steps,
             scene.particles.present ? scene.particles.dem.substeps : 0);
  fmt::print("{:>8} {:>11} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9} {:>11}\n", "ms/step", "fluid halo", "ghosts",
             "migration", "force ret.", "of which", "grain KB", "ghosts", "migrations");
  fmt::print("{:>8} {:>11} {:>10} {:>10} {:>10} {:>10} {:>10} {:>9} {:>11}\n", "", "ms/step", "ms/step", "ms/step",
             "ms/step", "messages", "sent/step", "a rank", "/step");
  fmt::print("{:>8.2f} {:>11.3f} {:>10.3f} {:>10.3f} {:>10.3f} {:>10.3f} {:>10.1f} {:>9.1f} {:>11.2f}\n", 1e3 * wall / S,
             1e3 * fluid_halo, 1e3 * ghost, 1e3 * migrate, 1e3 * partials, 1e3 * waiting,
             (ghost_b + migrate_b + partials_b) / 1e3, ghosts, migrated);
  t.insert("case", "mpi-grains");
  t.insert("scene", scene.name);
  t.insert("backend", to_string(o.backend));
  t.insert("precision", to_string(o.precision));
  t.insert("ranks", R);
  t.insert("grains", double(sim.grains() ? sim.grains()->size() : 0));
  t.insert("distributed", dd != nullptr);
  t.insert("steps", steps);
  t.insert("wall_seconds", wall);
  t.insert("seconds_per_step", wall / S);
  t.insert("fluid_halo_seconds_per_step_max", fluid_halo);
  t.insert("ghost_seconds_per_step_max", ghost);
  t.insert("migration_seconds_per_step_max", migrate);
  t.insert("force_return_seconds_per_step_max", partials);
  t.insert("grain_exchange_messages_seconds_per_step_max", waiting);
  t.insert("ghost_bytes_per_step_max", ghost_b);
  t.insert("migration_bytes_per_step_max", migrate_b);
  t.insert("force_return_bytes_per_step_max", partials_b);
  t.insert("ghosts_per_rank_mean", ghosts);
  t.insert("migrations_per_step", migrated);
  return json_string(t);
}

}  // namespace

std::string bench_mpi(const MpiBenchOptions& o, const Communicator& comm) {
  require_backend(o.backend);
  if (!o.scene.empty()) return bench_grains(o, comm);
  const int n = o.size > 0 ? o.size : (o.backend == Backend::Cuda ? 256 : 48);
  const std::string device = device_name(o.backend);
  const int R = comm.size();
  std::vector<MpiRun> runs;
  runs.push_back(run_box(o, comm, "weak", {{n * R, n, n}}));
  runs.push_back(run_box(o, comm, "strong", {{4 * n, n, n}}));
  toml::table head;
  if (!comm.root()) return json_string(head);
  fmt::print("{} ranks ({}), {} each, {} {}, periodic box in x-slabs, TRT\n", R, comm.describe(), device,
             to_string(o.lattice), to_string(o.precision));
  fmt::print("{:<7} {:>9} {:>9} {:>8} {:>11} {:>8} {:>13} {:>11} {:>8}\n", "mode", "cells", "per rank", "MLUPS",
             "MLUPS/rank", "ms/step", "halo ms/step", "of which", "halo KB");
  fmt::print("{:<7} {:>9} {:>9} {:>8} {:>11} {:>8} {:>13} {:>11} {:>8}\n", "", "", "", "", "", "",
             "(slowest)", "pack+unpack", "sent");
  toml::array out;
  for (const MpiRun& r : runs) {
    const double ms = 1e3 * r.wall / double(r.steps);
    fmt::print("{:<7} {:>9.0f} {:>9.0f} {:>8.2f} {:>11.2f} {:>8.2f} {:>13.3f} {:>11.3f} {:>8.1f}\n", r.mode, r.cells,
               r.cells_per_rank, r.mlups, r.mlups / R, ms, 1e3 * r.halo_max, 1e3 * r.copy_max, r.bytes / 1e3);
    toml::table t;
    t.insert("case", "mpi");
    t.insert("mode", r.mode);
    t.insert("backend", to_string(o.backend));
    t.insert("device", device);
    t.insert("precision", to_string(o.precision));
    t.insert("lattice", to_string(o.lattice));
    t.insert("ranks", R);
    t.insert("cells", r.cells);
    t.insert("cells_per_rank", r.cells_per_rank);
    t.insert("particles", 0);
    t.insert("steps", r.steps);
    t.insert("wall_seconds", r.wall);
    t.insert("mlups", r.mlups);
    t.insert("mlups_per_rank", r.mlups / R);
    t.insert("halo_seconds_per_step_max", r.halo_max);
    t.insert("halo_seconds_per_step_mean", r.halo_mean);
    t.insert("halo_copy_seconds_per_step_max", r.copy_max);
    t.insert("halo_fraction", r.halo_max * double(r.steps) / r.wall);
    t.insert("halo_bytes_per_step_per_rank", r.bytes);
    t.insert("decomposition", "x-slabs");
    if (head.empty()) head = t;
    out.push_back(t);
  }
  head.insert("runs", out);
  return json_string(head);
}

}  // namespace caisson
