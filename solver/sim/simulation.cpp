#include "sim/simulation.hpp"
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>
#include <limits>
#include <fmt/format.h>
#include "core/error.hpp"
#include "domain/decomposition.hpp"
#include "grains/bed.hpp"
#include "grains/dem_distributed.hpp"

namespace caisson {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// 17 significant digits: a double read back is the same double, so replay compares bit for bit.
std::string csv_num(double v) { return std::isfinite(v) ? fmt::format("{:.17g}", v) : "nan"; }
}  // namespace

std::string monitor_header() {
  return "step,time_s,dP_Pa,embedment_m,mean_contact_force_N,mean_particle_speed_m_s,mean_hydro_force_N,"
         "max_displacement_m,piping,mass_kg,kinetic_energy_J,max_velocity_m_s,inflow_m3_s,outflow_m3_s,"
         "wall_velocity_m_s,wall_fluid_force_N,wall_grain_force_N";
}
std::string monitor_csv(const MonitorRow& r) {
  return fmt::format("{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}", r.step, csv_num(r.time_s), csv_num(r.dP_Pa),
                     csv_num(r.embedment_m), csv_num(r.mean_contact_force_N), csv_num(r.mean_particle_speed_m_s),
                     csv_num(r.mean_hydro_force_N), csv_num(r.max_displacement_m), r.piping, csv_num(r.mass_kg),
                     csv_num(r.kinetic_energy_J), csv_num(r.max_velocity_m_s), csv_num(r.inflow_m3_s),
                     csv_num(r.outflow_m3_s), csv_num(r.wall_velocity_m_s), csv_num(r.wall_fluid_force_N),
                     csv_num(r.wall_grain_force_N));
}

Simulation::Simulation(const Scene& scene, Backend backend, Precision precision, const Communicator& comm)
    : scene_(scene), comm_(&comm), output_every_(scene.output_every), bed_surface_m_(kNaN) {
  const LatticeScene& L = scene_.lattice;
  const Decomposition d = decompose({{L.nx, L.ny, L.nz}}, comm.size(), comm.rank());
  fluid_ = FluidSolver::create(make_fluid_setup(scene_, d), backend, precision);
  fluid_->set_communicator(comm);
  setup_grains(backend);
  setup_probes();
  update_suction();
}

bool Simulation::has_monitor(const char* m) const {
  return std::find(scene_.monitors.begin(), scene_.monitors.end(), m) != scene_.monitors.end();
}

