#include "grains/bed.hpp"
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <random>
#include <sstream>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

namespace {
constexpr double kPi = 3.14159265358979323846;
double sphere_mass(double r, double rho) { return rho * 4.0 / 3.0 * kPi * r * r * r; }
}  // namespace

Spheres loose_spheres(const LooseSpec& L) {
  Spheres s;
  std::mt19937_64 rng(L.seed);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  const double a = L.spacing * L.diameter_max;
  int n[2];
  for (int k = 0; k < 2; ++k) {
    const double ext = L.hi[k] - L.lo[k];
    // Periodic: the lattice must tile the period; walls: keep a gap of half a spacing at each side.
    n[k] = L.periodic[k] ? int(std::floor(ext / a)) : int(std::floor((ext - 0.1 * a) / a));
    if (n[k] < 1)
      throw InputError(fmt::format("particles: the region is {:.4g} m wide along {}, less than one sphere spacing "
                                   "{:.4g} m", ext, "xy"[k], a));
  }
  const double ax = (L.hi.x - L.lo.x) / n[0], ay = (L.hi.y - L.lo.y) / n[1];
  const double room = 0.5 * (std::min(ax, ay) - L.diameter_max);  // jitter that cannot cause an overlap
  for (long long k = 0; k < L.count; ++k) {
    const long long layer = k / (n[0] * n[1]), in = k % (n[0] * n[1]);
    const int ix = int(in % n[0]), iy = int(in / n[0]);
    const double d = L.diameter_min + (L.diameter_max - L.diameter_min) * u01(rng);
    Vec3 x{L.lo.x + (ix + 0.5) * ax, L.lo.y + (iy + 0.5) * ay, L.lo.z + (layer + 0.5) * a};
    x.x += room * (2 * u01(rng) - 1);
    x.y += room * (2 * u01(rng) - 1);
    Vec3 v{L.jitter_speed * (2 * u01(rng) - 1), L.jitter_speed * (2 * u01(rng) - 1),
           L.jitter_speed * (2 * u01(rng) - 1)};
    s.add(x, 0.5 * d, L.density, v);
  }
  return s;
}

SettleReport settle(DemSystem& dem, double threshold, double max_time, int check_every) {
  SettleReport r;
  const Spheres st = dem.state();
  double m = 0, d = 0;
  for (size_t i = 0; i < st.size(); ++i) m += sphere_mass(st.radius[i], st.density[i]), d += 2 * st.radius[i];
  const size_t n = std::max<size_t>(1, st.size());
  const double g = length(dem.config().gravity);
  const double scale = (m / n) * (g > 0 ? g : 9.81) * (d / n);  // m g D of the mean sphere
  const long long t0 = dem.step_count();
  int calm = 0;
  while ((dem.step_count() - t0) * dem.config().dt < max_time) {
    dem.advance(check_every);
    r.kinetic_ratio = dem.sums().kinetic() / n / scale;
    calm = r.kinetic_ratio < threshold ? calm + 1 : 0;
    if (calm >= 3) {  // below the threshold three checks in a row: at rest, not a bounce's turning point
      r.settled = true;
      break;
    }
  }
  r.steps = dem.step_count() - t0;
  r.time = r.steps * dem.config().dt;
  return r;
}

double slab_porosity(const Spheres& s, const Vec3& lo, const Vec3& hi, double zlo, double zhi,
                     const std::vector<BoxWall>& boxes) {
  double solid = 0;
  for (size_t i = 0; i < s.size(); ++i) {
    const double r = s.radius[i], z0 = s.position[i].z;
    const double a = std::max(zlo, z0 - r), b = std::min(zhi, z0 + r);
    if (b <= a) continue;
    solid += kPi * (r * r * (b - a) - (std::pow(b - z0, 3) - std::pow(a - z0, 3)) / 3);
  }
  double volume = (hi.x - lo.x) * (hi.y - lo.y) * (zhi - zlo);
  for (auto& bx : boxes) {
    double v = 1;
    for (int k = 0; k < 3; ++k) {
      const double l = std::max(bx.lo[k], k == 2 ? zlo : lo[k]), h = std::min(bx.hi[k], k == 2 ? zhi : hi[k]);
      v *= std::max(0.0, h - l);
    }
    volume -= v;
  }
  return 1 - solid / volume;
}

