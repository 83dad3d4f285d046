#include "core/scene.hpp"
#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "core/error.hpp"
#include "core/toml_reader.hpp"

namespace caisson {

std::string to_string(LatticeKind l) { return l == LatticeKind::D3Q19 ? "D3Q19" : "D3Q27"; }
std::string to_string(CollisionKind c) { return c == CollisionKind::TRT ? "TRT" : "SRT"; }
std::string to_string(BcType b) {
  switch (b) {
    case BcType::NoSlip: return "no_slip";
    case BcType::FreeSlip: return "free_slip";
    case BcType::Velocity: return "velocity";
    case BcType::Pressure: return "pressure";
  }
  return "?";
}
std::string to_string(Face f) {
  static const char* n[] = {"x-", "x+", "y-", "y+", "z-", "z+"};
  return n[static_cast<int>(f)];
}

double SuctionSpec::velocity_from_flow_rate(double q) const {
  return q / 1000.0 / 60.0 / (3.14159265358979323846 * bucket_radius_m * bucket_radius_m) * alpha;
}
double SuctionSpec::flow_rate_from_velocity(double u) const {
  return u / alpha * (3.14159265358979323846 * bucket_radius_m * bucket_radius_m) * 60.0 * 1000.0;
}

double LatticeScene::mach() const { return max_velocity * std::sqrt(3.0); }
int LatticeScene::cell_of(double x_m) const { return static_cast<int>(std::floor(x_m / dx_m)); }

std::vector<ObstacleBox> Scene::solid_boxes() const {
  std::vector<ObstacleBox> b = obstacles;
  if (wall.present) b.push_back(ObstacleBox{wall.min_m, wall.max_m});
  return b;
}

long long Scene::total_steps() const {
  if (steps > 0) return steps;
  return static_cast<long long>(std::llround(time_s / lattice.dt_s));
}

namespace {

constexpr double kPi = 3.14159265358979323846;

void apply_override(toml::table& root, const std::string& kv) {
  auto eq = kv.find('=');
  if (eq == std::string::npos || eq == 0)
    throw InputError(fmt::format("--set {}: expected section.key=value", kv));
  std::string key = kv.substr(0, eq), value = kv.substr(eq + 1);
  toml::table parsed;
  try {
    parsed = toml::parse("v = " + value);
  } catch (const toml::parse_error&) {
    try {  // a bare word is taken as a string
      parsed = toml::parse("v = \"" + value + "\"");
    } catch (const toml::parse_error& e) {
      throw InputError(fmt::format("--set {}: cannot parse the value: {}", kv, e.description()));
    }
  }
  auto dot = key.find_last_of('.');
  toml::table* t = &root;
  if (dot != std::string::npos) {
    std::string sect = key.substr(0, dot);
    size_t start = 0;
    while (start <= sect.size()) {
      size_t d = sect.find('.', start);
      std::string part = sect.substr(start, d == std::string::npos ? std::string::npos : d - start);
      auto* n = t->get(part);
      if (!n) { t->insert(part, toml::table{}); n = t->get(part); }
      if (!n->is_table()) throw InputError(fmt::format("--set {}: {} is not a section", kv, part));
      t = n->as_table();
      if (d == std::string::npos) break;
      start = d + 1;
    }
  }
  t->insert_or_assign(key.substr(dot == std::string::npos ? 0 : dot + 1), *parsed.get("v"));
}

Face parse_face(const TomlReader& r, const std::string& path) {
  std::string s = r.get_string(path);
  const char* n[] = {"x-", "x+", "y-", "y+", "z-", "z+"};
  for (int i = 0; i < 6; ++i)
    if (s == n[i]) return static_cast<Face>(i);
  r.fail(path, "expected one of x-, x+, y-, y+, z-, z+ (got \"" + s + "\")");
}

BcType parse_bc(const TomlReader& r, const std::string& path) {
  std::string s = r.get_string(path);
  if (s == "no_slip") return BcType::NoSlip;
  if (s == "free_slip") return BcType::FreeSlip;
  if (s == "velocity") return BcType::Velocity;
  if (s == "pressure") return BcType::Pressure;
  r.fail(path, "expected no_slip, free_slip, velocity or pressure (got \"" + s + "\")");
}

void require_positive(const TomlReader& r, const std::string& key, double v) {
  if (!(v > 0) || !std::isfinite(v)) r.fail(key, fmt::format("must be positive (got {})", v));
}

int count_present(const TomlReader& r, std::initializer_list<const char*> keys) {
  int n = 0;
  for (auto* k : keys) n += r.has(k) ? 1 : 0;
  return n;
}

void read_resolution(const TomlReader& r, Scene& s) {
  LatticeScene& L = s.lattice;
  // dx: exactly one of three ways.
  int ndx = count_present(r, {"resolution.dx_m", "resolution.cells_x", "resolution.particle_diameter_cells"});
  if (ndx != 1)
    r.fail("resolution", "give exactly one of dx_m, cells_x, particle_diameter_cells");
  if (r.has("resolution.dx_m")) {
    L.dx_m = r.get_double("resolution.dx_m");
    require_positive(r, "resolution.dx_m", L.dx_m);
    s.dx_rule = fmt::format("dx given: {:.6g} m", L.dx_m);
  } else if (r.has("resolution.cells_x")) {
    long long n = r.get_int("resolution.cells_x");
    if (n < 1) r.fail("resolution.cells_x", "must be at least 1");
    L.dx_m = s.size_m.x / static_cast<double>(n);
    s.dx_rule = fmt::format("dx = size_x / cells_x = {:.6g} m", L.dx_m);
  } else {
    double cells = r.get_double("resolution.particle_diameter_cells");
    require_positive(r, "resolution.particle_diameter_cells", cells);
    double d = r.get_double("resolution.particle_diameter_m");
    require_positive(r, "resolution.particle_diameter_m", d);
    L.dx_m = d / cells;
    s.dx_rule = fmt::format("dx = particle_diameter_m / particle_diameter_cells = {:.6g} m / {:.6g} = {:.6g} m", d,
                            cells, L.dx_m);
  }
  // dt: exactly one of three ways.
  int ndt = count_present(r, {"resolution.dt_s", "resolution.tau", "resolution.reference_dt_s"});
  if (ndt != 1) r.fail("resolution", "give exactly one of dt_s, tau, reference_dt_s (with reference_dx_m)");
  double nu = s.fluid.kinematic_viscosity_m2_s;
  if (r.has("resolution.dt_s")) {
    L.dt_s = r.get_double("resolution.dt_s");
    require_positive(r, "resolution.dt_s", L.dt_s);
    s.dt_rule = fmt::format("dt given: {:.6g} s", L.dt_s);
  } else if (r.has("resolution.tau")) {
    double tau = r.get_double("resolution.tau");
    if (!(tau > 0.5)) r.fail("resolution.tau", fmt::format("must be above 0.5 for stability (got {})", tau));
    L.dt_s = (tau - 0.5) / 3.0 * L.dx_m * L.dx_m / nu;
    s.dt_rule = fmt::format("tau held at {:.6g}: dt = (tau - 1/2)/3 dx^2/nu = {:.6g} s", tau, L.dt_s);
  } else {
    double dt_ref = r.get_double("resolution.reference_dt_s");
    require_positive(r, "resolution.reference_dt_s", dt_ref);
    double dx_ref = r.get_double("resolution.reference_dx_m");
    require_positive(r, "resolution.reference_dx_m", dx_ref);
    std::string rule = r.get_string("resolution.time_scaling", "diffusive");
    double ratio = L.dx_m / dx_ref;
    if (rule == "diffusive") {
      L.dt_s = dt_ref * ratio * ratio;
      s.dt_rule = fmt::format("diffusive scaling from dx_ref = {:.6g} m, dt_ref = {:.6g} s: tau held, "
                              "dt = dt_ref (dx/dx_ref)^2 = {:.6g} s", dx_ref, dt_ref, L.dt_s);
    } else if (rule == "acoustic") {
      L.dt_s = dt_ref * ratio;
      s.dt_rule = fmt::format("acoustic scaling from dx_ref = {:.6g} m, dt_ref = {:.6g} s: lattice velocities "
                              "held, dt = dt_ref dx/dx_ref = {:.6g} s", dx_ref, dt_ref, L.dt_s);
    } else {
      r.fail("resolution.time_scaling", "expected \"diffusive\" or \"acoustic\" (got \"" + rule + "\")");
    }
  }
}

void check_inside(const TomlReader& r, const std::string& key, const Vec3& p, const Vec3& size) {
  for (int i = 0; i < 3; ++i)
    if (p[i] < -1e-12 * size[i] || p[i] > size[i] * (1 + 1e-12))
      r.fail(key, fmt::format("point ({}, {}, {}) lies outside the domain [0, {}] x [0, {}] x [0, {}] m", p.x, p.y,
                              p.z, size.x, size.y, size.z));
}

Scene build(const toml::table& root, const std::string& file) {
  TomlReader r(root, file);
  Scene s;
  s.file = file;
  s.name = r.get_string("scene.name");
  s.description = r.get_string("scene.description", "");

  s.size_m = r.get_vec3("domain.size_m");
  for (int i = 0; i < 3; ++i) require_positive(r, "domain.size_m", s.size_m[i]);
  s.periodic = r.get_bool3("domain.periodic", {false, false, false});

  FluidSpec& f = s.fluid;
  f.density_kg_m3 = r.get_double("fluid.density_kg_m3");
  require_positive(r, "fluid.density_kg_m3", f.density_kg_m3);
  f.kinematic_viscosity_m2_s = r.get_double("fluid.kinematic_viscosity_m2_s");
  require_positive(r, "fluid.kinematic_viscosity_m2_s", f.kinematic_viscosity_m2_s);
  std::string lat = r.get_string("fluid.lattice", "D3Q27");
  if (lat == "D3Q27") f.lattice = LatticeKind::D3Q27;
  else if (lat == "D3Q19") f.lattice = LatticeKind::D3Q19;
  else r.fail("fluid.lattice", "expected \"D3Q19\" or \"D3Q27\" (got \"" + lat + "\")");
  std::string col = r.get_string("fluid.collision", "TRT");
  if (col == "TRT") f.collision = CollisionKind::TRT;
  else if (col == "SRT") f.collision = CollisionKind::SRT;
  else r.fail("fluid.collision", "expected \"TRT\" or \"SRT\" (got \"" + col + "\")");
  f.magic = r.get_double("fluid.magic", 3.0 / 16.0);
  require_positive(r, "fluid.magic", f.magic);
  f.les = r.get_bool("fluid.les", false);
  f.smagorinsky_constant = r.get_double("fluid.smagorinsky_constant", 0.1);
  if (f.smagorinsky_constant < 0) r.fail("fluid.smagorinsky_constant", "must not be negative");
  f.body_acceleration_m_s2 = r.get_vec3("fluid.body_acceleration_m_s2", {});
  f.initial_velocity_m_s = r.get_vec3("fluid.initial_velocity_m_s", {});
  f.initial_pressure_Pa = r.get_double("fluid.initial_pressure_Pa", 0.0);

  read_resolution(r, s);
  LatticeScene& L = s.lattice;
  L.rho_kg_m3 = f.density_kg_m3;
  L.nx = static_cast<int>(std::llround(s.size_m.x / L.dx_m));
  L.ny = static_cast<int>(std::llround(s.size_m.y / L.dx_m));
  L.nz = static_cast<int>(std::llround(s.size_m.z / L.dx_m));
  if (L.nx < 1 || L.ny < 1 || L.nz < 1)
    r.fail("resolution", fmt::format("the domain has fewer than one cell along an axis ({} x {} x {})", L.nx, L.ny, L.nz));
  // A periodic axis must hold a whole number of cells (the fluid's period is n dx, the grains' the size).
  for (int a = 0; a < 3; ++a) {
    const int n = a == 0 ? L.nx : a == 1 ? L.ny : L.nz;
    if (s.periodic[a] && std::abs(n * L.dx_m - s.size_m[a]) > 1e-6 * L.dx_m + 1e-9 * s.size_m[a])
      r.fail("resolution", fmt::format("the periodic axis {} ({:.6g} m) is not a whole number of cells of {:.6g} m "
                                       "({:.4f}); choose a resolution that divides it", "xyz"[a], s.size_m[a], L.dx_m,
                                       s.size_m[a] / L.dx_m));
  }
  double cells = static_cast<double>(L.nx) * L.ny * L.nz;
  if (cells > 4e9) r.fail("resolution", fmt::format("{:.3g} cells is more than this build addresses", cells));
  L.nu = f.kinematic_viscosity_m2_s * L.dt_s / (L.dx_m * L.dx_m);
  L.tau = 3.0 * L.nu + 0.5;
  if (!(L.tau > 0.5 + 1e-9)) r.fail("resolution", fmt::format("tau = {:.6g} must be above 0.5", L.tau));
  double acc_scale = L.dt_s * L.dt_s / L.dx_m;  // m/s^2 -> lattice acceleration (rho0 = 1: force density)
  L.body_force = acc_scale * f.body_acceleration_m_s2;
  L.initial_velocity = (1.0 / L.velocity_scale()) * f.initial_velocity_m_s;
  L.initial_density = L.density_from_pressure(f.initial_pressure_Pa);
  L.max_velocity = norm(L.initial_velocity);

  if (r.has_section("suction")) {
    SuctionSpec& u = s.suction;
    u.enabled = true;
    u.alpha = r.get_double("suction.alpha", 0.63);
    require_positive(r, "suction.alpha", u.alpha);
    u.bucket_radius_m = r.get_double("suction.bucket_radius_m", 0.05);
    require_positive(r, "suction.bucket_radius_m", u.bucket_radius_m);
    int given = count_present(r, {"suction.velocity_m_s", "suction.flow_rate_l_min"});
    if (given != 1) r.fail("suction", "give exactly one of velocity_m_s, flow_rate_l_min");
    if (r.has("suction.velocity_m_s")) u.velocity_m_s = r.get_double("suction.velocity_m_s");
    else u.velocity_m_s = u.velocity_from_flow_rate(r.get_double("suction.flow_rate_l_min"));
    u.ramp_s = r.get_double("suction.ramp_s", 0.0);
    if (u.ramp_s < 0) r.fail("suction.ramp_s", "must not be negative");
  }
  size_t nb = r.array_size("boundary");
  bool any_suction = false;
  bool named[6] = {};
  for (size_t i = 0; i < nb; ++i) {
    std::string p = fmt::format("boundary[{}]", i);
    BoundarySpec b;
    b.face = parse_face(r, p + ".face");
    b.type = parse_bc(r, p + ".type");
    int axis = static_cast<int>(b.face) / 2;
    if (s.periodic[axis]) r.fail(p + ".face", "this axis is periodic; a boundary on it contradicts domain.periodic");
    b.suction = r.get_bool(p + ".suction", false);
    if (b.suction) {
      if (b.type != BcType::Velocity) r.fail(p + ".suction", "only a velocity boundary can carry the suction");
      if (!s.suction.enabled) r.fail(p + ".suction", "the scene has no [suction] section");
      if (r.has(p + ".velocity_m_s")) r.fail(p + ".velocity_m_s", "a suction boundary takes its velocity from [suction]");
      any_suction = true;
      L.max_velocity = std::max(L.max_velocity, std::abs(s.suction.velocity_m_s) / L.velocity_scale());
    } else if (b.type == BcType::Velocity) {
      b.velocity_m_s = r.get_vec3(p + ".velocity_m_s");
      L.max_velocity = std::max(L.max_velocity, norm(b.velocity_m_s) / L.velocity_scale());
    }
    if (b.type == BcType::Pressure) b.pressure_Pa = r.get_double(p + ".pressure_Pa", 0.0);
    if (r.has(p + ".from_m") || r.has(p + ".to_m")) {
      b.limited = true;
      b.from_m = r.get_vec3(p + ".from_m");
      b.to_m = r.get_vec3(p + ".to_m");
      check_inside(r, p + ".from_m", b.from_m, s.size_m);
      check_inside(r, p + ".to_m", b.to_m, s.size_m);
    } else {
      if (named[static_cast<int>(b.face)])
        r.fail(p + ".face", "this face already has a boundary covering it whole");
      named[static_cast<int>(b.face)] = true;
    }
    s.boundaries.push_back(b);
  }
  if (s.suction.enabled && !any_suction)
    r.fail("suction", "no [[boundary]] has suction = true, so the suction would act nowhere");
  size_t no = r.array_size("obstacle");
  for (size_t i = 0; i < no; ++i) {
    std::string p = fmt::format("obstacle[{}]", i);
    ObstacleBox o;
    o.min_m = r.get_vec3(p + ".min_m");
    o.max_m = r.get_vec3(p + ".max_m");
    check_inside(r, p + ".min_m", o.min_m, s.size_m);
    check_inside(r, p + ".max_m", o.max_m, s.size_m);
    for (int a = 0; a < 3; ++a)
      if (!(o.max_m[a] > o.min_m[a])) r.fail(p + ".max_m", "must be above min_m on every axis");
    s.obstacles.push_back(o);
  }
  if (r.has_section("wall")) {
    WallSpec& w = s.wall;
    w.present = true;
    w.min_m = r.get_vec3("wall.min_m");
    w.max_m = r.get_vec3("wall.max_m");
    check_inside(r, "wall.min_m", w.min_m, s.size_m);
    check_inside(r, "wall.max_m", w.max_m, s.size_m);
    for (int a = 0; a < 3; ++a)
      if (!(w.max_m[a] > w.min_m[a])) r.fail("wall.max_m", "must be above min_m on every axis");
    const std::string mode = r.get_string("wall.mode", "fixed");
    if (mode != "fixed" && mode != "free") r.fail("wall.mode", "expected \"fixed\" or \"free\" (got \"" + mode + "\")");
    w.free = mode == "free";
    w.force_N = r.get_double("wall.force_N", 0.0);
    w.density_kg_m3 = r.get_double("wall.density_kg_m3", 7850.0);
    require_positive(r, "wall.density_kg_m3", w.density_kg_m3);
    const Vec3 e = w.max_m - w.min_m;
    w.mass_kg = r.get_double("wall.mass_kg", w.density_kg_m3 * e.x * e.y * e.z);
    require_positive(r, "wall.mass_kg", w.mass_kg);
    if (!w.free && r.has("wall.force_N")) r.fail("wall.force_N", "a fixed wall takes no force; set mode = \"free\"");
    if (!w.free && r.has("wall.mass_kg")) r.fail("wall.mass_kg", "a fixed wall has no mass to set; set mode = \"free\"");
  }

  double ma = L.mach();
  if (ma > 0.1)
    r.fail(nb ? "boundary" : "fluid.initial_velocity_m_s",
           fmt::format("Mach number {:.3g} above 0.1 (largest prescribed velocity {:.4g} in lattice units); refine dt",
                       ma, L.max_velocity));
  double fmag = norm(L.body_force);
  if (fmag > 1e-2)
    r.fail("fluid.body_acceleration_m_s2", fmt::format("lattice force {:.3g} is too large for the LBM; refine dt", fmag));

  WatchdogSpec& w = s.watchdog;
  w.enabled = r.get_bool("watchdog.enabled", true);
  w.every_steps = r.get_int("watchdog.every_steps", 100);
  if (w.every_steps < 1) r.fail("watchdog.every_steps", "must be at least 1");
  w.max_mach = r.get_double("watchdog.max_mach", 0.1);
  require_positive(r, "watchdog.max_mach", w.max_mach);
  w.density_min = r.get_double("watchdog.density_min", 0.9);
  w.density_max = r.get_double("watchdog.density_max", 1.1);
  if (!(w.density_min < 1.0 && w.density_max > 1.0))
    r.fail("watchdog", "density_min must be below 1 and density_max above 1 (lattice density, rho0 = 1)");
  w.max_overlap_fraction = r.get_double("watchdog.max_overlap_fraction", 0.1);
  if (!(w.max_overlap_fraction > 0 && w.max_overlap_fraction <= 1))
    r.fail("watchdog.max_overlap_fraction", fmt::format("must be in (0, 1] (overlap / smaller diameter; got {})",
                                                        w.max_overlap_fraction));

  s.steps = r.get_int("run.steps", 0);
  s.time_s = r.get_double("run.time_s", 0.0);
  if (s.steps < 0) r.fail("run.steps", "must not be negative");
  if (s.time_s < 0) r.fail("run.time_s", "must not be negative");
  if (s.steps > 0 && s.time_s > 0) r.fail("run", "give steps or time_s, not both");
  if (r.has("output.every_steps") && r.has("output.every_s")) r.fail("output", "give every_steps or every_s, not both");
  if (r.has("output.every_s")) {  // a cadence in time holds when the resolution (and so dt) changes
    const double e = r.get_double("output.every_s");
    require_positive(r, "output.every_s", e);
    s.output_every = std::max(1LL, (long long)std::llround(e / L.dt_s));
  } else {
    s.output_every = r.get_int("output.every_steps", 100);
  }
  if (s.output_every < 1) r.fail("output.every_steps", "must be at least 1");
  read_particle_sections(r, s);
  // Monitors: the fluid's always-cheap sums, and those of the bucket (they need the wall, the grains or both).
  std::vector<std::string> dflt = {"mass", "kinetic_energy", "max_velocity"};
  if (s.wall.present) dflt.insert(dflt.end(), {"dP", "embedment"});
  if (s.wall.present && s.suction.enabled) dflt.push_back("flow_balance");
  if (s.particles.present) dflt.push_back("grains");
  if (s.particles.present && s.wall.present) dflt.push_back("piping");
  s.monitors = r.get_strings("output.monitors", dflt);
  for (auto& m : s.monitors) {
    static const char* known[] = {"mass", "kinetic_energy", "max_velocity", "flow_rate_x", "dP", "embedment",
                                  "flow_balance", "grains", "piping"};
    if (std::find(std::begin(known), std::end(known), m) == std::end(known))
      r.fail("output.monitors", "unknown monitor \"" + m + "\" (known: mass, kinetic_energy, max_velocity, "
                                "flow_rate_x, dP, embedment, flow_balance, grains, piping)");
    if ((m == "dP" || m == "embedment") && !s.wall.present)
      r.fail("output.monitors", "monitor \"" + m + "\" needs a [wall] section");
    if (m == "flow_balance" && !(s.wall.present && s.suction.enabled))
      r.fail("output.monitors", "monitor \"flow_balance\" needs a [wall] and a [suction] section");
    if (m == "grains" && !s.particles.present)
      r.fail("output.monitors", "monitor \"grains\" needs a [particles] section");
    if (m == "piping" && !(s.particles.present && s.wall.present))
      r.fail("output.monitors", "monitor \"piping\" needs [particles] and [wall] sections");
  }
  if (s.particles.present && s.particles.fixed && s.wall.free)
    r.fail("particles.fixed", "fixed grains need a fixed wall (the DEM, which moves a free wall, does not run)");
  if (s.wall.free && s.wall.present && s.solid_boxes().size() > 4)
    r.fail("wall", "the DEM takes at most 4 boxes (obstacles and the wall)");

  const std::string op = r.get_string("coupling.solid_operator", to_string(s.coupling.solid_operator));
  if (!parse(op, s.coupling.solid_operator))
    r.fail("coupling.solid_operator", "expected \"noble-torczynski\", \"superposition\" or \"bounce-back\" (got \"" +
                                          op + "\")");
  const std::string weighting = r.get_string("coupling.weighting", to_string(s.coupling.weighting));
  if (!parse(weighting, s.coupling.weighting))
    r.fail("coupling.weighting", "expected \"tau\" or \"eps\" (got \"" + weighting + "\")");
  s.coupling.overlap_samples = int(r.get_int("coupling.overlap_samples", 0));
  if (s.coupling.overlap_samples < 0 || s.coupling.overlap_samples > 32)
    r.fail("coupling.overlap_samples", "expected 0 (linear approximation) to 32");
  s.coupling.remap_distance_cells = r.get_double("coupling.remap_distance_cells", 0.0);
  if (!(s.coupling.remap_distance_cells >= 0 && s.coupling.remap_distance_cells <= 0.5))
    r.fail("coupling.remap_distance_cells", "expected 0 (every grain mapped every step) to 0.5 cells");
  r.reject_unknown();
  return s;
}

}  // namespace

Scene parse_scene(const std::string& text, const std::string& file, const std::vector<std::string>& overrides) {
  toml::table root;
  try {
    root = toml::parse(text, file);
  } catch (const toml::parse_error& e) {
    throw InputError(fmt::format("{}:{}: TOML syntax error: {}", file, e.source().begin.line, e.description()));
  }
  for (auto& o : overrides) apply_override(root, o);
  return build(root, file);
}

Scene load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open the scene file", path));
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_scene(ss.str(), path, overrides);
}

