// Fluid-only validation against closed-form solutions.
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include "fluid/fluid_solver.hpp"
#include "validate/case_util.hpp"

namespace caisson {

namespace {

ValidationResult begin(const std::string& name, const ValidateOptions& o) {
  ValidationResult r = begin_result(name, o);
  r.params["collision_trt"] = o.collision == CollisionKind::TRT;
  return r;
}

void finish(ValidationResult& r, const FluidSolver& s, double wall) {
  const BlockGeometry& g = s.geometry();
  r.cells = double(g.interior_cells());
  r.steps = double(s.time_step());
  r.wall_seconds = wall;
  r.mlups = wall > 0 ? r.cells * r.steps / wall / 1e6 : 0;
  r.passed = std::isfinite(r.rel_error) && r.rel_error <= r.tolerance;
}

// Steps until the field stops changing (relative max change of u_x over `chunk` steps below `tol`).
void run_to_steady(FluidSolver& s, int chunk, double tol, long long max_steps) {
  std::vector<double> prev = s.macroscopic().ux;
  while (s.time_step() < max_steps) {
    s.run(chunk);
    auto cur = s.macroscopic().ux;
    double dmax = 0, umax = 1e-300;
    for (size_t i = 0; i < cur.size(); ++i) {
      dmax = std::max(dmax, std::abs(cur[i] - prev[i]));
      umax = std::max(umax, std::abs(cur[i]));
    }
    prev.swap(cur);
    if (dmax / umax < tol) break;
  }
}

// Relative L2 error of u_x(y) against an analytic profile, over the fluid cells of the column x = z = 0.
double profile_error(const MacroFields& m, const std::function<double(double)>& exact, Series* out) {
  double num = 0, den = 0;
  for (int y = 0; y < m.g.ny; ++y) {
    index_t i = m.g.index(0, y, 0);
    double e = exact(y + 0.5);
    num += (m.ux[i] - e) * (m.ux[i] - e);
    den += e * e;
    if (out) out->rows.push_back({y + 0.5, m.ux[i], e});
  }
  return std::sqrt(num / den);
}

FluidSetup channel_setup(const ValidateOptions& o, int ny, double tau) {
  FluidSetup s = make_box_setup(1, ny, 1, {true, false, true}, o.lattice);
  s.collision = o.collision;
  s.tau = tau;
  return s;
}

double poiseuille_error(const ValidateOptions& o, int H, double tau, double umax, Series* series, long long* steps,
                        double* wall) {
  FluidSetup s = channel_setup(o, H, tau);
  double nu = (tau - 0.5) / 3.0;
  double F = 8.0 * nu * umax / (double(H) * H);
  s.body_force = {F, 0, 0};
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  Timer t;
  double tol = by_precision(o.precision, 1e-13, 1e-8, 1e-5);
  run_to_steady(*solver, 200, tol, (long long)(60.0 * H * H / nu));  // 60 diffusion times at most
  solver->synchronize();
  if (wall) *wall = t.seconds();
  if (steps) *steps = solver->time_step();
  auto m = solver->macroscopic();
  return profile_error(m, [&](double eta) { return F / (2 * nu) * eta * (H - eta); }, series);
}

}  // namespace

ValidationResult validate_poiseuille(const ValidateOptions& o) {
  ValidationResult r = begin("poiseuille", o);
  const bool trt = o.collision == CollisionKind::TRT;
  const double tau = o.knob("tau", 0.8), umax = 0.01;
  r.params["tau"] = tau;
  r.params["u_max"] = umax;
  Timer t;
  if (trt) {
    // TRT with magic 3/16: halfway bounce-back puts the wall exactly halfway, so the parabola is exact.
    int H = int(o.knob("resolution", 16));
    r.params["channel_width_cells"] = H;
    Series sr{"profile", "y (cells)", "u_x (lattice)", {"y", "simulated", "analytic"}, {}, "points"};
    long long steps = 0;
    double err = poiseuille_error(o, H, tau, umax, &sr, &steps, nullptr);
    r.metrics["profile_rel_l2"] = err;
    r.reference["profile_rel_l2"] = 0;
    r.rel_error = err;
    r.tolerance = by_precision(o.precision, 1e-6, 1e-4, 1.5e-3);
    r.series.push_back(sr);
    r.steps = double(steps);
    r.cells = H;
  } else {
    // SRT: the wall slip depends on tau; show second-order convergence over three resolutions.
    Series conv{"convergence", "channel width H (cells)", "relative L2 error", {"H", "error"}, {}, "loglog"};
    std::vector<int> Hs = {8, 16, 32};
    std::vector<double> errs;
    long long total_steps = 0;
    for (int H : Hs) {
      long long steps = 0;
      double e = poiseuille_error(o, H, tau, umax, nullptr, &steps, nullptr);
      errs.push_back(e);
      conv.rows.push_back({double(H), e});
      r.metrics[fmt::format("error_H{}", H)] = e;
      total_steps += steps;
    }
    double order1 = std::log(errs[0] / errs[1]) / std::log(2.0);
    double order2 = std::log(errs[1] / errs[2]) / std::log(2.0);
    r.metrics["order_8_16"] = order1;
    r.metrics["order_16_32"] = order2;
    r.reference["order"] = 2.0;
    r.rel_error = std::max(std::abs(order1 - 2.0), std::abs(order2 - 2.0)) / 2.0;
    r.tolerance = 0.05;  // observed order within 5% of 2
    r.series.push_back(conv);
    r.steps = double(total_steps);
    r.cells = 32;
  }
  r.wall_seconds = t.seconds();
  r.mlups = r.cells * r.steps / std::max(r.wall_seconds, 1e-9) / 1e6;
  r.passed = std::isfinite(r.rel_error) && r.rel_error <= r.tolerance;
  return r;
}

ValidationResult validate_couette(const ValidateOptions& o) {
  ValidationResult r = begin("couette", o);
  int H = int(o.knob("resolution", 16));
  double tau = o.knob("tau", 0.8), U = 0.01;
  FluidSetup s = channel_setup(o, H, tau);
  // The top halo (y = H) becomes a moving wall in slot 1.
  const BlockGeometry& g = s.geometry;
  for (int z = -1; z <= 1; ++z)
    for (int x = -1; x <= 1; ++x) s.flags[g.index(x, H, z)] = cell::make(cell::Velocity, 1);
  s.boundaries.slot[1].ux = float(U);
  finalize_setup(s);
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  Timer t;
  run_to_steady(*solver, 200, by_precision(o.precision, 1e-13, 1e-8, 1e-5),
                (long long)(60.0 * H * H * 3 / (tau - 0.5)));
  solver->synchronize();
  double wall = t.seconds();
  Series sr{"profile", "y (cells)", "u_x (lattice)", {"y", "simulated", "analytic"}, {}, "points"};
  double err = profile_error(solver->macroscopic(), [&](double eta) { return U * eta / H; }, &sr);
  r.params["tau"] = tau;
  r.params["wall_velocity"] = U;
  r.params["channel_width_cells"] = H;
  r.metrics["profile_rel_l2"] = err;
  r.reference["profile_rel_l2"] = 0;
  r.rel_error = err;
  r.tolerance = by_precision(o.precision, 1e-6, 1e-4, 1.5e-3);
  r.series.push_back(sr);
  finish(r, *solver, wall);
  return r;
}

namespace {
// Decay rate of a 2-D Taylor-Green vortex (z-invariant, in an N^3 periodic box) in diffusive scaling.
double tgv_viscosity(const ValidateOptions& o, int N, double nu, double u0_at_64, Series* series, double* wall,
                     long long* steps, double* cells) {
  FluidSetup s = make_box_setup(N, N, N, {true, true, true}, o.lattice);
  s.collision = o.collision;
  s.tau = 3 * nu + 0.5;
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  const double k = 2 * kPi / N;
  const double u0 = u0_at_64 * 64.0 / N;
  MacroFields m;
  m.g = s.geometry;
  const index_t n = m.g.cells();
  m.rho.assign(n, 1.0); m.ux.assign(n, 0.0); m.uy.assign(n, 0.0); m.uz.assign(n, 0.0);
  for (int z = -1; z <= N; ++z)
    for (int y = -1; y <= N; ++y)
      for (int x = -1; x <= N; ++x) {
        index_t i = m.g.index(x, y, z);
        double X = (x + 0.5) * k, Y = (y + 0.5) * k;
        m.ux[i] = u0 * std::sin(X) * std::cos(Y);
        m.uy[i] = -u0 * std::cos(X) * std::sin(Y);
        // pressure of the vortex, p = -rho u0^2/4 (cos 2x + cos 2y), as density (c_s^2 = 1/3)
        m.rho[i] = 1.0 - 0.75 * u0 * u0 * (std::cos(2 * X) + std::cos(2 * Y));
      }
  solver->set_equilibrium(m);
  // Diffusive time: the amplitude falls by e^-1 over 1/(2 nu k^2) steps; fit ln E over [0.1, 1] of it.
  const long long T = (long long)std::llround(1.0 / (2 * nu * k * k));
  const long long t0 = T / 10, samples = 20;
  std::vector<double> ts, lnE;
  Timer t;
  solver->run(t0);
  for (int j = 0; j <= samples; ++j) {
    if (j) solver->run((T - t0) / samples);
    double E = solver->sums().kinetic;
    ts.push_back(double(solver->time_step()));
    lnE.push_back(std::log(E));
    if (series) series->rows.push_back({double(solver->time_step()), E});
  }
  solver->synchronize();
  if (wall) *wall += t.seconds();
  if (steps) *steps += solver->time_step();
  if (cells) *cells = double(N) * N * N;
  // least-squares slope of ln E against t
  double mt = 0, me = 0;
  for (size_t j = 0; j < ts.size(); ++j) { mt += ts[j]; me += lnE[j]; }
  mt /= ts.size(); me /= ts.size();
  double sxy = 0, sxx = 0;
  for (size_t j = 0; j < ts.size(); ++j) { sxy += (ts[j] - mt) * (lnE[j] - me); sxx += (ts[j] - mt) * (ts[j] - mt); }
  double rate = -sxy / sxx;   // energy decays as exp(-4 nu k^2 t)
  return rate / (4 * k * k);
}
}  // namespace

ValidationResult validate_taylor_green(const ValidateOptions& o) {
  ValidationResult r = begin("taylor-green", o);
  const double nu = o.knob("nu", 0.05), u0 = 0.02;
  const int N = int(o.knob("resolution", 64));
  r.params["nu"] = nu;
  r.params["u0_at_64"] = u0;
  r.params["resolution"] = N;
  Series e64{fmt::format("energy_{}", N), "step", "kinetic energy (lattice)", {"step", "energy"}, {}, "line"};
  double wall = 0, cells = 0;
  long long steps = 0;
  double nu_fine = tgv_viscosity(o, N, nu, u0, &e64, &wall, &steps, &cells);
  double err_fine = std::abs(nu_fine - nu) / nu;
  r.metrics["nu_measured"] = nu_fine;
  r.reference["nu"] = nu;
  r.metrics["nu_rel_error"] = err_fine;
  r.series.push_back(e64);
  r.rel_error = err_fine;
  r.tolerance = 0.01;
  if (!o.quick) {
    double c2 = 0;
    double nu_coarse = tgv_viscosity(o, N / 2, nu, u0, nullptr, &wall, &steps, &c2);
    double err_coarse = std::abs(nu_coarse - nu) / nu;
    double ratio = err_coarse / err_fine;
    r.metrics[fmt::format("nu_rel_error_{}", N / 2)] = err_coarse;
    r.metrics["error_ratio"] = ratio;
    r.reference["error_ratio_min"] = 3.5;
    if (ratio < 3.5) r.rel_error = std::max(r.rel_error, 1.0 + (3.5 - ratio));  // fails the tolerance
  }
  r.cells = cells;
  r.steps = double(steps);
  r.wall_seconds = wall;
  r.mlups = cells * steps / std::max(wall, 1e-9) / 1e6;
  r.passed = std::isfinite(r.rel_error) && r.rel_error <= r.tolerance;
  return r;
}

ValidationResult validate_pressure_channel(const ValidateOptions& o) {
  ValidationResult r = begin("pressure-channel", o);
  // Anti-bounce-back leaves a pressure error worth about two cells of channel length, whatever the width
  // (measured with H = 16: flux 2.8% high at L = 64, 1.5% at 128, 0.84% at 256; H = 8, L = 128: 1.4%), so the
  // channel is 256 cells long.
  const int H = int(o.knob("resolution", 16)), Lx = int(o.knob("length_cells", 256));
  const double tau = o.knob("tau", 0.8), nu = (tau - 0.5) / 3;
  const double drho = o.knob("delta_rho", 2e-3);
  FluidSetup s = make_box_setup(Lx, H, 1, {false, false, true}, o.lattice);
  s.collision = o.collision;
  s.tau = tau;
  const BlockGeometry& g = s.geometry;
  for (int z = -1; z <= 1; ++z)
    for (int y = 0; y < H; ++y) {
      s.flags[g.index(-1, y, z)] = cell::make(cell::Pressure, 1);
      s.flags[g.index(Lx, y, z)] = cell::make(cell::Pressure, 2);
    }
  s.boundaries.slot[1].rho = float(1 + drho / 2);
  s.boundaries.slot[2].rho = float(1 - drho / 2);
  finalize_setup(s);
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  {
    // Start from the analytic estimate (linear density, parabolic profile) so that convergence to the LBM's
    // own steady state (which does not depend on the start) takes a few thousand steps instead of 1e5.
    MacroFields m0;
    m0.g = g;
    const index_t n = g.cells();
    m0.rho.assign(n, 1.0); m0.ux.assign(n, 0.0); m0.uy.assign(n, 0.0); m0.uz.assign(n, 0.0);
    const double grad = -drho / 3.0 / Lx;  // dp/dx
    for (int z = -1; z <= 1; ++z)
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < Lx; ++x) {
          index_t i = g.index(x, y, z);
          m0.rho[i] = 1 + drho / 2 - drho * (x + 0.5) / Lx;
          m0.ux[i] = -grad / (2 * nu) * (y + 0.5) * (H - y - 0.5);
        }
    solver->set_equilibrium(m0);
  }
  Timer t;
  // a 1% check: 1e-9 relative change per 500 steps is converged far enough (the slowest acoustic modes of a
  // long channel would need ~1e5 steps to reach 1e-11)
  run_to_steady(*solver, 500, by_precision(o.precision, 1e-9, 3e-6, 1e-4), (long long)(15.0 * H * H / nu));
  solver->synchronize();
  double wall = t.seconds();
  const double rho_in = s.boundaries.slot[1].rho, rho_out = s.boundaries.slot[2].rho;
  // Mass flux per unit depth of isothermal Poiseuille flow: c_s^2 (rho_in - rho_out) H^3 / (12 nu L).
  const double exact = (rho_in - rho_out) / 3.0 * double(H) * H * H / (12 * nu * Lx);
  FluidSums mid = solver->sums(CellBox{Lx / 2, 0, 0, Lx / 2 + 1, H, 1});
  double err = std::abs(mid.mx - exact) / exact;
  r.params["tau"] = tau;
  r.params["channel_width_cells"] = H;
  r.params["channel_length_cells"] = Lx;
  r.params["rho_in"] = rho_in;
  r.params["rho_out"] = rho_out;
  r.metrics["mass_flux"] = mid.mx;
  r.reference["mass_flux"] = exact;
  r.rel_error = err;
  r.tolerance = 0.01;
  auto m = solver->macroscopic();
  Series sr{"profile", "y (cells)", "u_x at mid-length", {"y", "simulated"}, {}, "points"};
  for (int y = 0; y < H; ++y) sr.rows.push_back({y + 0.5, m.ux[g.index(Lx / 2, y, 0)]});
  r.series.push_back(sr);
  finish(r, *solver, wall);
  return r;
}

