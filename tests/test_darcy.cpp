// The Darcy oracle (validate/darcy.hpp): exact 1-D solution, mass balance, linearity, grid convergence,
// insensitivity to the clear-fluid permeability, and bad input; the heterogeneous solve (solve_darcy_field) against
// the homogeneous one, layered columns in series and in parallel, its mass balance and grid convergence; the bed's
// fields (validate/bed_field.hpp): exact sphere volumes, the coupling's mapped fraction, the window, Kozeny-Carman.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "core/error.hpp"
#include "domain/setup.hpp"
#include "fluid/fluid_solver.hpp"
#include "validate/bed_field.hpp"
#include "validate/darcy.hpp"

using namespace caisson;

namespace {

// Width and height of the domain, bed top, the wall's faces and its tip (m).
DarcyGeometry geometry(double width, double height, double bed_top, double wall_x0, double wall_x1, double tip) {
  DarcyGeometry g;
  g.width_m = width;
  g.height_m = height;
  g.bed_top_m = bed_top;
  g.wall_x0_m = wall_x0;
  g.wall_x1_m = wall_x1;
  g.wall_tip_m = tip;
  return g;
}

// The seed suction-bucket scene (CASES.md): 0.111 x 0.1305 m, bed top 0.100, wall x in [0.0505, 0.0605], tip 0.080.
DarcyGeometry seed() { return geometry(0.111, 0.1305, 0.100, 0.0505, 0.0605, 0.080); }

DarcyOptions cells(double cell_m, double factor = 1e4) {
  DarcyOptions o;
  o.cell_m = cell_m;
  o.clear_permeability_factor = factor;
  return o;
}

constexpr double kPerm = 1.0e-9, kMu = 1179 * 2.12e-5, kU = 3.74e-3;   // bed, 74% glycerol, C2
constexpr double kPi = 3.14159265358979323846;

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
  const DarcyGeometry g = geometry(0.02, 0.1, 0.06, 0.0, 0.0, 0.1);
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

// ---- The heterogeneous oracle (solve_darcy_field) ----

namespace {

std::vector<double> homogeneous_field(const DarcyGeometry& g, const DarcyGrid& grid, double k, double k_clear) {
  std::vector<double> f(size_t(grid.nx) * grid.nz);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) f[size_t(j) * grid.nx + i] = grid.zc(j) < g.bed_top_m ? k : k_clear;
  return f;
}

DarcyGeometry open_column(double w, double h) { return geometry(w, h, h, 0.0, 0.0, h); }  // no wall cells

// A smooth heterogeneous bed in the seed geometry: a band of up to 4 times the permeability along the wall's faces
// and the domain's sides (decaying over 2 mm), clear fluid (1e4 k) above the bed.
double band_permeability(const DarcyGeometry& g, double x, double z) {
  if (z >= g.bed_top_m) return 1e4 * kPerm;
  double d = std::fmin(x, g.width_m - x);
  if (z >= g.wall_tip_m - 0.002) d = std::fmin(d, std::fmin(std::fabs(x - g.wall_x0_m), std::fabs(x - g.wall_x1_m)));
  return kPerm * (1 + 3 * std::exp(-d / 0.002)) * (1 + 0.5 * std::sin(40 * z));
}

}  // namespace

