#pragma once
// The time loop of a coupled step (MODEL.md, coupling): map the particles (and boxes) onto the cells, run the
// coupled collide-and-stream with its boundaries, reduce the hydrodynamic force and torque per solid, then the
// DEM sub-steps with that force held. The fluid runs in lattice units; the DEM in its own units, related by
// three scales (length, time and mass of one lattice unit in DEM units).
#include <vector>
#include "fluid/fluid_solver.hpp"
#include "grains/dem_system.hpp"

namespace caisson {

struct CouplingScales {
  double length = 1, time = 1, mass = 1;  // one lattice unit in DEM units (dx, dt, rho_f dx^3)
  double velocity() const { return length / time; }
  double force() const { return mass * length / (time * time); }
  double torque() const { return force() * length; }
};

class CoupledSystem {
 public:
  // substeps: DEM steps per fluid step (dem.config().dt * substeps must equal one fluid step).
  // coupled_boxes: which DEM boxes take part in the coupling (the bucket wall), in order. A coupled box free
  // along z feels the fluid: its applied force becomes the one it had here plus the fluid's vertical force.
  // Distributed (fluid.communicator() of several ranks): every rank holds all grains and runs the same DEM; each
  // maps them onto its own cells, and the per-solid force and torque partial sums are added over the ranks
  // before the DEM step, so every rank integrates the same forces.
  CoupledSystem(FluidSolver& fluid, DemSystem& dem, const CouplingScales& scales, int substeps,
                std::vector<int> coupled_boxes = {});

  void step();                       // one fluid step and its DEM sub-steps
  // Frozen: the solids stay where they are (mapped once), the DEM does not run; forces are still summed.
  void set_frozen(bool f) { frozen_ = f; }
  void run(long long steps) { for (long long k = 0; k < steps; ++k) step(); }
  // The external (non-fluid) vertical force on coupled box k (DEM units), e.g. steered by the interface.
  void set_box_external_force_z(int k, double f) { box_applied_z_.at(size_t(k)) = f; }

  // Hydrodynamic force and torque of the last step, DEM units: one per particle, then one per coupled box.
  const std::vector<Vec3>& hydro_force() const { return force_; }
  const std::vector<Vec3>& hydro_torque() const { return torque_; }
  Vec3 box_hydro_force(int k) const { return force_[dem_.size() + size_t(k)]; }
  // Solids as the fluid sees them (lattice units) for the current DEM state.
  SolidSet solids() const;

  // Checkpoint/restart: what a step carries to the next besides the fluid and the DEM (whose states are their
  // own): the hydrodynamic force and torque of the last step (the monitors' wall force reads them) and the external
  // force on each coupled box. The solids are mapped afresh at the start of every step from the DEM state, so no
  // mapping is kept; a frozen system maps once more after an import (from the same, unmoved solids).
  struct State {
    std::vector<Vec3> force, torque;
    std::vector<double> box_applied_z;
  };
  State export_state() const { return State{force_, torque_, box_applied_z_}; }
  void import_state(const State& s);  // InputError when the sizes do not fit

  FluidSolver& fluid() { return fluid_; }
  DemSystem& dem() { return dem_; }
  const CouplingScales& scales() const { return sc_; }

 private:
  FluidSolver& fluid_;
  DemSystem& dem_;
  CouplingScales sc_;
  int substeps_;
  bool frozen_ = false, mapped_ = false;
  std::vector<int> boxes_;
  std::vector<double> box_applied_z_;  // the external force on each coupled box that is free along z
  std::vector<Vec3> force_, torque_;
};

}  // namespace caisson