std::string scene_to_toml(const Scene& s) {
  std::string o;
  auto v3 = [](const Vec3& v) { return fmt::format("[{:.17g}, {:.17g}, {:.17g}]", v.x, v.y, v.z); };
  auto b3 = [](const std::array<bool, 3>& b) {
    return fmt::format("[{}, {}, {}]", b[0], b[1], b[2]);
  };
  o += fmt::format("# Resolved scene (written by caisson from {})\n", s.file);
  o += fmt::format("[scene]\nname = \"{}\"\ndescription = \"{}\"\n\n", s.name, s.description);
  o += fmt::format("[domain]\nsize_m = {}\nperiodic = {}\n\n", v3(s.size_m), b3(s.periodic));
  o += fmt::format("[resolution]\ndx_m = {:.17g}\ndt_s = {:.17g}\n\n", s.lattice.dx_m, s.lattice.dt_s);
  const FluidSpec& f = s.fluid;
  o += fmt::format(
      "[fluid]\ndensity_kg_m3 = {:.17g}\nkinematic_viscosity_m2_s = {:.17g}\nlattice = \"{}\"\ncollision = \"{}\"\n"
      "magic = {:.17g}\nles = {}\nsmagorinsky_constant = {:.17g}\nbody_acceleration_m_s2 = {}\n"
      "initial_velocity_m_s = {}\ninitial_pressure_Pa = {:.17g}\n\n",
      f.density_kg_m3, f.kinematic_viscosity_m2_s, to_string(f.lattice), to_string(f.collision), f.magic, f.les,
      f.smagorinsky_constant, v3(f.body_acceleration_m_s2), v3(f.initial_velocity_m_s), f.initial_pressure_Pa);
  for (auto& b : s.boundaries) {
    o += fmt::format("[[boundary]]\nface = \"{}\"\ntype = \"{}\"\n", to_string(b.face), to_string(b.type));
    if (b.suction) o += "suction = true\n";
    else if (b.type == BcType::Velocity) o += fmt::format("velocity_m_s = {}\n", v3(b.velocity_m_s));
    if (b.type == BcType::Pressure) o += fmt::format("pressure_Pa = {:.17g}\n", b.pressure_Pa);
    if (b.limited) o += fmt::format("from_m = {}\nto_m = {}\n", v3(b.from_m), v3(b.to_m));
    o += "\n";
  }
  if (s.suction.enabled)
    o += fmt::format("[suction]\nvelocity_m_s = {:.17g}\nalpha = {:.17g}\nbucket_radius_m = {:.17g}\nramp_s = {:.17g}\n\n",
                     s.suction.velocity_m_s, s.suction.alpha, s.suction.bucket_radius_m, s.suction.ramp_s);
  for (auto& ob : s.obstacles) o += fmt::format("[[obstacle]]\nmin_m = {}\nmax_m = {}\n\n", v3(ob.min_m), v3(ob.max_m));
  if (s.wall.present) {
    o += fmt::format("[wall]\nmin_m = {}\nmax_m = {}\nmode = \"{}\"\n", v3(s.wall.min_m), v3(s.wall.max_m),
                     s.wall.free ? "free" : "fixed");
    if (s.wall.free) o += fmt::format("force_N = {:.17g}\nmass_kg = {:.17g}\n", s.wall.force_N, s.wall.mass_kg);
    o += "\n";
  }
  o += particles_to_toml(s);
  o += fmt::format("[coupling]\nsolid_operator = \"{}\"\nweighting = \"{}\"\noverlap_samples = {}\n"
                   "remap_distance_cells = {:.17g}\n\n", to_string(s.coupling.solid_operator),
                   to_string(s.coupling.weighting), s.coupling.overlap_samples, s.coupling.remap_distance_cells);
  const WatchdogSpec& w = s.watchdog;
  o += fmt::format("[watchdog]\nenabled = {}\nevery_steps = {}\nmax_mach = {:.17g}\ndensity_min = {:.17g}\n"
                   "density_max = {:.17g}\nmax_overlap_fraction = {:.17g}\n\n", w.enabled, w.every_steps, w.max_mach,
                   w.density_min, w.density_max, w.max_overlap_fraction);
  o += "[run]\n";
  if (s.steps > 0) o += fmt::format("steps = {}\n", s.steps);
  else o += fmt::format("time_s = {:.17g}\n", s.time_s);
  o += fmt::format("\n[output]\nevery_steps = {}\nmonitors = [", s.output_every);
  for (size_t i = 0; i < s.monitors.size(); ++i) o += fmt::format("{}\"{}\"", i ? ", " : "", s.monitors[i]);
  o += "]\n";
  return o;
}

