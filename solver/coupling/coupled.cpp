#include "coupling/coupled.hpp"
#include <chrono>
#include <stdexcept>
#include <fmt/format.h>
#include "core/error.hpp"
#include "grains/dem_distributed.hpp"

namespace caisson {

CoupledSystem::CoupledSystem(FluidSolver& fluid, DemSystem& dem, const CouplingScales& scales, int substeps,
                             std::vector<int> coupled_boxes)
    : fluid_(fluid), dem_(dem), sc_(scales), substeps_(substeps), boxes_(std::move(coupled_boxes)) {
  if (substeps_ < 1) throw std::invalid_argument("coupling: substeps must be at least 1");
  force_.assign(dem_.size() + boxes_.size(), Vec3{});
  torque_.assign(force_.size(), Vec3{});
  for (int k : boxes_) box_applied_z_.push_back(dem_.box(k).applied_force_z);
  // On the backend when the fluid and the DEM share it and the grid is not split over ranks (a split grid maps the
  // spheres each block reaches, chosen on the host, and adds the ranks' force sums on the host).
  direct_ = dem_.backend() == fluid_.backend() && !fluid_.setup().decomposition.split() &&
            fluid_.communicator().size() == 1;
  dist_ = dynamic_cast<DistributedDem*>(&dem_);
}

namespace {
std::vector<SolidBox> lattice_boxes(const DemSystem& dem, const std::vector<int>& boxes, double L, double V) {
  std::vector<SolidBox> out;
  for (int k : boxes) {
    const BoxWall& b = dem.box(k);
    SolidBox sb;
    for (int a = 0; a < 3; ++a) sb.lo[a] = L * b.lo[a], sb.hi[a] = L * b.hi[a];
    sb.v[2] = V * b.velocity_z;
    out.push_back(sb);
  }
  return out;
}
}  // namespace

SolidSet CoupledSystem::solids() const {
  std::vector<int> ids;
  const Spheres s = dist_ ? dist_->local_spheres(ids) : dem_.state();
  SolidSet set;
  const double L = 1.0 / sc_.length, V = 1.0 / sc_.velocity(), W = sc_.time;
  set.x.reserve(s.size()), set.v.reserve(s.size()), set.w.reserve(s.size()), set.r.reserve(s.size());
  for (size_t i = 0; i < s.size(); ++i)
    set.add_sphere(L * s.position[i], L * s.radius[i], V * s.velocity[i], W * s.angular_velocity[i]);
  set.boxes = lattice_boxes(dem_, boxes_, L, V);
  return set;
}

SolidSource CoupledSystem::solid_source() const {
  const DemArrays a = dem_.arrays_on_backend();
  SolidSource src;
  src.n = a.n;
  src.x = a.x, src.v = a.v, src.w = a.w, src.r = a.radius;
  src.length = 1.0 / sc_.length, src.velocity = 1.0 / sc_.velocity(), src.rate = sc_.time;
  src.boxes = lattice_boxes(dem_, boxes_, src.length, src.velocity);
  return src;
}

bool CoupledSystem::any_free_box() const {
  for (int k : boxes_)
    if (dem_.box(k).free_z) return true;
  return false;
}

CoupledSystem::State CoupledSystem::export_state() const {
  if (!dist_) {
    refresh();
    return State{force_, torque_, box_applied_z_};
  }
  refresh_boxes();
  const long np = long(dem_.size());
  return State{std::vector<Vec3>(force_.begin() + np, force_.end()), std::vector<Vec3>(torque_.begin() + np, torque_.end()),
               box_applied_z_};
}

void CoupledSystem::import_state(const State& s) {
  const size_t first = dist_ ? dem_.size() : 0;  // distributed: the boxes' entries only
  if (s.force.size() != force_.size() - first || s.torque.size() != torque_.size() - first ||
      s.box_applied_z.size() != box_applied_z_.size())
    throw InputError(fmt::format("coupling state: {} forces, {} torques and {} box forces, this system has {} "
                                 "solids and {} coupled boxes{}", s.force.size(), s.torque.size(),
                                 s.box_applied_z.size(), force_.size() - first, box_applied_z_.size(),
                                 dist_ ? " (distributed grains: the boxes' only)" : ""));
  std::copy(s.force.begin(), s.force.end(), force_.begin() + long(first));
  std::copy(s.torque.begin(), s.torque.end(), torque_.begin() + long(first));
  stale_ = false;
  spheres_stale_ = dist_ != nullptr;
  box_applied_z_ = s.box_applied_z;
  mapped_ = false;  // the fluid of a restart has no mapping yet
}

void CoupledSystem::step() {
  using Clock = std::chrono::steady_clock;
  Clock::time_point t = profiling_ ? (fluid_.synchronize(), Clock::now()) : Clock::time_point{};
  auto lap = [&](double& into) {
    if (!profiling_) return;
    fluid_.synchronize();
    const Clock::time_point now = Clock::now();
    into += std::chrono::duration<double>(now - t).count();
    t = now;
  };
  if (!frozen_ || !mapped_) {
    if (direct_) fluid_.set_solids(solid_source());
    else if (dist_) {
      SolidSet set = solids();  // owned and ghost grains, global id order
      dist_->local_spheres(local_ids_);  // their ids (the ghosts are fresh: the same list)
      fluid_.set_solids(set);
    } else fluid_.set_solids(solids());
  }
  mapped_ = true;
  lap(profile_.map);
  fluid_.step();
  lap(profile_.fluid);
  const double F = sc_.force(), T = sc_.torque();
  const size_t np = dem_.size();
  if (direct_) {
    // The spheres' sums go to the DEM on the backend; only the free boxes' come to the host now.
    if (np > 0) dem_.set_hydrodynamic_from(fluid_.solid_force_sums(), F, T);
    stale_ = true;
    if (!frozen_ && any_free_box()) keep(fluid_.solid_forces(np, boxes_.size()), np);
  } else if (dist_) {
    // The boxes' partial sums over all ranks; each grain's to its owner (DistributedDem::set_hydrodynamic_partials).
    const SolidForces f = fluid_.solid_forces();
    const size_t nl = local_ids_.size(), nb = boxes_.size();
    if (f.force.size() != nl + nb) throw std::logic_error("coupling: the fluid's solids are not the ones mapped");
    std::vector<double> sums(6 * nb);
    for (size_t k = 0; k < nb; ++k)
      for (int a = 0; a < 3; ++a)
        sums[6 * k + size_t(a)] = f.force[nl + k][a], sums[6 * k + 3 + size_t(a)] = f.torque[nl + k][a];
    fluid_.communicator().sum(sums.data(), sums.size());
    for (size_t k = 0; k < nb; ++k)
      for (int a = 0; a < 3; ++a)
        force_[np + k][a] = F * sums[6 * k + size_t(a)], torque_[np + k][a] = T * sums[6 * k + 3 + size_t(a)];
    if (np > 0)
      dist_->set_hydrodynamic_partials(local_ids_, std::vector<Vec3>(f.force.begin(), f.force.begin() + long(nl)),
                                       std::vector<Vec3>(f.torque.begin(), f.torque.begin() + long(nl)), F, T);
    spheres_stale_ = true;
  } else {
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
    keep(f, 0);
    if (np > 0) {
      dem_.set_hydrodynamic(std::vector<Vec3>(force_.begin(), force_.begin() + long(np)),
                            std::vector<Vec3>(torque_.begin(), torque_.begin() + long(np)));
    }
  }
  lap(profile_.forces);
  if (!frozen_) {
    for (size_t k = 0; k < boxes_.size(); ++k) {
      if (dem_.box(boxes_[k]).free_z) dem_.set_box_applied_force(boxes_[k], box_applied_z_[k] + force_[np + k].z);
    }
    dem_.advance(substeps_);
  }
  lap(profile_.dem);
  if (profiling_) ++profile_.steps;
}

}  // namespace caisson