// 7. A field equal to the homogeneous bed (k below bed_top, factor * k above) gives the homogeneous solution bit
// for bit; a field uniform everywhere equals the homogeneous solve with factor 1.
TEST(DarcyField, ReducesToTheHomogeneousSolve) {
  const DarcyGeometry g = seed();
  const DarcyOptions o = cells(0.5e-3);
  const DarcyGrid grid = darcy_grid(g, o);
  const DarcyResult a = solve_darcy(g, kPerm, kMu, kU, o);
  const DarcyResult b = solve_darcy_field(g, homogeneous_field(g, grid, kPerm, 1e4 * kPerm), kMu, kU, o);
  std::printf("homogeneous %.15e Pa, field %.15e Pa\n", a.dP_Pa, b.dP_Pa);
  EXPECT_EQ(a.dP_Pa, b.dP_Pa);
  EXPECT_EQ(a.inflow_m2_s, b.inflow_m2_s);
  ASSERT_EQ(a.pressure.size(), b.pressure.size());
  double worst = 0;
  for (size_t c = 0; c < a.pressure.size(); ++c)
    if (std::isfinite(a.pressure[c])) worst = std::fmax(worst, std::fabs(a.pressure[c] - b.pressure[c]));
  EXPECT_EQ(worst, 0.0);
  const DarcyResult u1 = solve_darcy(g, kPerm, kMu, kU, cells(0.5e-3, 1.0));
  const DarcyResult u2 = solve_darcy_field(g, std::vector<double>(size_t(grid.nx) * grid.nz, kPerm), kMu, kU, o);
  EXPECT_NEAR(u2.dP_Pa, u1.dP_Pa, 1e-13 * std::fabs(u1.dP_Pa));
  std::printf("uniform k everywhere: %.15e against %.15e Pa\n", u2.dP_Pa, u1.dP_Pa);
}

// 8. Layers across the flow (series resistance): a column of three layers (bed tops on grid faces), suction on the
// whole top, p = 0 at the bottom. p(z) is piecewise linear with slopes mu u / k_i: dP over the column is
// mu u sum(L_i / k_i), and the two-point fluxes with harmonic transmissibilities reproduce it exactly.
TEST(DarcyField, LayersInSeriesAddTheirResistances) {
  const DarcyGeometry g = open_column(0.01, 0.06);
  DarcyOptions o;
  o.nx = 4;
  o.nz = 60;   // 1 mm cells; layers [0, 20), [20, 45), [45, 60) mm
  o.bottom_pressure = true;
  const DarcyGrid grid = darcy_grid(g, o);
  const double kl[3] = {1e-9, 7e-9, 0.3e-9}, zl[4] = {0, 0.020, 0.045, 0.060};
  std::vector<double> f(size_t(grid.nx) * grid.nz);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) f[size_t(j) * grid.nx + i] = kl[grid.zc(j) < zl[1] ? 0 : (grid.zc(j) < zl[2] ? 1 : 2)];
  const DarcyResult r = solve_darcy_field(g, f, kMu, kU, o);
  auto exact = [&](double z) {   // p(z) = -mu u (resistance from the bottom to z)
    double res = 0;
    for (int l = 0; l < 3; ++l) res += std::fmax(0.0, std::fmin(z, zl[l + 1]) - zl[l]) / kl[l];
    return -kMu * kU * res;
  };
  double worst = 0;
  for (int j = 0; j < r.nz; ++j)
    for (int i = 0; i < r.nx; ++i) worst = std::fmax(worst, std::fabs(r.pressure[size_t(j) * r.nx + i] - exact(grid.zc(j))));
  const double total = kMu * kU * (0.020 / kl[0] + 0.025 / kl[1] + 0.015 / kl[2]);
  const double k_series = 0.06 / (0.020 / kl[0] + 0.025 / kl[1] + 0.015 / kl[2]);
  // the top face's pressure: the top cell's plus the half cell above its centre
  const double p_top = r.pressure[size_t(r.nz - 1) * r.nx] - kMu * kU * 0.5 * grid.dz_m / kl[2];
  std::printf("series: max |p - exact| / dP = %.2e; column dP %.10e Pa, mu u L / k_series %.10e Pa\n", worst / total,
              -p_top, kMu * kU * 0.06 / k_series);
  EXPECT_LT(worst / total, 1e-12);
  EXPECT_NEAR(-p_top / total, 1.0, 1e-12);
  EXPECT_NEAR(r.inflow_m2_s / r.outflow_m2_s, 1.0, 1e-12);
}

