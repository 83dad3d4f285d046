#pragma once
// The choices of the partially saturated cells method, and their names (scenes, reports): one table.
#include <string>

namespace caisson {

enum class PsmWeighting { Tau, Eps };  // B = eps (tau - 1/2) / ((1 - eps) + (tau - 1/2)), or B = eps
// Solid collision operators:
//   Superposition (MODEL.md): C_s = [f_eq(rho, U_p) - f] + (1 - 1/tau) [f - f_eq(rho, u)]
//   NobleTorczynski (1998, bounce-back of the non-equilibrium part):
//                             C_s,q = f_qbar - f_q + f_eq_q(rho, U_p) - f_eq_qbar(rho, u)
//   BounceBack (experimental): NobleTorczynski with the fluid's equilibrium at the solid's velocity,
//                             C_s,q = f_qbar - f_q + f_eq_q(rho, U_p) - f_eq_qbar(rho, U_p)
//                             (at B = 1 the link-wise bounce-back of a moving wall: no mass crosses the solid)
enum class SolidOperator { Superposition, NobleTorczynski, BounceBack };

inline const char* to_string(SolidOperator op) {
  return op == SolidOperator::Superposition ? "superposition"
         : op == SolidOperator::NobleTorczynski ? "noble-torczynski" : "bounce-back";
}
inline const char* to_string(PsmWeighting w) { return w == PsmWeighting::Tau ? "tau" : "eps"; }
// False when the name is none of the above.
inline bool parse(const std::string& name, SolidOperator& op) {
  for (SolidOperator o : {SolidOperator::Superposition, SolidOperator::NobleTorczynski, SolidOperator::BounceBack})
    if (name == to_string(o)) return op = o, true;
  return false;
}
inline bool parse(const std::string& name, PsmWeighting& w) {
  for (PsmWeighting o : {PsmWeighting::Tau, PsmWeighting::Eps})
    if (name == to_string(o)) return w = o, true;
  return false;
}

}  // namespace caisson
