// The suction bucket against a Darcy-flow oracle that does not use the lattice Boltzmann solver
// (validate/darcy.hpp), with the grains held in place (a porous solid):
//  1. the bed's permeability at the scene's resolution, coupling and tau, measured by the fixed-bed set-up
//     (validate_fixed_bed) at the fixed bed's porosity;
//  2. the oracle: a permeability FIELD k(x, z) of the bucket bed itself (validate/bed_field.hpp): the exact solid
//     volume of its spheres in every Darcy cell (whole depth), averaged over a window of one mean grain diameter
//     (cut by the walls, not filled by them), carried to a permeability by Kozeny-Carman's phi^3 / (1 - phi)^2
//     from the fixed bed's (k, porosity); clear fluid above the bed; the steady 2-D Darcy solution of the same
//     geometry with that field, computed and printed before the lattice Boltzmann runs (knob oracle_only = 1 stops
//     there). Reported beside it: the same field from the coupling's own mapped solid fraction (linear eps per
//     lattice cell, carried from the fixed bed's mapped porosity), and the earlier homogeneous oracle (one k at
//     the bed's bulk porosity, a band of one diameter round every wall left out);
//  3. the bucket scene at three low suction velocities, each run until dP is steady.
// Checks: dP within 15% of the field oracle at the lowest velocity; dP / u the same within 5% at the three
// (linearity); inflow through the pressure face equals the suction outflow to 1e-3 relative once steady.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <fmt/format.h>
#include "core/error.hpp"
#include "grains/bed.hpp"
#include "sim/simulation.hpp"
#include "validate/case_util.hpp"
#include "validate/cases.hpp"
#include "validate/bed_field.hpp"
#include "validate/darcy.hpp"
#include "validate/reference.hpp"

namespace caisson {

namespace {

// Porosity of the bulk of a bucket bed: the box [lo, hi] less a band of `band` round the domain's side walls and the
// bucket wall, where the packing loosens against a flat wall (wall effect) and Kozeny-Carman's uniform bed does not
// hold. Sampled on a grid of `h` (periodic in y with period `py`).
double bulk_porosity(const Spheres& s, Vec3 lo, Vec3 hi, const ObstacleBox& wall, double band, double py, double h) {
  lo.x += band, hi.x -= band;
  long long in = 0, total = 0;
  const int nx = int((hi.x - lo.x) / h), ny = int((hi.y - lo.y) / h), nz = int((hi.z - lo.z) / h);
  std::vector<char> solid(size_t(nx) * ny * nz, 0);
  for (size_t k = 0; k < s.size(); ++k) {
    const double r = s.radius[k];
    for (int dy = -1; dy <= 1; ++dy) {  // periodic images along y
      const Vec3 c{s.position[k].x, s.position[k].y + dy * py, s.position[k].z};
      const int i0 = std::max(0, int((c.x - r - lo.x) / h)), i1 = std::min(nx - 1, int((c.x + r - lo.x) / h) + 1);
      const int j0 = std::max(0, int((c.y - r - lo.y) / h)), j1 = std::min(ny - 1, int((c.y + r - lo.y) / h) + 1);
      const int k0 = std::max(0, int((c.z - r - lo.z) / h)), k1 = std::min(nz - 1, int((c.z + r - lo.z) / h) + 1);
      for (int kk = k0; kk <= k1; ++kk)
        for (int j = j0; j <= j1; ++j)
          for (int i = i0; i <= i1; ++i) {
            const Vec3 p{lo.x + (i + 0.5) * h, lo.y + (j + 0.5) * h, lo.z + (kk + 0.5) * h};
            const Vec3 d = p - c;
            if (dot(d, d) <= r * r) solid[(size_t(kk) * ny + j) * nx + i] = 1;
          }
    }
  }
  for (int kk = 0; kk < nz; ++kk)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const Vec3 p{lo.x + (i + 0.5) * h, lo.y + (j + 0.5) * h, lo.z + (kk + 0.5) * h};
        if (p.x > wall.min_m.x - band && p.x < wall.max_m.x + band && p.z > wall.min_m.z - band) continue;
        ++total;
        in += solid[(size_t(kk) * ny + j) * nx + i];
      }
  return total > 0 ? 1.0 - double(in) / double(total) : std::nan("");
}

struct SteadyRun {
  double dP = 0, inflow = 0, outflow = 0, time_s = 0, seconds = 0;
  long long steps = 0;
  bool steady = false;
};

// Runs until dP changes by less than `rel` of itself over each of three successive windows of `window_s`.
SteadyRun run_to_steady(Simulation& sim, double window_s, double rel, double max_time_s) {
  Timer t;
  const long long chunk = std::max(1LL, (long long)std::llround(window_s / sim.scene().lattice.dt_s));
  SteadyRun r;
  double last = std::nan("");
  int calm = 0;
  while (sim.time_s() < max_time_s && calm < 3) {
    sim.run(chunk);
    const MonitorRow m = sim.monitors();
    calm = std::abs(m.dP_Pa - last) < rel * std::abs(m.dP_Pa) ? calm + 1 : 0;
    last = m.dP_Pa;
    r.dP = m.dP_Pa, r.inflow = m.inflow_m3_s, r.outflow = m.outflow_m3_s;
  }
  r.steady = calm >= 3;
  r.time_s = sim.time_s();
  r.steps = sim.step_count();
  r.seconds = t.seconds();
  return r;
}

}  // namespace

