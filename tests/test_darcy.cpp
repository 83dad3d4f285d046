// The Darcy oracle (validate/darcy.hpp): exact 1-D solution, mass balance, linearity, grid convergence,
// insensitivity to the clear-fluid permeability, and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "core/error.hpp"
#include "validate/darcy.hpp"

using namespace caisson;

namespace {

// The seed suction-bucket scene (CASES.md): 0.111 x 0.1305 m, bed top 0.100, wall x in [0.0505, 0.0605], tip 0.080.
DarcyGeometry seed() {
  DarcyGeometry g;
  g.width_m = 0.111;
  g.height_m = 0.1305;
  g.bed_top_m = 0.100;
  g.wall_x0_m = 0.0505;
  g.wall_x1_m = 0.0605;
  g.wall_tip_m = 0.080;
  return g;
}

DarcyOptions cells(double cell_m, double factor = 1e4) {
  DarcyOptions o;
  o.cell_m = cell_m;
  o.clear_permeability_factor = factor;
  return o;
}

constexpr double kPerm = 1.0e-9, kMu = 1179 * 2.12e-5, kU = 3.74e-3;   // bed, 74% glycerol, C2

std::string input_error_of(const DarcyGeometry& g, double k, double mu, double u, const DarcyOptions& o) {
  try {
    solve_darcy(g, k, mu, u, o);
  } catch (const InputError& e) {
    return e.what();
  } catch (...) {
    return "(another exception)";
  }
  return "(no exception)";
}

}  // namespace

// 1. Suction over the whole top (wall of zero width at x = 0 and zero height), p = 0 on the bottom: uniform upward
// flow q = u_s; p(z) = -mu u_s z / k in the bed and continues with slope mu u_s / k_clear above. The bed top lies
// on a grid face, where the two-point flux with harmonic transmissibility is exact for piecewise-linear p.
TEST(Darcy, OneDimensionalColumnIsExact) {
  DarcyGeometry g;
  g.width_m = 0.02;
  g.height_m = 0.1;
  g.bed_top_m = 0.06;
  g.wall_x0_m = g.wall_x1_m = 0.0;
  g.wall_tip_m = g.height_m;
  DarcyOptions o;
  o.nx = 5;
  o.nz = 50;   // dz = 2 mm, bed top at face 30
  o.clear_permeability_factor = 100;   // a visible slope above the bed too
  o.bottom_pressure = true;
  const DarcyResult r = solve_darcy(g, kPerm, kMu, kU, o);
  const double kc = kPerm * o.clear_permeability_factor;
  double max_err = 0, max_p = 0;
  for (int j = 0; j < r.nz; ++j) {
    const double z = (j + 0.5) * r.dz_m;
    const double exact = z < g.bed_top_m ? -kMu * kU * z / kPerm
                                         : -kMu * kU * (g.bed_top_m / kPerm + (z - g.bed_top_m) / kc);
    for (int i = 0; i < r.nx; ++i) {
      max_err = std::fmax(max_err, std::fabs(r.pressure[j * r.nx + i] - exact));
      max_p = std::fmax(max_p, std::fabs(exact));
    }
  }
  const double rel = max_err / max_p;
  std::printf("1-D column: max |p - exact| / max |p| = %.3e\n", rel);
  EXPECT_LT(rel, 1e-10);
  // Inflow through the bottom = outflow through the top = u_s W.
  EXPECT_NEAR(r.outflow_m2_s / (kU * g.width_m), 1.0, 1e-12);
  EXPECT_NEAR(r.inflow_m2_s / (kU * g.width_m), 1.0, 1e-10);
  EXPECT_TRUE(std::isnan(r.dP_Pa));   // no fluid cell left of a wall at x = 0
}

