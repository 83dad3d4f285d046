#pragma once
// The discrete element model of spheres, planes and rigid boxes on one backend (CPU reference or CUDA,
// the same kernels: grains/kernels.hpp). Units are whatever the caller uses consistently.
#include <array>
#include <memory>
#include <string>
#include <vector>
#include "backend/backend.hpp"
#include "grains/dem_types.hpp"

namespace caisson {

struct Spheres {  // host copy of the particle state (one entry per particle, id = index)
  std::vector<double> radius, density;
  std::vector<Vec3> position, velocity, angular_velocity;
  size_t size() const { return radius.size(); }
  void add(const Vec3& x, double r, double rho, const Vec3& v = {}, const Vec3& w = {}) {
    position.push_back(x), radius.push_back(r), density.push_back(rho), velocity.push_back(v),
        angular_velocity.push_back(w);
  }
};

struct BoxWall {  // a rigid axis-aligned box: fixed, or free to move along z under an applied force
  Vec3 lo, hi;
  bool free_z = false;
  double mass = 0;             // free_z: mass of the box
  double applied_force_z = 0;  // free_z: external force on it (no gravity acts on the bucket)
  double velocity_z = 0;       // current vertical velocity (a fixed box may be driven at a set velocity)
};

struct DemConfig {
  // Material and contact law (MODEL.md): collision time T_C, restitution e, Coulomb mu_p, Poisson nu_p.
  double collision_time = 0, restitution = 0.9, friction = 0.5, poisson = 0.25;
  double dt = 0;             // one DEM step; must be <= T_C / 10
  Vec3 gravity;
  double fluid_density = 0;  // buoyancy rho_f V g against gravity; 0 for none
  // Domain: the cell grid covers [lo, hi] (particles outside are still found, in the border cells);
  // periodic axes wrap with period hi - lo.
  Vec3 lo, hi;
  std::array<bool, 3> periodic{{false, false, false}};
  std::vector<PlaneWall> planes;
  std::vector<BoxWall> boxes;
  double cell_size = 0;      // 0: the largest diameter
};

struct GridGeom;  // grains/dem_types.hpp
// The contact search's uniform cell grid over the DEM's domain, cells of at least `cell` (the largest diameter):
// every backend and the distributed DEM build the same one. Throws InputError for a periodic axis shorter than three
// cells or a grid of more than 2e8 cells.
GridGeom dem_cell_grid(const DemConfig& cfg, double cell);
// The first periodic axis shorter than 3 cells of `cell` (which dem_cell_grid refuses), or -1.
int dem_short_periodic_axis(const DemConfig& cfg, double cell);

// Everything a DemSystem carries from one advance() to the next, for checkpoints: importing it into a DemSystem
// built from the same configuration and spheres continues bit for bit (same backend and build). Per particle
// (index = id): the velocity Verlet state (positions, velocities, angular velocities, and the force and torque of
// the last evaluation, which the next step's first half kick uses), the accumulated displacement, the held inputs
// (external, hydrodynamic force and torque), the last evaluation's outputs (coordination, contact-force sum,
// largest overlap ratio, force on each box), and the tangential history: kHistorySlots (partner id, spring) pairs
// per particle, kNoPartner after the last. Then the boxes as they are now (position, velocity, applied force),
// the spheres' force on each free box, gravity and planes (settable), the DEM step count and whether the
// positions have been wrapped into the periodic range. The cell grid is rebuilt from the positions on import.
struct DemState {
  long long steps = 0;
  int wrapped = 0;
  std::vector<double> radius;  // checked against the system's own (another bed is refused)
  std::vector<Vec3> position, velocity, angular_velocity, force, torque, displacement;
  std::vector<Vec3> external_force, hydro_force, hydro_torque;
  std::vector<int> coordination;
  std::vector<double> contact_force_sum, max_overlap;
  std::vector<Vec3> box_force;           // [i * kMaxBoxes + k]
  std::vector<int> history_partner;      // [i * kHistorySlots + slot]
  std::vector<Vec3> history_spring;      // [i * kHistorySlots + slot]
  // The neighbour list (CAISSON_DEM_LIST) as its last build left it, so that a restart visits the contacts in the
  // same order and continues bit for bit: the partners [i * slots + k] (slots: the list's a particle,
  // neighbour_list_slots; entries past a particle's count -1), their number a particle, the positions at the build.
  // Empty without a list (a system with a list then builds it again from the positions). A system with other slots
  // restrides it on import (states before session 28 have 32).
  std::vector<int> neighbour_list, neighbour_count;
  std::vector<Vec3> neighbour_reference;
  std::vector<BoxWall> boxes;
  std::array<double, kMaxBoxes> box_force_z{};  // the spheres' vertical force on each free box (last step)
  Vec3 gravity;
  std::vector<PlaneWall> planes;
  // A part of the grains (a rank's own, grains/dem_distributed.hpp): their global ids, ascending; empty: the whole
  // system, entry k is grain k.
  std::vector<int> id;
};
// A state's arrays against n particles (history_per_particle slots, boxes_per_particle box forces each): InputError
// naming the array and `whose` ("this system", "this part") when one is of another size.
void check_dem_state_sizes(const DemState& s, size_t n, size_t boxes_per_particle, size_t history_per_particle,
                           const char* whose);

// The neighbour list's slots a particle (CAISSON_DEM_LIST) for radii in [rmin, rmax] and a skin (lengths): at least
// the partners any particle can have within the skin while no two spheres overlap by more than kListOverlap of the
// smallest diameter, rounded up to a multiple of 8. The bound: shrink every sphere by h = kListOverlap * rmin, half
// that overlap, and the shrunk spheres are disjoint. A partner j of particle i (|x_j - x_i| < r_i + r_j + skin)
// holds a ball of radius rmin - h inside its shrunk sphere and inside the shell between the shrunk sphere of i and
// the ball of radius r_i + skin + 2 rmin - h about x_i (its centre x_j where |x_j - x_i| <= r_i + skin + rmin, else
// on the line from x_i to x_j at that distance), so the partners are at most the shell's volume over that ball's:
// ((rmax + skin + 2 rmin - h)^3 - (rmax - h)^3) / (rmin - h)^3, the worst i the largest. Equal spheres and a skin of
// 0.1 diameters: 39.9, 40 slots (12 partners in an FCC packing; 31.8 without overlaps); C3's bed (radii within 1.22
// of each other) 56. A bed that overlaps more than the bound assumes can overflow the list: the step then stops
// (InstabilityError), where the cell walk (CAISSON_DEM_LIST=0) has no limit.
constexpr double kListOverlap = 0.1;
int neighbour_list_slots(double rmin, double rmax, double skin);

// Adds the domain faces of the non-periodic axes as planes (optionally without the top face z+).
void add_domain_planes(DemConfig& c, bool top = true);
// Throws InputError with `where` in the message when the configuration cannot run (dt > T_C/10, ...).
void check_dem_config(const DemConfig& c, const Spheres& s, const std::string& where);

// The particle state on the DEM's backend (device pointers on CUDA), read-only, for a coupling on the same backend
// that maps the grains without a host copy. Valid until the DemSystem is destroyed; the values change with advance().
struct DemArrays {
  size_t n = 0;
  const Vec3* x = nullptr;
  const Vec3* v = nullptr;
  const Vec3* w = nullptr;
  const double* radius = nullptr;
};

class DemSystem {
 public:
  virtual ~DemSystem() = default;
  static std::unique_ptr<DemSystem> create(const DemConfig& c, const Spheres& s, Backend b);