// 9. Strips along the flow (parallel conductance): vertical strips of different k, p = 0 at the bottom and p = -P
// on the whole top (top_right_pressure_Pa): no flow crosses the strips, each carries k_i P W_i / (mu H), the column
// k_parallel = sum(W_i k_i) / W.
TEST(DarcyField, StripsInParallelAddTheirConductances) {
  const DarcyGeometry g = open_column(0.012, 0.03);
  DarcyOptions o;
  o.nx = 12;
  o.nz = 30;   // 1 mm cells; strips [0, 3), [3, 8), [8, 12) mm
  o.bottom_pressure = true;
  o.top_right_pressure_Pa = -250.0;
  const DarcyGrid grid = darcy_grid(g, o);
  const double ks[3] = {2e-9, 0.5e-9, 9e-9}, wx[4] = {0, 0.003, 0.008, 0.012};
  std::vector<double> f(size_t(grid.nx) * grid.nz);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) f[size_t(j) * grid.nx + i] = ks[grid.xc(i) < wx[1] ? 0 : (grid.xc(i) < wx[2] ? 1 : 2)];
  const DarcyResult r = solve_darcy_field(g, f, kMu, 0.0, o);
  const double P = 250.0, H = 0.03;
  const double k_par = (0.003 * ks[0] + 0.005 * ks[1] + 0.004 * ks[2]) / 0.012;
  const double q_exact = k_par * P * 0.012 / (kMu * H);
  double worst = 0;
  for (int j = 0; j < r.nz; ++j)
    for (int i = 0; i < r.nx; ++i) worst = std::fmax(worst, std::fabs(r.pressure[size_t(j) * r.nx + i] + P * grid.zc(j) / H));
  std::printf("parallel: outflow %.12e, inflow %.12e, k_par P W / (mu H) %.12e m^2/s; max |p - exact| / P %.2e\n",
              r.outflow_m2_s, r.inflow_m2_s, q_exact, worst / P);
  EXPECT_NEAR(r.outflow_m2_s / q_exact, 1.0, 1e-12);
  EXPECT_NEAR(r.inflow_m2_s / q_exact, 1.0, 1e-12);
  EXPECT_LT(worst / P, 1e-12);
}

// 10. Mass balance with a rough field: log-uniform over a factor 100 from cell to cell, in the bucket geometry.
TEST(DarcyField, MassBalanceWithARoughField) {
  const DarcyGeometry g = seed();
  const DarcyOptions o = cells(0.5e-3);
  const DarcyGrid grid = darcy_grid(g, o);
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> e(-1.0, 1.0);
  std::vector<double> f(size_t(grid.nx) * grid.nz);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) f[size_t(j) * grid.nx + i] = grid.zc(j) < g.bed_top_m ? kPerm * std::pow(10.0, e(rng)) : 1e4 * kPerm;
  const DarcyResult r = solve_darcy_field(g, f, kMu, kU, o);
  const double rel = std::fabs(r.inflow_m2_s - r.outflow_m2_s) / r.outflow_m2_s;
  std::printf("rough field: inflow %.12e, outflow %.12e m^2/s, imbalance %.2e, residual %.2e, dP %.6g Pa\n",
              r.inflow_m2_s, r.outflow_m2_s, rel, r.residual, r.dP_Pa);
  EXPECT_LT(rel, 1e-10);
  EXPECT_LT(r.residual, 1e-10);
  EXPECT_GT(r.dP_Pa, 0);
}

