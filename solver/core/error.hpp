#pragma once
// Errors that reach the user carry their exit code (INTERFACES.md):
// 1 tolerance failed, 2 bad input, 3 numerical instability, 4 missing capability.
#include <stdexcept>
#include <string>

namespace caisson {

class CaissonError : public std::runtime_error {
 public:
  CaissonError(int code, const std::string& msg) : std::runtime_error(msg), code_(code) {}
  int exit_code() const { return code_; }
 private:
  int code_;
};

// Bad input: a scene key, a file, an argument. The message names the file, line and key.
class InputError : public CaissonError {
 public:
  explicit InputError(const std::string& msg) : CaissonError(2, msg) {}
};
class InstabilityError : public CaissonError {
 public:
  explicit InstabilityError(const std::string& msg) : CaissonError(3, msg) {}
};
class CapabilityError : public CaissonError {
 public:
  explicit CapabilityError(const std::string& msg) : CaissonError(4, msg) {}
};

}  // namespace caisson
