#pragma once
// DEM kernels: CAISSON_HD functors applied per particle (or per cell) by CpuExec or CudaExec.
// One DEM step (velocity Verlet, see dem_impl.hpp):
//   KickDrift   v += kick F/m, w += kick T/I, x += dt v, wrap periodic axes, cell key
//   (sort ids by cell key)   CellStart   first sorted index of every cell (binary search; the CPU's
//                            counting sort yields both at once)
//   ContactForces   all contacts of one particle, in a fixed order, summed per particle (no atomics)
//   Kick        v += dt/2 F/m, w += dt/2 T/I
// With the neighbour list (CAISSON_DEM_LIST): its check in KickDrift (list_check), BuildNeighbourList after the sort,
// and ContactForces over the listed partners.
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

// The neighbour list's check (CAISSON_DEM_LIST; see BuildNeighbourList): whether particle i, now at x, has moved more
// than half the skin since the list's build (x_ref): then every particle's list is built again in this step. Minimum
// image along periodic axes, so a wrap into the periodic range moves nothing. flags: the rebuild requests by parity.
CAISSON_HD inline void list_check(const GridGeom& g, const Vec3* x_ref, double half_skin2, int* flags, int parity,
                                  index_t i, const Vec3& x) {
  if (i == 0) flags[1 - parity] = 0;
  const Vec3 d = g.separation(x_ref[i], x);
  if (dot(d, d) > half_skin2) flags[parity] = 1;  // every writer stores the same value
}

// a[i] of an array of Vec3 (24 bytes each, the array on a 16-byte boundary) with one 16-byte and one 8-byte access on
// the GPU instead of three of 8: the 16 bytes of a[i] that start on a 16-byte boundary (x and y for an even i, y and z
// for an odd one) and its other component. The same values; on the CPU a plain a[i].
static_assert(sizeof(Vec3) == 3 * sizeof(double), "a Vec3 is three doubles, no padding (load_vec3_wide)");
CAISSON_HD CAISSON_FORCEINLINE Vec3 load_vec3_wide(const Vec3* a, index_t i) {
#if defined(__CUDA_ARCH__)
  const double* d = &a[i].x;
  const int odd = int(i & 1);
  const double2 two = *reinterpret_cast<const double2*>(d + odd);
  const double one = d[odd ? 0 : 2];
  return odd ? Vec3{one, two.x, two.y} : Vec3{two.x, two.y, one};
#else
  return a[i];
#endif
}
CAISSON_HD CAISSON_FORCEINLINE void store_vec3_wide(Vec3* a, index_t i, const Vec3& v) {
#if defined(__CUDA_ARCH__)
  double* d = &a[i].x;
  const int odd = int(i & 1);
  *reinterpret_cast<double2*>(d + odd) = odd ? make_double2(v.y, v.z) : make_double2(v.x, v.y);
  d[odd ? 0 : 2] = odd ? v.x : v.z;
#else
  a[i] = v;
#endif
}

