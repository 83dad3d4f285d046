#include "sim/simulation.hpp"
#include <cmath>
#include <limits>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// 17 significant digits: a double read back is the same double, so replay compares bit for bit.
std::string csv_num(double v) { return std::isfinite(v) ? fmt::format("{:.17g}", v) : "nan"; }
}  // namespace

std::string monitor_header() {
  return "step,time_s,dP_Pa,embedment_m,mean_contact_force_N,mean_particle_speed_m_s,mean_hydro_force_N,"
         "max_displacement_m,piping,mass_kg,kinetic_energy_J,max_velocity_m_s";
}
std::string monitor_csv(const MonitorRow& r) {
  return fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}", r.step, csv_num(r.time_s), csv_num(r.dP_Pa),
                     csv_num(r.embedment_m), csv_num(r.mean_contact_force_N), csv_num(r.mean_particle_speed_m_s),
                     csv_num(r.mean_hydro_force_N), csv_num(r.max_displacement_m), r.piping, csv_num(r.mass_kg),
                     csv_num(r.kinetic_energy_J), csv_num(r.max_velocity_m_s));
}

Simulation::Simulation(const Scene& scene, Backend backend, Precision precision)
    : scene_(scene), output_every_(scene.output_every) {
  fluid_ = FluidSolver::create(make_fluid_setup(scene_), backend, precision);
  update_suction();
}

void Simulation::update_suction() {
  if (!scene_.suction.enabled) return;
  const SuctionSpec& u = scene_.suction;
  const double ramp = u.ramp_s > 0 ? std::min(1.0, time_s() / u.ramp_s) : 1.0;
  suction_now_ = u.velocity_m_s * ramp;
  const double lat = suction_now_ / scene_.lattice.velocity_scale();
  for (size_t k = 0; k < scene_.boundaries.size(); ++k) {
    const BoundarySpec& b = scene_.boundaries[k];
    if (!b.suction) continue;
    const int face = static_cast<int>(b.face), axis = face / 2;
    const double sign = (face & 1) ? 1.0 : -1.0;  // outward normal
    BoundarySlot slot = fluid_->boundary(int(k) + 1);
    slot.ux = slot.uy = slot.uz = 0.0f;
    (axis == 0 ? slot.ux : axis == 1 ? slot.uy : slot.uz) = float(sign * lat);
    fluid_->set_boundary(int(k) + 1, slot);
  }
}

void Simulation::apply_setting(const std::string& key, double value) {
  if (key == "output.every_steps") {
    if (value < 1) throw InputError(fmt::format("{}: must be at least 1 (got {})", key, value));
    output_every_ = (long long)value;
  } else if (key.rfind("fluid.body_acceleration_m_s2.", 0) == 0 && key.size() == 30) {
    int axis = key.back() - 'x';
    if (axis < 0 || axis > 2) throw InputError(fmt::format("{}: unknown axis", key));
    Vec3 a = scene_.fluid.body_acceleration_m_s2;
    a[axis] = value;
    scene_.fluid.body_acceleration_m_s2 = a;
    const LatticeScene& L = scene_.lattice;
    fluid_->set_body_force((L.dt_s * L.dt_s / L.dx_m) * a);
  } else if (key == "suction.velocity_m_s" || key == "suction.flow_rate_l_min") {
    if (!scene_.suction.enabled) throw InputError(fmt::format("{}: the scene has no [suction] section", key));
    double u = key == "suction.velocity_m_s" ? value : scene_.suction.velocity_from_flow_rate(value);
    if (std::abs(u / scene_.lattice.velocity_scale()) * std::sqrt(3.0) > 0.1)
      throw InputError(fmt::format("{}: {} gives Mach above 0.1 at this resolution", key, value));
    scene_.suction.velocity_m_s = u;
    update_suction();
  } else {
    throw InputError(fmt::format("{}: not a steerable setting (known: output.every_steps, suction.velocity_m_s, "
                                 "suction.flow_rate_l_min, fluid.body_acceleration_m_s2.x|y|z)", key));
  }
  applied_.push_back({step_count(), key, value});
}

void Simulation::step() {
  for (auto& [k, v] : control_.take_pending()) apply_setting(k, v);
  if (scene_.suction.enabled && scene_.suction.ramp_s > 0 && time_s() <= scene_.suction.ramp_s) update_suction();
  fluid_->step();
  const long long s = step_count();
  if (scene_.watchdog.enabled && s % scene_.watchdog.every_steps == 0) check_stability();
  for (auto& o : observers_)
    if (s % (o.every > 0 ? o.every : output_every_) == 0) o.f(StepView{*this, s, time_s()});
}

