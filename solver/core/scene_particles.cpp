#include "core/scene_particles.hpp"
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fmt/format.h>
#include "core/scene.hpp"
#include "core/toml_reader.hpp"

namespace caisson {

namespace {
constexpr double kPi = 3.14159265358979323846;
void positive(const TomlReader& r, const std::string& key, double v) {
  if (!(v > 0) || !std::isfinite(v)) r.fail(key, fmt::format("must be positive (got {})", v));
}
}  // namespace

void read_particle_sections(const TomlReader& r, Scene& s) {
  ParticleSpec& p = s.particles;
  p.present = r.has_section("particles");
  if (!p.present) {
    if (r.has_section("dem")) r.fail("dem", "a [dem] section needs a [particles] section");
    if (r.has_section("bed")) r.fail("bed", "a [bed] section needs a [particles] section");
    return;
  }
  p.density_kg_m3 = r.get_double("particles.density_kg_m3");
  positive(r, "particles.density_kg_m3", p.density_kg_m3);
  p.diameter_min_m = r.get_double("particles.diameter_min_m");
  positive(r, "particles.diameter_min_m", p.diameter_min_m);
  p.diameter_max_m = r.get_double("particles.diameter_max_m");
  positive(r, "particles.diameter_max_m", p.diameter_max_m);
  if (p.diameter_max_m < p.diameter_min_m) r.fail("particles.diameter_max_m", "must not be below diameter_min_m");
  p.region_min_m = r.get_vec3("particles.region_min_m", Vec3{});
  p.region_max_m = r.get_vec3("particles.region_max_m", s.size_m);
  for (int a = 0; a < 3; ++a)
    if (!(p.region_max_m[a] > p.region_min_m[a]))
      r.fail("particles.region_max_m", "must be above region_min_m on every axis");
  p.seed = r.get_int("particles.seed", 1);
  p.fixed = r.get_bool("particles.fixed", false);
  p.porosity = r.get_double("particles.porosity", 0.36);
  if (!(p.porosity > 0 && p.porosity < 1)) r.fail("particles.porosity", "must be in (0, 1)");
  const int given = int(r.has("particles.count")) + int(r.has("particles.fill_height_m")) + int(r.has("particles.bed_file"));
  if (given != 1) r.fail("particles", "give exactly one of count, fill_height_m, bed_file");
  if (r.has("particles.count")) {
    p.count = r.get_int("particles.count");
    if (p.count < 1) r.fail("particles.count", "must be at least 1");
  } else if (r.has("particles.fill_height_m")) {
    p.fill_height_m = r.get_double("particles.fill_height_m");
    positive(r, "particles.fill_height_m", p.fill_height_m);
    // Spheres of uniform diameter in [a, b]: mean volume pi/6 (a+b)(a^2+b^2)/4.
    const double a = p.diameter_min_m, b = p.diameter_max_m;
    const double vmean = kPi / 6 * (a + b) * (a * a + b * b) / 4;
    const Vec3 ext = p.region_max_m - p.region_min_m;
    p.count = std::llround((1 - p.porosity) * ext.x * ext.y * p.fill_height_m / vmean);
    if (p.count < 1) r.fail("particles.fill_height_m", "holds no sphere");
  } else {
    std::string f = r.get_string("particles.bed_file");
    std::filesystem::path fp(f);
    if (fp.is_relative() && s.file != "<string>") fp = std::filesystem::path(s.file).parent_path() / fp;
    p.bed_file = fp.string();
  }

  DemSpec& d = p.dem;
  d.friction = r.get_double("dem.friction");
  if (!(d.friction >= 0)) r.fail("dem.friction", "must not be negative");
  d.restitution = r.get_double("dem.restitution");
  if (!(d.restitution > 0 && d.restitution <= 1)) r.fail("dem.restitution", "must be in (0, 1]");
  d.poisson_ratio = r.get_double("dem.poisson_ratio");
  if (!(d.poisson_ratio > -1 && d.poisson_ratio < 0.5)) r.fail("dem.poisson_ratio", "must be in (-1, 0.5)");
  const double dt = s.lattice.dt_s;
  const int tc = int(r.has("dem.collision_time_s")) + int(r.has("dem.collision_time_steps"));
  if (tc != 1) r.fail("dem", "give exactly one of collision_time_s, collision_time_steps");
  if (r.has("dem.collision_time_s")) {
    d.collision_time_s = r.get_double("dem.collision_time_s");
    positive(r, "dem.collision_time_s", d.collision_time_s);
  } else {
    double n = r.get_double("dem.collision_time_steps");
    positive(r, "dem.collision_time_steps", n);
    d.collision_time_s = n * dt;
  }
  // Sub-steps: given, or (absent) the fewest with dt / n <= T_C / 10, so that a scene keeps its grains when its
  // resolution (and so the fluid dt) changes.
  d.substeps_auto = !r.has("dem.substeps");
  d.substeps = d.substeps_auto ? std::max(1, int(std::ceil(10 * dt / d.collision_time_s * (1 - 1e-12))))
                               : int(r.get_int("dem.substeps"));
  if (d.substeps < 1) r.fail("dem.substeps", "must be at least 1");
  d.dt_s = dt / d.substeps;
  d.gravity_m_s2 = r.get_vec3("dem.gravity_m_s2", Vec3{0, 0, -9.81});
  d.buoyancy = r.get_bool("dem.buoyancy", false);
  if (d.dt_s > d.collision_time_s / 10 * (1 + 1e-12))
    r.fail(r.has("dem.substeps") ? "dem.substeps" : "dem",
           fmt::format("the DEM step {:.4g} s (fluid dt / substeps) exceeds T_C / 10 = {:.4g} s; raise substeps to at "
                       "least {}", d.dt_s, d.collision_time_s / 10, int(std::ceil(10 * dt / d.collision_time_s))));

  BedSpec& b = p.bed;
  b.kinetic_energy_threshold = r.get_double("bed.kinetic_energy_threshold", 1e-6);
  positive(r, "bed.kinetic_energy_threshold", b.kinetic_energy_threshold);
  b.max_time_s = r.get_double("bed.max_time_s", 3.0);
  positive(r, "bed.max_time_s", b.max_time_s);
  b.dt_s = r.get_double("bed.dt_s", d.dt_s);
  positive(r, "bed.dt_s", b.dt_s);
  if (b.dt_s > d.collision_time_s / 10 * (1 + 1e-12))
    r.fail("bed.dt_s", fmt::format("{:.4g} s exceeds T_C / 10 = {:.4g} s", b.dt_s, d.collision_time_s / 10));
  b.overlap_tolerance = r.get_double("bed.overlap_tolerance", 0.02);
  positive(r, "bed.overlap_tolerance", b.overlap_tolerance);
  b.push_wall = r.get_bool("bed.push_wall", false);
  b.push_speed_m_s = r.get_double("bed.push_speed_m_s", 0.05);
  positive(r, "bed.push_speed_m_s", b.push_speed_m_s);
}

std::string particles_to_toml(const Scene& s) {
  const ParticleSpec& p = s.particles;
  if (!p.present) return "";
  auto v3 = [](const Vec3& v) { return fmt::format("[{:.17g}, {:.17g}, {:.17g}]", v.x, v.y, v.z); };
  std::string o = fmt::format("[particles]\ndensity_kg_m3 = {:.17g}\ndiameter_min_m = {:.17g}\ndiameter_max_m = {:.17g}\n",
                              p.density_kg_m3, p.diameter_min_m, p.diameter_max_m);
  if (!p.bed_file.empty())
    o += fmt::format("bed_file = \"{}\"\n", std::filesystem::absolute(p.bed_file).string());
  else
    o += fmt::format("count = {}\nseed = {}\nregion_min_m = {}\nregion_max_m = {}\n", p.count, p.seed,
                     v3(p.region_min_m), v3(p.region_max_m));
  o += fmt::format("porosity = {:.17g}\nfixed = {}\n\n", p.porosity, p.fixed);
  const DemSpec& d = p.dem;
  o += fmt::format("[dem]\nfriction = {:.17g}\nrestitution = {:.17g}\npoisson_ratio = {:.17g}\ncollision_time_s = {:.17g}\n"
                   "substeps = {}\ngravity_m_s2 = {}\nbuoyancy = {}\n\n", d.friction, d.restitution, d.poisson_ratio,
                   d.collision_time_s, d.substeps, v3(d.gravity_m_s2), d.buoyancy);
  const BedSpec& b = p.bed;
  o += fmt::format("[bed]\nkinetic_energy_threshold = {:.17g}\nmax_time_s = {:.17g}\ndt_s = {:.17g}\n"
                   "overlap_tolerance = {:.17g}\npush_wall = {}\npush_speed_m_s = {:.17g}\n\n", b.kinetic_energy_threshold,
                   b.max_time_s, b.dt_s, b.overlap_tolerance, b.push_wall, b.push_speed_m_s);
  return o;
}

std::string describe_particles(const Scene& s) {
  const ParticleSpec& p = s.particles;
  if (!p.present) return "";
  std::string o;
  if (p.bed_file.empty())
    o += fmt::format("particles    {} spheres, D {:.4g}..{:.4g} m (uniform), rho {:.6g} kg/m^3\n", p.count,
                     p.diameter_min_m, p.diameter_max_m, p.density_kg_m3);
  else
    o += fmt::format("particles    from the bed file {}, rho {:.6g} kg/m^3\n", p.bed_file, p.density_kg_m3);
  if (p.fixed) o += "             fixed: held in place, the DEM does not run\n";
  const DemSpec& d = p.dem;
  o += fmt::format("dem          mu_p {:.4g}, e {:.4g}, nu_p {:.4g}, T_C {:.4g} s = {:.4g} DEM steps of {:.4g} s "
                   "({} per fluid step{}), buoyancy {}\n",
                   d.friction, d.restitution, d.poisson_ratio, d.collision_time_s, d.collision_time_s / d.dt_s, d.dt_s,
                   d.substeps, d.substeps_auto ? ", auto: the fewest with dt / n <= T_C / 10" : "", d.buoyancy ? "on" : "off");
  return o;
}

}  // namespace caisson
