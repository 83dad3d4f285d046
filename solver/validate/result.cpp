#include "validate/result.hpp"
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <fmt/format.h>
#include <toml++/toml.h>
#include "io/json.hpp"

namespace caisson {

std::string to_json(const ValidationResult& r) {
  toml::table t;
  t.insert("case", r.case_name);
  t.insert("backend", r.backend);
  t.insert("precision", r.precision);
  t.insert("lattice", r.lattice);
  t.insert("quick", r.quick);
  t.insert("params", json_map(r.params));
  t.insert("metrics", json_map(r.metrics));
  t.insert("reference", json_map(r.reference));
  if (!r.notes.empty()) {
    toml::table n;
    for (auto& [k, v] : r.notes) n.insert(k, v);
    t.insert("notes", n);
  }
  t.insert("rel_error", json_number(r.rel_error));
  t.insert("tolerance", r.tolerance);
  t.insert("passed", r.passed);
  t.insert("cells", r.cells);
  t.insert("steps", r.steps);
  t.insert("wall_seconds", r.wall_seconds);
  t.insert("mlups", r.mlups);
  return json_string(t);
}

bool write_plot(const ValidationResult& r, const std::string& png) {
  if (r.series.empty()) return false;
  std::string base = png.size() > 4 && png.substr(png.size() - 4) == ".png" ? png.substr(0, png.size() - 4) : png;
  std::string csv_list;
  for (size_t k = 0; k < r.series.size(); ++k) {
    const Series& s = r.series[k];
    std::string csv = fmt::format("{}_{}.csv", base, s.name);
    std::ofstream out(csv);
    out << "# " << s.x_label << " | " << s.y_label << " | " << s.style << "\n";
    for (size_t c = 0; c < s.columns.size(); ++c) out << (c ? "," : "") << s.columns[c];
    out << "\n";
    for (auto& row : s.rows) {
      for (size_t c = 0; c < row.size(); ++c) out << (c ? "," : "") << fmt::format("{:.10g}", row[c]);
      out << "\n";
    }
    csv_list += " '" + csv + "'";
  }
  const char* script = std::getenv("CAISSON_PLOT_SCRIPT");
  std::string path = script ? script : CAISSON_PLOT_SCRIPT_DEFAULT;
  std::string title = fmt::format("{} ({}, {}, {}): rel. error {:.3g}, tolerance {:.3g}, {}", r.case_name, r.backend,
                                  r.precision, r.lattice, r.rel_error, r.tolerance, r.passed ? "passed" : "FAILED");
  std::string cmd = fmt::format("/usr/bin/python3 '{}' --title \"{}\" --out '{}'{} > /dev/null 2>&1", path, title,
                                png, csv_list);
  int rc = std::system(cmd.c_str());
  if (rc != 0) {
    fmt::print(stderr, "warning: no plot written: '{}' failed (needs /usr/bin/python3 with matplotlib); the CSV data is at {}_*.csv\n",
               path, base);
    return false;
  }
  return true;
}

}  // namespace caisson