double max_pair_overlap(const Spheres& s, const std::array<double, 3>& period, int* wi, int* wj) {
  const size_t n = s.size();
  if (n < 2) return 0;
  double rmax = 0;
  Vec3 lo = s.position[0], hi = s.position[0];
  for (size_t i = 0; i < n; ++i) {
    rmax = std::max(rmax, s.radius[i]);
    for (int a = 0; a < 3; ++a) lo[a] = std::min(lo[a], s.position[i][a]), hi[a] = std::max(hi[a], s.position[i][a]);
  }
  // Cells of at least a diameter, at most 1024 along an axis and about 8 per sphere in all (coarser cells where the
  // spheres are spread thin, so that neither the grid's memory nor its index arithmetic can blow up; found by
  // fuzzing the bed reader: three tiny spheres 1e14 diameters apart). An axis whose extent is not finite (spheres
  // near +-DBL_MAX) is one cell.
  double ext[3];
  for (int a = 0; a < 3; ++a) ext[a] = hi[a] - lo[a];
  auto cells_along = [&](int a, double c) {
    return std::isfinite(ext[a]) ? std::min(1024.0, std::floor(ext[a] / c) + 1) : 1.0;
  };
  const double cap = std::max(64.0, 8.0 * double(n));
  double cell = 2 * rmax;
  for (int k = 0; k < 4096 && cells_along(0, cell) * cells_along(1, cell) * cells_along(2, cell) > cap; ++k) cell *= 2;
  int nc[3];
  for (int a = 0; a < 3; ++a) nc[a] = int(cells_along(a, cell));
  auto coord = [&](const Vec3& x, int a) {
    const double q = (x[a] - lo[a]) / cell;
    return q >= double(nc[a] - 1) || !(q == q) ? nc[a] - 1 : int(q);
  };
  std::vector<std::pair<long long, int>> order(n);
  for (size_t i = 0; i < n; ++i)
    order[i] = {(long long)(coord(s.position[i], 2) * nc[1] + coord(s.position[i], 1)) * nc[0] +
                    coord(s.position[i], 0), int(i)};
  std::sort(order.begin(), order.end());
  const long long cells = (long long)nc[0] * nc[1] * nc[2];
  std::vector<int> start(cells + 1, 0);
  for (auto& o : order) start[o.first + 1]++;
  for (long long c = 0; c < cells; ++c) start[c + 1] += start[c];
  double worst = 0;
  for (size_t i = 0; i < n; ++i) {
    const Vec3& xi = s.position[i];
    int c[3] = {coord(xi, 0), coord(xi, 1), coord(xi, 2)};
    // Along a periodic axis every cell is a neighbour candidate through the wrap: visit them all then.
    int from[3], to[3];
    for (int a = 0; a < 3; ++a) {
      const bool all = period[a] > 0;
      from[a] = all ? 0 : std::max(0, c[a] - 1);
      to[a] = all ? nc[a] - 1 : std::min(nc[a] - 1, c[a] + 1);
      if (all && nc[a] > 3 && period[a] > 4 * cell) {  // wide period: neighbours and the far border only
        from[a] = std::max(0, c[a] - 1), to[a] = std::min(nc[a] - 1, c[a] + 1);
      }
    }
    auto visit = [&](int cx, int cy, int cz) {
      const long long cc = ((long long)cz * nc[1] + cy) * nc[0] + cx;
      for (int q = start[cc]; q < start[cc + 1]; ++q) {
        const int j = order[q].second;
        if (j <= int(i)) continue;
        Vec3 d = s.position[j] - xi;
        for (int a = 0; a < 3; ++a)
          if (period[a] > 0) d[a] -= period[a] * std::rint(d[a] / period[a]);
        const double ov = s.radius[i] + s.radius[j] - length(d);
        const double ratio = ov / (2 * std::min(s.radius[i], s.radius[j]));
        if (ratio > worst) {
          worst = ratio;
          if (wi) *wi = int(i);
          if (wj) *wj = j;
        }
      }
    };
    // With a wide period, the far border cells are neighbours of the first and last cells too.
    auto range = [&](int a, std::vector<int>& out) {
      out.clear();
      for (int k = from[a]; k <= to[a]; ++k) out.push_back(k);
      if (period[a] > 0 && !(from[a] == 0 && to[a] == nc[a] - 1)) {
        if (c[a] <= 1) out.push_back(nc[a] - 1);
        if (c[a] >= nc[a] - 2) out.push_back(0);
        std::sort(out.begin(), out.end());
        out.erase(std::unique(out.begin(), out.end()), out.end());
      }
    };
    std::vector<int> rx, ry, rz;
    range(0, rx), range(1, ry), range(2, rz);
    for (int cz : rz)
      for (int cy : ry)
        for (int cx : rx) visit(cx, cy, cz);
  }
  return worst;
}

