#include "validate/cases.hpp"

namespace caisson {

const std::vector<ValidationCase>& validation_cases() {
  static const std::vector<ValidationCase> cases = {
      {"poiseuille", "body-force channel: exact parabola with TRT (magic 3/16); second order with SRT",
       validate_poiseuille},
      {"couette", "moving-wall channel: exact linear profile", validate_couette},
      {"taylor-green", "decaying 2-D vortex in a periodic box: decay rate gives nu; second-order convergence",
       validate_taylor_green},
      {"pressure-channel", "channel between two density boundaries: mass flux against Poiseuille",
       validate_pressure_channel},
      {"periodic-mass", "mass in a periodic box over 1e4 steps", validate_mass_conservation},
      {"les-shear", "Smagorinsky in uniform shear: nu_eff = nu + (C_S Delta)^2 |S|", validate_les_shear},
  };
  return cases;
}

const ValidationCase* find_validation_case(const std::string& name) {
  for (auto& c : validation_cases())
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace caisson
