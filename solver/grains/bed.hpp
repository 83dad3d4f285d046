#pragma once
// Particle beds: a loose initial arrangement, settling under gravity, porosity and overlap measures, the
// bed file (format below) and `caisson bed` (generate_bed).
//
// Bed file, format 1 (plain text, CSV):
//   line 1:       # caisson-bed 1
//   then:         comment lines starting with '#' (free text and "# key = value" metadata)
//   header row:   x_m,y_m,z_m,radius_m,density_kg_m3
//   data rows:    one sphere per row, SI units (centre, radius, density)
// A reader rejects (InputError, exit 2) a wrong first line, a wrong header, a row that is not five finite
// numbers with positive radius and density, and spheres that overlap by more than the tolerance.
#include <array>
#include <functional>
#include <string>
#include "backend/backend.hpp"
#include "core/scene.hpp"
#include "grains/dem_system.hpp"

namespace caisson {

struct LooseSpec {
  Vec3 lo, hi;  // x, y extent of the region and its bottom (lo.z); rows go up from lo.z, above hi.z if needed
  double diameter_min = 0, diameter_max = 0, density = 0;
  long long count = 0;
  unsigned long long seed = 1;
  double spacing = 1.1;  // lattice spacing / largest diameter
  double jitter_speed = 0;  // random initial velocity magnitude
  std::array<bool, 3> periodic{{false, false, false}};
};
// Spheres on a jittered cubic lattice, diameters uniform in [min, max] (deterministic for a seed).
Spheres loose_spheres(const LooseSpec& s);

struct SettleReport {
  bool settled = false;
  long long steps = 0;
  double time = 0, kinetic_ratio = 0;  // mean kinetic energy per sphere / (m g D) of the mean sphere
};
// Advances until the kinetic ratio stays below `threshold` (checked every `check_every` steps) or max_time.
SettleReport settle(DemSystem& dem, double threshold, double max_time, int check_every = 200);

// Solid fraction of the slab zlo < z < zhi over the whole lateral domain [lo, hi] (exact: spheres are clipped
// in z; laterally they lie inside the walls, or wrap across periodic faces). Boxes are removed from the volume.
double slab_porosity(const Spheres& s, const Vec3& lo, const Vec3& hi, double zlo, double zhi,
                     const std::vector<BoxWall>& boxes = {});
// Largest sphere-sphere overlap over the smaller diameter (period[a] > 0: axis a wraps); the pair in i, j.
double max_pair_overlap(const Spheres& s, const std::array<double, 3>& period, int* i = nullptr, int* j = nullptr);

void write_bed_file(const std::string& path, const Spheres& s, const std::vector<std::string>& metadata);
// Throws InputError "file:line: problem" for a malformed file or an overlap above `tolerance` (fraction of
// the smaller diameter).
Spheres read_bed_file(const std::string& path, double tolerance, const std::array<double, 3>& period = {0, 0, 0});

// The DEM of a scene in SI units: material, walls (domain faces that are not periodic; no top face when
// `open_top`), the cell grid over the domain extended to `top_z` when that is higher.
DemConfig dem_config(const Scene& scene, double dt, bool open_top, double top_z = 0);

struct BedReport {
  long long placed = 0, removed_at_wall = 0, removed_above = 0, spheres = 0;
  SettleReport first, second;
  double porosity = 0, porosity_zlo = 0, porosity_zhi = 0;
  double max_overlap = 0, bed_height = 0;
  double wall_seconds = 0;
};
// `caisson bed`: pour, settle, cut the wall boxes (scene obstacles) out, add them as walls, settle again.
Spheres generate_bed(const Scene& scene, Backend backend, BedReport& report,
                     const std::function<void(const std::string&)>& log = {});
// The `caisson bed` command (bed_command.cpp): exit 0, or 1 when the bed did not come to rest or overlaps.
int run_bed_command(const std::string& scene, const std::string& out, const std::string& backend,
                    const std::vector<std::string>& sets);

}  // namespace caisson
