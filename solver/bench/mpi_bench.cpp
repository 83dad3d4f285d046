// `caisson bench mpi` (run it under mpirun -np N): the fluid step of a periodic box split in x-slabs over the
// ranks, weak scaling (a cube of n^3 cells per rank) and strong scaling (one box of 4n x n x n cells whatever the
// rank count), with the halo's share: the time each rank spends in the exchange with the other ranks (packing,
// the messages, unpacking, and waiting for the slowest neighbour) and the bytes it sends per step.
#include <algorithm>
#include <chrono>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "bench/bench.hpp"
#include "domain/decomposition.hpp"
#include "domain/setup.hpp"
#include "fluid/fluid_solver.hpp"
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

}  // namespace

std::string bench_mpi(const MpiBenchOptions& o, const Communicator& comm) {
  require_backend(o.backend);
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