// The grains and the walls they meet, in SI units, coupled to the fluid (one lattice unit is dx, dt and
// rho_f dx^3). A free wall without grains still lives in the DEM, as its only box.
void Simulation::setup_grains(Backend backend) {
  const ParticleSpec& p = scene_.particles;
  const bool free_wall = scene_.wall.present && scene_.wall.free;
  if (!p.present && !free_wall) return;
  const LatticeScene& L = scene_.lattice;
  Spheres s;
  if (p.present) {
    if (p.bed_file.empty())
      throw InputError(fmt::format("{}: particles: a run starts from a settled bed: set particles.bed_file (make one "
                                   "with `caisson bed`, from a scene with count or fill_height_m)", scene_.file));
    std::array<double, 3> period{};
    for (int a = 0; a < 3; ++a) period[a] = scene_.periodic[a] ? scene_.size_m[a] : 0;
    s = read_bed_file(p.bed_file, p.bed.overlap_tolerance, period);
    for (size_t i = 0; i < s.size(); ++i) {
      const double d = 2 * s.radius[i];
      if (d < p.diameter_min_m * (1 - 1e-6) || d > p.diameter_max_m * (1 + 1e-6))
        throw InputError(fmt::format("{}: sphere {} has diameter {:.4g} m, outside the scene's {:.4g}..{:.4g} m "
                                     "(a bed of another scene?)", p.bed_file, i, d, p.diameter_min_m, p.diameter_max_m));
      for (int a = 0; a < 3; ++a)
        if (!scene_.periodic[a] && (s.position[i][a] < 0 || s.position[i][a] > scene_.size_m[a]))
          throw InputError(fmt::format("{}: sphere {} lies outside the domain ({} = {:.4g} m)", p.bed_file, i,
                                       "xyz"[a], s.position[i][a]));
    }
  }
  DemConfig c = dem_config(scene_, p.present ? p.dem.dt_s : L.dt_s, true);
  if (!p.present) {  // no contacts to resolve: any valid law and grid
    c.collision_time = 10 * c.dt;
    c.cell_size = std::min({scene_.size_m.x, scene_.size_m.y, scene_.size_m.z}) / 3;
  }
  for (const ObstacleBox& o : scene_.obstacles) c.boxes.push_back(BoxWall{o.min_m, o.max_m});
  std::vector<int> coupled_boxes;
  if (scene_.wall.present) {
    BoxWall w{scene_.wall.min_m, scene_.wall.max_m};
    if (free_wall) {
      w.free_z = true;
      w.mass = scene_.wall.mass_kg;
      w.applied_force_z = -scene_.wall.force_N;
      coupled_boxes.push_back(int(c.boxes.size()));
    }
    wall_box_ = int(c.boxes.size());
    c.boxes.push_back(w);
  }
  check_dem_config(c, s, scene_.file + ": dem");
  // CAISSON_MPI_REPLICATED_GRAINS=1: the CPU too keeps every grain on every rank (for comparisons: bench mpi).
  const char* replicated = std::getenv("CAISSON_MPI_REPLICATED_GRAINS");
  if (comm_->size() > 1 && backend == Backend::Cpu && s.size() > 0 && !(replicated && std::string(replicated) == "1")) {
    // Distributed: each rank owns the grains of its x-slab (grains/dem_distributed.hpp). The CUDA backend keeps
    // every grain on every rank (the coupling adds the per-grain sums over all ranks).
    const Decomposition d = decompose({{L.nx, L.ny, L.nz}}, comm_->size(), comm_->rank());
    std::vector<double> edges;
    for (int r = 0; r <= comm_->size(); ++r) edges.push_back(d.start[size_t(r)] * L.dx_m);
    edges.front() = c.lo.x, edges.back() = c.hi.x;
    dem_ = make_dem_distributed(c, s, *comm_, edges, L.dx_m);
  } else {
    dem_ = DemSystem::create(c, s, backend);
  }
  CouplingScales sc;
  sc.length = L.dx_m, sc.time = L.dt_s, sc.mass = L.rho_kg_m3 * L.dx_m * L.dx_m * L.dx_m;
  coupled_ = std::make_unique<CoupledSystem>(*fluid_, *dem_, sc, p.present ? p.dem.substeps : 1, coupled_boxes);
  coupled_->set_frozen(p.present && p.fixed);
  if (s.size() > 0) {  // the bed surface: 98th percentile of the sphere tops (robust to a few loose spheres)
    std::vector<double> tops;
    for (size_t i = 0; i < s.size(); ++i) tops.push_back(s.position[i].z + s.radius[i]);
    std::sort(tops.begin(), tops.end());
    bed_surface_m_ = tops[size_t(0.98 * double(tops.size() - 1))];
  }
}

// Probes of the bucket monitors: the cells next to the wall at 95% of the height (whole depth), and the top
// layer of cells under the pressure face left of the wall and under the suction face right of it.
void Simulation::setup_probes() {
  if (!scene_.wall.present) return;
  const LatticeScene& L = scene_.lattice;
  auto clampi = [](int v, int lo, int hi) { return std::max(lo, std::min(hi, v)); };
  const int kz = clampi(int(std::lround(0.95 * scene_.size_m.z / L.dx_m - 0.5)), 0, L.nz - 1);
  const int il = clampi(int(std::ceil(scene_.wall.min_m.x / L.dx_m - 0.5)) - 1, 0, L.nx - 1);
  const int ir = clampi(int(std::floor(scene_.wall.max_m.x / L.dx_m - 0.5)) + 1, 0, L.nx - 1);
  probe_left_ = CellBox{il, 0, kz, il + 1, L.ny, kz + 1};
  probe_right_ = CellBox{ir, 0, kz, ir + 1, L.ny, kz + 1};
  for (const BoundarySpec& b : scene_.boundaries) {
    if (b.face != Face::ZPlus || !(b.suction || b.type == BcType::Pressure)) continue;
    int x0 = 0, x1 = L.nx;
    if (b.limited) {
      x0 = clampi(int(std::ceil(b.from_m.x / L.dx_m - 0.5)), 0, L.nx);
      x1 = clampi(int(std::floor(b.to_m.x / L.dx_m - 0.5)) + 1, x0, L.nx);
    }
    (b.suction ? outflow_layer_ : inflow_layer_) = CellBox{x0, 0, L.nz - 1, x1, L.ny, L.nz};
  }
}