struct KickDrift {
  ParticleArrays p;
  double kick, dt;
  GridGeom g;
  int* cell_key;
  int* ids;
  // The neighbour list's check (list_check, above), or list_flags null: none. In this kernel, so that the drifted
  // position is tested where it is written (no second kernel reading every position again).
  const Vec3* x_ref = nullptr;
  int* list_flags = nullptr;
  double half_skin2 = 0;
  int parity = 0;
  int unused = 0;  // no padding: the graphs' keys compare the argument's bytes
  // Each Vec3 loaded and stored with a 16-byte and an 8-byte access on the GPU (load_vec3_wide; the arrays are
  // cudaMalloc's, on 256-byte boundaries) instead of three of 8: fewer instructions in the load/store queue (where
  // session 27's ncu found it waiting 58 of 174 cycles an instruction), the same values. H100, `caisson bench dem` with
  // CAISSON_DEM_LIST=0.1: 10^6 grains 929.5 / 932.0 us a step against 947.0 / 950.0 (44 registers instead of 32);
  // 10^4 grains 21.6 / 21.8 against 21.2 / 21.4.
  CAISSON_HD void operator()(index_t i) const {
    Vec3 v = load_vec3_wide(p.v, i) + (kick * p.inv_mass[i]) * load_vec3_wide(p.f, i);
    store_vec3_wide(p.w, i, load_vec3_wide(p.w, i) + (kick * p.inv_inertia[i]) * load_vec3_wide(p.t, i));
    Vec3 x = load_vec3_wide(p.x, i) + dt * v;
    store_vec3_wide(p.displacement, i, load_vec3_wide(p.displacement, i) + dt * v);
    for (int a = 0; a < 3; ++a)
      if (g.periodic[a]) {
        if (x[a] < g.lo[a]) x[a] += g.period[a];
        else if (x[a] >= g.lo[a] + g.period[a]) x[a] -= g.period[a];
      }
    store_vec3_wide(p.v, i, v);
    store_vec3_wide(p.x, i, x);
    cell_key[i] = g.cell_of(x);
    ids[i] = static_cast<int>(i);
    if (list_flags) list_check(g, x_ref, half_skin2, list_flags, parity, i, x);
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

// The particles' positions and radii in cell order, in float (PosRadius), after each sort.
struct SortedPositions {
  const int* sorted_ids;
  const Vec3* x;
  const double* radius;
  Vec3 lo;
  PosRadius* out;
  CAISSON_HD void operator()(index_t q) const {
    const int j = sorted_ids[q];
    const Vec3 d = x[j] - lo;
    out[q] = PosRadius{float(d.x), float(d.y), float(d.z), float(radius[j])};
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

struct ZeroVectors {
  Vec3* p;
  CAISSON_HD void operator()(index_t i) const { p[i] = Vec3{}; }
};

// A kernel f over n indices as `threads` threads, thread t taking t, t + threads, ... while *request is set (a null
// request: always). For the kernels that a step launches whether or not they have work (the list's build and its
// sort, DemSystemT::sort_by_cell): when the request is off, a few thousand threads return at once instead of one per
// index (on an H200 about 11 us for 10^6 indices in blocks of 64, a quarter of the list's non-contact kernels).
template <class F>
struct Strided {
  F f;
  index_t n, threads;
  const int* request;
  CAISSON_HD void operator()(index_t t) const {
    if (request && !*request) return;
    for (index_t i = t; i < n; i += threads) f(i);
  }
};
constexpr index_t kStridedThreads = index_t(1) << 18;  // 4096 blocks of 64: every multiprocessor full
// f over n indices as min(n, kStridedThreads) threads (launch the result over its `threads`).
template <class F>
Strided<F> strided(index_t n, const F& f, const int* request) {
  return Strided<F>{f, n, n < kStridedThreads ? n : kStridedThreads, request};
}
// f over n indices in blocks of `block` on a GPU executor (CudaExec::for_each), or with a request (a flag on the
// device) as Strided's threads: the one way the step's kernels with or without work are launched (the list's build,
// DemSystemT::build_list, and its sort, CellSort<CudaExec>::count_sort). The CPU reads its requests on the host.
template <class Exec, class F>
void for_each_requested(index_t n, const F& f, int block, const int* request) {
  if (!request) return Exec::for_each(n, f, block);
  const Strided<F> s = strided(n, f, request);
  Exec::for_each(s.threads, s, block);
}

// The sort by cell as a counting sort with atomics (the GPU's CAISSON_DEM_SORT=count): the particles of each cell
// counted, the counts' exclusive sum is cell_start, the ids scattered into their cells in any order (taking the
// counts back to zero for the next sort), then each cell's ids put in ascending order: the stable sort's result.
struct CountCells {
  const int* key;
  int* count;
  CAISSON_HD void operator()(index_t i) const { atomic_increment(&count[key[i]]); }
};
struct ScatterByCell {
  const int* key;
  const int* cell_start;
  int* count;
  int* ids_out;
  CAISSON_HD void operator()(index_t i) const {
    const int c = key[i];
    ids_out[cell_start[c] + atomic_add_integer(&count[c], -1) - 1] = int(i);
  }
};
struct SortCellIds {
  const int* cell_start;
  int* ids;
  int* sorted_keys;
  CAISSON_HD void operator()(index_t c) const {
    const int a = cell_start[c], b = cell_start[c + 1];
    for (int j = a + 1; j < b; ++j) {  // a cell holds a few particles: insertion sort
      const int v = ids[j];
      int k = j - 1;
      while (k >= a && ids[k] > v) {
        ids[k + 1] = ids[k];
        --k;
      }
      ids[k + 1] = v;
    }
    for (int j = a; j < b; ++j) sorted_keys[j] = int(c);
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
  const double fn = -c.kn * overlap - c.dn * un;  // |r.fn| = |fn| (n a unit vector): no square root for the cap
  r.fn = fn * n;
  // Carry the spring over onto the current tangent plane, keeping its length (one root of the squares' ratio instead
  // of a root of each), then stretch it.
  const double old2 = dot(xi, xi);
  Vec3 s = xi - dot(xi, n) * n;
  const double new2 = dot(s, s);
  if (new2 > 0) s = ::sqrt(old2 / new2) * s;
  s = s + dt * ut;
  Vec3 ft = (-c.kt) * s - c.dt * ut;
  const double cap = law.friction * ::fabs(fn);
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

constexpr int kTouchBatch = 8;  // ContactForces::batch: touching candidates listed before their evaluation
// The neighbour list's entries a particle (BuildNeighbourList) are sized for each system from its radii and skin
// (neighbour_list_slots, dem_system.hpp: 40 for equal spheres and a skin of 0.1 diameters, where a sphere of an FCC
// packing has 12 partners); a particle with more sets the list's overflow flag.

struct ContactForces {
  ParticleArrays p;
  const int* sorted_ids;
  const int* cell_start;
  const int* hist_partner_old;
  const Vec3* hist_xi_old;
  int* hist_partner_new;
  Vec3* hist_xi_new;
  Vec3* box_force;      // [i * kMaxBoxes + k]: force of particle i on box k (k >= walls.nboxes: zero, not written)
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
  // The id a sphere partner is known by in the history and the records: partner_id[j] (a distributed DEM's global
  // ids, grains/dem_distributed.hpp), or j itself when null.
  const int* partner_id = nullptr;
  // The neighbour list (CAISSON_DEM_LIST, BuildNeighbourList), or null: where set, the sphere candidates of particle i
  // are its list_count[i] listed partners list[lslot(i, k)], in their order, instead of the particles of its 27
  // neighbour cells (particle<BATCH, FILTER, true>); list_slots entries a particle (neighbour_list_slots).
  const int* list = nullptr;
  const int* list_count = nullptr;
  // The per-particle evaluation (operator()): 0 each touching candidate at once; 1 listed first, then evaluated in
  // batches (the same results bit for bit).
  int batch = 0;
  // 0: the external and hydrodynamic inputs are all zero (none set yet: DemSystemT::inputs_), and finish() does not
  // load them (72 bytes a particle); 1: they are added.
  int inputs = 1;
  // With the neighbour list (CUDA: CAISSON_DEM_PREFETCH): 1 or 2, each listed partner's velocity, angular velocity and
  // mass prefetched into the L1 (1) or the L2 (2) when its position is loaded, and the particle's old springs at its
  // start, so that a touching partner's second round of loads finds them near; 0: none. No effect on any value.
  int prefetch = 0, prefetch_unused = 0;  // two ints: no padding before the pointer below (the graphs' keys)
  // The layouts of the history (hist_*) and of the neighbour list: slot_n 0, rows, slot s of particle i at
  // [i * slots + s] (the CPU, the CUDA group kernels, whose lanes share a particle); slot_n the particle count,
  // slot-major, at [s * n + i] (DemSystemT::slot_major_: the CUDA functor, whose warp's threads, consecutive particles,
  // then load and store one slot side by side). The functions of the contacts take it as SM (slot_n set), at compile
  // time: no registers for a stride. The state's are rows. list_slots: the list's slots a particle (0 without one).
  int slot_n = 0, list_slots = 0;  // two ints: no padding
  template <bool SM>
  CAISSON_HD index_t hslot(index_t i, int s) const {
    return SM ? index_t(s) * slot_n + i : i * kHistorySlots + s;
  }
  template <bool SM>
  CAISSON_HD index_t lslot(index_t i, int k) const {
    return SM ? index_t(k) * slot_n + i : i * list_slots + k;
  }
  // When set: the particles in cell order in float (SortedPositions), and the candidates tested with them first, with
  // a margin that keeps every contact (near_in_float), so that most candidates cost one 16-byte load in sorted order
  // instead of an id and then the particle's position and radius; the exact test decides as before (the same contacts
  // in the same order). Set only where every position lies in the periodic range and periodic axes have 6 cells or
  // more (filter_allowed).
  const PosRadius* sorted_xr = nullptr;
  float period_f[3] = {0, 0, 0};  // float periods of the periodic axes (0: not periodic)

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

  // ---- The per-candidate work, shared by operator() (one particle per thread: CPU, and CUDA with
  // CAISSON_DEM_WARP=0) and the CUDA group kernel (contact_groups.cuh: a group of lanes per particle). ----

  // The particle whose contacts are evaluated.
  struct Self {
    Vec3 x, v, w;
    double r, m;
  };
  CAISSON_HD Self self(index_t i) const { return Self{p.x[i], p.v[i], p.w[i], p.radius[i], p.mass[i]}; }
  // The prefetches of ContactForces::prefetch: partner j's velocity, angular velocity and mass (each Vec3 by its first
  // and last component: it may straddle two lines), and the line `part` of particle i's old springs.
  CAISSON_HD CAISSON_FORCEINLINE void prefetch_line(const void* a) const {
    if (prefetch == 1) prefetch_l1(a);
    else prefetch_l2(a);
  }
  CAISSON_HD CAISSON_FORCEINLINE void prefetch_partner(int j) const {
    if (!prefetch) return;
    prefetch_line(&p.v[j].x);
    prefetch_line(&p.v[j].z);
    prefetch_line(&p.w[j].x);
    prefetch_line(&p.w[j].z);
    prefetch_line(p.mass + j);
  }
  // (Slot-major: the springs' slots lie in as many lines; the warp's loads of one slot share them: none prefetched.)
  static constexpr int kSpringLines = int(kHistorySlots * sizeof(Vec3) + 127) / 128;
  CAISSON_HD CAISSON_FORCEINLINE void prefetch_springs(index_t i, int part) const {
    if (prefetch && !slot_n)
      prefetch_line(reinterpret_cast<const char*>(hist_xi_old + i * kHistorySlots) + 128 * part);
  }

  // The tangential spring of the contact with `partner` in the last evaluation: hp is particle i's row of
  // hist_partner_old (in global memory, slot s at hp[s * slot_n] where SM, or a copy of its row); the first slot that
  // holds the partner.
  // hint: the slot this contact takes now. The contacts are visited in the same order every step, so a lasting
  // contact mostly sits in the same slot as before, and one comparison finds it instead of a scan of the row. That
  // slot is the first one holding the partner as long as no row holds a partner twice: only a periodic axis of fewer
  // than 3 cells can (its neighbour cells wrap onto one another), and there the scan alone is used.
  template <bool SM = false>
  CAISSON_HD Vec3 old_spring(const int* hp, index_t i, int partner, int hint) const {
    const bool unique = !((g.periodic[0] && g.n[0] < 3) || (g.periodic[1] && g.n[1] < 3) ||
                          (g.periodic[2] && g.n[2] < 3));
    if (unique && hint < kHistorySlots && hp[hslot<SM>(0, hint)] == partner) return hist_xi_old[hslot<SM>(i, hint)];
    for (int k = 0; k < kHistorySlots && hp[hslot<SM>(0, k)] != kNoPartner; ++k)
      if (hp[hslot<SM>(0, k)] == partner) return hist_xi_old[hslot<SM>(i, k)];
    return Vec3{};
  }

  // Skipping neighbour cells that cannot hold a contact. below[a] / above[a]: a lower bound of the squared
  // distance along axis a from x_i to any particle of the cell below / above its own: the distance to the cell
  // face, less 1e-6 of a cell for the rounding of the cell assignment (a particle clamped into a border cell lies
  // beyond its far face, further away). A cell whose bound reaches (r_i + max radius)^2 (plus 1e-9) holds no
  // contact: every one of its candidates would fail the d2 >= rs * rs test, so skipping it changes nothing.
  struct Neighbourhood {
    int c0[3];
    double below[3], above[3];
    double far;
  };
  CAISSON_HD Neighbourhood neighbourhood(const Self& s) const {
    Neighbourhood h;
    for (int a = 0; a < 3; ++a) {
      h.c0[a] = g.coord(s.x, a);
      h.below[a] = h.above[a] = 0;
      if (max_radius > 0 && (wrapped || !g.periodic[a])) {
        const double cell = 1.0 / g.inv_cell[a], u = (s.x[a] - g.lo[a]) * g.inv_cell[a] - h.c0[a];
        const double lo_gap = (u - 1e-6) * cell, hi_gap = (1 - u - 1e-6) * cell;
        h.below[a] = lo_gap > 0 ? lo_gap * lo_gap : 0;
        h.above[a] = hi_gap > 0 ? hi_gap * hi_gap : 0;
      }
    }
    const double reach = s.r + max_radius;
    h.far = max_radius > 0 ? reach * reach * (1 + 1e-9) : 1e300;
    return h;
  }
  // The neighbour cell at offset (ox, oy, oz) in -1..1, or -1 where it lies outside a non-periodic grid or is
  // skipped (the tests of the nested loops this replaced, with the same sums: bz + by, then + bx).
  CAISSON_HD int neighbour_cell(const Neighbourhood& h, int oz, int oy, int ox) const {
    int cz = h.c0[2] + oz;
    if (g.periodic[2]) cz = cz < 0 ? cz + g.n[2] : (cz >= g.n[2] ? cz - g.n[2] : cz);
    else if (cz < 0 || cz >= g.n[2]) return -1;
    const double bz = oz < 0 ? h.below[2] : (oz > 0 ? h.above[2] : 0.0);
    int cy = h.c0[1] + oy;
    if (g.periodic[1]) cy = cy < 0 ? cy + g.n[1] : (cy >= g.n[1] ? cy - g.n[1] : cy);
    else if (cy < 0 || cy >= g.n[1]) return -1;
    const double bzy = bz + (oy < 0 ? h.below[1] : (oy > 0 ? h.above[1] : 0.0));
    if (bzy >= h.far) return -1;
    int cx = h.c0[0] + ox;
    if (g.periodic[0]) cx = cx < 0 ? cx + g.n[0] : (cx >= g.n[0] ? cx - g.n[0] : cx);
    else if (cx < 0 || cx >= g.n[0]) return -1;
    if (bzy + (ox < 0 ? h.below[0] : (ox > 0 ? h.above[0] : 0.0)) >= h.far) return -1;
    return (cz * g.n[1] + cy) * g.n[0] + cx;
  }

  // A touching candidate as the spring-dashpot sees it. n: unit normal from i towards the partner; u: velocity of
  // i's contact point relative to the partner's; lever: from i's centre to the contact point; dmin: the smaller
  // diameter (the overlap ratio's scale).
  struct Touch {
    int partner;
    Vec3 n, u;
    double overlap, m_eff, lever, dmin;
  };
  // Particle i in float for near_in_float: position relative to the grid's corner, radius, and the margin. The float
  // rounding of a coordinate, of a period and of their differences is at most 2^-24 (6e-8) of their size; a partner in
  // contact lies within 2 (r + max radius) of i, or a period further across a periodic axis, so its coordinates are
  // at most i's plus that plus the periods. The margin takes 1e-6 of that size, 16 times the rounding; the factor on
  // the bound covers the rounding of the radii and the squares.
  struct SelfF {
    float x, y, z, r, margin;
  };
  CAISSON_HD SelfF self_float(const Self& s) const {
    const Vec3 d = s.x - g.lo;
    double big = ::fmax(::fmax(::fabs(d.x), ::fabs(d.y)), ::fabs(d.z)) + 4 * (s.r + max_radius);
    for (int a = 0; a < 3; ++a)
      if (g.periodic[a]) big += g.period[a];
    return SelfF{float(d.x), float(d.y), float(d.z), float(s.r), float(1e-6 * big)};
  }
  // False only where sphere_near is false for the candidate at sorted position q: its float distance exceeds the sum
  // of the radii by more than the margin. Positions in the periodic range differ by less than a period along a
  // periodic axis, so one shift gives the nearest image (near half a period either image is far beyond a contact:
  // 3 cells or more, a cell at least a diameter).
  CAISSON_HD bool near_in_float(const SelfF& s, int q) const {
    const PosRadius o = sorted_xr[q];
    float d[3] = {o.x - s.x, o.y - s.y, o.z - s.z};
    for (int a = 0; a < 3; ++a) {
      const float P = period_f[a];
      if (P > 0) d[a] = d[a] > 0.5f * P ? d[a] - P : (d[a] < -0.5f * P ? d[a] + P : d[a]);
    }
    const float rs = s.r + o.r + s.margin;
    return d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= rs * rs * 1.00001f;
  }
  // Whether sorted_xr may be used: positions in the periodic range (wrapped), periodic axes of 6 cells or more.
  CAISSON_HD bool filter_allowed() const {
    if (!wrapped) return false;
    for (int a = 0; a < 3; ++a)
      if (g.periodic[a] && g.n[a] < 6) return false;
    return true;
  }

  // Sphere j (j != i): a contact when the centres are closer than the sum of the radii (d: the separation, rs: the
  // sum, d2: |d|^2). The one test that the batch's listing and the evaluation both take.
  CAISSON_HD bool sphere_near(const Self& s, int j, Vec3& d, double& rs, double& d2) const {
    d = separation(s.x, p.x[j]);
    rs = s.r + p.radius[j];
    d2 = dot(d, d);
    return !(d2 >= rs * rs);
  }
  CAISSON_HD bool sphere_near(const Self& s, int j) const {
    Vec3 d;
    double rs, d2;
    return sphere_near(s, j, d, rs, d2);
  }
  CAISSON_HD bool sphere_touch(const Self& s, int j, Touch& t) const {
    return sphere_touch(s, j, p.x[j], p.radius[j], t);
  }
  // The same with j's position xj and radius rj loaded by the caller (the list's way); sphere_near's test.
  CAISSON_HD bool sphere_touch(const Self& s, int j, const Vec3& xj, double rj, Touch& t) const {
    const Vec3 d = separation(s.x, xj);
    const double rs = s.r + rj;
    const double d2 = dot(d, d);
    if (d2 >= rs * rs) return false;
    const double dist = ::sqrt(d2);
    const Vec3 n = (1.0 / dist) * d;
    const double overlap = rs - dist;
    const double li = s.r - 0.5 * overlap, lj = rj - 0.5 * overlap;
    t.partner = partner_id ? partner_id[j] : j;
    t.n = n;
    t.u = (s.v + cross(s.w, li * n)) - (p.v[j] + cross(p.w[j], (-lj) * n));
    t.overlap = overlap;
    t.m_eff = pair_mass(s.m, p.mass[j]);
    t.lever = li;
    t.dmin = 2 * (s.r < rj ? s.r : rj);
    return true;
  }
  // Plane k.
  CAISSON_HD bool plane_touch(const Self& s, int k, Touch& t) const {
    const PlaneWall& pw = walls.plane[k];
    const double sd = dot(s.x - pw.point, pw.normal);
    const double overlap = s.r - sd;
    if (overlap <= 0) return false;
    const Vec3 n = -pw.normal;
    const double li = s.r - 0.5 * overlap;
    t.partner = plane_partner(k);
    t.n = n;
    t.u = s.v + cross(s.w, li * n);
    t.overlap = overlap;
    t.m_eff = s.m;
    t.lever = li;
    t.dmin = 2 * s.r;
    return true;
  }
  // Box k: the nearest point of the box; a centre inside the box is pushed out through the nearest face.
  CAISSON_HD bool box_touch(const Self& s, int k, Touch& t) const {
    const BoxGeom& b = walls.box[k];
    Vec3 q;
    bool inside = true;
    for (int a = 0; a < 3; ++a) {
      double c = s.x[a];
      if (c < b.lo[a]) c = b.lo[a], inside = false;
      else if (c > b.hi[a]) c = b.hi[a], inside = false;
      q[a] = c;
    }
    Vec3 n;
    double overlap;
    if (!inside) {
      const Vec3 d = q - s.x;
      const double d2 = dot(d, d);
      if (d2 >= s.r * s.r) return false;
      const double dist = ::sqrt(d2);
      n = (1.0 / dist) * d;
      overlap = s.r - dist;
    } else {
      double best = 1e300;
      int axis = 0, side = 0;
      for (int a = 0; a < 3; ++a) {
        const double dl = s.x[a] - b.lo[a], dh = b.hi[a] - s.x[a];
        if (dl < best) best = dl, axis = a, side = -1;
        if (dh < best) best = dh, axis = a, side = 1;
      }
      n = Vec3{};
      n[axis] = -side;  // from the centre towards the wall surface it is pushed through
      overlap = s.r + best;
    }
    const double li = s.r - 0.5 * overlap;
    t.partner = box_partner(k);
    t.n = n;
    t.u = s.v + cross(s.w, li * n) - b.velocity;
    t.overlap = overlap;
    t.m_eff = s.m;
    t.lever = li;
    t.dmin = 2 * s.r;
    return true;
  }

  // The force of one contact; xi: the spring, from the last evaluation (hp: i's old partners), updated. slot: the
  // history slot the contact takes now (old_spring's hint).
  template <bool SM = false>
  CAISSON_HD ContactResult contact(const int* hp, index_t i, const Touch& t, int slot, Vec3& xi) const {
    xi = old_spring<SM>(hp, i, t.partner, slot);
    return spring_dashpot(law, t.m_eff, t.n, t.overlap, t.u, t.lever, dt, xi);
  }
  // The contact's history slot (and record, in rows), or the overflow flag past the last slot.
  template <bool SM = false>
  CAISSON_HD void store(index_t i, int slot, const Self& s, const Touch& t, const ContactResult& c,
                        const Vec3& xi) const {
    if (slot < kHistorySlots) {
      hist_partner_new[hslot<SM>(i, slot)] = t.partner;
      hist_xi_new[hslot<SM>(i, slot)] = xi;
      if (record) {
        ContactRecord& rec = record[i * kHistorySlots + slot];
        rec.i = static_cast<int>(i);
        rec.j = t.partner;
        rec.point = s.x + t.lever * t.n;
        rec.normal_force = c.fn;
        rec.tangential_force = c.ft;
        rec.overlap = t.overlap;
        rec.sliding = c.sliding;
      }
    } else {
      *overflow = 1;  // every writer stores the same value
    }
  }
  // Slot k >= the number of contacts: empty.
  template <bool SM = false>
  CAISSON_HD void clear_slot(index_t i, int k) const {
    hist_partner_new[hslot<SM>(i, k)] = kNoPartner;
    if (record) record[i * kHistorySlots + k].i = -1;
  }
  // The per-particle results, and the total force: contacts plus gravity less buoyancy (rho_f V g), external and
  // hydrodynamic inputs.
  CAISSON_HD void finish(index_t i, const Self& s, Vec3 F, Vec3 T, double fsum, double worst, int spheres) const {
    p.coordination[i] = spheres;
    p.contact_force[i] = fsum;
    p.max_overlap[i] = worst;
    const double volume = (4.0 / 3.0) * 3.14159265358979323846 * s.r * s.r * s.r;
    F += (s.m - fluid_density * volume) * gravity;
    if (inputs) {
      F += p.f_ext[i];
      F += p.f_hydro[i];
      T += p.t_hydro[i];
    }
    p.f[i] = F;
    p.t[i] = T;
  }

  // The 27 neighbour cells of h's cell (oz, oy, ox from -1 to 1) that neighbour_cell keeps, as runs of the sorted
  // particles: cells(from, to) for the sorted positions from..to-1, in that order. The kept cells of a row along x
  // are consecutive cells unless the row wraps a periodic x axis: their particles are then one run of the sorted
  // ids, visited in the same order as cell by cell (one pair of bounds loaded instead of one a cell).
  template <class Cells>
  CAISSON_HD CAISSON_FORCEINLINE void walk_cells(const Neighbourhood& h, const Cells& cells) const {
    for (int oz = -1; oz <= 1; ++oz)
      for (int oy = -1; oy <= 1; ++oy) {
        int c[3], n = 0;
        for (int ox = -1; ox <= 1; ++ox) {
          const int cell = neighbour_cell(h, oz, oy, ox);
          if (cell >= 0) c[n++] = cell;
        }
        if (n == 0) continue;
        bool run = true;
        for (int k = 1; k < n; ++k) run = run && c[k] == c[k - 1] + 1;
        if (run) cells(cell_start[c[0]], cell_start[c[n - 1] + 1]);
        else
          for (int k = 0; k < n; ++k) cells(cell_start[c[k]], cell_start[c[k] + 1]);
      }
  }

  // All contacts of particle i, in the order: spheres of the 27 neighbouring cells (oz, oy, ox from -1 to 1, the
  // cell's particles in sorted order; the same order on every backend), planes, boxes. The group kernel gives
  // the same contacts in the same slots, and the same sums in the same order. With the neighbour list (LIST) the
  // spheres come in the list's order instead: the cell walk's at the list's last build.
  // The ways through the candidates (batch, sorted_xr) chosen at run time; particle<BATCH, FILTER, LIST> has one way's
  // code only (the CUDA launch of the functor takes it: ContactPath, contact_groups.cuh). The list's ways are launched
  // as ContactPath only (DemSystemT::launch_contacts), so that the kernel of this operator carries none of their code.
  // SM: the slot-major layouts (slot_n), which only ContactPath's launches take (rows here).
  CAISSON_HD void operator()(index_t i) const {
    if (batch) sorted_xr ? particle<true, true>(i) : particle<true, false>(i);
    else sorted_xr ? particle<false, true>(i) : particle<false, false>(i);
  }
  template <bool BATCH, bool FILTER, bool LIST = false, bool SM = false>
  CAISSON_HD CAISSON_FORCEINLINE void particle(index_t i) const {
    static_assert(!(FILTER && LIST), "the float test is for candidates in cell order, the list holds particle ids");
    const Self s = self(i);
    const int* hp = hist_partner_old + hslot<SM>(i, 0);
    Vec3 F{}, T{};
    double fsum = 0, worst = 0;
    int slot = 0, spheres = 0;

    auto add = [&](const Touch& t) {
      Vec3 xi;
      const ContactResult c = contact<SM>(hp, i, t, slot, xi);
      const Vec3 fc = c.fn + c.ft;
      F += fc;
      T += c.torque;
      fsum += length(fc);
      const double ratio = t.overlap / t.dmin;
      worst = worst > ratio ? worst : ratio;
      store<SM>(i, slot, s, t, c, xi);
      ++slot;
      return fc;
    };

    // With batch, the candidates are first only tested (sphere_near) and the touching ones listed, up to kTouchBatch;
    // a full list and the last one are then evaluated in their order: the same contacts, slots and sums. On the GPU
    // the lanes of a warp then run the contacts' arithmetic side by side (about 7 of some 30 candidates touch, and
    // unlisted a warp steps through the contact path at nearly every candidate that touches in any of its lanes).
    int touching[BATCH ? kTouchBatch : 1];
    int listed = 0;
    auto evaluate = [&] {
      if constexpr (BATCH) {
        for (int k = 0; k < listed; ++k) {
          Touch t;
          if (!sphere_touch(s, touching[k], t)) continue;  // passes: sphere_near, as listed
          add(t);
          ++spheres;
        }
        listed = 0;
      }
    };
    auto candidate = [&](int j) {  // sphere j != i
      if constexpr (BATCH) {
        if (!sphere_near(s, j)) return;
        touching[listed++] = j;
        if (listed == kTouchBatch) evaluate();
      } else {
        Touch t;
        if (!sphere_touch(s, j, t)) return;
        add(t);
        ++spheres;
      }
    };
    if constexpr (LIST && !BATCH) {
      // Each partner's id, position and radius loaded one partner ahead, before the previous partner's contact is
      // evaluated and stored: the loads wait alongside that arithmetic instead of after it (the compiler may not move
      // them past the stores). H200, 10^6 grains: the step 1151 instead of 1170 us (session 25).
      const int* row = list + lslot<SM>(i, 0);
      const int m = list_count[i];
      for (int part = 0; part < kSpringLines; ++part) prefetch_springs(i, part);
      int jn = m > 0 ? row[0] : int(i);  // the next partner (i itself where there is none: loads that go unused)
      Vec3 xn = p.x[jn];
      double rn = p.radius[jn];
      prefetch_partner(jn);
      for (int k = 0; k < m; ++k) {
        const int j = jn;
        const Vec3 xj = xn;
        const double rj = rn;
        if (k + 1 < m) {
          jn = row[lslot<SM>(0, k + 1)];
          xn = p.x[jn];
          rn = p.radius[jn];
          prefetch_partner(jn);
        }
        Touch t;
        if (!sphere_touch(s, j, xj, rj, t)) continue;
        add(t);
        ++spheres;
      }
    } else if constexpr (LIST) {
      const int* row = list + lslot<SM>(i, 0);
      const int m = list_count[i];
      for (int k = 0; k < m; ++k) candidate(row[lslot<SM>(0, k)]);
    } else {
      const SelfF sf = FILTER ? self_float(s) : SelfF{};
      walk_cells(neighbourhood(s), [&](int from, int to) {  // the sorted particles from..to-1
        for (int q = from; q < to; ++q) {
          if constexpr (FILTER)
            if (!near_in_float(sf, q)) continue;
          const int j = sorted_ids[q];
          if (j == i) continue;
          candidate(j);
        }
      });
    }
    evaluate();
    for (int k = 0; k < walls.nplanes; ++k) {
      Touch t;
      if (plane_touch(s, k, t)) add(t);
    }
    for (int k = 0; k < walls.nboxes; ++k) {
      Touch t;
      box_force[i * kMaxBoxes + k] = Vec3{};
      if (box_touch(s, k, t)) box_force[i * kMaxBoxes + k] = -add(t);
    }
    for (int k = slot; k < kHistorySlots; ++k) clear_slot<SM>(i, k);
    finish(i, s, F, T, fsum, worst, spheres);
  }
};

// The functor with one way through the candidates compiled in (ContactForces::particle): the CUDA launch's kernel
// then holds that way's code and registers only.
template <bool BATCH, bool FILTER, bool LIST = false, bool SM = false>
struct ContactPath {
  ContactForces k;
  CAISSON_HD void operator()(index_t i) const { k.template particle<BATCH, FILTER, LIST, SM>(i); }
};

// The neighbour list (a Verlet list, CAISSON_DEM_LIST; dem_impl.hpp launches both kernels every step, with no host
// round trip): the partners of each particle closer than the sum of the radii plus a skin, found by the cell walk of
// ContactForces, and kept until some particle has moved more than half the skin since the list was built. Until
// then no pair outside the list can touch: a pair apart by more than r_i + r_j + skin at the build has come closer by
// at most the skin. The rebuild requests: flags[p] for the steps of parity p (the history index at the step's
// start: consecutive steps alternate, and so do the steps of a replayed graph), written by list_check and read
// by the build; each check clears the other parity's request, which the step before it has read, so no reset kernel
// is needed. flags[2] counts the builds.

// The list of particle i where the check asked for it (or always): the cell walk of ContactForces::particle, in its
// order, over a reach enlarged by the skin (k.max_radius holds the largest radius plus the skin, and the grid's
// cells are at least the largest diameter plus the skin, so the 27 cells hold every partner within it), listing
// each sphere j != i closer than r_i + r_j + skin (and 1e-9 of its square, against the rounding of the distances);
// the particle's position is kept in x_ref. More than k.list_slots partners set *overflow (the host reports it).
struct BuildNeighbourList {
  ContactForces k;  // after the sort: sorted_ids and cell_start current
  double skin;
  int* list;   // entry m of particle i at k.lslot(i, m) (ContactForces::slot_n: rows or slot-major)
  int* count;  // [i]
  Vec3* x_ref;
  int* flags;
  int* overflow;
  int parity;
  int always;  // 1: a build forced, whatever the flags say: both requests cleared (nothing reads them meanwhile)
  CAISSON_HD void operator()(index_t i) const {  // launched only where a build is asked for (DemSystemT::build_list)
    if (i == 0) {
      ++flags[2];
      if (always) flags[0] = flags[1] = 0;
    }
    const ContactForces::Self s = k.self(i);
    const bool sm = k.slot_n != 0;
    int m = 0;
    k.walk_cells(k.neighbourhood(s), [&](int from, int to) {
      for (int q = from; q < to; ++q) {
        const int j = k.sorted_ids[q];
        if (j == i) continue;
        const Vec3 d = k.separation(s.x, k.p.x[j]);
        const double reach = s.r + k.p.radius[j] + skin;
        if (dot(d, d) >= reach * reach * (1 + 1e-9)) continue;
        if (m < k.list_slots) list[sm ? k.lslot<true>(i, m) : k.lslot<false>(i, m)] = j;
        else *overflow = 1;  // every writer stores the same value
        ++m;
      }
    });
    count[i] = m < k.list_slots ? m : k.list_slots;
    x_ref[i] = s.x;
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
