#pragma once
// The time loop of a coupled step (MODEL.md, coupling): map the particles (and boxes) onto the cells, run the
// coupled collide-and-stream with its boundaries, reduce the hydrodynamic force and torque per solid, then the
// DEM sub-steps with that force held. The fluid runs in lattice units; the DEM in its own units, related by
// three scales (length, time and mass of one lattice unit in DEM units).
#include <vector>
#include "fluid/fluid_solver.hpp"
#include "grains/dem_system.hpp"

namespace caisson {

class DistributedDem;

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
  // Distributed (fluid.communicator() of several ranks), with a DistributedDem (the CPU backend): each rank maps
  // the grains it owns and its ghosts (those within the halo of its slab) onto its own cells; the partial force and
  // torque sums of a grain go to its owner, who adds those of every rank that mapped it (in rank order) before the
  // DEM step. With another DemSystem (the CUDA backend) every rank holds all grains and runs the same DEM; each
  // maps them onto its own cells, and the per-solid partial sums are added over all ranks (all-reduced). The boxes'
  // sums are all-reduced in both cases.
  CoupledSystem(FluidSolver& fluid, DemSystem& dem, const CouplingScales& scales, int substeps,
                std::vector<int> coupled_boxes = {});

  void step();                       // one fluid step and its DEM sub-steps
  // Frozen: the solids stay where they are (mapped once), the DEM does not run; forces are still summed.
  void set_frozen(bool f) { frozen_ = f; }
  void run(long long steps) { for (long long k = 0; k < steps; ++k) step(); }
  // The external (non-fluid) vertical force on coupled box k (DEM units), e.g. steered by the interface.
  void set_box_external_force_z(int k, double f) { box_applied_z_.at(size_t(k)) = f; }

  // Hydrodynamic force and torque of the last step, DEM units: one per particle, then one per coupled box. When the
  // fluid and the DEM share a backend the sums go from one to the other on it, and these host copies are made
  // when asked for (at the monitors' cadence), not every step.
  // Distributed grains: gathered from their owners when asked (collective).
  const std::vector<Vec3>& hydro_force() const { refresh(); return force_; }
  const std::vector<Vec3>& hydro_torque() const { refresh(); return torque_; }
  Vec3 box_hydro_force(int k) const { refresh_boxes(); return force_[dem_.size() + size_t(k)]; }
  // Solids as the fluid sees them (lattice units) for the current DEM state: a host copy (distributed grains: this
  // rank's owned and ghost grains, in global id order).
  SolidSet solids() const;
  // The same as arrays on the backend (no copy), for a fluid on the DEM's backend.
  SolidSource solid_source() const;
  // Whether the step passes the grains and their forces on the backend (fluid and DEM on the same one).
  bool on_backend() const { return direct_; }

  // Optional timing of the parts of a step (each part ends with a synchronisation, so a profiled step is slower):
  // mapping the solids, the fluid step with the coupled collision and force sums, the forces handed to the DEM, the
  // DEM sub-steps. Seconds summed over the profiled steps.
  struct Profile {
    double map = 0, fluid = 0, forces = 0, dem = 0;
    long long steps = 0;
  };
  void set_profiling(bool on) { profiling_ = on; }
  const Profile& profile() const { return profile_; }
  void reset_profile() { profile_ = Profile{}; }

  // Checkpoint/restart: what a step carries to the next besides the fluid and the DEM (whose states are their
  // own): the hydrodynamic force and torque of the last step (the monitors' wall force reads them) and the external
  // force on each coupled box. The solids are mapped afresh at the start of every step from the DEM state, so no
  // mapping is kept; a frozen system maps once more after an import (from the same, unmoved solids). Distributed
  // grains (a DistributedDem): force and torque hold the coupled boxes' only (the grains' are in their owners' DEM
  // state), the same on every rank.
  struct State {
    std::vector<Vec3> force, torque;
    std::vector<double> box_applied_z;
  };
  State export_state() const;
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
  mutable std::vector<Vec3> force_, torque_;
  mutable bool stale_ = false;  // force_ and torque_ lag the backend's sums (direct_)
  bool direct_ = false;
  DistributedDem* dist_ = nullptr;   // the grains distributed by slab (null: every rank holds them all)
  std::vector<int> local_ids_;       // distributed: the global ids of the spheres mapped here, in mapping order
  mutable bool spheres_stale_ = false;  // distributed: force_ and torque_ of the spheres lag their owners'
  bool profiling_ = false;
  Profile profile_;
  // Inline (virtual calls only): the Catalyst adaptor, a library without the solver's symbols, reads hydro_force().
  void refresh_boxes() const {
    if (!stale_) return;
    keep(fluid_.solid_forces(), 0);
    stale_ = false;
  }
  void refresh() const {
    refresh_boxes();
    if (!spheres_stale_) return;
    const DemState s = dem_.export_state();  // distributed: gathered in global id order (collective)
    for (size_t k = 0; k < s.hydro_force.size() && k < force_.size(); ++k)
      force_[k] = s.hydro_force[k], torque_[k] = s.hydro_torque[k];
    spheres_stale_ = false;
  }
  // The fluid's sums (lattice units) of solids first, first + 1, ... into force_ and torque_ (DEM units).
  void keep(const SolidForces& f, size_t first) const {
    const double F = sc_.force(), T = sc_.torque();
    for (size_t k = 0; k < f.force.size() && first + k < force_.size(); ++k) {
      force_[first + k] = F * f.force[k];
      torque_[first + k] = T * f.torque[k];
    }
  }
  bool any_free_box() const;
};

}  // namespace caisson