// 11. Grid convergence with a smooth heterogeneous field (band_permeability sampled at the cell centres) in the
// geometry of bucket_small.toml (36 x 60 mm, wall x in [15, 21] mm from z = 12 mm, bed top 20 mm) on the aligned
// grids of 0.5, 0.25 and 0.125 mm: monotone, about first order (the tip's corners), finest two within 3%.
TEST(DarcyField, GridConvergenceWithABandAlongTheWalls) {
  const DarcyGeometry g = geometry(0.036, 0.06, 0.020, 0.015, 0.021, 0.012);
  const double h[3] = {0.5e-3, 0.25e-3, 0.125e-3};
  double f[3];
  for (int m = 0; m < 3; ++m) {
    const DarcyOptions o = cells(h[m]);
    const DarcyGrid grid = darcy_grid(g, o);
    std::vector<double> k(size_t(grid.nx) * grid.nz);
    for (int j = 0; j < grid.nz; ++j)
      for (int i = 0; i < grid.nx; ++i) k[size_t(j) * grid.nx + i] = band_permeability(g, grid.xc(i), grid.zc(j));
    f[m] = solve_darcy_field(g, k, kMu, kU, o).dP_Pa;
    std::printf("band field, cell %.3f mm: dP = %.6f Pa\n", h[m] * 1e3, f[m]);
  }
  const double d1 = f[1] - f[0], d2 = f[2] - f[1];
  const double order = std::log(std::fabs(d1 / d2)) / std::log(2.0);
  std::printf("differences %.3e, %.3e Pa; observed order %.2f; homogeneous k: %.6f Pa\n", d1, d2, order,
              solve_darcy(g, kPerm, kMu, kU, cells(h[2])).dP_Pa);
  EXPECT_GT(d1 * d2, 0);
  EXPECT_LT(std::fabs(d2) / std::fabs(f[2]), 0.03);
  EXPECT_GT(order, 0.7);
  EXPECT_LT(order, 2.2);
}