Simulation::WallNow Simulation::wall() const {
  WallNow w;
  w.lo = scene_.wall.min_m, w.hi = scene_.wall.max_m;
  if (!scene_.wall.present) return w;
  if (dem_ && wall_box_ >= 0) {
    const BoxWall& b = dem_->box(wall_box_);
    w.lo = b.lo, w.hi = b.hi, w.velocity_m_s = b.velocity_z;
    w.grain_force_N = dem_->size() > 0 ? dem_->box_force(wall_box_).z : 0.0;
  }
  if (scene_.wall.free) w.fluid_force_N = coupled_->box_hydro_force(0).z;
  else
    // The momentum exchange on a fixed wall includes the reference pressure rho0 c_s^2 on its tip: the force of
    // the fluid at rest (rho0 = 1) is the zero of the reported force, left out link by link. (A coupled box feels
    // no such force.)
    w.fluid_force_N = comm_->sum(fluid_->boundary_force_less_rest(kObstacleSlot).z) * scene_.lattice.force_scale();
  return w;
}

FluidSums Simulation::sums_over_ranks(const CellBox& b) const {
  const BlockGeometry& g = fluid_->geometry();
  CellBox c{std::max(b.x0 - g.ox, 0), std::max(b.y0 - g.oy, 0), std::max(b.z0 - g.oz, 0),
            std::min(b.x1 - g.ox, g.nx), std::min(b.y1 - g.oy, g.ny), std::min(b.z1 - g.oz, g.nz)};
  FluidSums s;
  if (c.x1 > c.x0 && c.y1 > c.y0 && c.z1 > c.z0) s = fluid_->sums(c);
  if (comm_->size() == 1) return s;
  double v[6] = {s.mass, s.mx, s.my, s.mz, s.kinetic, s.cells};
  comm_->sum(v, 6);
  s.mass = v[0], s.mx = v[1], s.my = v[2], s.mz = v[3], s.kinetic = v[4], s.cells = v[5];
  s.max_speed = comm_->max(s.max_speed);
  return s;
}

double Simulation::differential_pressure() const {
  const FluidSums a = sums_over_ranks(probe_left_), b = sums_over_ranks(probe_right_);
  return (a.mass / a.cells - b.mass / b.cells) / 3.0 * scene_.lattice.pressure_scale();
}

void Simulation::update_piping(double dP_Pa) {
  if (!std::isfinite(dP_Pa)) return;
  const Spheres st = dem_->state();
  const std::vector<Vec3> d = dem_->displacements();
  const WallNow w = wall();
  GrainSnapshot g;
  g.position = &st.position, g.radius = &st.radius, g.displacement = &d;
  g.period_y = scene_.periodic[1] ? scene_.size_m.y : 0.0;
  piping_.update(time_s(), dP_Pa, WallGeometry{w.lo.x, w.hi.x, w.lo.z}, g);
}