void write_bed_file(const std::string& path, const Spheres& s, const std::vector<std::string>& metadata) {
  std::ofstream o(path);
  if (!o) throw InputError(fmt::format("{}: cannot write the bed file", path));
  o << "# caisson-bed 1\n";
  o << "# one sphere per row, SI units: centre x_m, y_m, z_m [m], radius_m [m], density_kg_m3 [kg/m^3]\n";
  for (auto& m : metadata) o << "# " << m << "\n";
  o << "x_m,y_m,z_m,radius_m,density_kg_m3\n";
  for (size_t i = 0; i < s.size(); ++i)
    o << fmt::format("{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", s.position[i].x, s.position[i].y, s.position[i].z,
                     s.radius[i], s.density[i]);
  if (!o) throw InputError(fmt::format("{}: writing the bed file failed", path));
}

Spheres read_bed_file(const std::string& path, double tolerance, const std::array<double, 3>& period) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open the bed file", path));
  std::string line;
  int ln = 0;
  auto fail = [&](const std::string& what) -> void { throw InputError(fmt::format("{}:{}: {}", path, ln, what)); };
  if (!std::getline(in, line)) fail("empty file (expected \"# caisson-bed 1\")");
  ++ln;
  if (line.rfind("# caisson-bed ", 0) != 0) fail("not a caisson bed file (the first line must be \"# caisson-bed 1\")");
  if (line != "# caisson-bed 1") fail("unsupported bed file format \"" + line.substr(14) + "\" (this build reads 1)");
  bool header = false;
  Spheres s;
  while (std::getline(in, line)) {
    ++ln;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    if (!header) {
      if (line != "x_m,y_m,z_m,radius_m,density_kg_m3")
        fail("expected the header row \"x_m,y_m,z_m,radius_m,density_kg_m3\" (got \"" + line + "\")");
      header = true;
      continue;
    }
    double v[5];
    std::stringstream ss(line);
    std::string field;
    int k = 0;
    while (std::getline(ss, field, ',')) {
      if (k >= 5) fail("more than five columns");
      char* end = nullptr;
      v[k] = std::strtod(field.c_str(), &end);
      if (end == field.c_str() || *end != '\0' || !std::isfinite(v[k]))
        fail(fmt::format("column {}: \"{}\" is not a finite number", k + 1, field));
      ++k;
    }
    if (k != 5) fail(fmt::format("expected five columns, got {}", k));
    if (!(v[3] > 0)) fail(fmt::format("radius {} is not positive", v[3]));
    if (!(v[4] > 0)) fail(fmt::format("density {} is not positive", v[4]));
    s.add({v[0], v[1], v[2]}, v[3], v[4]);
  }
  if (!header) fail("no header row and no spheres");
  if (s.size() == 0) fail("no spheres");
  int i = -1, j = -1;
  const double ov = max_pair_overlap(s, period, &i, &j);
  if (ov > tolerance)
    throw InputError(fmt::format("{}: spheres {} and {} (data rows) overlap by {:.3g} of the smaller diameter, more "
                                 "than the tolerance {:.3g} (bed.overlap_tolerance)", path, i + 1, j + 1, ov, tolerance));
  return s;
}

