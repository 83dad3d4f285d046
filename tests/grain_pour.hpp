#pragma once
// What the grains' tests share (test_grains, test_grains_gpu): the pour, n spheres of 2.7 to 3.3 mm on a jittered
// lattice over a floor, periodic along x, gravity and the seed's contact law with T_C = 40 dt, colliding from the first
// steps on; and the differences between two systems' states.
#include <algorithm>
#include "grains/bed.hpp"
#include "grains/dem_system.hpp"
#include "grains/dem_types.hpp"

namespace caisson {

inline void pour_bed(long long n, DemConfig& c, Spheres& s) {
  const double side = 10 * 3e-3;
  LooseSpec L;
  L.lo = {0, 0, 0};
  L.hi = {side, side, 1};
  L.diameter_min = 2.7e-3, L.diameter_max = 3.3e-3, L.density = 2650;
  L.count = n;
  L.seed = 11;
  L.spacing = 1.02;
  L.jitter_speed = 0.2;
  L.periodic = {true, false, false};
  s = loose_spheres(L);
  for (auto& x : s.position) x.z -= 0.5 * 1.02 * 3.3e-3 - 0.5 * 3.3e-3 + 1e-5;  // bottom row just above the floor
  double top = 0;
  for (auto& x : s.position) top = std::max(top, x.z);
  c.collision_time = 8.8e-4;
  c.restitution = 0.926;
  c.friction = 0.16;
  c.poisson = 0.245;
  c.dt = 8.8e-4 / 40;
  c.gravity = {0, 0, -9.81};
  c.lo = {0, 0, 0};
  c.hi = {side, side, top + 3.3e-3};
  c.periodic = {true, false, false};
  add_domain_planes(c, false);
}

// The largest differences of positions, speeds and spins between systems a and b, with a's largest displacement,
// speed and spin as their scales.
struct StateDifference {
  double dx = 0, dv = 0, dw = 0, xs = 0, vs = 0, ws = 0;
};
inline StateDifference state_difference(const DemSystem& a, const DemSystem& b) {
  StateDifference d;
  const Spheres x = a.state(), y = b.state();
  const auto disp = a.displacements();
  for (size_t i = 0; i < x.size(); ++i) {
    d.dx = std::max(d.dx, length(x.position[i] - y.position[i]));
    d.dv = std::max(d.dv, length(x.velocity[i] - y.velocity[i]));
    d.dw = std::max(d.dw, length(x.angular_velocity[i] - y.angular_velocity[i]));
    d.xs = std::max(d.xs, length(disp[i]));
    d.vs = std::max(d.vs, length(x.velocity[i]));
    d.ws = std::max(d.ws, length(x.angular_velocity[i]));
  }
  return d;
}

}  // namespace caisson
