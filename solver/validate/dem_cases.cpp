// Particle-only validation against the analytic results of CASES.md, with the seed material
// (rho 2650, mu_p 0.16, e 0.926, nu_p 0.245, T_C = 8.8e-4 s) unless a case says otherwise.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <fmt/format.h>
#include "grains/bed.hpp"
#include "grains/dem_system.hpp"
#include "validate/case_util.hpp"

namespace caisson {

namespace {

constexpr double kRho = 2650, kMu = 0.16, kE = 0.926, kNu = 0.245, kTC = 8.8e-4;

ValidationResult begin(const std::string& name, const ValidateOptions& o) {
  ValidationResult r = begin_result(name, o);
  r.precision = "double";  // the DEM always runs in double precision
  r.lattice = "none";
  return r;
}

void finish(ValidationResult& r, double steps, double particles, double wall) {
  r.steps = steps;
  r.cells = 0;
  r.params["particles"] = particles;
  r.wall_seconds = wall;
  r.mlups = 0;
  r.metrics["particle_steps_per_s"] = wall > 0 ? particles * steps / wall : 0;
  r.passed = std::isfinite(r.rel_error) && r.rel_error <= r.tolerance;
}

DemConfig seed_config(double dt_over_tc) {
  DemConfig c;
  c.collision_time = kTC;
  c.restitution = kE;
  c.friction = kMu;
  c.poisson = kNu;
  c.dt = kTC / dt_over_tc;
  c.lo = {-0.05, -0.05, -0.05};
  c.hi = {0.05, 0.05, 0.05};
  return c;
}

// Gap of a pair (or sphere-wall) over time; contact start and end by linear interpolation of the gap.
struct ImpactMeasure {
  double t_start = NAN, t_end = NAN;
  void sample(double t, double gap, double& prev_t, double& prev_gap) {
    if (std::isnan(t_start) && prev_gap > 0 && gap <= 0) t_start = prev_t + (t - prev_t) * prev_gap / (prev_gap - gap);
    if (!std::isnan(t_start) && std::isnan(t_end) && prev_gap <= 0 && gap > 0)
      t_end = prev_t + (t - prev_t) * (-prev_gap) / (gap - prev_gap);
    prev_t = t, prev_gap = gap;
  }
};

struct ImpactResult { double restitution, contact_time; long long steps; };

// Two spheres (radii r1, r2) approaching head-on at relative speed 2 v0, or one sphere onto the plane z = 0.
ImpactResult head_on(const ValidateOptions& o, double r1, double r2, bool wall, double v0, double ratio) {
  DemConfig c = seed_config(ratio);
  c.cell_size = 0.02;  // two spheres: a coarse grid
  Spheres s;
  const double gap0 = 0.2 * r1;
  if (wall) {
    c.planes.push_back({Vec3{0, 0, -0.01}, Vec3{0, 0, 1}});
    s.add({0, 0, -0.01 + r1 + gap0}, r1, kRho, {0, 0, -v0});
  } else {
    s.add({-r1 - 0.5 * gap0, 0, 0}, r1, kRho, {v0, 0, 0});
    s.add({r2 + 0.5 * gap0, 0, 0}, r2, kRho, {-v0, 0, 0});
  }
  auto dem = DemSystem::create(c, s, o.backend);
  ImpactMeasure m;
  double pt = 0, pg = gap0;
  const double vin = wall ? v0 : 2 * v0;
  while (dem->time() < 20 * kTC) {
    dem->step();
    Spheres st = dem->state();
    double gap = wall ? st.position[0].z - st.radius[0] + 0.01
                      : (st.position[1].x - st.position[0].x) - r1 - r2;
    m.sample(dem->time(), gap, pt, pg);
    if (!std::isnan(m.t_end) && dem->time() > m.t_end + 2 * c.dt) {
      double vout = wall ? st.velocity[0].z : st.velocity[1].x - st.velocity[0].x;
      return {vout / vin, m.t_end - m.t_start, dem->step_count()};
    }
  }
  return {NAN, NAN, dem->step_count()};
}

}  // namespace

ValidationResult validate_dem_impact(const ValidateOptions& o) {
  ValidationResult r = begin("dem-impact", o);
  Timer timer;
  const double ratio = o.knob("tc_over_dt", 88);  // the seed: T_C = 88 fluid steps
  const double v0 = 0.1;
  r.params["tc_over_dt"] = ratio;
  r.params["restitution"] = kE;
  r.params["collision_time_s"] = kTC;
  r.params["impact_speed_m_s"] = v0;
  struct Case { const char* name; double r1, r2; bool wall; };
  const Case cases[] = {{"pp", 1.5e-3, 1.5e-3, false}, {"pp_unequal", 1.35e-3, 1.65e-3, false}, {"pw", 1.5e-3, 0, true}};
  double worst = 0, steps = 0;
  Series ser{"dem-impact", "case", "value / reference", {"case", "restitution_ratio", "contact_time_ratio"}, {}, "points"};
  int k = 0;
  for (auto& cs : cases) {
    ImpactResult ir = head_on(o, cs.r1, cs.r2, cs.wall, v0, ratio);
    const double ee = std::abs(ir.restitution - kE) / kE, et = std::abs(ir.contact_time - kTC) / kTC;
    r.metrics[fmt::format("restitution_{}", cs.name)] = ir.restitution;
    r.metrics[fmt::format("contact_time_{}_s", cs.name)] = ir.contact_time;
    r.metrics[fmt::format("rel_error_restitution_{}", cs.name)] = ee;
    r.metrics[fmt::format("rel_error_contact_time_{}", cs.name)] = et;
    r.reference[fmt::format("restitution_{}", cs.name)] = kE;
    r.reference[fmt::format("contact_time_{}_s", cs.name)] = kTC;
    // One tolerance for the result: 1% on e, 2% on T_C (its error counts at half weight).
    worst = std::max({worst, std::isfinite(ee) ? ee : 1e9, std::isfinite(et) ? 0.5 * et : 1e9});
    steps += double(ir.steps);
    ser.rows.push_back({double(k++), ir.restitution / kE, ir.contact_time / kTC});
  }
  r.notes["tolerance"] = "rel_error = max(error of e, error of T_C / 2): 1% on the rebound ratio, 2% on the contact time";
  r.series.push_back(ser);
  r.rel_error = worst;
  r.tolerance = 0.01;
  finish(r, steps, 2, timer.seconds());
  return r;
}

// Oblique impact onto the plane z = 0: psi = tangential velocity of the contact point / normal velocity.
// Sliding throughout when chi = 2 psi_in / (mu (1 + e)) >= 7 - 1/kappa; then psi_out = psi_in - 7/2 mu (1 + e).
double oblique_psi_out(const ValidateOptions& o, double psi_in, double ratio, long long* steps) {
  DemConfig c = seed_config(ratio);
  c.planes.push_back({Vec3{0, 0, 0}, Vec3{0, 0, 1}});
  c.lo = {-0.05, -0.05, -0.01};
  c.cell_size = 0.02;
  const double R = 1.5e-3, vn = 0.2;
  Spheres s;
  s.add({0, 0, R * 1.05}, R, kRho, {psi_in * vn, 0, -vn});
  auto dem = DemSystem::create(c, s, o.backend);
  bool touched = false;
  while (dem->time() < 10 * kTC) {
    dem->advance(4);
    Spheres st = dem->state();
    const double gap = st.position[0].z - R;
    if (gap < 0) touched = true;
    if (touched && gap > 0.02 * R) {
      *steps += dem->step_count();
      // contact point at -R z: its velocity is v + w x (-R z) = (v_x - R w_y, v_y + R w_x, .)
      return (st.velocity[0].x - R * st.angular_velocity[0].y) / vn;
    }
  }
  return NAN;
}

ValidationResult validate_dem_oblique(const ValidateOptions& o) {
  ValidationResult r = begin("dem-oblique", o);
  Timer timer;
  const double ratio = o.knob("tc_over_dt", 88);
  const double kappa = 2 * (1 - kNu) / (2 - kNu);
  const double chi_c = 7 - 1 / kappa;
  const double slide = 3.5 * kMu * (1 + kE);
  r.params["friction"] = kMu;
  r.params["restitution"] = kE;
  r.params["kappa"] = kappa;
  r.reference["chi_regime_change"] = chi_c;
  Series ser{"dem-oblique", "chi = 2 psi_in / (mu (1 + e))", "psi_out", {"chi", "psi_out", "psi_out_sliding"}, {}, "points"};
  double worst = 0;
  long long steps = 0;
  // Sliding regime: chi from just above the change to far above it.
  const double chis_slide[] = {1.05 * chi_c, 1.2 * chi_c, 1.5 * chi_c, 2.0 * chi_c, 3.0 * chi_c, 5.0 * chi_c};
  for (double chi : chis_slide) {
    const double psi_in = chi * kMu * (1 + kE) / 2;
    const double psi = oblique_psi_out(o, psi_in, ratio, &steps), ref = psi_in - slide;
    // Relative to the incoming value: the sliding result crosses zero near the regime change.
    const double err = std::abs(psi - ref) / psi_in;
    worst = std::max(worst, std::isfinite(err) ? err : 1e9);
    ser.rows.push_back({chi, psi, ref});
  }
  r.metrics["max_rel_error_sliding"] = worst;
  // Below the change the contact sticks for part of the impact and psi_out departs from the sliding line.
  double below_dev = 0;
  const double chis_stick[] = {0.5 * chi_c, 0.7 * chi_c, 0.9 * chi_c};
  for (double chi : chis_stick) {
    const double psi_in = chi * kMu * (1 + kE) / 2;
    const double psi = oblique_psi_out(o, psi_in, ratio, &steps), ref = psi_in - slide;
    below_dev = std::max(below_dev, std::abs(psi - ref) / psi_in);
    ser.rows.push_back({chi, psi, ref});
    r.metrics[fmt::format("deviation_at_chi_{:.2f}", chi)] = std::abs(psi - ref) / psi_in;
  }
  // The regime change: psi_out - psi_slide is a small constant far in the sliding regime (the lever arm of the
  // contact point is R - delta/2, not R) and grows quickly once the contact sticks. Found as the smallest chi of
  // a scan in steps of 2% of chi_c whose excess over that constant is below 0.25% of psi_in.
  long long dummy = 0;
  const double far_psi = 5.0 * chi_c * kMu * (1 + kE) / 2;
  const double offset = oblique_psi_out(o, far_psi, ratio, &dummy) - (far_psi - slide);
  r.metrics["sliding_offset_far"] = offset;
  double chi_found = NAN;
  for (int k = 0; k <= 20; k += o.quick ? 2 : 1) {
    const double chi = (0.80 + 0.02 * k) * chi_c, psi_in = chi * kMu * (1 + kE) / 2;
    const double psi = oblique_psi_out(o, psi_in, ratio, &steps);
    if ((psi - (psi_in - slide) - offset) / psi_in < 0.0025) { chi_found = chi; break; }
  }
  r.metrics["chi_regime_change"] = chi_found;
  const double regime_err = std::abs(chi_found - chi_c) / chi_c;
  r.metrics["rel_error_regime_change"] = regime_err;
  r.notes["regime"] = "regime change: must lie within 5% of chi_c = 7 - 1/kappa (its error counts at 2/5 weight "
                      "against the 2% tolerance); sliding errors are relative to psi_in";
  r.series.push_back(ser);
  r.rel_error = std::max({worst, std::isfinite(regime_err) ? 0.4 * regime_err : 1e9});
  r.tolerance = 0.02;
  r.metrics["max_deviation_below_change"] = below_dev;
  finish(r, double(steps), 1, timer.seconds());
  r.passed = r.passed && below_dev > 0.05;  // and the sticking regime must differ from the sliding line
  return r;
}

// A sphere on a plane inclined by theta: rolls with a = 5/7 g sin(theta) when tan(theta) <= 7/2 mu,
// slips with a = g (sin(theta) - mu cos(theta)) above.
ValidationResult validate_dem_incline(const ValidateOptions& o) {
  ValidationResult r = begin("dem-incline", o);
  Timer timer;
  const double g = 9.81, R = 1.5e-3, ratio = o.knob("tc_over_dt", 88);
  const double theta_c = std::atan(3.5 * kMu);
  r.reference["slip_angle_deg"] = theta_c * 180 / kPi;
  Series ser{"dem-incline", "theta [deg]", "a / (g sin theta)", {"theta_deg", "measured", "analytic"}, {}, "points"};
  const double angles[] = {10, 20, 27, 32, 40};
  double worst = 0, steps = 0;
  for (double deg : angles) {
    const double th = deg * kPi / 180;
    DemConfig c = seed_config(ratio);
    c.lo = {-0.05, -0.01, -0.05};  // it travels about 3 cm down the slope
    c.hi = {0.01, 0.01, 0.01};
    c.cell_size = 0.01;
    const Vec3 n{-std::sin(th), 0, std::cos(th)}, down{-std::cos(th), 0, -std::sin(th)};  // down the slope
    c.planes.push_back({Vec3{}, n});
    c.gravity = {0, 0, -g};
    Spheres s;
    const double m = kRho * 4.0 / 3.0 * kPi * R * R * R;
    const double kn = m * (kPi * kPi + std::log(kE) * std::log(kE)) / (kTC * kTC);
    const double d0 = m * g * std::cos(th) / kn;  // resting overlap
    s.add((R - d0) * n, R, kRho);
    auto dem = DemSystem::create(c, s, o.backend);
    // Speed along the slope at two times after the transient: a from the slope of v(t).
    const double t1 = 20 * kTC, t2 = 120 * kTC;
    double v1 = 0;
    while (dem->time() < t1 - 0.5 * c.dt) dem->advance(10);
    v1 = dot(dem->state().velocity[0], down);
    const double tt1 = dem->time();
    while (dem->time() < t2 - 0.5 * c.dt) dem->advance(10);
    Spheres st = dem->state();
    const double a = (dot(st.velocity[0], down) - v1) / (dem->time() - tt1);
    const bool rolls = std::tan(th) <= 3.5 * kMu;
    const double ref = rolls ? 5.0 / 7.0 * g * std::sin(th) : g * (std::sin(th) - kMu * std::cos(th));
    const double err = std::abs(a - ref) / ref;
    // Rolling: the contact point is at rest (v = w R); slipping: it is not.
    const double vcp = dot(st.velocity[0] + cross(st.angular_velocity[0], (-R) * n), down);
    const double slip = std::abs(vcp) / std::abs(dot(st.velocity[0], down));
    r.metrics[fmt::format("a_{:.0f}deg", deg)] = a;
    r.reference[fmt::format("a_{:.0f}deg", deg)] = ref;
    r.metrics[fmt::format("slip_ratio_{:.0f}deg", deg)] = slip;
    worst = std::max(worst, std::isfinite(err) ? err : 1e9);
    if (rolls && slip > 0.01) worst = std::max(worst, slip);       // must roll without slip
    if (!rolls && slip < 0.05) worst = std::max(worst, 1.0);        // must slip
    steps += double(dem->step_count());
    ser.rows.push_back({deg, a / (g * std::sin(th)), ref / (g * std::sin(th))});
  }
  r.series.push_back(ser);
  r.rel_error = worst;
  r.tolerance = 0.01;
  finish(r, steps, 1, timer.seconds());
  return r;
}

// A poured bed: spheres of the seed's distribution rain into a box periodic in x and y and come to rest.
ValidationResult validate_dem_pour(const ValidateOptions& o) {
  ValidationResult r = begin("dem-pour", o);
  Timer timer;
  // Quick: 1000 spheres in an 8 D wide column; full: 2000 in a 12 D wide one (both about 13 D deep).
  const long long n = static_cast<long long>(o.knob("spheres", o.quick ? 1000 : 2000));
  const double dmin = 2.7e-3, dmax = 3.3e-3, dmean = 3e-3;
  const double side = (o.quick ? 8 : 12) * dmean;
  // The seed's collision time (k_n = 318 N/m) lets the force chains of a bed 13 D deep overlap by about 3% of
  // D (T_C / 2: 1.3%, measured): the pour uses T_C / 3 (k_n 9x stiffer; overlaps scale with T_C^2), which keeps
  // the largest overlap below 1%, with the seed's e, mu_p and nu_p.
  const double steps_per_collision = o.knob("tc_over_dt", o.quick ? 15 : 30);
  DemConfig c = seed_config(steps_per_collision);
  c.collision_time = o.knob("collision_time_s", kTC / 3);
  c.dt = c.collision_time / steps_per_collision;
  c.lo = {0, 0, 0};
  c.periodic = {true, true, false};
  c.gravity = {0, 0, -9.81};
  LooseSpec L;
  L.lo = {0, 0, 0};
  L.hi = {side, side, 1};
  L.diameter_min = dmin, L.diameter_max = dmax, L.density = kRho;
  L.count = n;
  L.seed = 7;
  L.spacing = 1.15;
  L.jitter_speed = 0.05;
  L.periodic = c.periodic;
  Spheres s = loose_spheres(L);
  double top = 0;
  for (auto& x : s.position) top = std::max(top, x.z);
  c.hi = {side, side, top + dmax};
  add_domain_planes(c, false);
  auto dem = DemSystem::create(c, s, o.backend);
  const double threshold = o.knob("kinetic_threshold", 1e-5);
  SettleReport sr = settle(*dem, threshold, o.knob("max_time_s", 3.0));
  Spheres st = dem->state();
  std::vector<double> tops;
  for (size_t i = 0; i < st.size(); ++i) tops.push_back(st.position[i].z + st.radius[i]);
  std::sort(tops.begin(), tops.end());
  const double h = tops[size_t(0.99 * (tops.size() - 1))];
  const double zlo = 2 * dmax, zhi = h - 2 * dmax;
  const double phi = slab_porosity(st, c.lo, Vec3{side, side, 0}, zlo, zhi);
  const double ov = max_pair_overlap(st, {side, side, 0});
  double wall_ov = 0;
  for (size_t i = 0; i < st.size(); ++i) wall_ov = std::max(wall_ov, (st.radius[i] - st.position[i].z) / (2 * st.radius[i]));
  r.params["spheres"] = double(n);
  r.params["box_side_m"] = side;
  r.params["kinetic_threshold"] = threshold;
  r.params["collision_time_s"] = c.collision_time;
  r.params["dt_s"] = c.dt;
  r.metrics["porosity"] = phi;
  r.metrics["max_overlap_over_d"] = std::max(ov, wall_ov);
  r.metrics["settle_time_s"] = sr.time;
  r.metrics["kinetic_ratio"] = sr.kinetic_ratio;
  r.metrics["bed_height_m"] = h;
  r.metrics["mean_coordination"] = dem->sums().coordination_sum / double(n);
  r.reference["porosity_min"] = 0.36;
  r.reference["porosity_max"] = 0.42;
  r.reference["max_overlap_over_d"] = 0.01;
  // Distance outside the porosity band (relative to the band's centre), the overlap beyond 1% of D, no rest.
  const double band = phi < 0.36 ? (0.36 - phi) / 0.39 : (phi > 0.42 ? (phi - 0.42) / 0.39 : 0.0);
  const double over = std::max(0.0, std::max(ov, wall_ov) - 0.01);
  r.rel_error = std::max({std::isfinite(phi) ? band : 1e9, over, sr.settled ? 0.0 : 1.0});
  r.tolerance = 0.0;
  r.notes["tolerance"] = "passes when the bed comes to rest with 0.36 <= porosity <= 0.42 (slab 2 D above the floor "
                         "to 2 D below the surface) and no overlap above 1% of D: rel_error is the distance outside";
  finish(r, double(dem->step_count()), double(n), timer.seconds());
  return r;
}

}  // namespace caisson
