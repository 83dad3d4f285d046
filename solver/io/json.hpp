#pragma once
// JSON through toml++'s JSON formatter (no JSON library of our own).
#include <cmath>
#include <map>
#include <sstream>
#include <string>
#include <toml++/toml.h>

namespace caisson {

// JSON has no NaN or infinity: they become strings, so a reader sees them instead of a parse error.
inline toml::table json_map(const std::map<std::string, double>& m) {
  toml::table t;
  for (auto& [k, v] : m) {
    if (std::isfinite(v)) t.insert(k, v);
    else t.insert(k, std::isnan(v) ? "nan" : (v > 0 ? "inf" : "-inf"));
  }
  return t;
}
inline double json_number(double v) { return std::isfinite(v) ? v : 1e308; }
inline std::string json_string(const toml::table& t) {
  std::ostringstream os;
  os << toml::json_formatter{t} << "\n";
  return os.str();
}

}  // namespace caisson