std::string Simulation::particles_csv() const {
  std::string o = "id,x_m,y_m,z_m,radius_m,displacement_m,speed_m_s,coordination,contact_force_sum_N\n";
  if (!dem_) return o;
  const Spheres s = dem_->state();
  const std::vector<Vec3> d = dem_->displacements();
  const std::vector<int> z = dem_->coordination();
  const std::vector<double> f = dem_->contact_force_sums();
  for (size_t i = 0; i < s.size(); ++i)
    o += fmt::format("{},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{:.9g},{},{:.9g}\n", i, s.position[i].x, s.position[i].y,
                     s.position[i].z, s.radius[i], norm(d[i]), norm(s.velocity[i]), z[i], f[i]);
  return o;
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
  } else if (key == "wall.force_N") {  // the free wall's F_segment, downward positive (scene [wall] force_N)
    if (!scene_.wall.present || !scene_.wall.free)
      throw InputError(fmt::format("{}: the scene has no free wall ([wall] mode = \"free\")", key));
    if (!std::isfinite(value)) throw InputError(fmt::format("{}: must be a finite force in N (got {})", key, value));
    scene_.wall.force_N = value;
    coupled_->set_box_external_force_z(0, -value);
  } else {
    throw InputError(fmt::format("{}: not a steerable setting (known: output.every_steps, suction.velocity_m_s, "
                                 "suction.flow_rate_l_min, wall.force_N, fluid.body_acceleration_m_s2.x|y|z)", key));
  }
  applied_.push_back({step_count(), key, value});
}

void Simulation::step() {
  for (auto& [k, v] : control_.take_pending()) apply_setting(k, v);
  if (scene_.suction.enabled && scene_.suction.ramp_s > 0 && time_s() <= scene_.suction.ramp_s) update_suction();
  try {
    if (coupled_) coupled_->step();
    else fluid_->step();
  } catch (const InstabilityError& e) {  // the DEM's own check (more contacts than history slots): no cell, no grain
    alarm_ = Alarm{};
    alarm_.step = step_count();
    alarm_.what = e.what();
    throw;
  }
  const long long s = step_count();
  if (scene_.watchdog.enabled && s % scene_.watchdog.every_steps == 0) check_stability();
  if (s % output_every_ == 0 && has_particles() && has_monitor("piping")) update_piping(differential_pressure());
  for (auto& o : observers_)
    if (s % (o.every > 0 ? o.every : output_every_) == 0) o.f(StepView{*this, s, time_s()});
}

// The grain part of the watchdog: one reduction over the particles (DemSystem::watch); the contacts are searched on
// the host only when it fires, to name the partner of the largest overlap.
void Simulation::check_grains() {
  const DemWatch dw = dem_->watch();
  const double limit = scene_.watchdog.max_overlap_fraction;
  int id = -1;
  if (dw.nonfinite > 0) id = dw.first_nonfinite;
  else if (dw.outside > 0) id = dw.first_outside;
  else if (dw.max_overlap > limit) id = dw.max_overlap_id;
  if (id < 0) return;
  const Spheres st = dem_->state();
  const Vec3 c = st.position[size_t(id)], v = st.velocity[size_t(id)];
  const LatticeScene& L = scene_.lattice;
  Alarm a;
  a.step = step_count();
  a.grain = id;
  auto cell = [&](double x, int n) {
    const double k = std::floor(x / L.dx_m);
    return !(k >= 0) ? 0 : (k >= n ? n - 1 : int(k));  // NaN -> 0
  };
  a.x = cell(c.x, L.nx), a.y = cell(c.y, L.ny), a.z = cell(c.z, L.nz);
  auto plane_name = [&](int k) {  // the domain faces (add_domain_planes): the axis and the side
    const std::vector<PlaneWall>& planes = dem_->config().planes;
    if (k < 0 || k >= int(planes.size())) return fmt::format("plane {}", k);
    const Vec3 n = planes[size_t(k)].normal;
    for (int ax = 0; ax < 3; ++ax)
      if (std::abs(n[ax]) == 1) return fmt::format("the domain face {}{}", "xyz"[ax], n[ax] > 0 ? '-' : '+');
    return fmt::format("plane {}", k);
  };
  std::string what;
  if (dw.nonfinite > 0) {
    what = fmt::format("position, velocity or angular velocity is not finite ({} grain{} so; velocity ({:.4g}, "
                       "{:.4g}, {:.4g}) m/s)", dw.nonfinite, dw.nonfinite == 1 ? "" : "s", v.x, v.y, v.z);
  } else if (dw.outside > 0) {
    int axis = 0;
    for (int k = 0; k < 3; ++k)
      if (!scene_.periodic[k] && (c[k] < 0 || c[k] > scene_.size_m[k])) { axis = k; break; }
    what = fmt::format("left the domain: {} = {:.4g} m outside [0, {:.4g}] m ({} grain{} outside; speed {:.4g} m/s)",
                       "xyz"[axis], c[axis], scene_.size_m[axis], dw.outside, dw.outside == 1 ? "" : "s", norm(v));
  } else {
    // The partner: the contact of this grain with the largest overlap ratio.
    std::string partner = "?";
    double best = -1;
    for (const ContactRecord& r : dem_->contacts()) {
      if (r.i != id && r.j != id) continue;
      const int other = r.i == id ? r.j : r.i;
      const double ri = st.radius[size_t(id)];
      const double dmin = other >= 0 ? 2 * std::min(ri, st.radius[size_t(other)]) : 2 * ri;
      if (r.overlap / dmin <= best) continue;
      best = r.overlap / dmin;
      if (other >= 0) partner = fmt::format("grain {}", other);
      else if (other >= box_partner(kMaxBoxes - 1) && other <= box_partner(0))
        partner = box_partner(0) - other == wall_box_ ? std::string("the wall")
                                                      : fmt::format("box {}", box_partner(0) - other);
      else partner = plane_name(plane_partner(0) - other);
    }
    what = fmt::format("overlap {:.4g} of the smaller diameter with {}, above {:.4g} (watchdog.max_overlap_fraction)",
                       dw.max_overlap, partner, limit);
  }
  a.what = fmt::format("step {}: grain {} at ({:.4g}, {:.4g}, {:.4g}) m: {}", a.step, id, c.x, c.y, c.z, what);
  alarm_ = a;
  throw InstabilityError("numerical instability: " + a.what);
}