ValidationResult validate_mass_conservation(const ValidateOptions& o) {
  ValidationResult r = begin("periodic-mass", o);
  const int N = int(o.knob("resolution", 16));
  const long long steps = (long long)o.knob("steps", 10000);
  FluidSetup s = make_box_setup(N, N, N, {true, true, true}, o.lattice);
  s.collision = o.collision;
  s.tau = 0.6;
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  MacroFields m;
  m.g = s.geometry;
  const index_t n = m.g.cells();
  m.rho.assign(n, 1.0); m.ux.assign(n, 0.0); m.uy.assign(n, 0.0); m.uz.assign(n, 0.0);
  for (int z = 0; z < N; ++z)
    for (int y = 0; y < N; ++y)
      for (int x = 0; x < N; ++x) {
        index_t i = m.g.index(x, y, z);
        double X = 2 * kPi * (x + 0.5) / N, Y = 2 * kPi * (y + 0.5) / N, Z = 2 * kPi * (z + 0.5) / N;
        m.ux[i] = 0.03 * std::sin(Y) * std::cos(2 * Z);
        m.uy[i] = 0.03 * std::sin(Z + 0.3) * std::cos(X);
        m.uz[i] = 0.03 * std::cos(X + Y);
        m.rho[i] = 1.0 + 0.01 * std::sin(X) * std::sin(Y + Z);
      }
  solver->set_equilibrium(m);
  double m0 = solver->sums().mass;
  Timer t;
  solver->run(steps);
  solver->synchronize();
  double wall = t.seconds();
  double m1 = solver->sums().mass;
  r.params["steps"] = double(steps);
  r.params["resolution"] = N;
  r.metrics["mass_initial"] = m0;
  r.metrics["mass_final"] = m1;
  r.rel_error = std::abs(m1 - m0) / m0;
  r.tolerance = by_precision(o.precision, 1e-12, 1e-6, 1e-6);
  finish(r, *solver, wall);
  return r;
}