TEST(DarcyField, BadFieldThrowsInputError) {
  const DarcyGeometry g = seed();
  const DarcyOptions o = cells(1e-3);
  const DarcyGrid grid = darcy_grid(g, o);
  std::vector<double> f(size_t(grid.nx) * grid.nz, kPerm);
  auto msg = [&](const std::vector<double>& ff) {
    try {
      solve_darcy_field(g, ff, kMu, kU, o);
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("(no exception)");
  };
  EXPECT_NE(msg(std::vector<double>(10, kPerm)).find("permeability field of 10 values"), std::string::npos);
  f[5] = 0.0;
  EXPECT_NE(msg(f).find("in cell (5, 0) must be positive"), std::string::npos) << msg(f);
  f[5] = kPerm;
  // a wall cell's value is not used
  const size_t wall_cell = size_t(grid.nz - 1) * grid.nx + size_t(0.055 / grid.dx_m);
  ASSERT_TRUE(grid.wall(g, int(wall_cell % grid.nx), grid.nz - 1));
  f[wall_cell] = -1;
  EXPECT_EQ(msg(f), "(no exception)");
}

// ---- The bed's fields (bed_field.hpp) ----

namespace {
struct Bed {
  std::vector<Vec3> x;
  std::vector<double> r;
};
// Spheres of 1.35..1.65 mm radius, apart from each other, in a 36 x 12 x 30 mm box (x, y, z).
Bed random_spheres(int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(0.002, 0.034), uy(0.0, 0.012), uz(0.002, 0.028), ur(1.35e-3, 1.65e-3);
  Bed b;
  while (int(b.r.size()) < n) {
    const Vec3 c{ux(rng), uy(rng), uz(rng)};
    const double r = ur(rng);
    bool apart = c.x - r > 0 && c.x + r < 0.036 && c.z - r > 0 && c.z + r < 0.03;
    for (size_t k = 0; k < b.r.size() && apart; ++k) {
      double dy = std::fabs(c.y - b.x[k].y);
      dy = std::fmin(dy, 0.012 - dy);
      const double dx = c.x - b.x[k].x, dz = c.z - b.x[k].z;
      apart = dx * dx + dy * dy + dz * dz > (r + b.r[k] + 1e-4) * (r + b.r[k] + 1e-4);
    }
    if (apart) b.x.push_back(c), b.r.push_back(r);
  }
  return b;
}
}  // namespace

// The exact solid fraction: the summed volume of every sphere is 4/3 pi R^3 to round-off on any grid (the x
// quadrature is exact for the chord's area pi (R^2 - x^2)); a single cell's value against a fine sampling.
TEST(BedField, ExactSolidVolumeOfTheSpheres) {
  const DarcyGeometry g = open_column(0.036, 0.03);
  const Bed b = random_spheres(40, 3);
  double V = 0;
  for (double r : b.r) V += 4.0 / 3.0 * kPi * r * r * r;
  for (double h : {0.25e-3, 0.4e-3, 1.5e-3}) {
    DarcyOptions o;
    o.cell_m = h;
    const DarcyGrid grid = darcy_grid(g, o);
    const std::vector<double> f = solid_fraction_exact(grid, b.x, b.r, 0.012);
    double sum = 0;
    for (double v : f) sum += v * 0.012 * grid.dx_m * grid.dz_m;
    std::printf("cells of %.2f mm: summed solid volume / sum 4/3 pi R^3 - 1 = %.2e\n", h * 1e3, sum / V - 1);
    EXPECT_NEAR(sum / V, 1.0, 1e-12);
  }
  // one sphere cut by a cell's corner: the cell's fraction against a midpoint sampling of the chord (2000^2 points)
  DarcyOptions o;
  o.nx = 36;
  o.nz = 30;   // 1 mm cells
  const DarcyGrid grid = darcy_grid(g, o);
  const Vec3 c{0.0102, 0.006, 0.0147};
  const double R = 1.5e-3;
  const std::vector<double> f = solid_fraction_exact(grid, {c}, {R}, 0.012);
  double worst = 0;
  for (int j = 13; j <= 16; ++j)
    for (int i = 8; i <= 11; ++i) {
      const int s = 2000;
      double v = 0;
      for (int b2 = 0; b2 < s; ++b2)
        for (int a = 0; a < s; ++a) {
          const double x = (i + (a + 0.5) / s) * 1e-3 - c.x, z = (j + (b2 + 0.5) / s) * 1e-3 - c.z;
          const double q = R * R - x * x - z * z;
          if (q > 0) v += 2 * std::sqrt(q);
        }
      v *= 1e-6 / (double(s) * s) / (0.012 * 1e-6);
      worst = std::fmax(worst, std::fabs(v - f[size_t(j) * grid.nx + i]));
    }
  std::printf("per-cell fraction against sampling: largest difference %.2e\n", worst);
  EXPECT_LT(worst, 1e-4);
}

// The mapped fraction is the coupling's: on a Darcy grid equal to the lattice's columns, the summed fraction times
// the depth equals the covered volume the fluid solver maps (FluidSolver::set_solids, mapping_stats) for spheres
// that do not share cells; and it is within 2% of the spheres' volume.
TEST(BedField, MappedFractionIsTheCouplingsMapping) {
  const int nx = 24, ny = 8, nz = 20;
  const double h = 1.5e-3;
  const DarcyGeometry g = open_column(nx * h, nz * h);
  DarcyOptions o;
  o.nx = nx;
  o.nz = nz;
  const DarcyGrid grid = darcy_grid(g, o);
  const Bed b = random_spheres(6, 9);
  FluidSetup s = make_box_setup(nx, ny, nz, {false, true, false}, LatticeKind::D3Q27);
  auto fl = FluidSolver::create(s, Backend::Cpu, Precision::Double);
  SolidSet set;
  double V = 0;
  for (size_t k = 0; k < b.r.size(); ++k) {
    set.add_sphere({b.x[k].x / h, b.x[k].y / h, b.x[k].z / h}, b.r[k] / h);
    V += 4.0 / 3.0 * kPi * std::pow(b.r[k] / h, 3);
  }
  fl->set_solids(set);
  const MappingStats m = fl->mapping_stats();
  long long over = -1;
  const std::vector<double> f = solid_fraction_mapped(grid, b.x, b.r, MappedLattice{h, nx, ny, nz}, &over);
  double sum = 0;
  for (double v : f) sum += v * ny;
  std::printf("mapped: host %.10f, solver %.10f cells, spheres %.10f cells (%+.2f%%)\n", sum, m.volume, V,
              100 * (sum / V - 1));
  EXPECT_NEAR(sum, m.volume, 1e-9 * m.volume);
  EXPECT_EQ(over, 0);
  EXPECT_NEAR(sum / V, 1.0, 0.02);
}

// The window: a uniform field stays uniform everywhere (the window cut by the walls and the faces); a field linear
// in x is unchanged away from the faces and the wall (a symmetric window); the average of a step over a window of
// width w moves the step's value linearly across it.
TEST(BedField, WindowAverage) {
  const DarcyGeometry g = seed();
  const DarcyOptions o = cells(0.5e-3);
  const DarcyGrid grid = darcy_grid(g, o);
  const size_t n = size_t(grid.nx) * grid.nz;
  const std::vector<double> u = window_average(std::vector<double>(n, 0.4), g, grid, 3e-3);
  double worst = 0;
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i)
      if (!grid.wall(g, i, j)) worst = std::fmax(worst, std::fabs(u[size_t(j) * grid.nx + i] - 0.4));
  EXPECT_LT(worst, 1e-15);
  std::vector<double> lin(n), step(n);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      lin[size_t(j) * grid.nx + i] = 0.3 + 2.0 * grid.xc(i);
      step[size_t(j) * grid.nx + i] = grid.xc(i) < 0.025 ? 1.0 : 0.0;
    }
  const std::vector<double> l2 = window_average(lin, g, grid, 3e-3), s2 = window_average(step, g, grid, 3e-3);
  double wl = 0;
  for (int j = 4; j < 100; ++j)
    for (int i = 4; i < 90; ++i) wl = std::fmax(wl, std::fabs(l2[size_t(j) * grid.nx + i] - lin[size_t(j) * grid.nx + i]));
  EXPECT_LT(wl, 1e-13);
  // the step at x = 25 mm (a cell face) seen from the cell centred at 24.75 mm: a window [23.25, 26.25] holds
  // 1.75 mm of ones
  const int i = int(0.02475 / grid.dx_m), j = 50;
  EXPECT_NEAR(s2[size_t(j) * grid.nx + i], 1.75 / 3.0, 1e-14);
  // next to the domain's face x = 0 the window holds only the domain: a field 1 in the first cell, 0 elsewhere
  std::vector<double> edge(n, 0.0);
  for (int jj = 0; jj < grid.nz; ++jj) edge[size_t(jj) * grid.nx] = 1.0;
  const std::vector<double> e2 = window_average(edge, g, grid, 3e-3);
  EXPECT_NEAR(e2[size_t(j) * grid.nx], 0.5e-3 / 1.75e-3, 1e-14);   // the window [0, 1.75 mm] of the first cell
}

TEST(BedField, KozenyCarmanFromTheReference) {
  const std::vector<double> phi = {0.362, 0.30, 0.45, 0.9, 0.9999, 1.0};
  const std::vector<double> k = kozeny_carman_permeability(phi, 2.58e-9, 0.362, 1e4 * 2.58e-9);
  EXPECT_DOUBLE_EQ(k[0], 2.58e-9);
  EXPECT_NEAR(k[1] / k[0], kozeny_carman_shape(0.30) / kozeny_carman_shape(0.362), 1e-14);
  EXPECT_NEAR(k[2] / k[0], (0.45 * 0.45 * 0.45 / (0.55 * 0.55)) / (0.362 * 0.362 * 0.362 / (0.638 * 0.638)), 1e-13);
  EXPECT_LT(k[1], k[0]);
  EXPECT_GT(k[2], k[0]);
  EXPECT_LT(k[3], 1e4 * 2.58e-9);
  EXPECT_DOUBLE_EQ(k[4], 1e4 * 2.58e-9);   // capped at the clear fluid
  EXPECT_DOUBLE_EQ(k[5], 1e4 * 2.58e-9);
}
