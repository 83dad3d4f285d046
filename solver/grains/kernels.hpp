#pragma once
// DEM kernels: CAISSON_HD functors applied per particle (or per cell) by CpuExec or CudaExec.
// One DEM step (velocity Verlet, see dem_impl.hpp):
//   KickDrift   v += kick F/m, w += kick T/I, x += dt v, wrap periodic axes, cell key
//   (sort ids by cell key)   CellStart   first sorted index of every cell (binary search; the CPU's
//                            counting sort yields both at once)
//   ContactForces   all contacts of one particle, in a fixed order, summed per particle (no atomics)
//   Kick        v += dt/2 F/m, w += dt/2 T/I
#include "grains/dem_types.hpp"

namespace caisson {

struct ParticleArrays {  // raw pointers into the structure of arrays (dem_impl.hpp owns them)
  Vec3 *x, *v, *w, *f, *t;
  Vec3* displacement;     // accumulated displacement since the start (unwrapped)
  const double *radius, *mass, *inv_mass, *inv_inertia;
  const Vec3 *f_ext, *f_hydro, *t_hydro;  // inputs, held constant over sub-steps
  int* coordination;      // sphere-sphere contacts
  double* contact_force;  // sum over contacts of |F_n + F_t|
  double* max_overlap;    // largest overlap / smaller diameter of this particle's contacts
};

struct KickDrift {
  ParticleArrays p;
  double kick, dt;
  GridGeom g;
  int* cell_key;
  int* ids;
  CAISSON_HD void operator()(index_t i) const {
    Vec3 v = p.v[i] + (kick * p.inv_mass[i]) * p.f[i];
    p.w[i] = p.w[i] + (kick * p.inv_inertia[i]) * p.t[i];
    Vec3 x = p.x[i] + dt * v;
    p.displacement[i] = p.displacement[i] + dt * v;
    for (int a = 0; a < 3; ++a)
      if (g.periodic[a]) {
        if (x[a] < g.lo[a]) x[a] += g.period[a];
        else if (x[a] >= g.lo[a] + g.period[a]) x[a] -= g.period[a];
      }
    p.v[i] = v;
    p.x[i] = x;
    cell_key[i] = g.cell_of(x);
    ids[i] = static_cast<int>(i);
  }
};

struct Kick {
  ParticleArrays p;
  double kick;
  CAISSON_HD void operator()(index_t i) const {
    p.v[i] = p.v[i] + (kick * p.inv_mass[i]) * p.f[i];
    p.w[i] = p.w[i] + (kick * p.inv_inertia[i]) * p.t[i];
  }
};

// A new held hydrodynamic force and torque from a coupling's sums (6 per particle, scaled), keeping the total force
// of the last evaluation consistent for the next kick (as DemSystemT::adjust_force does on the host).
struct ReplaceHydro {
  Vec3* f_hydro;
  Vec3* t_hydro;
  Vec3* f;
  Vec3* t;
  const double* sums;
  double force_scale, torque_scale;
  CAISSON_HD void operator()(index_t i) const {
    const double* s = sums + 6 * i;
    const Vec3 nf{force_scale * s[0], force_scale * s[1], force_scale * s[2]};
    const Vec3 nt{torque_scale * s[3], torque_scale * s[4], torque_scale * s[5]};
    f[i] = f[i] + (nf - f_hydro[i]);
    t[i] = t[i] + (nt - t_hydro[i]);
    f_hydro[i] = nf;
    t_hydro[i] = nt;
  }
};

struct CellKeys {  // keys without moving (initial force evaluation)
  const Vec3* x;
  GridGeom g;
  int* cell_key;
  int* ids;
  CAISSON_HD void operator()(index_t i) const {
    cell_key[i] = g.cell_of(x[i]);
    ids[i] = static_cast<int>(i);
  }
};

// cell_start[c] = first position in the sorted keys with key >= c, for c = 0..cells (inclusive),
// so the particles of cell c are sorted[cell_start[c] .. cell_start[c+1]).
struct CellStart {
  const int* sorted_keys;
  int n;
  int* cell_start;
  CAISSON_HD void operator()(index_t c) const {
    int lo = 0, hi = n;
    while (lo < hi) {
      int mid = (lo + hi) >> 1;
      if (sorted_keys[mid] < c) lo = mid + 1;
      else hi = mid;
    }
    cell_start[c] = lo;
  }
};

struct ContactResult {
  Vec3 fn, ft, torque;
  int sliding;
};

// The linear spring-dashpot contact of MODEL.md, seen from sphere i.
// n: unit normal from i towards the partner; overlap > 0; u: velocity of i's contact point relative to
// the partner's; lever: distance from i's centre to the contact point; xi: tangential spring (updated).
CAISSON_HD inline ContactResult spring_dashpot(const ContactLaw& law, double m_eff, const Vec3& n, double overlap,
                                               const Vec3& u, double lever, double dt, Vec3& xi) {
  const ContactCoefficients c = contact_coefficients(law, m_eff);
  const double un = dot(u, n);
  const Vec3 ut = u - un * n;
  ContactResult r;
  r.fn = (-c.kn * overlap - c.dn * un) * n;
  // Carry the spring over onto the current tangent plane, keeping its length, then stretch it.
  const double old_len = length(xi);
  Vec3 s = xi - dot(xi, n) * n;
  const double new_len = length(s);
  if (new_len > 0) s = (old_len / new_len) * s;
  s = s + dt * ut;
  Vec3 ft = (-c.kt) * s - c.dt * ut;
  const double cap = law.friction * length(r.fn);
  const double ftl = length(ft);
  r.sliding = 0;
  if (ftl > cap) {  // Coulomb: cap the force and reset the spring to match it (it must not grow)
    ft = (ftl > 0 ? cap / ftl : 0.0) * ft;
    s = (-1.0 / c.kt) * (ft + c.dt * ut);
    r.sliding = 1;
  }
  xi = s;
  r.ft = ft;
  r.torque = cross(lever * n, ft);
  return r;
}

struct ContactForces {
  ParticleArrays p;
  const int* sorted_ids;
  const int* cell_start;
  const int* hist_partner_old;
  const Vec3* hist_xi_old;
  int* hist_partner_new;
  Vec3* hist_xi_new;
  Vec3* box_force;      // [i * kMaxBoxes + k]: force of particle i on box k
  int* overflow;        // set to 1 when a particle has more contacts than history slots
  ContactRecord* record;  // nullptr, or [i * kHistorySlots + slot] for the contact list
  GridGeom g;
  WallSet walls;
  ContactLaw law;
  Vec3 gravity;
  double fluid_density;  // buoyancy: 0 for none
  double dt;
  // Skipping neighbour cells that cannot hold a contact (exact: the same contacts, in the same order):
  // max_radius is the largest radius (0: no skipping); wrapped: every position lies inside the periodic range
  // (true once a step has wrapped them), needed to skip across a periodic axis.
  double max_radius = 0;
  int wrapped = 0;