  // n DEM steps of dt with the hydrodynamic force and torque held (one fluid step sub-cycled n times).
  virtual void advance(int steps) = 0;
  void step() { advance(1); }
  virtual long long step_count() const = 0;
  double time() const { return step_count() * config().dt; }

  // Inputs held constant until changed (one value per particle).
  virtual void set_hydrodynamic(const std::vector<Vec3>& force, const std::vector<Vec3>& torque) = 0;
  // The same from an array on this DEM's backend (a device pointer on CUDA): particle i takes the force
  // force_scale * sums[6i .. 6i+2] and the torque torque_scale * sums[6i+3 .. 6i+5] (a coupling's sums in its own
  // units), with no host round trip. The numbers are those set_hydrodynamic gives for the same values.
  virtual void set_hydrodynamic_from(const double* sums, double force_scale, double torque_scale) = 0;
  virtual DemArrays arrays_on_backend() const = 0;
  virtual void set_external(const std::vector<Vec3>& force) = 0;
  virtual void set_gravity(const Vec3& g) = 0;
  virtual void set_box(int k, const BoxWall& b) = 0;  // move / change a box (e.g. add the wall's load)
  // The external vertical force on box k (free along z) from now on; nothing else changes (no force update).
  virtual void set_box_applied_force(int k, double force_z) = 0;
  virtual void set_planes(const std::vector<PlaneWall>& planes) = 0;

  // Host copies.
  virtual Spheres state() const = 0;
  virtual std::vector<Vec3> forces() const = 0;        // total force on each particle
  virtual std::vector<Vec3> displacements() const = 0; // accumulated since the start
  virtual std::vector<int> coordination() const = 0;
  virtual std::vector<double> contact_force_sums() const = 0;
  virtual std::vector<ContactRecord> contacts() const = 0;  // each pair once (i < j), walls included
  virtual DemSums sums() const = 0;
  virtual const BoxWall& box(int k) const = 0;
  virtual Vec3 box_force(int k) const = 0;  // force of the spheres on box k (last step)

  // The watchdog's reduction (one pass over the particles, on the backend): see DemWatch.
  virtual DemWatch watch() const = 0;

  // Checkpoint/restart: the whole state (DemState); import throws InputError naming the first thing that does not
  // fit this system (particle count, radii, number of boxes or planes).
  virtual DemState export_state() const = 0;
  virtual void import_state(const DemState& s) = 0;

  virtual const DemConfig& config() const = 0;
  virtual size_t size() const = 0;
  virtual Backend backend() const = 0;
  // Distributed over ranks (DistributedDem): the global ids of the grains this rank owns, ascending; null when
  // this system holds every grain (one process, or the replicated scheme under mpirun). Virtual so that a
  // library without the solver's symbols (the Catalyst adaptor) can ask.
  virtual const std::vector<int>* owned_grain_ids() const { return nullptr; }
  // The neighbour list's builds since creation (CAISSON_DEM_LIST; the first force evaluation's included); 0 without
  // a list.
  virtual long long neighbour_list_builds() const { return 0; }
  // The neighbour list's slots a particle (neighbour_list_slots); 0 without a list.
  virtual int list_slots() const { return 0; }
};

std::unique_ptr<DemSystem> make_dem_cpu(const DemConfig& c, const Spheres& s);
std::unique_ptr<DemSystem> make_dem_cuda(const DemConfig& c, const Spheres& s);

}  // namespace caisson
