#pragma once
// Validation cases: each runs the solver on a problem with a known answer and compares.
// `caisson validate NAME` and the test suite call the same functions.
#include <functional>
#include <string>
#include <vector>
#include "backend/backend.hpp"
#include "core/scene.hpp"
#include "validate/result.hpp"

namespace caisson {

struct ValidateOptions {
  Backend backend = Backend::Cpu;
  Precision precision = Precision::Double;
  LatticeKind lattice = LatticeKind::D3Q27;
  CollisionKind collision = CollisionKind::TRT;
  bool quick = false;
  // Case-specific knobs (tests use them; the CLI passes none): e.g. {"resolution", 16}.
  std::map<std::string, double> knobs;
  double knob(const std::string& k, double dflt) const {
    auto it = knobs.find(k);
    return it == knobs.end() ? dflt : it->second;
  }
};

struct ValidationCase {
  std::string name, summary;
  std::function<ValidationResult(const ValidateOptions&)> run;
};

const std::vector<ValidationCase>& validation_cases();
const ValidationCase* find_validation_case(const std::string& name);

// Fluid cases (validate/fluid_cases.cpp).
ValidationResult validate_poiseuille(const ValidateOptions& o);
ValidationResult validate_bucket_darcy(const ValidateOptions& o);  // validate/bucket_cases.cpp
ValidationResult validate_couette(const ValidateOptions& o);
ValidationResult validate_taylor_green(const ValidateOptions& o);
ValidationResult validate_pressure_channel(const ValidateOptions& o);
ValidationResult validate_mass_conservation(const ValidateOptions& o);
ValidationResult validate_les_shear(const ValidateOptions& o);

// Particle cases (validate/dem_cases.cpp).
ValidationResult validate_dem_impact(const ValidateOptions& o);
ValidationResult validate_dem_oblique(const ValidateOptions& o);
ValidationResult validate_dem_incline(const ValidateOptions& o);
ValidationResult validate_dem_pour(const ValidateOptions& o);

// Coupled cases (validate/coupling_cases.cpp).
ValidationResult validate_stokes_array(const ValidateOptions& o);
ValidationResult validate_settling_sphere(const ValidateOptions& o);
ValidationResult validate_fixed_bed(const ValidateOptions& o);
ValidationResult validate_shear_wall(const ValidateOptions& o);

}  // namespace caisson