ValidationResult validate_les_shear(const ValidateOptions& o) {
  // Couette flow with Smagorinsky LES: the shear is uniform, so nu_eff = nu + (C_S Delta)^2 |S| everywhere.
  // nu_eff is measured independently of the LES formula, from the force on the moving wall (momentum exchange).
  ValidationResult r = begin("les-shear", o);
  const int H = int(o.knob("resolution", 12));
  const double tau = 0.55, nu = (tau - 0.5) / 3, U = 0.05, Cs = o.knob("smagorinsky", 1.5);
  FluidSetup s = make_box_setup(1, H, 1, {true, false, true}, o.lattice);
  s.collision = o.collision;
  s.tau = tau;
  s.les = true;
  s.smagorinsky_constant = Cs;
  const BlockGeometry& g = s.geometry;
  for (int z = -1; z <= 1; ++z)
    for (int x = -1; x <= 1; ++x) s.flags[g.index(x, H, z)] = cell::make(cell::Velocity, 1);
  s.boundaries.slot[1].ux = float(U);
  finalize_setup(s);
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  Timer t;
  run_to_steady(*solver, 200, by_precision(o.precision, 1e-12, 1e-7, 1e-5), (long long)(60.0 * H * H / nu));
  solver->synchronize();
  double wall = t.seconds();
  Force3 F = solver->boundary_force(1);   // force of the fluid on the moving wall (area 1 x 1 cells)
  const double G = double(s.boundaries.slot[1].ux) / H;
  const double nu_eff = -F.x / G;         // the wall drags the fluid: the fluid pulls back on it
  const double expected = nu + Cs * Cs * G;
  r.params["tau"] = tau;
  r.params["smagorinsky_constant"] = Cs;
  r.params["shear_rate"] = G;
  r.metrics["nu_eff_measured"] = nu_eff;
  r.reference["nu_eff"] = expected;
  r.metrics["les_share"] = (expected - nu) / expected;
  r.rel_error = std::abs(nu_eff - expected) / expected;
  r.tolerance = 0.01;
  finish(r, *solver, wall);
  return r;
}

}  // namespace caisson
