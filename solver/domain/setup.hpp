#pragma once
// Host-side description of one block of fluid, built from a scene: cell flags from the scene geometry
// (domain faces, patches of faces, obstacle boxes), the boundary slots, and the halo copy lists.
#include <string>
#include <vector>
#include "core/scene.hpp"
#include "domain/block.hpp"
#include "domain/decomposition.hpp"
#include "coupling/psm.hpp"
#include "fluid/kernels.hpp"

namespace caisson {

// The halo messages exchanged with one other rank: the cells (this block's indices) and the populations of each,
// in the order both ranks agree on (the ghost-holder's halo order).
struct PeerHalo {
  int peer = 0;
  std::vector<HaloLink> links;
  size_t values(int q) const;  // populations in the message
};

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
  double remap_distance = 0;            // lattice units: 0 maps every sphere every step (psm.hpp, MovedFilter)
  double initial_density = 1.0;
  Vec3 initial_velocity;
  BlockGeometry geometry;               // this block (ox, oy, oz: its place in the global grid)
  Decomposition decomposition;          // the global grid and its blocks (one block: the whole grid)
  std::array<bool, 3> periodic{{false, false, false}};
  std::vector<std::uint8_t> flags;     // cells() entries
  BoundaryTable boundaries;
  std::vector<std::string> slot_names; // what each boundary slot is (for reports)
  std::vector<HaloCopy> fill_ghosts;   // before odd steps
  std::vector<HaloCopy> return_ghosts; // after odd steps
  // The same two exchanges with the blocks of other ranks (empty for one block): after an even step every ghost
  // whose image lives on another rank receives it (send_fill / recv_fill), after an odd step what the step wrote
  // into such a ghost goes to the image's rank (send_return / recv_return).
  std::vector<PeerHalo> send_fill, recv_fill, send_return, recv_return;
};

// Slot 0: the default no-slip wall (faces not named, edges, corners); slot 1 + k: scene.boundaries[k];
// the last slot: obstacle boxes.
constexpr int kObstacleSlot = BoundaryTable::kSlots - 1;

FluidSetup make_fluid_setup(const Scene& scene);
// Block d.rank of the scene's grid: cell flags and boundary conditions from the global coordinates of its cells
// (every rank gets its part of each face, patch and obstacle), halo cells towards other blocks as ghosts.
FluidSetup make_fluid_setup(const Scene& scene, const Decomposition& d);

// Low-level builder for tests and benchmarks: a box of nx*ny*nz cells, periodic where asked,
// no-slip elsewhere; then mark the near-boundary bits and build the halo lists.
FluidSetup make_box_setup(int nx, int ny, int nz, std::array<bool, 3> periodic, LatticeKind lattice);
FluidSetup make_box_setup(const Decomposition& d, std::array<bool, 3> periodic, LatticeKind lattice);
// Recompute near-boundary bits and halo lists after flags were edited.
void finalize_setup(FluidSetup& s);

}  // namespace caisson
