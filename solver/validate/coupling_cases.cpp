// Coupled fluid-grain validation: the seed paper's benchmarks (CASES.md) and the fixed bed.
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include "coupling/coupled.hpp"
#include "fluid/fluid_solver.hpp"
#include "grains/bed.hpp"
#include "grains/dem_system.hpp"
#include "validate/case_util.hpp"
#include "validate/reference.hpp"

namespace caisson {

namespace {

const SolidOperator kDefaultOperator = FluidSetup{}.solid_operator;
const PsmWeighting kDefaultWeighting = FluidSetup{}.psm_weighting;


// Sangani & Acrivos (1982) series K(chi) = sum q_s chi^s.
double sangani_acrivos(double chi) {
  const ReferenceTable t = read_reference_csv("sangani_acrivos_1982_series.csv");
  double K = 0;
  for (auto& row : t.rows) K += row[1] * std::pow(chi, row[0]);
  return K;
}

// Runs `chunk` steps at a time until metric() changes by less than rel_tol (relative) `times` chunks in a row,
// or until max_steps; returns whether it settled.
template <class F>
bool run_until_steady(FluidSolver& s, int chunk, long long max_steps, double rel_tol, int times, F metric) {
  double prev = 0;
  int calm = 0;
  while (s.time_step() < max_steps && calm < times) {
    s.run(chunk);
    const double v = metric();
    calm = std::abs(v - prev) < rel_tol * std::abs(v) ? calm + 1 : 0;
    prev = v;
  }
  return calm >= times;
}

struct StokesRun {
  double C = 0, U = 0, F = 0;
  long long steps = 0;
  double cells = 0, wall = 0;
  MappingStats map;
};

// Fixed sphere (diameter D cells) at the centre of a periodic box of 2D, flow driven by a body force g along x.
// C = (F + g V_s) / (6 pi mu R U_mean): the hydrodynamic force plus the body force the displaced fluid would
// carry (the pressure-gradient share of Sangani & Acrivos' drag), over Stokes' drag at the box-mean velocity.
StokesRun stokes_array(const ValidateOptions& o, double nu, int D, SolidOperator op, PsmWeighting w) {
  const int N = 2 * D;
  const double g = 1e-8, R = 0.5 * D;
  FluidSetup s = make_box_setup(N, N, N, {true, true, true}, o.lattice);
  s.collision = o.collision;
  s.tau = 3 * nu + 0.5;
  s.body_force = {g, 0, 0};
  s.solid_operator = op;
  s.psm_weighting = w;
  auto solver = FluidSolver::create(s, o.backend, o.precision);
  SolidSet set;
  set.add_sphere({0.5 * N, 0.5 * N, 0.5 * N}, R);
  solver->set_solids(set);
  StokesRun out;
  out.map = solver->mapping_stats();
  Timer t;
  // Slowest mode of the start-up decays like exp(-4 pi^2 nu t / N^2); stop when C changes by less than what
  // a remaining error of 1e-5 would give over one chunk.
  const double k = 4 * kPi * kPi * nu / (double(N) * N);
  const int chunk = 100;
  const double tol = 1e-5 * (1 - std::exp(-k * chunk));
  const long long max_steps = (long long)(40.0 / k);
  const double Vs = 4.0 / 3.0 * kPi * R * R * R, mu = nu;  // rho0 = 1
  run_until_steady(*solver, chunk, max_steps, tol, 1, [&] {
    const FluidSums sum = solver->sums();
    out.U = sum.mx / sum.cells;
    out.F = solver->solid_forces().force[0].x;
    out.C = (out.F + g * Vs) / (6 * kPi * mu * R * out.U);
    return out.C;
  });
  solver->synchronize();
  out.wall = t.seconds();
  out.steps = solver->time_step();
  out.cells = double(N) * N * N;
  return out;
}

// Linear interpolation of (xs, ys) at x (clamped at the ends).
double interp(const std::vector<double>& xs, const std::vector<double>& ys, double x) {
  if (x <= xs.front()) return ys.front();
  if (x >= xs.back()) return ys.back();
  const size_t k = size_t(std::upper_bound(xs.begin(), xs.end(), x) - xs.begin());
  const double a = (x - xs[k - 1]) / (xs[k] - xs[k - 1]);
  return ys[k - 1] + a * (ys[k] - ys[k - 1]);
}

}  // namespace

ValidationResult validate_stokes_array(const ValidateOptions& o) {
  ValidationResult r = begin_result("stokes-array", o);
  const int D = int(o.knob("diameter_cells", 20));
  const double K = sangani_acrivos(0.5);
  r.reference["normalised_drag_sangani_acrivos"] = K;
  r.params["diameter_cells"] = D;
  r.params["box_cells"] = 2 * D;
  r.params["body_acceleration"] = 1e-8;
  // The seed paper's errors at the viscosities it reports (lattice units).
  const std::vector<std::pair<double, double>> paper = {{9.42e-3, 0.035}, {0.0167, 0.039}, {0.5, 0.155}};
  auto paper_error = [&](double nu) {
    for (auto& p : paper)
      if (std::abs(p.first - nu) < 1e-6) return p.second;
    return std::nan("");
  };
  std::vector<double> nus = {9.42e-3, 0.0167, 0.05, 0.1, 0.2, 0.3, 0.5};
  if (o.quick) nus = {o.knob("nu", 0.1)};
  const SolidOperator def_op = SolidOperator(int(o.knob("operator", int(kDefaultOperator))));
  const PsmWeighting def_w = PsmWeighting(int(o.knob("weighting", int(kDefaultWeighting))));
  // Full run: every combination of operator and weighting, to show which is the better default.
  std::vector<std::pair<SolidOperator, PsmWeighting>> variants = {{def_op, def_w}};
  if (!o.quick)
    for (SolidOperator op : {SolidOperator::Superposition, SolidOperator::NobleTorczynski, SolidOperator::BounceBack})
      for (PsmWeighting w : {PsmWeighting::Tau, PsmWeighting::Eps})
        if (op != def_op || w != def_w) variants.push_back({op, w});
  Series sweep{"error_vs_viscosity", "nu (lattice)", "|C - C_SA| / C_SA", {"nu"}, {}, "points"};
  for (auto& v : variants) sweep.columns.push_back(fmt::format("{}, B {}", to_string(v.first), to_string(v.second)));
  sweep.columns.push_back("seed paper");
  double worst = 0, steps = 0, cells = 0, wall = 0;
  for (double nu : nus) {
    std::vector<double> row = {nu};
    for (size_t k = 0; k < variants.size(); ++k) {
      const StokesRun run = stokes_array(o, nu, D, variants[k].first, variants[k].second);
      const double err = std::abs(run.C - K) / K;
      const std::string tag = fmt::format("nu{:g}_{}_B{}", nu, to_string(variants[k].first),
                                          to_string(variants[k].second));
      r.metrics["C_" + tag] = run.C;
      r.metrics["error_" + tag] = err;
      row.push_back(err);
      steps += run.steps;
      cells = run.cells;
      wall += run.wall;
      if (run.map.overflow_cells > 0) r.notes["overflow"] = "cells with more solids than slots";
      if (k == 0) {  // the default variant decides the outcome
        worst = std::max(worst, err);
        r.metrics["covered_volume"] = run.map.volume;
        r.reference["sphere_volume"] = kPi / 6 * D * D * D;
      }
    }
    row.push_back(paper_error(nu));
    sweep.rows.push_back(row);
  }
  r.series.push_back(sweep);
  r.params["solid_operator_default"] = double(int(def_op));
  r.notes["default_variant"] = fmt::format("{}, B {}", to_string(def_op), to_string(def_w));
  r.rel_error = worst;
  // Tolerance: the seed paper's error at the same setting where it gives one (3.5 % to 15.5 %); between, the
  // interpolation of its reported errors. Our measured errors (docs/VALIDATION.md) are well inside.
  double tol = 0.155;
  if (o.quick) {
    const double nu = nus[0];
    tol = nu <= 0.0167 ? 0.039 : 0.039 + (0.155 - 0.039) * (nu - 0.0167) / (0.5 - 0.0167);
  }
  r.tolerance = o.knob("tolerance", tol);
  finish_result(r, steps, cells, wall, wall);
  return r;
}

// Ten Cate et al. (2002): a sphere settling onto the floor of a closed tank, fluids E1..E4.
ValidationResult validate_settling_sphere(const ValidateOptions& o) {
  ValidationResult r = begin_result("settling-sphere", o);
  struct Fluid { double rho, mu, umax, paper_error; };
  const Fluid fluids[4] = {{970, 0.373, 0.036, 0.032}, {965, 0.212, 0.057, 0.043}, {962, 0.113, 0.087, 0.020},
                           {960, 0.058, 0.122, 0.002}};
  const double Dp = 0.015, rho_p = 1120, g = 9.81, Lx = 0.1, Lz = 0.16, gap0 = 8.25;
  // Resolution: D = 20.25 cells gives the paper's 135 x 135 x 216; quick: D = 6.75 cells (45 x 45 x 72).
  const double Dc = o.knob("diameter_cells", o.quick ? 6.75 : 20.25);
  const double dx = Dp / Dc;
  const int nx = int(std::lround(Lx / dx)), nz = int(std::lround(Lz / dx));
  // Lattice viscosity 0.1 (tau = 0.8) unless the settling speed would then exceed Ma_lattice = u dt / dx.
  const double nu_lat_max = o.knob("nu_lattice", 0.1), u_lat_max = o.knob("u_lattice", 0.04);
  std::vector<int> which = {1, 2, 3, 4};
  if (o.quick || o.knob("fluid", 0) > 0) which = {int(o.knob("fluid", 1))};
  const double t_end_quick = o.knob("time_s", 1.5);
  r.params["diameter_cells"] = Dc;
  r.params["cells_x"] = nx;
  r.params["cells_z"] = nz;
  double worst = 0, steps = 0, wall = 0;
  Timer clock;
  for (int e : which) {
    const Fluid& F = fluids[e - 1];
    const double nu = F.mu / F.rho;
    const double dt = std::min(nu_lat_max * dx * dx / nu, u_lat_max * dx / F.umax);
    const double nu_lat = nu * dt / (dx * dx);
    FluidSetup s = make_box_setup(nx, nx, nz, {false, false, false}, o.lattice);
    s.collision = o.collision;
    s.tau = 3 * nu_lat + 0.5;
    s.solid_operator = SolidOperator(int(o.knob("operator", int(kDefaultOperator))));
    s.psm_weighting = PsmWeighting(int(o.knob("weighting", int(kDefaultWeighting))));
    s.remap_distance = o.knob("remap_distance_cells", 0.0);
    auto fluid = FluidSolver::create(s, o.backend, o.precision);
    // DEM in SI: the tank's faces as planes, reduced gravity (buoyancy), a soft floor contact (T_C = 10 dt).
    DemConfig c;
    c.collision_time = 10 * dt;
    c.restitution = 0.1;
    c.friction = 0.1;
    c.dt = dt;
    c.gravity = {0, 0, -g};
    c.fluid_density = F.rho;
    c.lo = {0, 0, 0};
    c.hi = {nx * dx, nx * dx, nz * dx};
    add_domain_planes(c);
    Spheres sp;
    sp.add({0.5 * nx * dx, 0.5 * nx * dx, (gap0 + 0.5) * Dp}, 0.5 * Dp, rho_p);
    auto dem = DemSystem::create(c, sp, o.backend);
    CoupledSystem sys(*fluid, *dem, CouplingScales{dx, dt, F.rho * dx * dx * dx}, 1);
    const ReferenceTable gap_ref = read_reference_csv(fmt::format("ten_cate_2002/E{}_gap.csv", e));
    const ReferenceTable vel_ref = read_reference_csv(fmt::format("ten_cate_2002/E{}_velocity.csv", e));
    const std::vector<double> tg = gap_ref.column("t_s"), gr = gap_ref.column("gap_over_D");
    const std::vector<double> tv = vel_ref.column("t_s"), vr = vel_ref.column("u_z_m_per_s");
    const double t_end = o.quick ? t_end_quick : std::max(tg.back(), tv.back());
    std::vector<double> ts, gaps, vels;
    double vmax = 0;
    Timer t;
    while (dem->time() < t_end) {
      sys.step();
      const Spheres st = dem->state();
      const double gap = (st.position[0].z - 0.5 * Dp) / Dp;
      ts.push_back(dem->time());
      gaps.push_back(gap);
      vels.push_back(st.velocity[0].z);
      vmax = std::max(vmax, -st.velocity[0].z);
      if (!std::isfinite(gap)) break;
    }
    wall += t.seconds();
    steps += double(fluid->time_step());
    const MappingWork mw = fluid->mapping_work();
    r.metrics[fmt::format("E{}_sphere_mappings_per_step", e)] = double(mw.spheres) / double(std::max(1LL, mw.mappings));
    const double err = std::abs(vmax - F.umax) / F.umax;
    r.metrics[fmt::format("E{}_max_velocity_m_s", e)] = vmax;
    r.metrics[fmt::format("E{}_max_velocity_error", e)] = err;
    r.reference[fmt::format("E{}_max_velocity_m_s", e)] = F.umax;
    r.reference[fmt::format("E{}_paper_error", e)] = F.paper_error;
    r.params[fmt::format("E{}_tau", e)] = s.tau;
    r.params[fmt::format("E{}_dt_s", e)] = dt;
    r.params[fmt::format("E{}_reynolds", e)] = F.rho * F.umax * Dp / F.mu;
    worst = std::max(worst, err);
    Series gs{fmt::format("E{}_gap", e), "t (s)", "gap / D", {"t", "simulated", "Ten Cate et al. 2002"}, {}, "points"};
    Series vs{fmt::format("E{}_velocity", e), "t (s)", "u_z (m/s)", {"t", "simulated", "Ten Cate et al. 2002"}, {},
              "points"};
    double rms_gap = 0;
    int ng = 0;
    for (size_t k = 0; k < tg.size(); ++k) {
      if (tg[k] < 0 || tg[k] > ts.back()) continue;
      const double sim = interp(ts, gaps, tg[k]);
      gs.rows.push_back({tg[k], sim, gr[k]});
      rms_gap += (sim - gr[k]) * (sim - gr[k]);
      ++ng;
    }
    for (size_t k = 0; k < tv.size(); ++k)
      if (tv[k] >= 0 && tv[k] <= ts.back()) vs.rows.push_back({tv[k], interp(ts, vels, tv[k]), vr[k]});
    r.metrics[fmt::format("E{}_gap_rms_over_D", e)] = ng ? std::sqrt(rms_gap / ng) : std::nan("");
    r.series.push_back(gs);
    r.series.push_back(vs);
    r.cells = double(nx) * nx * nz;
  }
  r.rel_error = worst;
  // Full resolution: the paper's errors (0.2 to 4.3 %) are within the digitising error of the data (a few %):
  // 5 %. Quick (D = 6.75 cells, the first 1.5 s of E1): 8 % (measured 4.3 %).
  r.tolerance = o.knob("tolerance", o.quick ? 0.08 : 0.05);
  finish_result(r, steps, r.cells, clock.seconds(), wall);
  return r;
}

// Flow through a random packing of fixed spheres (the seed's 2.7..3.3 mm grains, poured and settled by the
// DEM in a box periodic in x and y): a slab inside the bed, free-slip above and below, body force along x.
// Permeability k = nu U_superficial / g against Kozeny-Carman k = phi^3 d^2 / (180 (1 - phi)^2), phi the
// slab's porosity as mapped and d the volume-surface (Sauter) mean diameter of the spheres in it.
ValidationResult validate_fixed_bed(const ValidateOptions& o) {
  ValidationResult r = begin_result("fixed-bed", o);
  Timer clock;
  const double dmin = 2.7e-3, dmax = 3.3e-3, dmean = 3e-3;
  const int W = int(o.knob("width_diameters", o.quick ? 4 : 6));  // box side and slab height, in mean diameters
  const int H = int(o.knob("slab_diameters", o.quick ? 3 : 4));
  // Pour about (W D)^2 x (H + 5) D of bed with little friction (a dense random packing, porosity near 0.36).
  DemConfig c;
  c.collision_time = 8.8e-4 / 3;
  c.restitution = 0.5;
  c.friction = o.knob("friction", 0.02);
  c.poisson = 0.245;
  c.dt = c.collision_time / 15;
  c.periodic = {true, true, false};
  c.gravity = {0, 0, -9.81};
  const double side = W * dmean;
  const double bed_height = (H + 5) * dmean;
  LooseSpec L;
  L.lo = {0, 0, 0};
  L.hi = {side, side, 1};
  L.diameter_min = dmin, L.diameter_max = dmax, L.density = 2650;
  L.count = (long long)(side * side * bed_height * 0.64 / (kPi / 6 * dmean * dmean * dmean));
  L.seed = (unsigned long long)o.knob("seed", 11);
  L.spacing = 1.15;
  L.jitter_speed = 0.05;
  L.periodic = c.periodic;
  const Spheres loose = loose_spheres(L);
  double top = 0;
  for (auto& x : loose.position) top = std::max(top, x.z);
  c.lo = {0, 0, 0};
  c.hi = {side, side, top + dmax};
  add_domain_planes(c, false);
  // pour_on_cpu = 1: the pour runs on the CPU whatever the backend (the GPU DEM sums its contact forces with atomics,
  // so each GPU pour settles a slightly different bed; the CPU's is the same on every run and thread count).
  auto dem = DemSystem::create(c, loose, o.knob("pour_on_cpu", 0) > 0 ? Backend::Cpu : o.backend);
  const SettleReport sr = settle(*dem, o.knob("kinetic_threshold", 1e-5), 3.0);
  const Spheres bed = dem->state();
  const double zlo = 2 * dmean, zhi = zlo + H * dmean;
  r.params["spheres"] = double(bed.size());
  r.params["friction_of_the_pour"] = c.friction;
  r.params["box_side_m"] = side;
  r.params["slab_m"] = zhi - zlo;
  r.metrics["bed_settled"] = sr.settled;
  r.metrics["dem_porosity_of_the_slab"] = slab_porosity(bed, c.lo, Vec3{side, side, 0}, zlo, zhi);

  // D = 8 to 24: the permeability converges towards Kozeny-Carman from above (docs/VALIDATION.md); the full run is
  // judged at its finest resolution (the coarse ones show the dependence), the quick one at its only one.
  std::vector<int> resolutions = {8, 12, 16, 20, 24};
  if (o.quick) resolutions = {int(o.knob("diameter_cells", 8))};
  // tau = 0.6: close to the bucket scenes' 0.528 and still steady within CI time at D = 8.
  const double tau = o.knob("tau", 0.6), nu = (tau - 0.5) / 3, g = 1e-6;
  Series conv{"permeability_vs_resolution", "D (cells)", "k / k_Kozeny-Carman", {"D", "k / k_KC", "1 + tol", "1 - tol"},
              {}, "line"};
  const double tol = 0.20;
  double worst = 0, steps = 0, cells = 0, wall = 0;
  for (int Dc : resolutions) {
    const double dx = dmean / Dc;
    const int n = W * Dc, nz = H * Dc;
    FluidSetup s = make_box_setup(n, n, nz, {true, true, false}, o.lattice);
    const BlockGeometry& gg = s.geometry;
    for (int y = -1; y <= n; ++y)
      for (int x = -1; x <= n; ++x) {
        s.flags[gg.index(x, y, -1)] = cell::make(cell::FreeSlip, 1);
        s.flags[gg.index(x, y, nz)] = cell::make(cell::FreeSlip, 1);
      }
    s.boundaries.slot[1].normal_axis = 2;
    // staircase = 1: the same spheres as no-slip cells (centre inside a sphere) with halfway bounce-back, the
    // classic pore-scale LBM, as a check of the set-up that does not depend on the coupling.
    const bool staircase = o.knob("staircase", 0) > 0;
    if (staircase)
      for (size_t i = 0; i < bed.size(); ++i) {
        const Vec3 c{bed.position[i].x / dx, bed.position[i].y / dx, (bed.position[i].z - zlo) / dx};
        const double R = bed.radius[i] / dx;
        for (int z = int(std::floor(c.z - R)); z <= int(std::ceil(c.z + R)); ++z)
          for (int y = int(std::floor(c.y - R)) - 1; y <= int(std::ceil(c.y + R)); ++y)
            for (int x = int(std::floor(c.x - R)) - 1; x <= int(std::ceil(c.x + R)); ++x) {
              if (z < 0 || z >= nz) continue;
              const double ddx = x + 0.5 - c.x, ddy = y + 0.5 - c.y, ddz = z + 0.5 - c.z;
              if (ddx * ddx + ddy * ddy + ddz * ddz > R * R) continue;
              const int xx = ((x % n) + n) % n, yy = ((y % n) + n) % n;
              s.flags[gg.index(xx, yy, z)] = cell::make(cell::Wall, kObstacleSlot);
            }
      }
    finalize_setup(s);
    s.collision = o.collision;
    s.tau = tau;
    s.body_force = {g, 0, 0};
    // Fixed spheres: the bounce-back operator (no mass crosses a covered region, and it reaches steady state ten
    // times sooner than Noble-Torczynski here; docs/VALIDATION.md compares them).
    s.solid_operator = SolidOperator(int(o.knob("operator", int(SolidOperator::BounceBack))));
    s.psm_weighting = PsmWeighting(int(o.knob("weighting", int(kDefaultWeighting))));
    auto fluid = FluidSolver::create(s, o.backend, o.precision);
    SolidSet set;
    double d3 = 0, d2 = 0;
    for (size_t i = 0; i < bed.size(); ++i) {
      const Vec3& x = bed.position[i];
      const double R = bed.radius[i];
      if (x.z + R < zlo || x.z - R > zhi) continue;
      set.add_sphere({x.x / dx, x.y / dx, (x.z - zlo) / dx}, R / dx);
      d3 += R * R * R, d2 += R * R;
    }
    const double total = double(n) * n * nz;
    MappingStats m;
    if (staircase) {
      double solid = 0;
      for (int z = 0; z < nz; ++z)
        for (int y = 0; y < n; ++y)
          for (int x = 0; x < n; ++x) solid += cell::type(s.flags[gg.index(x, y, z)]) == cell::Wall;
      m.volume = solid;
    } else {
      fluid->set_solids(set);
      m = fluid->mapping_stats();
    }
    const double phi = 1 - m.volume / total;
    const double d = 2 * d3 / d2;  // Sauter mean of the spheres the slab cuts
    const double k_kc = phi * phi * phi * d * d / (180 * (1 - phi) * (1 - phi));
    Timer t;
    // Steady when the superficial velocity changes by less than 1e-6 relative per 200 steps, three times in a
    // row (sound waves can make a single small change a coincidence).
    double U = 0;
    run_until_steady(*fluid, 200, (long long)(60.0 * Dc * Dc / nu), 1e-6, 3,
                     [&] { return U = fluid->sums().mx / total; });
    fluid->synchronize();
    wall += t.seconds();
    steps += double(fluid->time_step());
    cells = total;
    const double k = nu * U / g * dx * dx;
    const double ratio = k / k_kc;
    r.metrics[fmt::format("porosity_D{}", Dc)] = phi;
    r.metrics[fmt::format("permeability_m2_D{}", Dc)] = k;
    r.metrics[fmt::format("k_over_kozeny_carman_D{}", Dc)] = ratio;
    r.reference[fmt::format("kozeny_carman_m2_D{}", Dc)] = k_kc;
    if (m.overflow_cells > 0) r.notes["overflow"] = fmt::format("{} cells with more solids than slots", m.overflow_cells);
    conv.rows.push_back({double(Dc), ratio, 1 + tol, 1 - tol});
    worst = std::abs(ratio - 1);  // the last (finest) resolution decides
  }
  // and the error must shrink with resolution where the run has several
  bool converging = true;
  for (size_t k = 1; k < conv.rows.size(); ++k)
    converging = converging && std::abs(conv.rows[k][1] - 1) < std::abs(conv.rows[k - 1][1] - 1);
  r.metrics["error_shrinks_with_resolution"] = converging;
  r.series.push_back(conv);
  r.params["tau"] = tau;
  r.params["solid_operator"] = o.knob("operator", int(SolidOperator::BounceBack));
  r.rel_error = worst;
  r.tolerance = o.knob("tolerance", tol);
  r.notes["tolerance"] = "Kozeny-Carman (constant 180) is itself an empirical fit: within 20 % at the finest resolution, "
                         "the error shrinking from each resolution to the next";
  finish_result(r, steps, cells, clock.seconds(), wall);
  r.passed = r.passed && sr.settled && converging;
  return r;
}

// A fixed sphere near a wall in linear shear (Zeng et al. 2009): box 48D x 16D x 8D, periodic in x and y, the
// bottom wall at rest, the top wall moving at U_w along x; the sphere centre at height L D above the bottom.
// C = F / ((pi / 8) rho G^2 (L D)^2 D^2), G = U_w / H: drag along x, lift along z.
ValidationResult validate_shear_wall(const ValidateOptions& o) {
  ValidationResult r = begin_result("shear-wall", o);
  Timer clock;
  const ReferenceTable ref = read_reference_csv("zeng_2009_reference.csv");
  const std::vector<double> Ls = ref.column("L_over_D"), Res = ref.column("Re_s"), Cd = ref.column("drag_coefficient"),
                            Cl = ref.column("lift_coefficient");
  const double paper_drag[4] = {0.071, 0.020, 0.097, 0.039}, paper_lift[4] = {0.124, 0.057, 0.112, 0.156};
  const int D = int(o.knob("diameter_cells", o.quick ? 10 : 20));
  const double bx = o.knob("box_x_diameters", o.quick ? 16 : 48), by = o.knob("box_y_diameters", o.quick ? 8 : 16),
               bz = o.knob("box_z_diameters", 8);
  const int nx = int(bx * D), ny = int(by * D), nz = int(bz * D);
  const double Uw = o.knob("wall_velocity", 0.1), G = Uw / nz;
  const long long max_steps = (long long)o.knob("max_steps", o.quick ? 4000 : 40000);
  std::vector<int> which = {0, 1, 2, 3};
  if (o.quick) which = {2};  // L = 1, Re_s = 1
  if (o.knob("case", -1) >= 0) which = {int(o.knob("case", 0))};
  r.params["diameter_cells"] = D;
  r.params["cells_x"] = nx, r.params["cells_y"] = ny, r.params["cells_z"] = nz;
  r.params["wall_velocity"] = Uw;
  Series table{"coefficients", "case (L, Re_s) = (0.505, 1), (0.505, 25), (1, 1), (1, 25)", "C",
               {"case", "drag simulated", "drag Zeng", "lift simulated", "lift Zeng"}, {}, "points"};
  Series errs{"errors", "case (L, Re_s) = (0.505, 1), (0.505, 25), (1, 1), (1, 25)", "relative error",
              {"case", "drag", "drag, seed paper", "lift", "lift, seed paper"}, {}, "points"};
  double worst = 0, steps = 0, wall = 0;
  for (int k : which) {
    const double L = Ls[k], Re = Res[k];
    const double nu = G * L * D * D / Re;
    FluidSetup s = make_box_setup(nx, ny, nz, {true, true, false}, o.lattice);
    const BlockGeometry& g = s.geometry;
    for (int y = -1; y <= ny; ++y)
      for (int x = -1; x <= nx; ++x) s.flags[g.index(x, y, nz)] = cell::make(cell::Velocity, 1);
    s.boundaries.slot[1].ux = float(Uw);
    finalize_setup(s);
    s.collision = o.collision;
    s.tau = 3 * nu + 0.5;
    s.solid_operator = SolidOperator(int(o.knob("operator", int(kDefaultOperator))));
    s.psm_weighting = PsmWeighting(int(o.knob("weighting", int(kDefaultWeighting))));
    auto fluid = FluidSolver::create(s, o.backend, o.precision);
    MacroFields m;  // start from the undisturbed shear flow
    m.g = g;
    m.rho.assign(g.cells(), 1.0), m.uy.assign(g.cells(), 0.0), m.uz.assign(g.cells(), 0.0), m.ux.resize(g.cells());
    for (index_t i = 0; i < g.cells(); ++i) {
      int x, y, z;
      g.coords(i, x, y, z);
      m.ux[i] = G * std::min(std::max(z + 0.5, 0.0), double(nz));
    }
    fluid->set_equilibrium(m);
    SolidSet set;
    set.add_sphere({0.5 * nx, 0.5 * ny, L * D}, 0.5 * D);
    fluid->set_solids(set);
    Timer t;
    const double scale = kPi / 8 * G * G * (L * D) * (L * D) * D * D;
    double cd = 0, cl = 0;
    const bool steady = run_until_steady(*fluid, 500, max_steps, 2e-4, 3, [&] {
      const Vec3 F = fluid->solid_forces().force[0];
      cd = F.x / scale, cl = F.z / scale;
      return cd;
    });
    fluid->synchronize();
    wall += t.seconds();
    steps += double(fluid->time_step());
    // A run that blew up (NaN or Inf in the force: tau too close to 1/2 for the resolution, e.g. L = 0.505, Re_s = 25
    // at D = 10) fails the case: an infinite error, never a NaN that the comparisons below would pass over.
    const bool finite = std::isfinite(cd) && std::isfinite(cl);
    const double ed = finite ? std::abs(cd - Cd[k]) / Cd[k] : HUGE_VAL, el = finite ? std::abs(cl - Cl[k]) / Cl[k] : HUGE_VAL;
    if (!finite) r.notes["diverged_" + fmt::format("L{:g}_Re{:g}", L, Re)] = "the force is not finite: the run blew up";
    const std::string tag = fmt::format("L{:g}_Re{:g}", L, Re);
    r.metrics["drag_" + tag] = cd;
    r.metrics["lift_" + tag] = cl;
    r.metrics["drag_error_" + tag] = ed;
    r.metrics["lift_error_" + tag] = el;
    r.metrics["steps_" + tag] = double(fluid->time_step());
    r.metrics["converged_" + tag] = steady;
    r.reference["drag_" + tag] = Cd[k];
    r.reference["lift_" + tag] = Cl[k];
    r.reference["paper_drag_error_" + tag] = paper_drag[k];
    r.reference["paper_lift_error_" + tag] = paper_lift[k];
    r.params["tau_" + tag] = s.tau;
    table.rows.push_back({double(k), cd, Cd[k], cl, Cl[k]});
    errs.rows.push_back({double(k), ed, paper_drag[k], el, paper_lift[k]});
    worst = std::max({worst, ed, el});
    r.cells = double(nx) * ny * nz;
  }
  r.series.push_back(table);
  r.series.push_back(errs);
  r.rel_error = worst;
  // The seed paper's worst error (lift at L = 1, Re_s = 25: 15.6 %); the quick variant (D = 10, a smaller box,
  // one case) 25 %.
  r.tolerance = o.knob("tolerance", o.quick ? 0.25 : 0.156);
  finish_result(r, steps, r.cells, clock.seconds(), wall);
  return r;
}

}  // namespace caisson
