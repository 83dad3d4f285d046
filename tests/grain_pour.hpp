#pragma once
// The pour the grains' tests share (test_grains, test_grains_gpu): n spheres of 2.7 to 3.3 mm on a jittered lattice
// over a floor, periodic along x, gravity and the seed's contact law with T_C = 40 dt, colliding from the first steps
// on.
#include <algorithm>
#include "grains/bed.hpp"
#include "grains/dem_system.hpp"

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

}  // namespace caisson
