#pragma once
// One simulation: the scene's solvers, assembled; its step reads like the algorithm.
// Front-ends watch it through observers (called every k steps with a read-only view) and steer it
// through the control block (applied at step boundaries).
#include <functional>
#include <memory>
#include <string>
#include <vector>
#include "backend/backend.hpp"
#include "core/scene.hpp"
#include "coupling/coupled.hpp"
#include "fluid/fluid_solver.hpp"
#include "grains/dem_system.hpp"
#include "sim/control.hpp"
#include "sim/piping.hpp"

namespace caisson {

class Simulation;

struct StepView {  // read-only view handed to observers
  const Simulation& sim;
  long long step;
  double time_s;
};

struct MonitorRow {  // one row of monitors.csv, SI units (NaN where the scene has no such quantity)
  long long step = 0;
  double time_s = 0;
  double dP_Pa, embedment_m, mean_contact_force_N, mean_particle_speed_m_s, mean_hydro_force_N, max_displacement_m;
  int piping = 0;
  double mass_kg = 0, kinetic_energy_J = 0, max_velocity_m_s = 0;
  double inflow_m3_s, outflow_m3_s;  // through the pressure face left of the wall and the suction face right of it
  double wall_velocity_m_s, wall_fluid_force_N, wall_grain_force_N;  // vertical, up positive
};
std::string monitor_header();
std::string monitor_csv(const MonitorRow& r);

// The full state of a Simulation, for checkpoints (io/checkpoint.hpp): importing it into a Simulation built
// from the same scene, backend and precision continues the run bit for bit.
struct SimState {
  long long time_step = 0;
  std::vector<double> populations;  // FluidSolver::populations() (AA layout of the current parity)
  double suction_target_m_s = 0, suction_now_m_s = 0;
  Vec3 body_acceleration_m_s2;
  long long output_every = 0;
  std::vector<BoundarySlot> slots;  // every boundary slot of the fluid solver
  std::vector<AppliedChange> applied;
  // Grains, the wall and the coupling: present when the simulation has a DEM (scenes with [particles] or a free
  // wall); the piping detector's state and the wall's load (wall.force_N, steerable) always.
  bool has_grains = false;
  DemState dem;
  CoupledSystem::State coupling;
  MappingState mapping;  // the fluid's incremental mapping (a remap distance); empty without one
  PipingDetector::State piping;
  double wall_force_N = 0;
};

class Simulation {
 public:
  // Distributed over the ranks of comm: each holds one x-slab of the grid (domain/decomposition.hpp) and, on the
  // CPU backend, the grains whose centre lies in it (grains/dem_distributed.hpp; on CUDA all of the grains); every
  // method below is then collective (all ranks call it, all get the same answer).
  Simulation(const Scene& scene, Backend backend, Precision precision,
             const Communicator& comm = serial_communicator());

  // One time step: apply pending control changes, advance the fluid, call due observers.
  void step();
  void run(long long steps);
  long long step_count() const { return fluid_->time_step(); }
  double time_s() const { return double(step_count()) * scene_.lattice.dt_s; }

  using Observer = std::function<void(const StepView&)>;
  void add_observer(long long every, Observer f);
  ControlBlock& control() { return control_; }
  const std::vector<AppliedChange>& applied_changes() const { return applied_; }

  MonitorRow monitors() const;  // the row of now; piping is the detector's latched state

  // The bucket application (scenes with [particles] and/or [wall]). Grains: the DEM in SI units, coupled to the
  // fluid; null without [particles] (and without a free wall, which lives in the DEM as a box).
  const DemSystem* grains() const { return dem_.get(); }
  DemSystem* grains() { return dem_.get(); }  // e.g. to set a grain's state (every rank the same; collective)
  const CoupledSystem* coupling() const { return coupled_.get(); }
  CoupledSystem* coupling() { return coupled_.get(); }  // benchmarks: profiling of the step's parts
  bool has_particles() const { return dem_ && dem_->size() > 0; }
  struct WallNow {
    Vec3 lo, hi;                 // m
    double velocity_m_s = 0;     // vertical
    double fluid_force_N = 0;    // vertical force of the fluid on the wall, less that of the fluid at rest
    double grain_force_N = 0;    // vertical force of the grains on the wall
  };
  WallNow wall() const;          // the [wall] now (its start position when the scene has none)
  double bed_surface_m() const { return bed_surface_m_; }  // of the bed at the start (NaN without grains)
  // Per-particle state (SI): id, centre, radius, accumulated displacement, speed, coordination number and the sum
  // of contact-force magnitudes; CSV with a header row. Collective (distributed grains are gathered).
  std::string particles_csv() const;
  // Piping (sim/piping.hpp): fed at every output step with the monitors' dP and the grains.
  const PipingDetector& piping() const { return piping_; }
  const Scene& scene() const { return scene_; }
  const FluidSolver& fluid() const { return *fluid_; }
  FluidSolver& fluid() { return *fluid_; }
  long long output_every() const { return output_every_; }
  const Communicator& communicator() const { return *comm_; }

  // Applies one setting now (used at step boundaries); throws InputError for unknown keys.
  void apply_setting(const std::string& key, double value);
  // Instability watchdog (scene [watchdog]): checked every k steps inside step(); when it fires, step()
  // throws InstabilityError (exit 3) with the step, the cell or grain and the value, and alarm() keeps the details.
  // The grains are checked first (their state drives the fluid's through the coupling): a position, velocity or
  // angular velocity that is not finite, a centre outside the domain along a non-periodic axis, an overlap above
  // watchdog.max_overlap_fraction of the smaller diameter of the pair (the grain's own against a wall).
  struct Alarm {
    long long step = -1;
    int x = 0, y = 0, z = 0;     // grid coordinates of the cell (of the grain's centre, clamped to the grid)
    int grain = -1;              // the grain, when a grain check fired
    std::string what;            // one line
  };
  const Alarm& alarm() const { return alarm_; }
  void check_stability();

  // The suction velocity in force now (after the ramp) and its target, m/s.
  double suction_velocity() const { return suction_now_; }
  double suction_target() const { return scene_.suction.velocity_m_s; }

  // Checkpoint/restart: the whole state; import throws InputError when it does not fit this simulation.
  SimState export_state() const;
  void import_state(const SimState& s);

 private:
  Scene scene_;
  const Communicator* comm_;
  std::unique_ptr<FluidSolver> fluid_;
  ControlBlock control_;
  std::vector<AppliedChange> applied_;
  struct Obs { long long every; Observer f; };
  std::vector<Obs> observers_;
  long long output_every_;
  double suction_now_ = 0.0;
  Alarm alarm_;
  std::unique_ptr<DemSystem> dem_;
  std::unique_ptr<CoupledSystem> coupled_;
  int wall_box_ = -1;            // index of the wall among the DEM boxes
  double bed_surface_m_;
  PipingDetector piping_;
  void update_piping(double dP_Pa);
  void check_grains();
  double differential_pressure() const;  // dP of the probes next to the wall, Pa (two small reductions)
  CellBox probe_left_, probe_right_, inflow_layer_, outflow_layer_;  // grid coordinates
  FluidSums sums_over_ranks(const CellBox& grid_box) const;  // of the cells of a box of the grid, on every rank
  bool has_monitor(const char* m) const;
  void setup_grains(Backend backend);
  void setup_probes();
  void update_suction();
};

}  // namespace caisson
