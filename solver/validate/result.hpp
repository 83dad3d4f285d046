#pragma once
// The outcome of one validation case, written as the JSON of INTERFACES.md.
#include <map>
#include <string>
#include <vector>

namespace caisson {

struct Series {  // a curve for the plot and the CSV: x against one or more named columns
  std::string name, x_label, y_label;
  std::vector<std::string> columns;           // first is x
  std::vector<std::vector<double>> rows;
  std::string style;                          // "line", "points", "loglog"
};

struct ValidationResult {
  std::string case_name, backend, precision, lattice;
  bool quick = false;
  std::map<std::string, double> params, metrics, reference;
  std::map<std::string, std::string> notes;
  double rel_error = 0, tolerance = 0;
  bool passed = false;
  double cells = 0, steps = 0, wall_seconds = 0, mlups = 0;
  std::vector<Series> series;
};

std::string to_json(const ValidationResult& r);
// Writes the series next to the JSON as CSV and renders the PNG with the project's plot script
// (matplotlib through /usr/bin/python3); returns false with a warning when no plotter is available.
bool write_plot(const ValidationResult& r, const std::string& png_path);

}  // namespace caisson