DemConfig dem_config(const Scene& scene, double dt, bool open_top, double top_z) {
  const ParticleSpec& p = scene.particles;
  DemConfig c;
  c.collision_time = p.dem.collision_time_s;
  c.restitution = p.dem.restitution;
  c.friction = p.dem.friction;
  c.poisson = p.dem.poisson_ratio;
  c.dt = dt;
  c.gravity = p.dem.gravity_m_s2;
  c.fluid_density = p.dem.buoyancy ? scene.fluid.density_kg_m3 : 0.0;
  c.lo = Vec3{};
  c.hi = scene.size_m;
  c.periodic = scene.periodic;
  add_domain_planes(c, !open_top);
  if (top_z > c.hi.z && !c.periodic[2]) c.hi.z = top_z;
  return c;
}

Spheres generate_bed(const Scene& scene, Backend backend, BedReport& rep,
                     const std::function<void(const std::string&)>& log) {
  auto say = [&](const std::string& m) { if (log) log(m); };
  const auto t0 = std::chrono::steady_clock::now();
  const ParticleSpec& p = scene.particles;
  if (!p.present) throw InputError(fmt::format("{}: bed: the scene has no [particles] section", scene.file));
  if (!p.bed_file.empty())
    throw InputError(fmt::format("{}: bed: particles.bed_file is set; `caisson bed` generates a bed from count or "
                                 "fill_height_m", scene.file));
  LooseSpec L;
  L.lo = p.region_min_m;
  L.hi = p.region_max_m;
  L.diameter_min = p.diameter_min_m;
  L.diameter_max = p.diameter_max_m;
  L.density = p.density_kg_m3;
  L.count = p.count;
  L.seed = static_cast<unsigned long long>(p.seed);
  L.jitter_speed = 0.05 * std::sqrt(9.81 * p.diameter_max_m);
  L.periodic = scene.periodic;
  Spheres s = loose_spheres(L);
  rep.placed = static_cast<long long>(s.size());
  double top = 0;
  for (size_t i = 0; i < s.size(); ++i) top = std::max(top, s.position[i].z + 2 * s.radius[i]);
  const BedSpec& b = p.bed;

  // 1. Pour and settle without the wall.
  DemConfig c = dem_config(scene, b.dt_s, true, top);
  say(fmt::format("bed: {} spheres poured from up to z = {:.4g} m, DEM step {:.4g} s (T_C / {:.1f})", s.size(), top,
                  c.dt, c.collision_time / c.dt));
  {
    auto dem = DemSystem::create(c, s, backend);
    rep.first = settle(*dem, b.kinetic_energy_threshold, b.max_time_s);
    s = dem->state();
  }
  say(fmt::format("bed: {} after {:.3g} s ({} steps), kinetic ratio {:.3g}", rep.first.settled ? "at rest" : "NOT at rest",
                  rep.first.time, rep.first.steps, rep.first.kinetic_ratio));

  // 2. Cut the embedded wall boxes out, drop spheres above the domain, add the walls, settle again. With
  //    bed.push_wall the last box (the bucket wall) is not cut out: it starts with its tip above the bed and is
  //    driven down into it at bed.push_speed_m_s (C5*).
  std::vector<ObstacleBox> walls = scene.solid_boxes();
  const bool push = b.push_wall && !walls.empty();
  ObstacleBox pushed;
  double travel = 0;
  if (push) {
    pushed = walls.back();
    walls.pop_back();
    double surface = 0;
    for (size_t i = 0; i < s.size(); ++i)
      if (s.position[i].x + s.radius[i] > pushed.min_m.x && s.position[i].x - s.radius[i] < pushed.max_m.x)
        surface = std::max(surface, s.position[i].z + s.radius[i]);
    travel = std::max(0.0, surface + 0.5 * p.diameter_max_m - pushed.min_m.z);
  }
  Spheres kept;
  for (size_t i = 0; i < s.size(); ++i) {
    bool hit = false;
    for (auto& o : walls) {
      Vec3 q;
      for (int a = 0; a < 3; ++a) q[a] = std::min(std::max(s.position[i][a], o.min_m[a]), o.max_m[a]);
      if (length(q - s.position[i]) < s.radius[i]) hit = true;
    }
    if (hit) { ++rep.removed_at_wall; continue; }
    if (s.position[i].z + s.radius[i] > scene.size_m.z) { ++rep.removed_above; continue; }
    kept.add(s.position[i], s.radius[i], s.density[i]);
  }
  s = kept;
  if (!walls.empty() || push) {
    c = dem_config(scene, b.dt_s, true, std::max(top, scene.size_m.z + travel));
    if (walls.size() + (push ? 1 : 0) > size_t(kMaxBoxes))
      throw InputError(fmt::format("{}: bed: {} obstacles, the DEM takes at most {} boxes", scene.file,
                                   walls.size(), kMaxBoxes));
    for (auto& o : walls) {
      BoxWall w;
      w.lo = o.min_m;
      w.hi = o.max_m;
      c.boxes.push_back(w);
    }
    say(fmt::format("bed: removed {} spheres overlapping the wall box(es), {} above the domain; settling again",
                    rep.removed_at_wall, rep.removed_above));
    if (push) {
      BoxWall w{pushed.min_m, pushed.max_m};
      w.lo.z += travel, w.hi.z += travel;
      w.velocity_z = -b.push_speed_m_s;  // a fixed box driven at a set velocity
      c.boxes.push_back(w);
    }
    auto dem = DemSystem::create(c, s, backend);
    if (push) {
      const int k = int(c.boxes.size()) - 1;
      const long long n = std::llround(travel / b.push_speed_m_s / c.dt);
      say(fmt::format("bed: pushing the wall {:.4g} m into the bed at {:.3g} m/s ({} steps)", travel, b.push_speed_m_s, n));
      dem->advance(int(n));
      BoxWall w = dem->box(k);
      w.velocity_z = 0, w.lo.z = pushed.min_m.z, w.hi.z = pushed.max_m.z;  // exactly where the scene puts it
      dem->set_box(k, w);
    }
    rep.second = settle(*dem, b.kinetic_energy_threshold, b.max_time_s);
    s = dem->state();
    say(fmt::format("bed: {} after {:.3g} s ({} steps), kinetic ratio {:.3g}",
                    rep.second.settled ? "at rest" : "NOT at rest", rep.second.time, rep.second.steps, rep.second.kinetic_ratio));
  } else {
    rep.second = rep.first;
  }
  rep.spheres = static_cast<long long>(s.size());
  // Porosity over the bulk: above two diameters from the floor to two diameters below the mean surface.
  double hmax = 0;
  std::vector<double> tops;
  for (size_t i = 0; i < s.size(); ++i) tops.push_back(s.position[i].z + s.radius[i]);
  std::sort(tops.begin(), tops.end());
  if (!tops.empty()) hmax = tops[size_t(0.99 * (tops.size() - 1))];
  rep.bed_height = hmax;
  rep.porosity_zlo = 2 * p.diameter_max_m;
  rep.porosity_zhi = hmax - 2 * p.diameter_max_m;
  std::vector<BoxWall> boxes;
  for (auto& o : walls) boxes.push_back(BoxWall{o.min_m, o.max_m});
  if (push) boxes.push_back(BoxWall{pushed.min_m, pushed.max_m});
  rep.porosity = rep.porosity_zhi > rep.porosity_zlo
                     ? slab_porosity(s, Vec3{}, scene.size_m, rep.porosity_zlo, rep.porosity_zhi, boxes)
                     : std::nan("");
  std::array<double, 3> period{};
  for (int a = 0; a < 3; ++a) period[a] = scene.periodic[a] ? scene.size_m[a] : 0;
  rep.max_overlap = max_pair_overlap(s, period);
  rep.wall_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return s;
}

}  // namespace caisson