void Simulation::check_stability() {
  const WatchdogSpec& w = scene_.watchdog;
  const WatchStats st = fluid_->watch();
  const BlockGeometry& g = fluid_->geometry();
  const LatticeScene& L = scene_.lattice;
  auto describe = [&](index_t cell, const std::string& what) {
    Alarm a;
    a.step = step_count();
    g.coords(cell, a.x, a.y, a.z);
    a.what = fmt::format("step {}: cell ({}, {}, {}) at ({:.4g}, {:.4g}, {:.4g}) m: {}", a.step, a.x, a.y, a.z,
                         (a.x + 0.5) * L.dx_m, (a.y + 0.5) * L.dx_m, (a.z + 0.5) * L.dx_m, what);
    alarm_ = a;
    throw InstabilityError("numerical instability: " + a.what);
  };
  if (st.nonfinite > 0)
    describe(st.first_nonfinite, fmt::format("density or velocity is not finite ({} cells)", st.nonfinite));
  const double mach = st.max_speed * std::sqrt(3.0);
  if (mach > w.max_mach)
    describe(st.max_speed_cell, fmt::format("Mach {:.4g} above {:.4g} (speed {:.4g} m/s)", mach, w.max_mach,
                                            st.max_speed * L.velocity_scale()));
  if (st.rho_min < w.density_min)
    describe(st.rho_min_cell, fmt::format("density {:.6g} below {:.6g}", st.rho_min, w.density_min));
  if (st.rho_max > w.density_max)
    describe(st.rho_max_cell, fmt::format("density {:.6g} above {:.6g}", st.rho_max, w.density_max));
}

void Simulation::run(long long steps) {
  for (long long k = 0; k < steps; ++k) step();
}

void Simulation::add_observer(long long every, Observer f) { observers_.push_back({every, std::move(f)}); }

SimState Simulation::export_state() const {
  SimState s;
  s.time_step = fluid_->time_step();
  s.populations = fluid_->populations();
  s.suction_target_m_s = scene_.suction.velocity_m_s;
  s.suction_now_m_s = suction_now_;
  s.body_acceleration_m_s2 = scene_.fluid.body_acceleration_m_s2;
  s.output_every = output_every_;
  for (int k = 0; k < BoundaryTable::kSlots; ++k) s.slots.push_back(fluid_->boundary(k));
  s.applied = applied_;
  return s;
}

void Simulation::import_state(const SimState& s) {
  const size_t n = fluid_->populations().size();
  if (s.populations.size() != n)
    throw InputError(fmt::format("checkpoint: {} populations, this scene needs {}", s.populations.size(), n));
  if (s.slots.size() != size_t(BoundaryTable::kSlots))
    throw InputError(fmt::format("checkpoint: {} boundary slots, expected {}", s.slots.size(), BoundaryTable::kSlots));
  if (s.output_every < 1 || s.time_step < 0) throw InputError("checkpoint: bad output cadence or time step");
  fluid_->set_populations(s.populations, s.time_step);
  scene_.suction.velocity_m_s = s.suction_target_m_s;
  suction_now_ = s.suction_now_m_s;
  output_every_ = s.output_every;
  for (int k = 0; k < BoundaryTable::kSlots; ++k) fluid_->set_boundary(k, s.slots[k]);
  applied_ = s.applied;
  // The body force as apply_setting() left it (the constructor's value when it was never steered).
  scene_.fluid.body_acceleration_m_s2 = s.body_acceleration_m_s2;
  for (const AppliedChange& c : applied_)
    if (c.key.rfind("fluid.body_acceleration_m_s2.", 0) == 0) {
      const LatticeScene& L = scene_.lattice;
      fluid_->set_body_force((L.dt_s * L.dt_s / L.dx_m) * scene_.fluid.body_acceleration_m_s2);
      break;
    }
}

MonitorRow Simulation::monitors() const {
  MonitorRow r{};
  r.step = step_count();
  r.time_s = time_s();
  r.dP_Pa = r.embedment_m = r.mean_contact_force_N = r.mean_particle_speed_m_s = r.mean_hydro_force_N =
      r.max_displacement_m = kNaN;
  const LatticeScene& L = scene_.lattice;
  FluidSums s = fluid_->sums();
  const double cell_mass = L.rho_kg_m3 * L.dx_m * L.dx_m * L.dx_m;
  r.mass_kg = s.mass * cell_mass;
  r.kinetic_energy_J = s.kinetic * cell_mass * L.velocity_scale() * L.velocity_scale();
  r.max_velocity_m_s = s.max_speed * L.velocity_scale();
  return r;
}

}  // namespace caisson
