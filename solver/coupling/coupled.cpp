#include "coupling/coupled.hpp"
#include <stdexcept>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

CoupledSystem::CoupledSystem(FluidSolver& fluid, DemSystem& dem, const CouplingScales& scales, int substeps,
                             std::vector<int> coupled_boxes)
    : fluid_(fluid), dem_(dem), sc_(scales), substeps_(substeps), boxes_(std::move(coupled_boxes)) {
  if (substeps_ < 1) throw std::invalid_argument("coupling: substeps must be at least 1");
  force_.assign(dem_.size() + boxes_.size(), Vec3{});
  torque_.assign(force_.size(), Vec3{});
  for (int k : boxes_) box_applied_z_.push_back(dem_.box(k).applied_force_z);
}

SolidSet CoupledSystem::solids() const {
  const Spheres s = dem_.state();
  SolidSet set;
  const double L = 1.0 / sc_.length, V = 1.0 / sc_.velocity(), W = sc_.time;
  set.x.reserve(s.size()), set.v.reserve(s.size()), set.w.reserve(s.size()), set.r.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i)
    set.add_sphere(L * s.position[i], L * s.radius[i], V * s.velocity[i], W * s.angular_velocity[i]);
  for (int k : boxes_) {
    const BoxWall& b = dem_.box(k);
    SolidBox sb;
    for (int a = 0; a < 3; ++a) sb.lo[a] = L * b.lo[a], sb.hi[a] = L * b.hi[a];
    sb.v[2] = V * b.velocity_z;
    set.boxes.push_back(sb);
  }
  return set;
}

void CoupledSystem::import_state(const State& s) {
  if (s.force.size() != force_.size() || s.torque.size() != torque_.size() ||
      s.box_applied_z.size() != box_applied_z_.size())
    throw InputError(fmt::format("coupling state: {} forces, {} torques and {} box forces, this system has {} "
                                 "solids and {} coupled boxes", s.force.size(), s.torque.size(),
                                 s.box_applied_z.size(), force_.size(), box_applied_z_.size()));
  force_ = s.force;
  torque_ = s.torque;
  box_applied_z_ = s.box_applied_z;
  mapped_ = false;  // the fluid of a restart has no mapping yet
}

void CoupledSystem::step() {
  if (!frozen_ || !mapped_) fluid_.set_solids(solids());
  mapped_ = true;
  fluid_.step();
  SolidForces f = fluid_.solid_forces();
  const Communicator& comm = fluid_.communicator();
  if (comm.size() > 1) {  // each rank summed over its own cells: add the ranks' partial sums
    std::vector<double> sums(6 * f.force.size());
    for (size_t k = 0; k < f.force.size(); ++k)
      for (int a = 0; a < 3; ++a) sums[6 * k + size_t(a)] = f.force[k][a], sums[6 * k + 3 + size_t(a)] = f.torque[k][a];
    comm.sum(sums.data(), sums.size());
    for (size_t k = 0; k < f.force.size(); ++k)
      for (int a = 0; a < 3; ++a) f.force[k][a] = sums[6 * k + size_t(a)], f.torque[k][a] = sums[6 * k + 3 + size_t(a)];
  }
  const double F = sc_.force(), T = sc_.torque();
  const size_t np = dem_.size();
  for (size_t k = 0; k < force_.size() && k < f.force.size(); ++k) {
    force_[k] = F * f.force[k];
    torque_[k] = T * f.torque[k];
  }
  if (np > 0) {
    dem_.set_hydrodynamic(std::vector<Vec3>(force_.begin(), force_.begin() + long(np)),
                          std::vector<Vec3>(torque_.begin(), torque_.begin() + long(np)));
  }
  if (frozen_) return;
  for (size_t k = 0; k < boxes_.size(); ++k) {
    if (dem_.box(boxes_[k]).free_z) dem_.set_box_applied_force(boxes_[k], box_applied_z_[k] + force_[np + k].z);
  }
  dem_.advance(substeps_);
}

}  // namespace caisson
