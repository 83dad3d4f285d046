#include "validate/reference.hpp"
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

std::vector<double> ReferenceTable::column(const std::string& name) const {
  for (size_t c = 0; c < header.size(); ++c)
    if (header[c] == name) {
      std::vector<double> v;
      for (auto& r : rows) v.push_back(r[c]);
      return v;
    }
  throw InputError(fmt::format("reference table has no column '{}'", name));
}

std::string reference_dir() {
  if (const char* e = std::getenv("CAISSON_REFERENCE_DIR"); e && *e) return e;
  return CAISSON_REFERENCE_DIR_DEFAULT;
}

ReferenceTable read_reference_csv(const std::string& name) {
  const std::string path = reference_dir() + "/" + name;
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("{}: cannot open reference data (set CAISSON_REFERENCE_DIR)", path));
  ReferenceTable t;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    std::string cell;
    std::vector<std::string> cells;
    while (std::getline(ss, cell, ',')) cells.push_back(cell);
    if (t.header.empty()) { t.header = cells; continue; }
    if (cells.size() != t.header.size())
      throw InputError(fmt::format("{}:{}: {} fields, header has {}", path, lineno, cells.size(), t.header.size()));
    std::vector<double> row;
    for (auto& c : cells) {
      char* end = nullptr;
      const double v = std::strtod(c.c_str(), &end);
      if (end == c.c_str()) throw InputError(fmt::format("{}:{}: '{}' is not a number", path, lineno, c));
      row.push_back(v);
    }
    t.rows.push_back(row);
  }
  if (t.rows.empty()) throw InputError(fmt::format("{}: no data rows", path));
  return t;
}

}  // namespace caisson
