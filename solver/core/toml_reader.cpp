#include "core/toml_reader.hpp"
#include <fmt/format.h>
#include <functional>

namespace caisson {

namespace {
// Splits "a.b[2].c" into path components understood by toml::path.
toml::path to_path(const std::string& p) { return toml::path(p); }
}  // namespace

const toml::node* TomlReader::find(const std::string& path) const {
  auto v = root_.at_path(to_path(path));
  return v.node();
}

int TomlReader::line_of(const std::string& path) const {
  std::string p = path;
  while (true) {
    if (auto* n = find(p)) {
      auto l = n->source().begin.line;
      if (l > 0) return static_cast<int>(l);
    }
    auto dot = p.find_last_of('.');
    auto br = p.find_last_of('[');
    size_t cut = std::string::npos;
    if (dot != std::string::npos) cut = dot;
    if (br != std::string::npos && (cut == std::string::npos || br > cut)) cut = br;
    if (cut == std::string::npos || cut == 0) return 1;
    p = p.substr(0, cut);
  }
}

void TomlReader::fail(const std::string& path, const std::string& problem) const {
  throw InputError(fmt::format("{}:{}: {}: {}", file_, line_of(path), path, problem));
}

bool TomlReader::has(const std::string& path) const {
  read_.insert(path);
  return find(path) != nullptr;
}
bool TomlReader::has_section(const std::string& section) const {
  auto* n = find(section);
  return n && (n->is_table() || n->is_array_of_tables());
}

std::optional<double> TomlReader::opt_double(const std::string& path) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) return std::nullopt;
  if (auto v = n->value<double>(); v && (n->is_floating_point() || n->is_integer())) return *v;
  fail(path, "expected a number");
}
double TomlReader::get_double(const std::string& path) const {
  auto v = opt_double(path);
  if (!v) fail(path, "missing key (a number is required)");
  return *v;
}
long long TomlReader::get_int(const std::string& path) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) fail(path, "missing key (an integer is required)");
  if (!n->is_integer()) fail(path, "expected an integer");
  return *n->value<long long>();
}
long long TomlReader::get_int(const std::string& path, long long dflt) const {
  read_.insert(path);
  return find(path) ? get_int(path) : dflt;
}
bool TomlReader::get_bool(const std::string& path, bool dflt) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) return dflt;
  if (!n->is_boolean()) fail(path, "expected true or false");
  return *n->value<bool>();
}
std::string TomlReader::get_string(const std::string& path) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) fail(path, "missing key (a string is required)");
  if (!n->is_string()) fail(path, "expected a string");
  return *n->value<std::string>();
}
std::string TomlReader::get_string(const std::string& path, const std::string& dflt) const {
  read_.insert(path);
  return find(path) ? get_string(path) : dflt;
}
Vec3 TomlReader::get_vec3(const std::string& path) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) fail(path, "missing key (an array of three numbers is required)");
  auto* a = n->as_array();
  if (!a || a->size() != 3) fail(path, "expected an array of three numbers");
  Vec3 v;
  for (int i = 0; i < 3; ++i) {
    auto& e = (*a)[i];
    if (!(e.is_floating_point() || e.is_integer())) fail(path, "expected an array of three numbers");
    v[i] = *e.value<double>();
  }
  return v;
}
Vec3 TomlReader::get_vec3(const std::string& path, const Vec3& dflt) const {
  read_.insert(path);
  return find(path) ? get_vec3(path) : dflt;
}
std::array<bool, 3> TomlReader::get_bool3(const std::string& path, std::array<bool, 3> dflt) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) return dflt;
  auto* a = n->as_array();
  if (!a || a->size() != 3) fail(path, "expected an array of three booleans");
  std::array<bool, 3> r{};
  for (int i = 0; i < 3; ++i) {
    if (!(*a)[i].is_boolean()) fail(path, "expected an array of three booleans");
    r[i] = *(*a)[i].value<bool>();
  }
  return r;
}
std::vector<std::string> TomlReader::get_strings(const std::string& path,
                                                 const std::vector<std::string>& dflt) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) return dflt;
  auto* a = n->as_array();
  if (!a) fail(path, "expected an array of strings");
  std::vector<std::string> r;
  for (auto& e : *a) {
    if (!e.is_string()) fail(path, "expected an array of strings");
    r.push_back(*e.value<std::string>());
  }
  return r;
}
size_t TomlReader::array_size(const std::string& path) const {
  read_.insert(path);
  auto* n = find(path);
  if (!n) return 0;
  auto* a = n->as_array();
  if (!a || !a->is_array_of_tables()) fail(path, "expected an array of tables ([[" + path + "]])");
  return a->size();
}

void TomlReader::reject_unknown() const {
  std::function<void(const toml::table&, const std::string&)> walk = [&](const toml::table& t,
                                                                         const std::string& prefix) {
    for (auto&& [k, v] : t) {
      std::string path = prefix.empty() ? std::string(k.str()) : prefix + "." + std::string(k.str());
      if (auto* sub = v.as_table()) {
        walk(*sub, path);
      } else if (auto* arr = v.as_array(); arr && arr->is_array_of_tables()) {
        for (size_t i = 0; i < arr->size(); ++i)
          walk(*(*arr)[i].as_table(), path + "[" + std::to_string(i) + "]");
      } else if (!read_.count(path)) {
        throw InputError(fmt::format("{}:{}: {}: unknown key", file_, v.source().begin.line, path));
      }
    }
  };
  walk(root_, "");
}

}  // namespace caisson