void Simulation::check_stability() {
  const WatchdogSpec& w = scene_.watchdog;
  if (has_particles()) check_grains();
  WatchStats st = fluid_->watch();
  const BlockGeometry& g = fluid_->geometry();
  const LatticeScene& L = scene_.lattice;
  // Every rank's worst cells in grid coordinates; over ranks the worst value wins (ties: the lowest rank, which
  // holds the lowest x, as the single block's lowest cell index within a rank).
  struct Worst { double value; int x, y, z; };
  auto grid_cell = [&](index_t cell, double value) {
    Worst r{value, 0, 0, 0};
    if (cell >= 0) g.coords(cell, r.x, r.y, r.z), r.x += g.ox, r.y += g.oy, r.z += g.oz;
    return r;
  };
  auto over_ranks = [&](Worst mine) {
    if (comm_->size() == 1) return mine;
    const double best = comm_->max(mine.value);
    double who = mine.value == best ? double(comm_->rank()) : 1e300;
    comm_->min(&who, 1);
    double c[3] = {0, 0, 0};
    if (double(comm_->rank()) == who) c[0] = mine.x, c[1] = mine.y, c[2] = mine.z;
    comm_->sum(c, 3);
    return Worst{best, int(c[0]), int(c[1]), int(c[2])};
  };
  const double nonfinite = comm_->sum(st.nonfinite);
  // the first non-finite cell: the lowest rank that has one
  const Worst bad = over_ranks(grid_cell(st.first_nonfinite, st.nonfinite > 0 ? 1.0 : 0.0));
  const Worst fast = over_ranks(grid_cell(st.max_speed_cell, st.max_speed));
  const Worst low = over_ranks(grid_cell(st.rho_min_cell, -st.rho_min));
  const Worst high = over_ranks(grid_cell(st.rho_max_cell, st.rho_max));
  auto describe = [&](const Worst& c, const std::string& what) {
    Alarm a;
    a.step = step_count();
    a.x = c.x, a.y = c.y, a.z = c.z;
    a.what = fmt::format("step {}: cell ({}, {}, {}) at ({:.4g}, {:.4g}, {:.4g}) m: {}", a.step, a.x, a.y, a.z,
                         (a.x + 0.5) * L.dx_m, (a.y + 0.5) * L.dx_m, (a.z + 0.5) * L.dx_m, what);
    alarm_ = a;
    throw InstabilityError("numerical instability: " + a.what);
  };
  if (nonfinite > 0) describe(bad, fmt::format("density or velocity is not finite ({} cells)", nonfinite));
  const double mach = fast.value * std::sqrt(3.0);
  if (mach > w.max_mach)
    describe(fast, fmt::format("Mach {:.4g} above {:.4g} (speed {:.4g} m/s)", mach, w.max_mach,
                               fast.value * L.velocity_scale()));
  if (-low.value < w.density_min) describe(low, fmt::format("density {:.6g} below {:.6g}", -low.value, w.density_min));
  if (high.value > w.density_max)
    describe(high, fmt::format("density {:.6g} above {:.6g}", high.value, w.density_max));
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
  if (dem_) {
    s.has_grains = true;
    const auto* dist = dynamic_cast<const DistributedDem*>(dem_.get());
    s.dem = dist ? dist->export_part() : dem_->export_state();  // distributed: this rank's grains
    s.coupling = coupled_->export_state();
    s.mapping = fluid_->mapping_state();
  }
  s.piping = piping_.export_state();
  s.wall_force_N = scene_.wall.force_N;
  return s;
}