  // GridGeom::separation, bit for bit, without its division. Positions wrapped into the period differ by less
  // than a period, so rint(d / period) is k = +1 for d > period / 2, -1 for d < -period / 2, else 0 (a quotient
  // that rounds to 0.5 rounds to 0, ties to even); d - period * k is then the same, but for d = -0, which the
  // original turns into +0, as + 0.0 does. A wide period (6 cells or more) has every candidate within 0.49 of it:
  // k = 0 there, without the arithmetic. Larger |d| (unwrapped positions before the first step): the original.
  CAISSON_HD Vec3 separation(const Vec3& from, const Vec3& to) const {
    Vec3 d = to - from;
    for (int a = 0; a < 3; ++a)
      if (g.periodic[a]) {
        const double P = g.period[a], m = ::fabs(d[a]);
        if (g.n[a] >= 6 && m < 0.49 * P) {
          d[a] = d[a] + 0.0;
        } else if (m < P) {
          const double k = double(int(d[a] > 0.5 * P) - int(d[a] < -0.5 * P));
          d[a] = (d[a] - P * k) + 0.0;
        } else {
          d[a] -= P * ::rint(d[a] / P);
        }
      }
    return d;
  }

  CAISSON_HD Vec3 old_spring(index_t i, int partner) const {
    const int* hp = hist_partner_old + i * kHistorySlots;
    for (int k = 0; k < kHistorySlots && hp[k] != kNoPartner; ++k)
      if (hp[k] == partner) return hist_xi_old[i * kHistorySlots + k];
    return Vec3{};
  }

