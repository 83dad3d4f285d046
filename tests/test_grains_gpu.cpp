// Grains on the GPU against the CPU reference: the same kernels, the same contact order (stable sort by
// cell, then id), so a 1000-sphere pour agrees to 1e-5 over 1000 steps (only FMA contraction and the
// order of floating-point sums inside nvcc's code differ).
#include <cmath>
#include <cstdio>
#include <gtest/gtest.h>
#include "grains/bed.hpp"
#include "grains/dem_system.hpp"

using namespace caisson;

namespace {
struct Pour {
  DemConfig c;
  Spheres s;
};
Pour pour(long long n) {
  Pour p;
  const double D = 3e-3, side = 10 * D;
  LooseSpec L;
  L.lo = {0, 0, 0};
  L.hi = {side, side, 1};
  L.diameter_min = 2.7e-3, L.diameter_max = 3.3e-3, L.density = 2650;
  L.count = n;
  L.seed = 11;
  L.spacing = 1.02;
  L.jitter_speed = 0.2;  // collisions from the first steps on
  L.periodic = {true, false, false};
  p.s = loose_spheres(L);
  for (auto& x : p.s.position) x.z -= 0.5 * 1.02 * 3.3e-3 - 0.5 * 3.3e-3 + 1e-5;  // bottom row just above the floor
  double top = 0;
  for (auto& x : p.s.position) top = std::max(top, x.z);
  p.c.collision_time = 8.8e-4;
  p.c.restitution = 0.926;
  p.c.friction = 0.16;
  p.c.poisson = 0.245;
  p.c.dt = 8.8e-4 / 40;
  p.c.gravity = {0, 0, -9.81};
  p.c.lo = {0, 0, 0};
  p.c.hi = {side, side, top + 3.3e-3};
  p.c.periodic = {true, false, false};
  add_domain_planes(p.c, false);
  return p;
}
}  // namespace

TEST(GrainsGpu, PourMatchesCpu) {
  ASSERT_TRUE(cuda_device_available());
  Pour p = pour(1000);
  auto cpu = DemSystem::create(p.c, p.s, Backend::Cpu);
  auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
  long long contacts = 0;
  for (int k = 0; k < 10; ++k) {
    cpu->advance(100);
    gpu->advance(100);
    contacts += (long long)cpu->contacts().size();
  }
  const Spheres a = cpu->state(), b = gpu->state();
  const auto da = cpu->displacements();
  double dx = 0, dv = 0, dw = 0, xs = 0, vs = 0, ws = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    dx = std::max(dx, length(a.position[i] - b.position[i]));
    dv = std::max(dv, length(a.velocity[i] - b.velocity[i]));
    dw = std::max(dw, length(a.angular_velocity[i] - b.angular_velocity[i]));
    xs = std::max(xs, length(da[i]));
    vs = std::max(vs, length(a.velocity[i]));
    ws = std::max(ws, length(a.angular_velocity[i]));
  }
  std::printf("  1000 steps, %lld contacts sampled: max |dx| %.3e of largest displacement %.3e; |dv| %.3e of %.3e; "
              "|dw| %.3e of %.3e\n", contacts, dx, xs, dv, vs, dw, ws);
  EXPECT_GT(contacts, 1000);
  EXPECT_LT(dx, 1e-5 * xs);
  EXPECT_LT(dv, 1e-5 * vs);
  EXPECT_LT(dw, 1e-5 * ws);
  EXPECT_EQ(cpu->coordination(), gpu->coordination());
}

TEST(GrainsGpu, FreeBoxAndSubCyclingMatchCpu) {
  ASSERT_TRUE(cuda_device_available());
  Pour p = pour(300);
  BoxWall w;
  w.lo = {0.01, 0.0, 0.004};
  w.hi = {0.02, 0.03, 0.03};
  w.free_z = true;
  w.mass = 1e-3;
  w.applied_force_z = -5e-3;
  p.c.boxes.push_back(w);
  auto cpu = DemSystem::create(p.c, p.s, Backend::Cpu);
  auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
  std::vector<Vec3> f(p.s.size(), Vec3{1e-5, 0, 2e-5}), t(p.s.size(), Vec3{0, 1e-9, 0});
  cpu->set_hydrodynamic(f, t);
  gpu->set_hydrodynamic(f, t);
  for (int k = 0; k < 50; ++k) cpu->advance(4), gpu->advance(4);
  EXPECT_NEAR(cpu->box(0).lo.z, gpu->box(0).lo.z, 1e-9);
  const Spheres a = cpu->state(), b = gpu->state();
  double dx = 0;
  for (size_t i = 0; i < a.size(); ++i) dx = std::max(dx, length(a.position[i] - b.position[i]));
  EXPECT_LT(dx, 1e-9);
}