std::string describe_remap(double d) {
  return d > 0 ? fmt::format("a grain mapped again once it moved {:.6g} cells", d)
               : std::string("every grain mapped every step");
}

std::string describe_scene(const Scene& s, const std::string& backend, const std::string& precision) {
  const LatticeScene& L = s.lattice;
  int q = s.fluid.lattice == LatticeKind::D3Q27 ? 27 : 19;
  int bytes = precision == "double" ? 8 : precision == "half" ? 2 : 4;
  double cells_with_halo = double(L.nx + 2) * (L.ny + 2) * (L.nz + 2);
  double per_cell = q * bytes + 1;  // one in-place population array (AA pattern) + one flag byte
  // The coupling's per-cell slots (coupling/psm.hpp: a count byte, and 4 slots of solid id and fraction, 4 bytes
  // each; a byte per 256-cell tile) where grains or a moving wall are mapped onto the cells.
  const bool coupled = s.particles.present || (s.wall.present && s.wall.free);
  const double slots = coupled ? 1 + 4 * (4 + 4) + 1.0 / 256 : 0;
  per_cell += slots;
  std::string o;
  o += fmt::format("scene        {}  ({})\n", s.name, s.file);
  if (!s.description.empty()) o += fmt::format("             {}\n", s.description);
  o += fmt::format("domain       {:.6g} x {:.6g} x {:.6g} m  ->  {} x {} x {} cells ({:.4g} M), periodic x:{} y:{} z:{}\n",
                   s.size_m.x, s.size_m.y, s.size_m.z, L.nx, L.ny, L.nz, double(L.nx) * L.ny * L.nz / 1e6,
                   s.periodic[0], s.periodic[1], s.periodic[2]);
  o += fmt::format("dx           {:.6g} m   ({})\n", L.dx_m, s.dx_rule);
  o += fmt::format("dt           {:.6g} s   ({})\n", L.dt_s, s.dt_rule);
  o += fmt::format("fluid        rho {:.6g} kg/m^3, nu {:.6g} m^2/s  ->  nu {:.6g}, tau {:.6g} (lattice)\n",
                   s.fluid.density_kg_m3, s.fluid.kinematic_viscosity_m2_s, L.nu, L.tau);
  o += fmt::format("lattice      {} {} (magic {:.6g}){}\n", to_string(s.fluid.lattice), to_string(s.fluid.collision),
                   s.fluid.magic, s.fluid.les ? fmt::format(", Smagorinsky LES C_S = {}", s.fluid.smagorinsky_constant) : "");
  o += fmt::format("body force   {:.6g} {:.6g} {:.6g} m/s^2  ->  {:.6g} {:.6g} {:.6g} (lattice)\n",
                   s.fluid.body_acceleration_m_s2.x, s.fluid.body_acceleration_m_s2.y, s.fluid.body_acceleration_m_s2.z,
                   L.body_force.x, L.body_force.y, L.body_force.z);
  o += fmt::format("Mach         {:.4g} (largest prescribed velocity {:.4g} m/s = {:.4g} lattice)\n", L.mach(),
                   L.max_velocity * L.velocity_scale(), L.max_velocity);
  o += fmt::format("scales       velocity {:.6g} m/s, pressure {:.6g} Pa, force {:.6g} N per lattice unit\n",
                   L.velocity_scale(), L.pressure_scale(), L.force_scale());
  for (auto& b : s.boundaries) {
    o += fmt::format("boundary     {} {}", to_string(b.face), to_string(b.type));
    if (b.suction) o += " (suction)";
    else if (b.type == BcType::Velocity)
      o += fmt::format(" u = ({:.4g}, {:.4g}, {:.4g}) m/s", b.velocity_m_s.x, b.velocity_m_s.y, b.velocity_m_s.z);
    if (b.type == BcType::Pressure)
      o += fmt::format(" p = {:.6g} Pa (rho = {:.8g})", b.pressure_Pa, L.density_from_pressure(b.pressure_Pa));
    if (b.limited)
      o += fmt::format(" on [{:.4g},{:.4g},{:.4g}]..[{:.4g},{:.4g},{:.4g}] m", b.from_m.x, b.from_m.y, b.from_m.z,
                       b.to_m.x, b.to_m.y, b.to_m.z);
    o += "\n";
  }
  if (s.suction.enabled)
    o += fmt::format("suction      u = {:.6g} m/s (Q = {:.4g} L/min at alpha {:.3g}, A_bucket = pi {:.3g}^2 m^2) = {:.4g} "
                     "lattice{}\n", s.suction.velocity_m_s, s.suction.flow_rate_from_velocity(s.suction.velocity_m_s),
                     s.suction.alpha, s.suction.bucket_radius_m, s.suction.velocity_m_s / L.velocity_scale(),
                     s.suction.ramp_s > 0 ? fmt::format(", ramped over {:.4g} s", s.suction.ramp_s) : "");
  o += fmt::format("obstacles    {}\n", s.obstacles.size());
  if (s.wall.present) {
    const WallSpec& w = s.wall;
    o += fmt::format("wall         [{:.4g},{:.4g},{:.4g}]..[{:.4g},{:.4g},{:.4g}] m, tip at z = {:.4g} m ({:.1f} cells), ",
                     w.min_m.x, w.min_m.y, w.min_m.z, w.max_m.x, w.max_m.y, w.max_m.z, w.tip_m(), w.tip_m() / L.dx_m);
    if (w.free)
      o += fmt::format("free along z: force {:.4g} N down, mass {:.4g} kg; the fluid sees it as a moving coupled box\n",
                       w.force_N, w.mass_kg);
    else
      o += "fixed; the fluid sees it as a no-slip obstacle\n";
  }
  o += describe_particles(s);
  {
    std::string m;
    for (auto& k : s.monitors) m += (m.empty() ? "" : ", ") + k;
    o += fmt::format("monitors     {}\n", m);
  }
  o += fmt::format("coupling     partially saturated cells: {} operator, B from {}, overlap {}, {}\n",
                   to_string(s.coupling.solid_operator), to_string(s.coupling.weighting),
                   s.coupling.overlap_samples ? fmt::format("{}^3 sub-samples", s.coupling.overlap_samples)
                                              : std::string("linear approximation"),
                   describe_remap(s.coupling.remap_distance_cells));
  o += fmt::format("run          {} steps ({:.6g} s simulated), output every {} steps\n", s.total_steps(),
                   s.total_steps() * L.dt_s, s.output_every);
  o += fmt::format("kernels      stream-collide {} {}{}{} (AA pattern, in place); halo exchange{}\n",
                   to_string(s.fluid.lattice), to_string(s.fluid.collision), s.fluid.les ? " +LES" : "",
                   norm(L.body_force) > 0 ? " +force" : "",
                   (s.periodic[0] || s.periodic[1] || s.periodic[2]) ? " (periodic)" : " (none needed)");
  o += fmt::format("memory       {:.4g} bytes/cell ({} {} populations + flags{}), {:.4g} MB on the {} backend ({})\n",
                   per_cell, q, precision, coupled ? " + the coupling's slots" : "", per_cell * cells_with_halo / 1e6,
                   backend, precision);
  return o;
}

}  // namespace caisson
