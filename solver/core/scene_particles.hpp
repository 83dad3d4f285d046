#pragma once
// The particle part of a scene: [particles], [dem] and [bed] sections, SI units.
//
// [particles]  density_kg_m3, diameter_min_m, diameter_max_m (uniform distribution of diameters),
//              count or fill_height_m (with porosity, default 0.36), seed; or bed_file = "FILE" (a settled bed
//              written by `caisson bed`); region_min_m / region_max_m: where spheres are poured (default: domain)
// [dem]        friction (mu_p), restitution (e), poisson_ratio (nu_p), collision_time_s or collision_time_steps
//              (a multiple of the fluid dt), substeps (DEM steps per fluid step), gravity_m_s2, buoyancy
// [bed]        kinetic_energy_threshold (mean kinetic energy per sphere over m g D of the mean sphere),
//              max_time_s, dt_s (DEM step for settling; default the DEM step of the run),
//              overlap_tolerance (largest overlap a bed file may have, fraction of the smaller diameter),
//              push_wall, push_speed_m_s (push the wall in from above instead of cutting it out)
//              particles.fixed = true holds the grains in place (a porous solid: checks of the flow against Darcy)
#include <string>
#include "core/vec3.hpp"

namespace caisson {

struct Scene;
class TomlReader;

struct DemSpec {
  double friction = 0.5, restitution = 0.9, poisson_ratio = 0.25;
  double collision_time_s = 0;  // resolved: from collision_time_s or collision_time_steps * dt
  int substeps = 1;
  bool substeps_auto = false;   // not given: the fewest with dt / substeps <= T_C / 10
  double dt_s = 0;              // resolved DEM step: fluid dt / substeps
  Vec3 gravity_m_s2{0, 0, -9.81};
  bool buoyancy = false;        // rho_f V g against gravity, rho_f = fluid.density_kg_m3
};

struct BedSpec {
  double kinetic_energy_threshold = 1e-6;
  double max_time_s = 3.0;
  double dt_s = 0;               // 0: dem.dt_s
  double overlap_tolerance = 0.02;
  // push_wall: the wall is pushed into the settled bed from above its surface at push_speed_m_s (C5*, "pushed")
  // instead of being placed and the spheres it overlaps deleted ("wished in place").
  bool push_wall = false;
  double push_speed_m_s = 0.05;
};

struct ParticleSpec {
  bool present = false;          // the scene has a [particles] section
  double density_kg_m3 = 2650;
  double diameter_min_m = 0, diameter_max_m = 0;
  long long count = 0;           // resolved from fill_height_m when that is given
  double fill_height_m = 0, porosity = 0.36;
  Vec3 region_min_m, region_max_m;
  long long seed = 1;
  std::string bed_file;          // resolved relative to the scene file
  bool fixed = false;            // grains held where the bed puts them (the DEM does not run; a fixed wall only)
  DemSpec dem;
  BedSpec bed;
  double mean_diameter() const { return 0.5 * (diameter_min_m + diameter_max_m); }
};

// Reads [particles], [dem] and [bed] (after [domain] and [resolution]); throws InputError on any defect.
void read_particle_sections(const TomlReader& r, Scene& s);
// The particle sections as TOML (part of scene_to_toml; the bed file as an absolute path).
std::string particles_to_toml(const Scene& s);
// `caisson info` lines for the particle part (empty when the scene has none).
std::string describe_particles(const Scene& s);

}  // namespace caisson
