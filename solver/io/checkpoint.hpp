#pragma once
// Checkpoint and restart (HDF5): the whole state of a Simulation plus the run's outputs so far, so that a
// restarted run continues bit for bit as if never stopped (same backend and build).
// Written to a temporary file in the same folder, fsync'ed, then renamed: a crash while writing leaves the
// previous checkpoint intact. Without HDF5 (CAISSON_HAVE_HDF5 undefined) every call throws CapabilityError.
#include <string>
#include "core/scene.hpp"
#include "sim/simulation.hpp"

namespace caisson {

// 1: the fluid only. 2: also the grains (DemState), the coupling's held forces, the wall and the piping detector.
constexpr int kCheckpointVersion = 2;

struct Checkpoint {
  int version = kCheckpointVersion;
  std::string scene_name, lattice, precision, backend;
  int nx = 0, ny = 0, nz = 0;        // the whole grid
  int ranks = 1, rank = 0;           // distributed: this file holds rank `rank` of `ranks` (its block's fluid)
  SimState state;
  std::string monitors_csv;  // monitors.csv as written up to the checkpoint
  std::string steering_csv;  // steering.csv as written up to the checkpoint
};

bool checkpoint_available();  // built with HDF5

// The file of rank r of a distributed checkpoint: rank 0's is `path` itself (the whole run's file with one rank, and
// the one holding the run's monitors and steering log), rank r's is path with ".h5" replaced by ".rank<r>.h5".
std::string checkpoint_rank_path(const std::string& path, int rank);

// Fills the header fields from the simulation (scene name, lattice, precision, backend, size, state).
Checkpoint make_checkpoint(const Simulation& sim);
void write_checkpoint(const std::string& path, const Checkpoint& c);
// Reads and checks version, cell count, lattice and precision against the scene; InputError naming the file
// and the mismatch (or the damage: truncated, missing dataset).
Checkpoint read_checkpoint(const std::string& path, const Scene& scene, Precision precision);
Checkpoint read_checkpoint(const std::string& path);  // no checks against a scene

// Test hook (or CAISSON_CHECKPOINT_FAULT=throw|abort): after half the populations are written, throw
// (before the rename) or abort the process.
enum class CheckpointFault { None, Throw, Abort };
void set_checkpoint_fault(CheckpointFault f);

}  // namespace caisson
