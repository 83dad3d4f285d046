#pragma once
#include <string>
#include <vector>
#include "backend/backend.hpp"
#include "core/scene.hpp"
#include "parallel/communicator.hpp"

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

struct StabilityBenchOptions {
  Backend backend = Backend::Cpu;
  Precision precision = Precision::Double;
  LatticeKind lattice = LatticeKind::D3Q27;
  CollisionKind collision = CollisionKind::TRT;
  int size = 0;                      // cells per edge of the cube (0: 16 on the CPU, 48 on the GPU)
  std::vector<double> taus, lids;    // empty: the default map
  bool les_both = true;              // each point without and with LES
  double passages = 3.0;             // lid passages (N / u steps) per run
  std::string csv, plot;             // outputs (the plot reads the CSV)
};
// Stable or not over tau, lid velocity and LES (bench/stability_bench.cpp); JSON text, a table on stdout.
std::string bench_stability(const StabilityBenchOptions& o);
// One point of the map: the lid-driven cube of n^3 cells for `steps` steps.
struct StabilityOutcome {
  bool stable = true;
  long long failed_step = -1;  // the check (every 50 steps) that found it
  std::string reason;
  double max_speed = 0, rho_min = 1, rho_max = 1;
};

struct AccuracyBenchOptions {
  Backend backend = Backend::Cpu;
  std::vector<std::string> cases;         // stokes-array, settling-sphere (empty: both)
  std::vector<double> resolutions;        // particle diameters in cells (empty: 8 12 16 [24 on the GPU])
  std::vector<Precision> precisions;      // empty: double, float, half
  std::vector<LatticeKind> lattices;      // empty: D3Q27, D3Q19
  std::vector<CollisionKind> collisions;  // empty: TRT, SRT
  double target_error = 0.05;             // the recommendation: the fastest run within this relative error
  double settling_time_s = 1.5;           // simulated time of the settling sphere
  std::string csv, plot;
};
// Time to solution against error (bench/accuracy_bench.cpp); JSON text, a table on stdout.
std::string bench_accuracy(const AccuracyBenchOptions& o);

// Renders a benchmark's CSV into a PNG with a project plot script (env_var overrides default_path) through Debian's
// /usr/bin/python3; a warning, no error, when it cannot (the CSV stays).
void run_plot_script(const char* env_var, const std::string& default_path, const std::string& csv,
                     const std::string& png, const std::string& title);

struct MpiBenchOptions {
  Backend backend = Backend::Cpu;
  Precision precision = Precision::Double;
  LatticeKind lattice = LatticeKind::D3Q27;
  int size = 0;         // n: weak scaling n^3 cells per rank, strong scaling 4n x n x n (0: 48 on the CPU)
  long long steps = 0;  // 0: about two seconds each (with a scene: 40 steps)
  // A coupled scene with grains instead of the periodic box: the whole step, the fluid's halo, and the grains' ghost
  // exchange, migration and return of the partial force sums per step (the CPU backend distributes the grains).
  std::string scene;
  std::vector<std::string> sets;
};
// Weak and strong scaling of the fluid over the ranks of comm, and the halo's cost per step (bench/mpi_bench.cpp);
// or, with a scene, the coupled step and the grains' exchanges; collective; JSON text and a table on rank 0.
std::string bench_mpi(const MpiBenchOptions& o, const Communicator& comm);

StabilityOutcome stability_run(const StabilityBenchOptions& o, int n, double tau, double lid, bool les, long long steps);

}  // namespace caisson