// 2. Mass balance in the bucket geometry: inflow through p = 0 equals outflow through the suction faces.
TEST(Darcy, MassBalanceInTheBucket) {
  const DarcyGeometry g = seed();
  const DarcyResult r = solve_darcy(g, kPerm, kMu, kU, cells(0.5e-3));
  const double rel = std::fabs(r.inflow_m2_s - r.outflow_m2_s) / r.outflow_m2_s;
  std::printf("bucket 0.5 mm: inflow %.12e, outflow %.12e m^2/s, relative imbalance %.3e, residual %.3e\n",
              r.inflow_m2_s, r.outflow_m2_s, rel, r.residual);
  EXPECT_LT(rel, 1e-10);
  // On an aligned grid the suction faces span exactly W - x1.
  EXPECT_NEAR(r.outflow_m2_s, kU * (g.width_m - g.wall_x1_m), 1e-12 * kU * g.width_m);
  EXPECT_GT(r.dP_Pa, 0);   // positive under suction
  EXPECT_EQ(r.monitor_row, static_cast<int>(0.95 * 0.1305 / r.dz_m));
  EXPECT_LT((r.left_column + 0.5) * r.dx_m, g.wall_x0_m);
  EXPECT_GT((r.right_column + 0.5) * r.dx_m, g.wall_x1_m);
}

// 3. dP is linear in u_s and in mu / k.
TEST(Darcy, LinearInSuctionAndViscosityOverPermeability) {
  const DarcyGeometry g = seed();
  const DarcyOptions o = cells(1e-3);
  const double base = solve_darcy(g, kPerm, kMu, kU, o).dP_Pa;
  const double u2 = solve_darcy(g, kPerm, kMu, 2.5 * kU, o).dP_Pa;
  const double mu3 = solve_darcy(g, kPerm, 3 * kMu, kU, o).dP_Pa;
  const double k4 = solve_darcy(g, 4 * kPerm, kMu, kU, o).dP_Pa;
  const double e_u = std::fabs(u2 / (2.5 * base) - 1), e_mu = std::fabs(mu3 / (3 * base) - 1),
               e_k = std::fabs(k4 * 4 / base - 1);
  std::printf("linearity: relative deviations u_s x2.5 %.2e, mu x3 %.2e, k x4 %.2e\n", e_u, e_mu, e_k);
  EXPECT_LT(e_u, 1e-10);
  EXPECT_LT(e_mu, 1e-10);
  EXPECT_LT(e_k, 1e-10);
  const double factor = darcy_geometric_factor(g, o);
  EXPECT_NEAR(factor, base * kPerm / (kMu * kU), 1e-10 * factor);
}

// 4. Grid convergence of dP in the bucket at cells of 0.5, 0.25 and 0.125 mm, the grids whose faces fall on every
// edge of the seed geometry (coarser grids snap the wall and tip by up to half a cell and do not converge
// monotonically). The re-entrant corners at the wall tip make the solution singular: expect about first order.
TEST(Darcy, GridConvergenceInTheBucket) {
  const DarcyGeometry g = seed();
  const double h[3] = {0.5e-3, 0.25e-3, 0.125e-3};
  double f[3];
  for (int m = 0; m < 3; ++m) {
    f[m] = darcy_geometric_factor(g, cells(h[m]));
    std::printf("bucket cell %.3f mm: dP k / (mu u_s) = %.6f m\n", h[m] * 1e3, f[m]);
  }
  const double d1 = f[1] - f[0], d2 = f[2] - f[1];
  const double order = std::log(std::fabs(d1 / d2)) / std::log(2.0);
  const double extrapolated = f[2] + d2 / (std::pow(2.0, order) - 1);
  std::printf("differences %.3e, %.3e m; observed order %.2f; Richardson estimate %.6f m\n", d1, d2, order,
              extrapolated);
  std::printf("SEED GEOMETRY FACTOR dP k / (mu u_s) = %.6f m (0.125 mm cells)\n", f[2]);
  ::testing::Test::RecordProperty("seed_factor_m", std::to_string(f[2]));
  ::testing::Test::RecordProperty("seed_factor_extrapolated_m", std::to_string(extrapolated));
  ::testing::Test::RecordProperty("observed_order", std::to_string(order));
  EXPECT_LT(std::fabs(d2), std::fabs(d1));                   // differences shrink
  EXPECT_GT(d1 * d2, 0);                                     // monotonically
  EXPECT_LT(std::fabs(d2) / std::fabs(f[2]), 0.03);          // finest two within 3%
  EXPECT_GT(order, 0.7);
  EXPECT_LT(order, 2.2);
  // Grids of 2, 1 and 0.5 mm (2 and 1 mm snap the wall to 11.9 and 11 mm and shift the tip and bed top): their
  // factors are within 2% of the finest one.
  for (double hc : {2e-3, 1e-3}) {
    const double fc = darcy_geometric_factor(g, cells(hc));
    std::printf("bucket cell %.3f mm (geometry snapped): %.6f m, %+.2f%% from 0.125 mm\n", hc * 1e3, fc,
                100 * (fc / f[2] - 1));
    EXPECT_LT(std::fabs(fc / f[2] - 1), 0.02);
  }
}

