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
#include "fluid/fluid_solver.hpp"
#include "sim/control.hpp"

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
};

class Simulation {
 public:
  Simulation(const Scene& scene, Backend backend, Precision precision);

  // One time step: apply pending control changes, advance the fluid, call due observers.
  void step();
  void run(long long steps);
  long long step_count() const { return fluid_->time_step(); }
  double time_s() const { return double(step_count()) * scene_.lattice.dt_s; }

  using Observer = std::function<void(const StepView&)>;
  void add_observer(long long every, Observer f);
  ControlBlock& control() { return control_; }
  const std::vector<AppliedChange>& applied_changes() const { return applied_; }

  MonitorRow monitors() const;
  const Scene& scene() const { return scene_; }
  const FluidSolver& fluid() const { return *fluid_; }
  FluidSolver& fluid() { return *fluid_; }
  long long output_every() const { return output_every_; }

  // Applies one setting now (used at step boundaries); throws InputError for unknown keys.
  void apply_setting(const std::string& key, double value);
  // Instability watchdog (scene [watchdog]): checked every k steps inside step(); when it fires, step()
  // throws InstabilityError (exit 3) with the step, the cell and the value, and alarm() keeps the details.
  struct Alarm {
    long long step = -1;
    int x = 0, y = 0, z = 0;     // block coordinates of the cell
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
  std::unique_ptr<FluidSolver> fluid_;
  ControlBlock control_;
  std::vector<AppliedChange> applied_;
  struct Obs { long long every; Observer f; };
  std::vector<Obs> observers_;
  long long output_every_;
  double suction_now_ = 0.0;
  Alarm alarm_;
  void update_suction();
};

}  // namespace caisson
