// DemSystem: the backend choice and the checks every configuration passes before it runs.
#include "grains/dem_system.hpp"
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include "core/error.hpp"
#include "grains/dem_types.hpp"

namespace caisson {

void check_dem_state_sizes(const DemState& s, size_t n, size_t boxes_per_particle, size_t history_per_particle,
                           const char* whose) {
  const size_t nh = n * history_per_particle, nb = n * boxes_per_particle;
  auto need = [&](size_t got, size_t want, const char* what) {
    if (got != want)
      throw InputError(fmt::format("dem state: {} values of {}, {} of {} particles needs {}", got, what, whose, n, want));
  };
  need(s.radius.size(), n, "radius");
  need(s.position.size(), n, "position");
  need(s.velocity.size(), n, "velocity");
  need(s.angular_velocity.size(), n, "angular velocity");
  need(s.force.size(), n, "force");
  need(s.torque.size(), n, "torque");
  need(s.displacement.size(), n, "displacement");
  need(s.external_force.size(), n, "external force");
  need(s.hydro_force.size(), n, "hydrodynamic force");
  need(s.hydro_torque.size(), n, "hydrodynamic torque");
  need(s.coordination.size(), n, "coordination");
  need(s.contact_force_sum.size(), n, "contact-force sum");
  need(s.max_overlap.size(), n, "largest overlap");
  need(s.box_force.size(), nb, "box force");
  need(s.history_partner.size(), nh, "contact history partner");
  need(s.history_spring.size(), nh, "contact history spring");
}

int neighbour_list_slots(double rmin, double rmax, double skin) {
  if (!(rmin > 0) || !(rmax >= rmin) || !(skin >= 0))
    throw InputError(fmt::format("neighbour list: radii {:.6g} to {:.6g} and skin {:.6g}, expected 0 < rmin <= rmax and "
                                 "skin >= 0", rmin, rmax, skin));
  const double h = kListOverlap * rmin;
  // (the build lists a pair within 1e-9 of the square of its reach beyond it: the skin widened by that much)
  const double s = skin + 1e-9 * (2 * rmax + skin);
  const double outer = rmax + s + 2 * rmin - h, inner = rmax - h, ball = rmin - h;
  const double bound = (outer * outer * outer - inner * inner * inner) / (ball * ball * ball);
  if (!(bound < 1e6)) throw InputError(fmt::format("neighbour list: {:.3g} slots a particle for radii {:.6g} to {:.6g}"
                                                   " (too wide a size ratio for a list)", bound, rmin, rmax));
  const int slots = int(std::floor(bound));
  return (slots + 7) / 8 * 8;
}

int dem_short_periodic_axis(const DemConfig& cfg, double cell) {
  for (int a = 0; a < 3; ++a)
    if (cfg.periodic[a] && std::floor((cfg.hi[a] - cfg.lo[a]) / cell) < 3) return a;
  return -1;
}

GridGeom dem_cell_grid(const DemConfig& cfg, double cell) {
  GridGeom grid;
  const int short_axis = dem_short_periodic_axis(cfg, cell);
  for (int a = 0; a < 3; ++a) {
    const double L = cfg.hi[a] - cfg.lo[a];
    grid.lo[a] = cfg.lo[a];
    if (cfg.periodic[a]) {
      grid.n[a] = int(std::floor(L / cell));
      if (a == short_axis)
        throw InputError(fmt::format("dem: periodic axis {} is {:.4g} long, less than 3 cells of {:.4g} (the "
                                     "largest diameter, with the neighbour list's skin where CAISSON_DEM_LIST names "
                                     "one)", "xyz"[a], L, cell));
      grid.inv_cell[a] = grid.n[a] / L;
      grid.periodic[a] = 1;
      grid.period[a] = L;
    } else {
      grid.n[a] = std::max(1, int(std::ceil(L / cell)));
      grid.inv_cell[a] = 1.0 / cell;
    }
  }
  if (double(grid.n[0]) * grid.n[1] * grid.n[2] > 2e8)
    throw InputError(fmt::format("dem: the cell grid {} x {} x {} is too large", grid.n[0], grid.n[1], grid.n[2]));
  return grid;
}

std::unique_ptr<DemSystem> DemSystem::create(const DemConfig& c, const Spheres& s, Backend b) {
  require_backend(b);
  if (b == Backend::Cuda) return make_dem_cuda(c, s);
  return make_dem_cpu(c, s);
}

#ifndef CAISSON_HAVE_CUDA
std::unique_ptr<DemSystem> make_dem_cuda(const DemConfig&, const Spheres&) {
  throw CapabilityError("dem: this build has no CUDA backend");
}
#endif

void add_domain_planes(DemConfig& c, bool top) {
  for (int a = 0; a < 3; ++a) {
    if (c.periodic[a]) continue;
    Vec3 n;
    n[a] = 1;
    c.planes.push_back({c.lo, n});
    if (a == 2 && !top) continue;
    n[a] = -1;
    c.planes.push_back({c.hi, n});
  }
}

void check_dem_config(const DemConfig& c, const Spheres& s, const std::string& where) {
  auto fail = [&](const std::string& what) { throw InputError(fmt::format("{}: {}", where, what)); };
  if (!(c.collision_time > 0)) fail(fmt::format("collision time must be positive (got {})", c.collision_time));
  if (!(c.dt > 0)) fail(fmt::format("time step must be positive (got {})", c.dt));
  if (c.dt > c.collision_time / 10 * (1 + 1e-12))
    fail(fmt::format("DEM time step {:.4g} exceeds T_C / 10 = {:.4g} (collision time {:.4g}); add sub-steps or "
                     "lengthen the collision time", c.dt, c.collision_time / 10, c.collision_time));
  if (!(c.restitution > 0 && c.restitution <= 1)) fail(fmt::format("restitution must be in (0, 1] (got {})", c.restitution));
  if (!(c.friction >= 0)) fail(fmt::format("friction must not be negative (got {})", c.friction));
  if (!(c.poisson > -1 && c.poisson < 1)) fail(fmt::format("Poisson ratio must be in (-1, 1) (got {})", c.poisson));
  if (c.planes.size() > size_t(kMaxPlanes)) fail(fmt::format("{} planes (at most {})", c.planes.size(), kMaxPlanes));
  if (c.boxes.size() > size_t(kMaxBoxes)) fail(fmt::format("{} boxes (at most {})", c.boxes.size(), kMaxBoxes));
  for (auto& b : c.boxes) {
    for (int a = 0; a < 3; ++a)
      if (!(b.hi[a] > b.lo[a])) fail("a box must have hi above lo on every axis");
    if (b.free_z && !(b.mass > 0)) fail("a box free along z needs a positive mass");
  }
  for (auto& p : c.planes)
    if (std::abs(std::sqrt(dot(p.normal, p.normal)) - 1) > 1e-9) fail("a plane normal must be a unit vector");
  for (int a = 0; a < 3; ++a)
    if (!(c.hi[a] > c.lo[a])) fail("the domain must have hi above lo on every axis");
  const size_t n = s.size();
  if (s.density.size() != n || s.position.size() != n || s.velocity.size() != n || s.angular_velocity.size() != n)
    fail("the particle arrays differ in length");
  if (n > size_t(1) << 30) fail("too many particles");
  for (size_t i = 0; i < n; ++i) {
    if (!(s.radius[i] > 0) || !std::isfinite(s.radius[i])) fail(fmt::format("particle {}: radius {} is not positive", i, s.radius[i]));
    if (!(s.density[i] > 0) || !std::isfinite(s.density[i])) fail(fmt::format("particle {}: density {} is not positive", i, s.density[i]));
    for (int a = 0; a < 3; ++a)
      if (!std::isfinite(s.position[i][a])) fail(fmt::format("particle {}: position is not finite", i));
  }
}

}  // namespace caisson
