#pragma once
// Typed, tracked access to a parsed TOML scene. Every key read is recorded, so that the
// loader can reject the keys nobody read ("unknown key") with file and line.
#include <array>
#include <optional>
#include <set>
#include <string>
#include <vector>
#include <toml++/toml.h>
#include "core/error.hpp"
#include "core/vec3.hpp"

namespace caisson {

class TomlReader {
 public:
  TomlReader(const toml::table& root, std::string file) : root_(root), file_(std::move(file)) {}

  const std::string& file() const { return file_; }
  bool has(const std::string& path) const;
  bool has_section(const std::string& section) const;

  double get_double(const std::string& path) const;
  std::optional<double> opt_double(const std::string& path) const;
  double get_double(const std::string& path, double dflt) const { return opt_double(path).value_or(dflt); }
  long long get_int(const std::string& path) const;
  long long get_int(const std::string& path, long long dflt) const;
  bool get_bool(const std::string& path, bool dflt) const;
  std::string get_string(const std::string& path) const;
  std::string get_string(const std::string& path, const std::string& dflt) const;
  Vec3 get_vec3(const std::string& path) const;
  Vec3 get_vec3(const std::string& path, const Vec3& dflt) const;
  std::array<bool, 3> get_bool3(const std::string& path, std::array<bool, 3> dflt) const;
  std::vector<std::string> get_strings(const std::string& path, const std::vector<std::string>& dflt) const;
  // An array of tables ([[name]]); each element is read through a reader rooted at "name[i]".
  size_t array_size(const std::string& path) const;

  // "file:line: key: problem" as an InputError.
  [[noreturn]] void fail(const std::string& path, const std::string& problem) const;
  // Rejects every key present in the file that no getter asked for.
  void reject_unknown() const;

 private:
  const toml::node* find(const std::string& path) const;
  int line_of(const std::string& path) const;
  const toml::table& root_;
  std::string file_;
  mutable std::set<std::string> read_;
};

}  // namespace caisson
