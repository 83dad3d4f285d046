#pragma once
// Host-side description of one block of fluid, built from a scene: cell flags from the scene geometry
// (domain faces, patches of faces, obstacle boxes), the boundary slots, and the halo copy lists.
#include <string>
#include <vector>
#include "core/scene.hpp"
#include "domain/block.hpp"
#include "coupling/psm.hpp"
#include "fluid/kernels.hpp"

namespace caisson {

struct FluidSetup {
  LatticeKind lattice = LatticeKind::D3Q27;
  CollisionKind collision = CollisionKind::TRT;
  double tau = 1.0, magic = 3.0 / 16.0;
  bool les = false;
  double smagorinsky_constant = 0.1;
  Vec3 body_force;
  // Coupling (coupling/psm.hpp): weighting of the covered fraction, solid collision operator, and the mapping
  // of spheres onto cells (0: linear approximation; s > 0: s^3 sub-samples per cell, the reference).
  PsmWeighting psm_weighting = CouplingSpec{}.weighting;          // defaults: the scene's (core/scene.hpp),
  SolidOperator solid_operator = CouplingSpec{}.solid_operator;   // chosen by measurement (docs/VALIDATION.md)
  int overlap_samples = 0;
  double initial_density = 1.0;
  Vec3 initial_velocity;
  BlockGeometry geometry;
  std::array<bool, 3> periodic{{false, false, false}};
  std::vector<std::uint8_t> flags;     // cells() entries
  BoundaryTable boundaries;
  std::vector<std::string> slot_names; // what each boundary slot is (for reports)
  std::vector<HaloCopy> fill_ghosts;   // before odd steps
  std::vector<HaloCopy> return_ghosts; // after odd steps
};

// Slot 0: the default no-slip wall (faces not named, edges, corners); slot 1 + k: scene.boundaries[k];
// the last slot: obstacle boxes.
constexpr int kObstacleSlot = BoundaryTable::kSlots - 1;

FluidSetup make_fluid_setup(const Scene& scene);

// Low-level builder for tests and benchmarks: a box of nx*ny*nz cells, periodic where asked,
// no-slip elsewhere; then mark the near-boundary bits and build the halo lists.
FluidSetup make_box_setup(int nx, int ny, int nz, std::array<bool, 3> periodic, LatticeKind lattice);
// Recompute near-boundary bits and halo lists after flags were edited.
void finalize_setup(FluidSetup& s);

}  // namespace caisson
