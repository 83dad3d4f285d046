// `caisson bed SCENE.toml [--out FILE]`: generate and settle the scene's bed, write the bed file, report.
#include <fmt/format.h>
#include "core/error.hpp"
#include "grains/bed.hpp"

namespace caisson {

int run_bed_command(const std::string& scene_path, const std::string& out, const std::string& backend_name,
                    const std::vector<std::string>& sets) {
  Scene scene = load_scene(scene_path, sets);
  Backend backend = parse_backend(backend_name);
  require_backend(backend);
  const std::string file = out.empty() ? scene.name + "_bed.csv" : out;
  BedReport rep;
  Spheres bed = generate_bed(scene, backend, rep, [](const std::string& m) { fmt::print(stderr, "{}\n", m); });
  const ParticleSpec& p = scene.particles;
  std::vector<std::string> meta = {
      fmt::format("scene = {}", scene.file),
      fmt::format("domain_m = {:.9g} {:.9g} {:.9g}", scene.size_m.x, scene.size_m.y, scene.size_m.z),
      fmt::format("periodic = {} {} {}", scene.periodic[0], scene.periodic[1], scene.periodic[2]),
      fmt::format("diameter_m = {:.6g} .. {:.6g} (uniform), density_kg_m3 = {:.6g}", p.diameter_min_m, p.diameter_max_m,
                  p.density_kg_m3),
      fmt::format("spheres = {} (placed {}, removed at the wall {}, above the domain {})", rep.spheres, rep.placed,
                  rep.removed_at_wall, rep.removed_above),
      fmt::format("porosity = {:.4f} (slab {:.4g} < z < {:.4g} m, wall boxes excluded)", rep.porosity, rep.porosity_zlo,
                  rep.porosity_zhi),
      fmt::format("bed_height_m = {:.6g} (99th percentile of sphere tops)", rep.bed_height),
      fmt::format("max_overlap = {:.4g} (of the smaller diameter)", rep.max_overlap),
      fmt::format("settled = {} (kinetic ratio {:.3g} after {:.3g} s), {} (kinetic ratio {:.3g} after {:.3g} s)",
                  rep.first.settled, rep.first.kinetic_ratio, rep.first.time, rep.second.settled,
                  rep.second.kinetic_ratio, rep.second.time),
  };
  write_bed_file(file, bed, meta);
  fmt::print("bed file     {}\n", file);
  fmt::print("spheres      {} (placed {}, removed at the wall {}, above the domain {})\n", rep.spheres, rep.placed,
             rep.removed_at_wall, rep.removed_above);
  fmt::print("porosity     {:.4f} (slab {:.4g} < z < {:.4g} m)\n", rep.porosity, rep.porosity_zlo, rep.porosity_zhi);
  fmt::print("bed height   {:.5g} m\n", rep.bed_height);
  fmt::print("max overlap  {:.4g} of the smaller diameter (tolerance {:.4g})\n", rep.max_overlap, p.bed.overlap_tolerance);
  fmt::print("time         {:.1f} s on {}\n", rep.wall_seconds, to_string(backend));
  if (!rep.first.settled || !rep.second.settled) {
    fmt::print(stderr, "caisson: bed: not at rest within bed.max_time_s = {} s (kinetic ratio {:.3g} > {:.3g})\n",
               p.bed.max_time_s, std::max(rep.first.kinetic_ratio, rep.second.kinetic_ratio),
               p.bed.kinetic_energy_threshold);
    return 1;
  }
  if (rep.max_overlap > p.bed.overlap_tolerance) {
    fmt::print(stderr, "caisson: bed: largest overlap {:.3g} above bed.overlap_tolerance {:.3g}\n", rep.max_overlap,
               p.bed.overlap_tolerance);
    return 1;
  }
  return 0;
}

}  // namespace caisson
