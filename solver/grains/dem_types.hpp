#pragma once
// The discrete element model's data, shared by host code and the CAISSON_HD kernels (kernels.hpp).
// Units: any consistent set (the DEM never assumes SI or lattice units); scene_particles.cpp converts.
#include <cmath>
#include "backend/hd.hpp"
#include "core/vec3.hpp"

namespace caisson {

// Tangential history: each particle owns kHistorySlots slots keyed by partner id. 16 covers the
// kissing number of the seed's 2.7..3.3 mm spheres (at most 13-14 neighbours) plus wall contacts;
// a particle with more contacts sets the overflow flag and the step reports it (never silently).
constexpr int kHistorySlots = 16;
constexpr int kMaxPlanes = 6;
constexpr int kMaxBoxes = 4;
constexpr int kNoPartner = -1;
// Partner ids: >= 0 a sphere; plane k is -2 - k; box k is -2 - kMaxPlanes - k.
CAISSON_HD inline int plane_partner(int k) { return -2 - k; }
CAISSON_HD inline int box_partner(int k) { return -2 - kMaxPlanes - k; }

// ---- small vector helpers usable on host and device ----
CAISSON_HD inline Vec3 cross(const Vec3& a, const Vec3& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
CAISSON_HD inline double length(const Vec3& a) { return ::sqrt(dot(a, a)); }
CAISSON_HD inline Vec3 operator-(const Vec3& a) { return {-a.x, -a.y, -a.z}; }

// Linear spring-dashpot coefficients per unit effective mass (MODEL.md): every contact has the same
// collision time T_C and restitution e, whatever the masses; k and d scale with m_eff.
struct ContactLaw {
  double kn_per_mass = 0;  // (pi^2 + ln^2 e) / T_C^2
  double dn_per_mass = 0;  // -2 ln(e) / T_C
  double kappa = 1;        // k_t / k_n = 2 (1 - nu) / (2 - nu)
  double sqrt_kappa = 1;   // d_t / d_n
  double friction = 0;     // Coulomb mu_p
};

struct ContactCoefficients {
  double kn, dn, kt, dt;
};

CAISSON_HD inline ContactCoefficients contact_coefficients(const ContactLaw& L, double m_eff) {
  const double kn = m_eff * L.kn_per_mass, dn = m_eff * L.dn_per_mass;
  return {kn, dn, L.kappa * kn, L.sqrt_kappa * dn};
}
// m_eff rules: two spheres m_i m_j / (m_i + m_j); a sphere against a wall m_i.
CAISSON_HD inline double pair_mass(double mi, double mj) { return mi * mj / (mi + mj); }

inline ContactLaw make_contact_law(double collision_time, double restitution, double friction, double poisson) {
  constexpr double pi = 3.14159265358979323846;
  ContactLaw L;
  const double le = std::log(restitution);
  L.kn_per_mass = (pi * pi + le * le) / (collision_time * collision_time);
  L.dn_per_mass = -2.0 * le / collision_time;
  L.kappa = 2.0 * (1.0 - poisson) / (2.0 - poisson);
  L.sqrt_kappa = std::sqrt(L.kappa);
  L.friction = friction;
  return L;
}

struct PlaneWall {  // infinite plane; normal points to the side where the spheres are
  Vec3 point, normal;
};
struct BoxGeom {  // axis-aligned rigid box as the kernels see it (current position and velocity)
  Vec3 lo, hi, velocity;
};
struct WallSet {  // passed by value into the kernels
  int nplanes = 0, nboxes = 0;
  PlaneWall plane[kMaxPlanes];
  BoxGeom box[kMaxBoxes];
};

// Uniform cell grid: cell size >= the largest diameter, so contacts lie in the 27 neighbouring cells.
struct GridGeom {
  Vec3 lo;                  // corner of cell (0, 0, 0)
  double inv_cell[3] = {1, 1, 1};
  int n[3] = {1, 1, 1};
  int periodic[3] = {0, 0, 0};
  double period[3] = {0, 0, 0};  // domain length along periodic axes
  CAISSON_HD int cells() const { return n[0] * n[1] * n[2]; }
  CAISSON_HD int coord(const Vec3& x, int a) const {
    int c = static_cast<int>(::floor((x[a] - lo[a]) * inv_cell[a]));
    return c < 0 ? 0 : (c >= n[a] ? n[a] - 1 : c);  // outside the grid: the border cell (still correct)
  }
  CAISSON_HD int cell_of(const Vec3& x) const { return (coord(x, 2) * n[1] + coord(x, 1)) * n[0] + coord(x, 0); }
  // Minimum image along periodic axes; exactly antisymmetric (d(j,i) == -d(i,j) bit for bit).
  CAISSON_HD Vec3 separation(const Vec3& from, const Vec3& to) const {
    Vec3 d = to - from;
    for (int a = 0; a < 3; ++a)
      if (periodic[a]) d[a] -= period[a] * ::rint(d[a] / period[a]);
    return d;
  }
};

// A particle's position (relative to the grid's corner) and radius in float, 16 bytes: the copy in cell order that the
// contact kernel tests its candidates with before the exact test (ContactForces::sorted_xr).
struct alignas(16) PosRadius {
  float x, y, z, r;
};

// One contact, as data (the contact-force network the in-situ pipelines draw).
struct ContactRecord {
  int i = -1, j = -1;  // j < 0: a wall (plane_partner / box_partner)
  Vec3 point;          // contact point
  Vec3 normal_force;   // on i
  Vec3 tangential_force;
  double overlap = 0;
  int sliding = 0;
};

// Reductions over the particles (Exec::reduce): sums, and a few maxima.
struct DemSums {
  double kinetic_translational = 0, kinetic_rotational = 0;
  Vec3 momentum, angular_momentum;  // angular momentum about the origin, spin included
  double max_speed = 0, max_overlap_ratio = 0;
  double contact_force_sum = 0, speed_sum = 0, hydro_force_sum = 0, coordination_sum = 0;
  double max_displacement = 0;
  double count = 0;
  CAISSON_HD DemSums& operator+=(const DemSums& o) {
    kinetic_translational += o.kinetic_translational;
    kinetic_rotational += o.kinetic_rotational;
    momentum += o.momentum;
    angular_momentum += o.angular_momentum;
    max_speed = max_speed > o.max_speed ? max_speed : o.max_speed;
    max_overlap_ratio = max_overlap_ratio > o.max_overlap_ratio ? max_overlap_ratio : o.max_overlap_ratio;
    max_displacement = max_displacement > o.max_displacement ? max_displacement : o.max_displacement;
    contact_force_sum += o.contact_force_sum;
    speed_sum += o.speed_sum;
    hydro_force_sum += o.hydro_force_sum;
    coordination_sum += o.coordination_sum;
    count += o.count;
    return *this;
  }
  double kinetic() const { return kinetic_translational + kinetic_rotational; }
};

// The watchdog's reduction over the particles (kernels.hpp WatchParticles): the largest overlap ratio (overlap /
// smaller diameter of the pair; the particle's diameter against a wall) and its particle, particles whose state is
// not finite, and particles whose centre lies outside the domain along a non-periodic axis. Ids: the lowest one
// (ties of the largest overlap too), -1 for none, so the result does not depend on the order of the reduction.
struct DemWatch {
  double max_overlap = 0;
  int max_overlap_id = -1;
  int nonfinite = 0, first_nonfinite = -1;
  int outside = 0, first_outside = -1;
  CAISSON_HD DemWatch& operator+=(const DemWatch& o) {
    if (o.max_overlap_id >= 0 &&
        (max_overlap_id < 0 || o.max_overlap > max_overlap || (o.max_overlap == max_overlap && o.max_overlap_id < max_overlap_id))) {
      max_overlap = o.max_overlap;
      max_overlap_id = o.max_overlap_id;
    }
    nonfinite += o.nonfinite;
    if (o.first_nonfinite >= 0 && (first_nonfinite < 0 || o.first_nonfinite < first_nonfinite)) first_nonfinite = o.first_nonfinite;
    outside += o.outside;
    if (o.first_outside >= 0 && (first_outside < 0 || o.first_outside < first_outside)) first_outside = o.first_outside;
    return *this;
  }
};

struct BoxForces {  // force of the spheres on each box
  Vec3 f[kMaxBoxes];
  CAISSON_HD BoxForces& operator+=(const BoxForces& o) {
    for (int k = 0; k < kMaxBoxes; ++k) f[k] += o.f[k];
    return *this;
  }
};

}  // namespace caisson