  CAISSON_HD void operator()(index_t i) const {
    const Vec3 xi_ = p.x[i], vi = p.v[i], wi = p.w[i];
    const double ri = p.radius[i], mi = p.mass[i];
    Vec3 F{}, T{};
    double fsum = 0, worst = 0;
    int slot = 0, spheres = 0;

    auto add = [&](int partner, const Vec3& n, double overlap, const Vec3& u, double m_eff, double lever,
                   double dmin) {
      Vec3 s = old_spring(i, partner);
      ContactResult c = spring_dashpot(law, m_eff, n, overlap, u, lever, dt, s);
      const Vec3 fc = c.fn + c.ft;
      F += fc;
      T += c.torque;
      fsum += length(fc);
      worst = worst > overlap / dmin ? worst : overlap / dmin;
      if (slot < kHistorySlots) {
        hist_partner_new[i * kHistorySlots + slot] = partner;
        hist_xi_new[i * kHistorySlots + slot] = s;
        if (record) {
          ContactRecord& rec = record[i * kHistorySlots + slot];
          rec.i = static_cast<int>(i);
          rec.j = partner;
          rec.point = xi_ + lever * n;
          rec.normal_force = c.fn;
          rec.tangential_force = c.ft;
          rec.overlap = overlap;
          rec.sliding = c.sliding;
        }
      } else {
        *overflow = 1;  // every writer stores the same value
      }
      ++slot;
      return fc;
    };

    // Spheres in the 27 neighbouring cells, visited in sorted order (same order on every backend).
    // below[a] / above[a]: a lower bound of the squared distance along axis a from x_i to any particle of the
    // cell below / above its own: the distance to the cell face, less 1e-6 of a cell for the rounding of the cell
    // assignment (a particle clamped into a border cell lies beyond its far face, further away). A cell whose
    // bound reaches (r_i + max radius)^2 (plus 1e-9) holds no contact: every one of its candidates would fail the
    // d2 >= rs * rs test below, so skipping it changes nothing.
    int c0[3];
    double below[3], above[3];
    for (int a = 0; a < 3; ++a) {
      c0[a] = g.coord(xi_, a);
      below[a] = above[a] = 0;
      if (max_radius > 0 && (wrapped || !g.periodic[a])) {
        const double h = 1.0 / g.inv_cell[a], u = (xi_[a] - g.lo[a]) * g.inv_cell[a] - c0[a];
        const double lo_gap = (u - 1e-6) * h, hi_gap = (1 - u - 1e-6) * h;
        below[a] = lo_gap > 0 ? lo_gap * lo_gap : 0;
        above[a] = hi_gap > 0 ? hi_gap * hi_gap : 0;
      }
    }
    const double reach = ri + max_radius, far = max_radius > 0 ? reach * reach * (1 + 1e-9) : 1e300;
    for (int oz = -1; oz <= 1; ++oz) {
      int cz = c0[2] + oz;
      if (g.periodic[2]) cz = cz < 0 ? cz + g.n[2] : (cz >= g.n[2] ? cz - g.n[2] : cz);
      else if (cz < 0 || cz >= g.n[2]) continue;
      const double bz = oz < 0 ? below[2] : (oz > 0 ? above[2] : 0.0);
      for (int oy = -1; oy <= 1; ++oy) {
        int cy = c0[1] + oy;
        if (g.periodic[1]) cy = cy < 0 ? cy + g.n[1] : (cy >= g.n[1] ? cy - g.n[1] : cy);
        else if (cy < 0 || cy >= g.n[1]) continue;
        const double bzy = bz + (oy < 0 ? below[1] : (oy > 0 ? above[1] : 0.0));
        if (bzy >= far) continue;
        for (int ox = -1; ox <= 1; ++ox) {
          int cx = c0[0] + ox;
          if (g.periodic[0]) cx = cx < 0 ? cx + g.n[0] : (cx >= g.n[0] ? cx - g.n[0] : cx);
          else if (cx < 0 || cx >= g.n[0]) continue;
          if (bzy + (ox < 0 ? below[0] : (ox > 0 ? above[0] : 0.0)) >= far) continue;
          const int cell = (cz * g.n[1] + cy) * g.n[0] + cx;
          for (int q = cell_start[cell]; q < cell_start[cell + 1]; ++q) {
            const int j = sorted_ids[q];
            if (j == i) continue;
            const Vec3 d = separation(xi_, p.x[j]);
            const double rj = p.radius[j], rs = ri + rj, d2 = dot(d, d);
            if (d2 >= rs * rs) continue;
            const double dist = ::sqrt(d2);
            const Vec3 n = (1.0 / dist) * d;
            const double overlap = rs - dist;
            const double li = ri - 0.5 * overlap, lj = rj - 0.5 * overlap;
            const Vec3 u = (vi + cross(wi, li * n)) - (p.v[j] + cross(p.w[j], (-lj) * n));
            const double dmin = 2 * (ri < rj ? ri : rj);
            add(j, n, overlap, u, pair_mass(mi, p.mass[j]), li, dmin);
            ++spheres;
          }
        }
      }
    }
    // Planes.
    for (int k = 0; k < walls.nplanes; ++k) {
      const PlaneWall& pw = walls.plane[k];
      const double sd = dot(xi_ - pw.point, pw.normal);
      const double overlap = ri - sd;
      if (overlap <= 0) continue;
      const Vec3 n = -pw.normal;
      const double li = ri - 0.5 * overlap;
      add(plane_partner(k), n, overlap, vi + cross(wi, li * n), mi, li, 2 * ri);
    }
    // Boxes: the nearest point of the box; a centre inside the box is pushed out through the nearest face.
    for (int k = 0; k < walls.nboxes; ++k) {
      const BoxGeom& b = walls.box[k];
      box_force[i * kMaxBoxes + k] = Vec3{};
      Vec3 q;
      bool inside = true;
      for (int a = 0; a < 3; ++a) {
        double c = xi_[a];
        if (c < b.lo[a]) c = b.lo[a], inside = false;
        else if (c > b.hi[a]) c = b.hi[a], inside = false;
        q[a] = c;
      }
      Vec3 n;
      double overlap;
      if (!inside) {
        const Vec3 d = q - xi_;
        const double d2 = dot(d, d);
        if (d2 >= ri * ri) continue;
        const double dist = ::sqrt(d2);
        n = (1.0 / dist) * d;
        overlap = ri - dist;
      } else {
        double best = 1e300;
        int axis = 0, side = 0;
        for (int a = 0; a < 3; ++a) {
          const double dl = xi_[a] - b.lo[a], dh = b.hi[a] - xi_[a];
          if (dl < best) best = dl, axis = a, side = -1;
          if (dh < best) best = dh, axis = a, side = 1;
        }
        n = Vec3{};
        n[axis] = -side;  // from the centre towards the wall surface it is pushed through
        overlap = ri + best;
      }
      const double li = ri - 0.5 * overlap;
      const Vec3 fc = add(box_partner(k), n, overlap, vi + cross(wi, li * n) - b.velocity, mi, li, 2 * ri);
      box_force[i * kMaxBoxes + k] = -fc;
    }
    for (int k = slot; k < kHistorySlots; ++k) hist_partner_new[i * kHistorySlots + k] = kNoPartner;
    if (record)
      for (int k = slot; k < kHistorySlots; ++k) record[i * kHistorySlots + k].i = -1;
    for (int k = walls.nboxes; k < kMaxBoxes; ++k) box_force[i * kMaxBoxes + k] = Vec3{};

    p.coordination[i] = spheres;
    p.contact_force[i] = fsum;
    p.max_overlap[i] = worst;
    // Body forces: gravity less buoyancy (rho_f V g), external and hydrodynamic inputs.
    const double volume = (4.0 / 3.0) * 3.14159265358979323846 * ri * ri * ri;
    F += (mi - fluid_density * volume) * gravity;
    F += p.f_ext[i];
    F += p.f_hydro[i];
    T += p.t_hydro[i];
    p.f[i] = F;
    p.t[i] = T;
  }
};

struct SumParticles {
  ParticleArrays p;
  CAISSON_HD DemSums operator()(index_t i) const {
    DemSums s;
    const Vec3 v = p.v[i], w = p.w[i];
    const double m = p.mass[i], inertia = p.inv_inertia[i] > 0 ? 1.0 / p.inv_inertia[i] : 0.0;
    s.kinetic_translational = 0.5 * m * dot(v, v);
    s.kinetic_rotational = 0.5 * inertia * dot(w, w);
    s.momentum = m * v;
    s.angular_momentum = m * cross(p.x[i], v) + inertia * w;
    s.max_speed = length(v);
    s.speed_sum = s.max_speed;
    s.max_overlap_ratio = p.max_overlap[i];
    s.contact_force_sum = p.contact_force[i];
    s.hydro_force_sum = length(p.f_hydro[i]);
    s.coordination_sum = p.coordination[i];
    s.max_displacement = length(p.displacement[i]);
    s.count = 1;
    return s;
  }
};

// The watchdog's check of one particle (DemWatch): position, velocity and angular velocity finite, centre inside
// [lo, hi] along the non-periodic axes, and its largest overlap ratio of the last force evaluation.
struct WatchParticles {
  ParticleArrays p;
  Vec3 lo, hi;
  int periodic[3];
  CAISSON_HD static bool ok(double c) { return c == c && c <= 1e300 && c >= -1e300; }  // NaN fails c == c
  CAISSON_HD DemWatch operator()(index_t i) const {
    DemWatch s;
    const int id = static_cast<int>(i);
    const Vec3 x = p.x[i], v = p.v[i], w = p.w[i];
    bool finite = true;
    for (int a = 0; a < 3; ++a) finite = finite && ok(x[a]) && ok(v[a]) && ok(w[a]);
    if (!finite) {
      s.nonfinite = 1;
      s.first_nonfinite = id;
      return s;
    }
    for (int a = 0; a < 3; ++a)
      if (!periodic[a] && (x[a] < lo[a] || x[a] > hi[a])) {
        s.outside = 1;
        s.first_outside = id;
      }
    s.max_overlap = p.max_overlap[i];
    s.max_overlap_id = id;
    return s;
  }
};

struct SumBoxForces {
  const Vec3* box_force;
  CAISSON_HD BoxForces operator()(index_t i) const {
    BoxForces b;
    for (int k = 0; k < kMaxBoxes; ++k) b.f[k] = box_force[i * kMaxBoxes + k];
    return b;
  }
};

}  // namespace caisson
