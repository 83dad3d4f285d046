// `caisson bench accuracy`: time to solution against error. Runs the Stokes-array drag (Sangani & Acrivos) and the
// settling sphere (Ten Cate et al. 2002, fluid E1) over particle resolution, storage precision, lattice and
// collision; writes one CSV row per run, the JSON, and a PNG of error against wall time with the Pareto front
// (solver/plots/plot_accuracy.py), and prints the cheapest setting of each case within the error target.
#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "bench/bench.hpp"
#include "core/error.hpp"
#include "io/json.hpp"
#include "validate/cases.hpp"

namespace caisson {

std::string bench_accuracy(const AccuracyBenchOptions& o) {
  require_backend(o.backend);
  std::vector<std::string> cases = o.cases.empty() ? std::vector<std::string>{"stokes-array", "settling-sphere"} : o.cases;
  for (const auto& c : cases)
    if (c != "stokes-array" && c != "settling-sphere")
      throw InputError(fmt::format("bench accuracy: case {}: expected stokes-array or settling-sphere", c));
  std::vector<double> res = o.resolutions;
  if (res.empty()) res = o.backend == Backend::Cuda ? std::vector<double>{8, 12, 16, 24} : std::vector<double>{8, 12, 16};
  for (double d : res)
    if (!(d >= 4 && d <= 64)) throw InputError(fmt::format("bench accuracy: diameter {} cells outside 4..64", d));
  const std::vector<Precision> precs = o.precisions.empty() ? std::vector<Precision>{Precision::Double, Precision::Float, Precision::Half}
                                                            : o.precisions;
  const std::vector<LatticeKind> lats = o.lattices.empty() ? std::vector<LatticeKind>{LatticeKind::D3Q27, LatticeKind::D3Q19}
                                                           : o.lattices;
  const std::vector<CollisionKind> cols = o.collisions.empty() ? std::vector<CollisionKind>{CollisionKind::TRT, CollisionKind::SRT}
                                                               : o.collisions;
  std::ofstream csv;
  if (!o.csv.empty()) {
    csv.open(o.csv);
    if (!csv) throw InputError(fmt::format("bench accuracy: cannot write {}", o.csv));
    csv << "case,diameter_cells,precision,lattice,collision,rel_error,wall_seconds,cells,steps,mlups\n";
  }
  struct Row { std::string c; double d; Precision p; LatticeKind l; CollisionKind k; double err, wall; };
  std::vector<Row> rows;
  toml::array runs;
  fmt::print("{:<16} {:>5} {:<7} {:<6} {:<4} {:>10} {:>9} {:>8}\n", "case", "D", "prec", "lat", "coll", "rel.error",
             "wall s", "MLUPS");
  for (const auto& c : cases)
    for (double d : res)
      for (Precision p : precs)
        for (LatticeKind l : lats)
          for (CollisionKind k : cols) {
            ValidateOptions v;
            v.backend = o.backend, v.precision = p, v.lattice = l, v.collision = k;
            v.quick = true;  // one viscosity (Stokes array) / one fluid (settling sphere)
            v.knobs["diameter_cells"] = d;
            if (c == "settling-sphere") v.knobs["time_s"] = o.settling_time_s;
            const ValidationResult r = find_validation_case(c)->run(v);
            const char* kname = k == CollisionKind::TRT ? "TRT" : "SRT";
            fmt::print("{:<16} {:>5g} {:<7} {:<6} {:<4} {:>10.4g} {:>9.3f} {:>8.1f}\n", c, d, to_string(p), to_string(l),
                       kname, r.rel_error, r.wall_seconds, r.mlups);
            rows.push_back({c, d, p, l, k, r.rel_error, r.wall_seconds});
            if (csv)
              csv << fmt::format("{},{},{},{},{},{:.6g},{:.6g},{},{},{:.6g}\n", c, d, to_string(p), to_string(l), kname,
                                 r.rel_error, r.wall_seconds, r.cells, r.steps, r.mlups);
            toml::table t;
            t.insert("case", c);
            t.insert("diameter_cells", d);
            t.insert("precision", to_string(p));
            t.insert("lattice", to_string(l));
            t.insert("collision", kname);
            t.insert("rel_error", r.rel_error);
            t.insert("wall_seconds", r.wall_seconds);
            t.insert("cells", r.cells);
            t.insert("steps", r.steps);
            t.insert("mlups", r.mlups);
            runs.push_back(t);
          }
  csv.close();
  // recommended: per case, the fastest run within the error target
  toml::table rec;
  for (const auto& c : cases) {
    const Row* best = nullptr;
    for (const Row& r : rows)
      if (r.c == c && r.err <= o.target_error && (!best || r.wall < best->wall)) best = &r;
    if (!best) {
      fmt::print("{}: no setting reached the error target {:.3g}; refine (--resolution)\n", c, o.target_error);
      continue;
    }
    const char* kname = best->k == CollisionKind::TRT ? "TRT" : "SRT";
    fmt::print("recommended for {} (error at most {:.3g}): D = {:g} cells, {} storage, {}, {}: error {:.3g} in {:.2f} s\n",
               c, o.target_error, best->d, to_string(best->p), to_string(best->l), kname, best->err, best->wall);
    toml::table t;
    t.insert("diameter_cells", best->d);
    t.insert("precision", to_string(best->p));
    t.insert("lattice", to_string(best->l));
    t.insert("collision", kname);
    t.insert("rel_error", best->err);
    t.insert("wall_seconds", best->wall);
    rec.insert(c, t);
  }
  if (!o.plot.empty()) {
    if (o.csv.empty()) throw InputError("bench accuracy: --plot needs --csv (the plot reads the CSV)");
    run_plot_script("CAISSON_ACCURACY_PLOT_SCRIPT", CAISSON_ACCURACY_PLOT_DEFAULT, o.csv, o.plot,
                    fmt::format("time to solution against error, {}", device_name(o.backend)));
  }
  toml::table head;
  head.insert("case", "accuracy");
  head.insert("backend", to_string(o.backend));
  head.insert("device", device_name(o.backend));
  head.insert("precision", "several");
  head.insert("lattice", "several");
  head.insert("cells", 0);
  head.insert("particles", 1);
  head.insert("target_error", o.target_error);
  head.insert("recommended", rec);
  head.insert("runs", runs);
  return json_string(head);
}

}  // namespace caisson