ValidationResult validate_bucket_darcy(const ValidateOptions& o) {
  ValidationResult r = begin_result("bucket-darcy", o);
  Timer clock;
  const double Dc = o.knob("diameter_cells", 2.2);  // D_max in cells (2.2: dx 1.5 mm; 4.4: 0.75 mm)
  const std::string file = reference_dir() + "/../scenes/bucket_small.toml";
  const double u0 = o.knob("suction_m_s", 0.5e-3);
  auto scene_at = [&](double u) {
    return load_scene(file, {fmt::format("resolution.particle_diameter_cells={}", Dc), "particles.fixed=true",
                             fmt::format("suction.velocity_m_s={}", u)});
  };
  const Scene base = scene_at(u0);
  const LatticeScene& L = base.lattice;
  const double mu = base.fluid.density_kg_m3 * base.fluid.kinematic_viscosity_m2_s;

  // 1. Permeability of a fixed bed of the same grains at the same dx, tau and coupling.
  const double dmean = 3e-3;  // the fixed-bed set-up's mean diameter (2.7..3.3 mm uniform)
  const long long fb_cells = std::llround(dmean / L.dx_m);
  if (std::abs(fb_cells * L.dx_m - dmean) > 1e-9)
    throw InputError(fmt::format("bucket-darcy: dx = {:.6g} m is not 3 mm / n, so the fixed-bed set-up cannot use "
                                 "it (diameter_cells = 1.1 n)", L.dx_m));
  // The fixed bed is poured and settled on the CPU whatever the backend of the bucket runs, so that the oracle has
  // one value per resolution (the GPU DEM sums contact forces with atomics, so each GPU pour settles a slightly
  // different bed: the session-4 H100 run's fixed bed carried k = 1.43e-9 m^2 to 1.72e-9 at the bucket's
  // porosity where this CPU bed gives 1.65e-9); its flow runs on the bucket's backend (in double the backends agree
  // to round-off). At D = 4 cells the CPU flow takes about 20 s on one core; at D = 8 it is the GPU's work.
  ValidateOptions fo = o;
  fo.quick = true;
  fo.knobs = {{"diameter_cells", double(fb_cells)},
              {"width_diameters", o.knob("fixed_bed_width_diameters", 6)},
              {"slab_diameters", 4},
              {"tau", L.tau},
              {"operator", double(int(base.coupling.solid_operator))},
              {"weighting", double(int(base.coupling.weighting))},
              {"pour_on_cpu", 1}};
  const ValidationResult fb = validate_fixed_bed(fo);
  const double k_fb = fb.metrics.at(fmt::format("permeability_m2_D{}", fb_cells));
  const double phi_fb = fb.metrics.at("dem_porosity_of_the_slab");
  const double phi_fb_mapped = fb.metrics.at(fmt::format("porosity_D{}", fb_cells));
  fmt::print(stderr, "bucket-darcy: fixed bed at D = {} cells: k = {:.4g} m^2 at porosity {:.4f} (mapped {:.4f}), {:.0f} s\n",
             fb_cells, k_fb, phi_fb, phi_fb_mapped, clock.seconds());

  // 2. The oracle, from the bed's geometry only (the grains as the first run holds them).
  const std::vector<double> us = {u0, 2 * u0, 3 * u0};
  auto first = std::make_unique<Simulation>(scene_at(u0), o.backend, o.precision);
  const Spheres bed = first->grains()->state();
  const double bed_top = first->bed_surface_m();
  const double D = base.particles.diameter_max_m;
  const double phi_b = bulk_porosity(bed, Vec3{0, 0, 2 * D}, Vec3{base.size_m.x, base.size_m.y, bed_top - 2 * D},
                                     ObstacleBox{base.wall.min_m, base.wall.max_m}, D, base.size_m.y, 0.1e-3);
  const double k_b = k_fb * kozeny_carman_shape(phi_b) / kozeny_carman_shape(phi_fb);

  DarcyGeometry g;
  g.width_m = base.size_m.x, g.height_m = base.size_m.z, g.bed_top_m = bed_top;
  g.wall_x0_m = base.wall.min_m.x, g.wall_x1_m = base.wall.max_m.x, g.wall_tip_m = base.wall.min_m.z;
  DarcyOptions dopt;
  dopt.cell_m = o.knob("darcy_cell_m", 0.25e-3);
  const double factor = darcy_geometric_factor(g, dopt);   // homogeneous: dP = factor mu u / k
  const double dP_homogeneous = factor * mu * u0 / k_b;

  const DarcyGrid grid = darcy_grid(g, dopt);
  double dsum = 0;
  for (double rr : bed.radius) dsum += 2 * rr;
  const double d_mean = bed.size() ? dsum / double(bed.size()) : D;
  const double window = o.knob("window_diameters", 1.0) * d_mean;
  const double k_clear = dopt.clear_permeability_factor * k_fb;
  std::vector<double> raw_exact = solid_fraction_exact(grid, bed.position, bed.radius, base.size_m.y);
  for (double& v : raw_exact) v = 1 - v;   // porosity
  const std::vector<double> phi_exact = window_average(raw_exact, g, grid, window);
  const DarcyResult field = solve_darcy_field(g, kozeny_carman_permeability(phi_exact, k_fb, phi_fb, k_clear), mu, u0, dopt);
  long long overflow = 0;
  std::vector<double> raw_mapped = solid_fraction_mapped(grid, bed.position, bed.radius, MappedLattice{L.dx_m, L.nx, L.ny, L.nz},
                                                         &overflow);
  for (double& v : raw_mapped) v = 1 - v;
  const std::vector<double> phi_mapped = window_average(raw_mapped, g, grid, window);
  const DarcyResult mapped =
      solve_darcy_field(g, kozeny_carman_permeability(phi_mapped, k_fb, phi_fb_mapped, k_clear), mu, u0, dopt);
  const double dP_darcy = field.dP_Pa;

  // Statistics of the fields: means over cells of the Darcy grid (equal areas).
  auto mean_of = [&](const std::vector<double>& f, auto&& in) {
    double sum = 0, n = 0;
    for (int j = 0; j < grid.nz; ++j)
      for (int i = 0; i < grid.nx; ++i)
        if (!grid.wall(g, i, j) && in(grid.xc(i), grid.zc(j))) sum += f[size_t(j) * grid.nx + i], n += 1;
    return n > 0 ? sum / n : std::nan("");
  };
  const double deep = bed_top - d_mean, half = 0.5 * d_mean;
  auto in_bed = [&](double, double z) { return z < deep; };
  auto in_wall_band = [&](double x, double z) {
    return z >= g.wall_tip_m && z < deep && ((x < g.wall_x0_m && x >= g.wall_x0_m - half) ||
                                             (x > g.wall_x1_m && x <= g.wall_x1_m + half));
  };
  auto in_tip_band = [&](double x, double z) {   // the half diameter under the tip, as wide as the wall
    return x >= g.wall_x0_m && x <= g.wall_x1_m && z < g.wall_tip_m && z >= g.wall_tip_m - half;
  };
  auto in_side_band = [&](double x, double z) { return z < deep && (x < half || x > g.width_m - half); };
  auto in_bottom_band = [&](double, double z) { return z < half; };
  auto in_bulk = [&](double x, double z) {   // the region bulk_porosity samples
    return x > D && x < g.width_m - D && z > 2 * D && z < bed_top - 2 * D &&
           !(x > g.wall_x0_m - D && x < g.wall_x1_m + D && z > g.wall_tip_m - D);
  };
  double phi_min = 1, phi_max = 0;
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i)
      if (!grid.wall(g, i, j) && grid.zc(j) < deep) {
        phi_min = std::min(phi_min, phi_exact[size_t(j) * grid.nx + i]);
        phi_max = std::max(phi_max, phi_exact[size_t(j) * grid.nx + i]);
      }
  fmt::print(stderr,
             "bucket-darcy: D_max = {} cells (dx = {:.4g} m): fixed bed k = {:.4g} m^2 at porosity {:.4f} (mapped "
             "{:.4f}); bed: porosity {:.4f} mean, {:.4f} bulk, {:.4f} within D/2 of the bucket wall, {:.4f} of the "
             "domain's sides\n"
             "bucket-darcy: Darcy dP at u = {:.4g} m/s: {:.5g} Pa with the bed's field (exact geometry), {:.5g} Pa "
             "(the coupling's mapping), {:.5g} Pa homogeneous (k = {:.4g} m^2 at porosity {:.4f})\n",
             Dc, L.dx_m, k_fb, phi_fb, phi_fb_mapped, mean_of(raw_exact, in_bed), mean_of(raw_exact, in_bulk),
             mean_of(raw_exact, in_wall_band), mean_of(raw_exact, in_side_band), u0, dP_darcy, mapped.dP_Pa,
             dP_homogeneous, k_b, phi_b);
  std::fflush(stderr);

  r.reference["dP_darcy_Pa"] = dP_darcy;
  r.reference["dP_darcy_mapped_Pa"] = mapped.dP_Pa;
  r.reference["dP_darcy_homogeneous_Pa"] = dP_homogeneous;
  r.metrics["fixed_bed_mapped_porosity"] = phi_fb_mapped;
  r.metrics["field_window_m"] = window;
  r.metrics["field_porosity_min"] = phi_min;
  r.metrics["field_porosity_mean"] = mean_of(phi_exact, in_bed);
  r.metrics["field_porosity_max"] = phi_max;
  r.metrics["field_porosity_raw_mean"] = mean_of(raw_exact, in_bed);
  r.metrics["field_porosity_raw_bulk"] = mean_of(raw_exact, in_bulk);
  r.metrics["band_porosity_bucket_wall"] = mean_of(raw_exact, in_wall_band);
  r.metrics["band_porosity_bucket_wall_window"] = mean_of(phi_exact, in_wall_band);
  r.metrics["band_porosity_under_tip"] = mean_of(raw_exact, in_tip_band);
  r.metrics["band_porosity_domain_sides"] = mean_of(raw_exact, in_side_band);
  r.metrics["band_porosity_bottom"] = mean_of(raw_exact, in_bottom_band);
  r.metrics["mapped_porosity_raw_mean"] = mean_of(raw_mapped, in_bed);
  r.metrics["mapped_band_porosity_bucket_wall"] = mean_of(raw_mapped, in_wall_band);
  r.metrics["mapped_overflow_cells"] = double(overflow);
  r.metrics["field_effective_permeability_m2"] = factor * mu * u0 / dP_darcy;
  r.metrics["mapped_effective_permeability_m2"] = factor * mu * u0 / mapped.dP_Pa;
  r.metrics["darcy_field_mass_balance"] = std::abs(field.inflow_m2_s - field.outflow_m2_s) / field.outflow_m2_s;
  r.notes["oracle"] = "Darcy with k(x, z) from the bed's exact solid volume per cell, window of one mean diameter, "
                      "Kozeny-Carman from the fixed bed";

  r.notes["scene"] = file;
  r.params["diameter_cells"] = Dc;
  r.params["dx_m"] = L.dx_m;
  r.params["dt_s"] = L.dt_s;
  r.params["tau"] = L.tau;
  r.params["suction_m_s"] = u0;
  r.notes["coupling"] = fmt::format("{}, B from {}", to_string(base.coupling.solid_operator), to_string(base.coupling.weighting));
  r.metrics["fixed_bed_permeability_m2"] = k_fb;
  r.metrics["fixed_bed_porosity"] = phi_fb;
  r.metrics["bucket_bed_porosity"] = phi_b;
  r.metrics["bucket_permeability_m2"] = k_b;
  r.metrics["bed_top_m"] = bed_top;
  r.metrics["darcy_factor_m"] = factor;
  r.tolerance = o.knob("tolerance", 0.15);
  r.notes["tolerance"] = "dP within 15% of Darcy (lowest suction); linearity within 5%; mass balance within 1e-3";
  if (o.knob("oracle_only", 0) > 0) {   // the prediction alone: no lattice Boltzmann run, no verdict
    r.notes["oracle_only"] = "the LBM runs were skipped (knob oracle_only): no comparison, not passed";
    r.rel_error = std::nan("");
    finish_result(r, 0, double(L.nx) * L.ny * L.nz, clock.seconds(), 0);
    r.passed = false;
    return r;
  }

  // 3. The bucket at three low suction velocities.
  std::vector<SteadyRun> runs;
  double steps = 0, fluid_seconds = 0;
  for (double u : us) {
    std::unique_ptr<Simulation> sim = runs.empty() ? std::move(first)
                                                   : std::make_unique<Simulation>(scene_at(u), o.backend, o.precision);
    runs.push_back(run_to_steady(*sim, o.knob("window_s", 0.02), o.knob("steady_rel", 5e-5), o.knob("max_time_s", 4.0)));
    steps += double(runs.back().steps);
    fluid_seconds += runs.back().seconds;
  }

  Series lin{"dP_vs_suction", "suction velocity (m/s)", "dP (Pa)", {"u", "LBM", "Darcy"}, {}, "line"};
  double worst_lin = 0, worst_balance = 0;
  for (size_t i = 0; i < runs.size(); ++i) {
    const SteadyRun& s = runs[i];
    r.metrics[fmt::format("dP_Pa_u{}", i + 1)] = s.dP;
    r.metrics[fmt::format("steady_u{}", i + 1)] = s.steady;
    r.metrics[fmt::format("time_to_steady_s_u{}", i + 1)] = s.time_s;
    r.metrics[fmt::format("mass_balance_u{}", i + 1)] = std::abs(s.inflow - s.outflow) / std::abs(s.outflow);
    worst_balance = std::max(worst_balance, std::abs(s.inflow - s.outflow) / std::abs(s.outflow));
    lin.rows.push_back({us[i], s.dP, dP_darcy * us[i] / u0});
  }
  std::vector<double> per_u;
  for (size_t i = 0; i < runs.size(); ++i) per_u.push_back(runs[i].dP / us[i]);
  const double mean_per_u = (per_u[0] + per_u[1] + per_u[2]) / 3;
  for (double v : per_u) worst_lin = std::max(worst_lin, std::abs(v / mean_per_u - 1));
  r.series.push_back(lin);
  r.metrics["linearity"] = worst_lin;
  r.metrics["mass_balance"] = worst_balance;
  r.rel_error = std::abs(runs[0].dP - dP_darcy) / dP_darcy;
  r.metrics["signed_error"] = runs[0].dP / dP_darcy - 1;
  r.metrics["signed_error_mapped"] = runs[0].dP / mapped.dP_Pa - 1;
  r.metrics["signed_error_homogeneous"] = runs[0].dP / dP_homogeneous - 1;
  finish_result(r, steps, double(L.nx) * L.ny * L.nz, clock.seconds(), fluid_seconds);
  for (const SteadyRun& s : runs) r.passed = r.passed && s.steady;
  r.passed = r.passed && worst_lin <= 0.05 && worst_balance <= 1e-3 && fb.metrics.at("bed_settled") > 0;
  return r;
}

}  // namespace caisson
