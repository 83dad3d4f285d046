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
      {"dem-impact", "head-on sphere-sphere and sphere-wall impact: rebound ratio e, contact time T_C",
       validate_dem_impact},
      {"dem-oblique", "oblique sphere-wall impact: sliding-regime rebound and where the regime changes",
       validate_dem_oblique},
      {"dem-incline", "sphere on an incline: rolls with a = 5/7 g sin(theta) below the slip angle, slips above",
       validate_dem_incline},
      {"dem-pour", "poured bed of 2000 spheres comes to rest at porosity 0.36..0.42, overlaps below 1% of D",
       validate_dem_pour},
      {"stokes-array", "fixed sphere in a periodic simple cubic array in Stokes flow: drag against Sangani-Acrivos",
       validate_stokes_array},
      {"settling-sphere", "sphere settling onto a tank floor (Ten Cate et al. 2002, E1..E4): gap and velocity",
       validate_settling_sphere},
      {"fixed-bed", "flow through a random packing of fixed spheres: permeability against Kozeny-Carman",
       validate_fixed_bed},
      {"bucket-darcy", "suction bucket with fixed grains: dP against a Darcy solution, linearity, mass balance",
       validate_bucket_darcy},
      {"shear-wall", "fixed sphere near a wall in linear shear: drag and lift against Zeng et al. (2009)",
       validate_shear_wall},
  };
  return cases;
}

const ValidationCase* find_validation_case(const std::string& name) {
  for (auto& c : validation_cases())
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace caisson
