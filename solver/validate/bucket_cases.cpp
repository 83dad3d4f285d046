// The suction bucket against a Darcy-flow oracle that does not use the lattice Boltzmann solver
// (validate/darcy.hpp), with the grains held in place (a porous solid):
//  1. the bed's permeability at the scene's resolution, coupling and tau, measured by the fixed-bed set-up
//     (validate_fixed_bed) and carried to the bucket bed's porosity by Kozeny-Carman's phi^3 / (1 - phi)^2;
//  2. the bucket scene at three low suction velocities, each run until dP is steady;
//  3. the steady 2-D Darcy solution of the same geometry with that permeability.
// The bed's porosity is that of its bulk (a band of one diameter round every wall left out: the wall effect).
// Checks: dP within 15% of Darcy at the lowest velocity; dP / u the same within 5% at the three (linearity);
// inflow through the pressure face equals the suction outflow to 1e-3 relative once steady (mass balance).
#include <algorithm>
#include <cmath>
#include <fmt/format.h>
#include "core/error.hpp"
#include "grains/bed.hpp"
#include "sim/simulation.hpp"
#include "validate/case_util.hpp"
#include "validate/cases.hpp"
#include "validate/darcy.hpp"
#include "validate/reference.hpp"

namespace caisson {

namespace {

double kozeny_carman_shape(double phi) { return phi * phi * phi / ((1 - phi) * (1 - phi)); }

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
  ValidateOptions fo = o;
  fo.quick = true;
  fo.knobs = {{"diameter_cells", double(fb_cells)},
              {"width_diameters", o.knob("fixed_bed_width_diameters", 6)},
              {"slab_diameters", 4},
              {"tau", L.tau},
              {"operator", double(int(base.coupling.solid_operator))},
              {"weighting", double(int(base.coupling.weighting))}};
  const ValidationResult fb = validate_fixed_bed(fo);
  const double k_fb = fb.metrics.at(fmt::format("permeability_m2_D{}", fb_cells));
  const double phi_fb = fb.metrics.at("dem_porosity_of_the_slab");

  // 2. The bucket at three low suction velocities.
  const std::vector<double> us = {u0, 2 * u0, 3 * u0};
  std::vector<SteadyRun> runs;
  double phi_b = 0, bed_top = 0;
  double steps = 0, fluid_seconds = 0;
  for (double u : us) {
    Simulation sim(scene_at(u), o.backend, o.precision);
    if (runs.empty()) {
      const Spheres s = sim.grains()->state();
      bed_top = sim.bed_surface_m();
      const double D = base.particles.diameter_max_m;
      phi_b = bulk_porosity(s, Vec3{0, 0, 2 * D}, Vec3{base.size_m.x, base.size_m.y, bed_top - 2 * D},
                            ObstacleBox{base.wall.min_m, base.wall.max_m}, D, base.size_m.y, 0.1e-3);
    }
    runs.push_back(run_to_steady(sim, o.knob("window_s", 0.02), o.knob("steady_rel", 5e-5), o.knob("max_time_s", 4.0)));
    steps += double(runs.back().steps);
    fluid_seconds += runs.back().seconds;
  }
  const double k_b = k_fb * kozeny_carman_shape(phi_b) / kozeny_carman_shape(phi_fb);

  // 3. Darcy in the same geometry (per unit depth; the scene is periodic in y).
  DarcyGeometry g;
  g.width_m = base.size_m.x, g.height_m = base.size_m.z, g.bed_top_m = bed_top;
  g.wall_x0_m = base.wall.min_m.x, g.wall_x1_m = base.wall.max_m.x, g.wall_tip_m = base.wall.min_m.z;
  DarcyOptions dopt;
  dopt.cell_m = o.knob("darcy_cell_m", 0.25e-3);
  const double factor = darcy_geometric_factor(g, dopt);
  const double dP_darcy = factor * mu * u0 / k_b;

  Series lin{"dP_vs_suction", "suction velocity (m/s)", "dP (Pa)", {"u", "LBM", "Darcy"}, {}, "line"};
  double worst_lin = 0, worst_balance = 0;
  for (size_t i = 0; i < runs.size(); ++i) {
    const SteadyRun& s = runs[i];
    r.metrics[fmt::format("dP_Pa_u{}", i + 1)] = s.dP;
    r.metrics[fmt::format("steady_u{}", i + 1)] = s.steady;
    r.metrics[fmt::format("time_to_steady_s_u{}", i + 1)] = s.time_s;
    r.metrics[fmt::format("mass_balance_u{}", i + 1)] = std::abs(s.inflow - s.outflow) / std::abs(s.outflow);
    worst_balance = std::max(worst_balance, std::abs(s.inflow - s.outflow) / std::abs(s.outflow));
    lin.rows.push_back({us[i], s.dP, factor * mu * us[i] / k_b});
  }
  std::vector<double> per_u;
  for (size_t i = 0; i < runs.size(); ++i) per_u.push_back(runs[i].dP / us[i]);
  const double mean_per_u = (per_u[0] + per_u[1] + per_u[2]) / 3;
  for (double v : per_u) worst_lin = std::max(worst_lin, std::abs(v / mean_per_u - 1));
  r.series.push_back(lin);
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
  r.metrics["linearity"] = worst_lin;
  r.metrics["mass_balance"] = worst_balance;
  r.reference["dP_darcy_Pa"] = dP_darcy;
  r.rel_error = std::abs(runs[0].dP - dP_darcy) / dP_darcy;
  r.tolerance = o.knob("tolerance", 0.15);
  r.notes["tolerance"] = "dP within 15% of Darcy (lowest suction); linearity within 5%; mass balance within 1e-3";
  finish_result(r, steps, double(L.nx) * L.ny * L.nz, clock.seconds(), fluid_seconds);
  for (const SteadyRun& s : runs) r.passed = r.passed && s.steady;
  r.passed = r.passed && worst_lin <= 0.05 && worst_balance <= 1e-3 && fb.metrics.at("bed_settled") > 0;
  return r;
}

}  // namespace caisson