void Simulation::import_state(const SimState& s) {
  const size_t n = fluid_->populations().size();
  if (s.populations.size() != n)
    throw InputError(fmt::format("checkpoint: {} populations, this scene needs {}", s.populations.size(), n));
  if (s.slots.size() != size_t(BoundaryTable::kSlots))
    throw InputError(fmt::format("checkpoint: {} boundary slots, expected {}", s.slots.size(), BoundaryTable::kSlots));
  if (s.output_every < 1 || s.time_step < 0) throw InputError("checkpoint: bad output cadence or time step");
  if (s.has_grains != bool(dem_))
    throw InputError(fmt::format("checkpoint: {} grains or free wall, but scene '{}' {}",
                                 s.has_grains ? "holds" : "holds no", scene_.name, dem_ ? "has them" : "has none"));
  if (dem_) {  // first: these check sizes and radii against the scene's bed before anything changes
    if (auto* dist = dynamic_cast<DistributedDem*>(dem_.get())) dist->import_part(s.dem);
    else dem_->import_state(s.dem);
    coupled_->import_state(s.coupling);
    fluid_->set_mapping_state(s.mapping);
  }
  piping_.import_state(s.piping);
  scene_.wall.force_N = s.wall_force_N;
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
  const FluidSums s = sums_over_ranks(CellBox{0, 0, 0, L.nx, L.ny, L.nz});
  const double cell_mass = L.rho_kg_m3 * L.dx_m * L.dx_m * L.dx_m;
  r.mass_kg = s.mass * cell_mass;
  r.kinetic_energy_J = s.kinetic * cell_mass * L.velocity_scale() * L.velocity_scale();
  r.max_velocity_m_s = s.max_speed * L.velocity_scale();
  r.inflow_m3_s = r.outflow_m3_s = r.wall_velocity_m_s = r.wall_fluid_force_N = r.wall_grain_force_N = kNaN;
  if (scene_.wall.present) {
    const WallNow w = wall();
    r.wall_velocity_m_s = w.velocity_m_s, r.wall_fluid_force_N = w.fluid_force_N, r.wall_grain_force_N = w.grain_force_N;
    if (has_monitor("dP")) r.dP_Pa = differential_pressure();
    if (has_monitor("embedment")) r.embedment_m = bed_surface_m_ - w.lo.z;
    if (has_monitor("flow_balance")) {
      const double q = L.dx_m * L.dx_m * L.dx_m / L.dt_s;  // lattice volume flux (rho0 = 1) -> m^3/s
      r.inflow_m3_s = -sums_over_ranks(inflow_layer_).mz * q;
      r.outflow_m3_s = sums_over_ranks(outflow_layer_).mz * q;
    }
  }
  if (has_particles() && has_monitor("grains")) {
    const DemSums g = dem_->sums();
    r.mean_contact_force_N = g.contact_force_sum / g.count;
    r.mean_particle_speed_m_s = g.speed_sum / g.count;
    r.mean_hydro_force_N = g.hydro_force_sum / g.count;
    r.max_displacement_m = g.max_displacement;
  }
  r.piping = piping_.detected() ? 1 : 0;
  return r;
}

}  // namespace caisson
