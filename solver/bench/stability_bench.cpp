// `caisson bench stability`: a stability map of the fluid solver. A lid-driven cube (no-slip walls, the lid at
// z = N moving along x) is started impulsively for each relaxation time tau (towards 1/2), lid velocity (lattice
// Mach number) and LES switch, and run for a fixed number of lid passages. A run fails when the watchdog's
// quantities leave physical bounds: a NaN or Inf, a speed above 2.5 lid velocities or above 0.5 (lattice), or a
// density outside [0.5, 1.5]. CSV (one row per run), JSON, and a PNG of the map (solver/plots/plot_stability.py).
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "domain/setup.hpp"
#include "fluid/fluid_solver.hpp"
#include "io/json.hpp"

namespace caisson {

namespace {
using Outcome = StabilityOutcome;

FluidSetup cavity(int n, double tau, double lid, bool les, const StabilityBenchOptions& o) {
  FluidSetup s = make_box_setup(n, n, n, {false, false, false}, o.lattice);
  s.tau = tau;
  s.collision = o.collision;
  s.les = les;
  const BlockGeometry& g = s.geometry;
  BoundarySlot slot;
  slot.ux = float(lid);
  s.boundaries.slot[1] = slot;
  s.slot_names.resize(std::max<size_t>(s.slot_names.size(), 2));
  s.slot_names[1] = "lid";
  for (int y = -1; y <= n; ++y)
    for (int x = -1; x <= n; ++x) s.flags[g.index(x, y, n)] = cell::make(cell::Velocity, 1);
  finalize_setup(s);
  return s;
}

}  // namespace

StabilityOutcome stability_run(const StabilityBenchOptions& o, int n, double tau, double lid, bool les, long long steps) {
  auto solver = FluidSolver::create(cavity(n, tau, lid, les, o), o.backend, o.precision);
  Outcome r;
  const long long every = 50;
  for (long long done = 0; done < steps;) {
    const long long k = std::min(every, steps - done);
    solver->run(k);
    done += k;
    const WatchStats w = solver->watch();
    r.max_speed = std::max(r.max_speed, w.max_speed);
    r.rho_min = std::min(r.rho_min, w.rho_min);
    r.rho_max = std::max(r.rho_max, w.rho_max);
    std::string why;
    if (w.nonfinite > 0) why = "NaN or Inf";
    else if (w.max_speed > std::min(0.5, 2.5 * lid)) why = fmt::format("speed {:.3g}", w.max_speed);
    else if (w.rho_min < 0.5 || w.rho_max > 1.5) why = fmt::format("density {:.3g}..{:.3g}", w.rho_min, w.rho_max);
    if (!why.empty()) {
      r.stable = false, r.failed_step = done, r.reason = why;
      break;
    }
  }
  return r;
}

void run_plot_script(const char* env_var, const std::string& default_path, const std::string& csv,
                     const std::string& png, const std::string& title) {
  const char* script = std::getenv(env_var);
  const std::string path = script ? script : default_path;
  const std::string cmd = fmt::format("/usr/bin/python3 '{}' '{}' --out '{}' --title '{}'", path, csv, png, title);
  if (std::system(cmd.c_str()) != 0)
    fmt::print(stderr, "warning: no plot written: '{}' failed (needs /usr/bin/python3 with matplotlib)\n", path);
}

std::string bench_stability(const StabilityBenchOptions& o) {
  require_backend(o.backend);
  const int n = o.size > 0 ? o.size : (o.backend == Backend::Cuda ? 48 : 16);
  const std::vector<double> taus = o.taus.empty() ? std::vector<double>{0.50005, 0.5001, 0.5002, 0.5005, 0.501, 0.505, 0.55}
                                                  : o.taus;
  const std::vector<double> lids = o.lids.empty() ? std::vector<double>{0.05, 0.1, 0.15, 0.2, 0.3, 0.4} : o.lids;
  for (double t : taus)
    if (!(t > 0.5)) throw InputError(fmt::format("bench stability: tau {} must be above 1/2", t));
  for (double u : lids)
    if (!(u > 0 && u < 0.5)) throw InputError(fmt::format("bench stability: lid velocity {} must be in (0, 0.5)", u));
  std::ofstream csv;
  if (!o.csv.empty()) {
    csv.open(o.csv);
    if (!csv) throw InputError(fmt::format("bench stability: cannot write {}", o.csv));
    csv << "tau,lid_velocity,mach,reynolds,les,stable,failed_step,steps,max_speed,rho_min,rho_max,reason\n";
  }
  fmt::print("stability map: lid-driven cube {}^3, {} {} {}, {} lid passages per run\n", n, to_string(o.lattice),
             o.collision == CollisionKind::TRT ? "TRT" : "SRT", to_string(o.precision), o.passages);
  fmt::print("{:>8} {:>6} {:>6} {:>9} {:>4} {:>8} {:>9}  {}\n", "tau", "u_lid", "Mach", "Re", "LES", "stable", "failed", "why");
  toml::array runs;
  int stable_count = 0, total = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int les = 0; les < (o.les_both ? 2 : 1); ++les)
    for (double tau : taus)
      for (double u : lids) {
        const double nu = (tau - 0.5) / 3.0, re = u * n / nu, mach = u * std::sqrt(3.0);
        const long long steps = std::max<long long>(100, (long long)std::ceil(o.passages * n / u));
        const Outcome r = stability_run(o, n, tau, u, les == 1, steps);
        total++, stable_count += r.stable;
        fmt::print("{:>8.5g} {:>6.3g} {:>6.3g} {:>9.4g} {:>4} {:>8} {:>9}  {}\n", tau, u, mach, re, les ? "on" : "off",
                   r.stable ? "yes" : "NO", r.stable ? std::string("-") : std::to_string(r.failed_step), r.reason);
        if (csv)
          csv << fmt::format("{},{},{:.6g},{:.6g},{},{},{},{},{:.6g},{:.6g},{:.6g},{}\n", tau, u, mach, re, les,
                             int(r.stable), r.failed_step, steps, r.max_speed, r.rho_min, r.rho_max, r.reason);
        toml::table t;
        t.insert("tau", tau);
        t.insert("lid_velocity", u);
        t.insert("mach", mach);
        t.insert("reynolds", re);
        t.insert("les", les == 1);
        t.insert("stable", r.stable);
        t.insert("failed_step", r.failed_step);
        t.insert("steps", steps);
        t.insert("max_speed", r.max_speed);
        t.insert("reason", r.reason);
        runs.push_back(t);
      }
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  fmt::print("{} of {} runs stable ({:.1f} s)\n", stable_count, total, wall);
  csv.close();
  if (!o.plot.empty()) {
    if (o.csv.empty()) throw InputError("bench stability: --plot needs --csv (the plot reads the CSV)");
    run_plot_script("CAISSON_STABILITY_PLOT_SCRIPT", CAISSON_STABILITY_PLOT_DEFAULT, o.csv, o.plot,
                    fmt::format("lid-driven cube {}^3, {}, {}", n, to_string(o.lattice), to_string(o.precision)));
  }
  toml::table head;
  head.insert("case", "stability");
  head.insert("backend", to_string(o.backend));
  head.insert("device", device_name(o.backend));
  head.insert("precision", to_string(o.precision));
  head.insert("lattice", to_string(o.lattice));
  head.insert("collision", o.collision == CollisionKind::TRT ? "TRT" : "SRT");
  head.insert("cells", double(n) * n * n);
  head.insert("particles", 0);
  head.insert("lid_passages", o.passages);
  head.insert("runs_total", total);
  head.insert("runs_stable", stable_count);
  head.insert("wall_seconds", wall);
  head.insert("runs", runs);
  return json_string(head);
}

}  // namespace caisson