// 5. The clear fluid's permeability hardly matters: factor 1e3 against 1e5 changes dP by under 1%.
TEST(Darcy, InsensitiveToClearFluidPermeability) {
  const DarcyGeometry g = seed();
  const double a = darcy_geometric_factor(g, cells(0.5e-3, 1e3));
  const double b = darcy_geometric_factor(g, cells(0.5e-3, 1e5));
  const double rel = std::fabs(a - b) / std::fabs(b);
  std::printf("k_clear / k = 1e3: %.6f m, 1e5: %.6f m, relative change %.2e\n", a, b, rel);
  EXPECT_LT(rel, 0.01);
}

// 6. Bad input throws InputError naming the problem.
TEST(Darcy, BadInputThrowsInputError) {
  const DarcyGeometry g = seed();
  const DarcyOptions o = cells(1e-3);
  auto expect_error = [&](const DarcyGeometry& gg, double k, double mu, const DarcyOptions& oo, const char* what) {
    const std::string msg = input_error_of(gg, k, mu, kU, oo);
    EXPECT_NE(msg.find(what), std::string::npos) << "message: " << msg << " (expected to name " << what << ")";
  };
  DarcyGeometry out = g;
  out.wall_x1_m = 0.2;   // right of W
  expect_error(out, kPerm, kMu, o, "wall_x1_m = 0.2 is outside the domain");
  out = g;
  out.wall_x0_m = -0.01;
  expect_error(out, kPerm, kMu, o, "wall_x0_m = -0.01 is outside the domain");
  out = g;
  out.wall_tip_m = 0.2;
  expect_error(out, kPerm, kMu, o, "wall_tip_m = 0.2 is outside the domain");
  out = g;
  out.wall_x0_m = 0.07;   // x1 < x0
  expect_error(out, kPerm, kMu, o, "left of wall_x0_m");
  out = g;
  out.wall_tip_m = 0.0;   // wall down to the bottom: the inside is cut off from p = 0
  expect_error(out, kPerm, kMu, o, "cut off from the pressure boundary");
  expect_error(g, 0.0, kMu, o, "permeability = 0 m^2 must be positive");
  expect_error(g, -1e-9, kMu, o, "permeability = -1e-09 m^2 must be positive");
  expect_error(g, kPerm, 0.0, o, "viscosity = 0 Pa s must be positive");
  expect_error(g, kPerm, kMu, DarcyOptions{}, "grid of zero cells");
  DarcyOptions zero;
  zero.nx = 0;
  zero.nz = 10;
  expect_error(g, kPerm, kMu, zero, "give both");
  expect_error(g, kPerm, kMu, cells(1.0), "grid of zero cells");   // 1 m cells in a 0.111 m domain
  expect_error(g, kPerm, kMu, cells(1e-3, 0.0), "clear_permeability_factor = 0 must be positive");
  DarcyGeometry no_p = g;
  no_p.wall_x0_m = 0.0;   // wall from x = 0: no p = 0 face on the top
  expect_error(no_p, kPerm, kMu, o, "no pressure (p = 0) boundary face");
}
