// DistributedDem (grains/dem_distributed.hpp): grains owned by x-slab, ghosts near the faces, migration with the
// whole state. The kernels are DemSystemT's (grains/kernels.hpp), applied to the owned grains of the local arrays;
// the steps are DemSystemT::run_steps' with the exchanges between the drift and the force evaluation.
#include "grains/dem_distributed.hpp"
#include <omp.h>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <fmt/format.h>
#include "core/error.hpp"
#include "grains/kernels.hpp"

namespace caisson {

namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
constexpr double kPi = 3.14159265358979323846;
constexpr int kParallelMin = 4096;  // DemSystemT's: smaller sets run serially

// f(i) for i in [0, n): serially below kParallelMin; each index writes only its own entries (any schedule).
template <class F>
void for_each(int n, const F& f, int grain = 64) {
  if (n < kParallelMin || omp_get_max_threads() == 1 || omp_in_parallel()) {
    for (int i = 0; i < n; ++i) f(index_t(i));
    return;
  }
#pragma omp parallel for schedule(dynamic, grain)
  for (int i = 0; i < n; ++i) f(index_t(i));
}

std::string to_bytes(const std::vector<double>& v) {
  return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(double));
}
std::vector<double> from_bytes(const std::string& s) {
  std::vector<double> v(s.size() / sizeof(double));
  if (!v.empty()) std::memcpy(v.data(), s.data(), v.size() * sizeof(double));
  return v;
}
double* put(double* o, const Vec3& a) {
  o[0] = a.x, o[1] = a.y, o[2] = a.z;
  return o + 3;
}
const double* get(const double* i, Vec3& a) {
  a = Vec3{i[0], i[1], i[2]};
  return i + 3;
}

// DemSums as a row of doubles (the gather), and back.
constexpr int kSumsWidth = 16;
void put_sums(double* o, const DemSums& s) {
  *o++ = s.kinetic_translational, *o++ = s.kinetic_rotational;
  o = put(o, s.momentum);
  o = put(o, s.angular_momentum);
  *o++ = s.max_speed, *o++ = s.max_overlap_ratio, *o++ = s.contact_force_sum, *o++ = s.speed_sum;
  *o++ = s.hydro_force_sum, *o++ = s.coordination_sum, *o++ = s.max_displacement, *o++ = s.count;
}
DemSums get_sums(const double* i) {
  DemSums s;
  s.kinetic_translational = *i++, s.kinetic_rotational = *i++;
  i = get(i, s.momentum);
  i = get(i, s.angular_momentum);
  s.max_speed = *i++, s.max_overlap_ratio = *i++, s.contact_force_sum = *i++, s.speed_sum = *i++;
  s.hydro_force_sum = *i++, s.coordination_sum = *i++, s.max_displacement = *i++, s.count = *i++;
  return s;
}

}  // namespace

struct DistributedDem::Impl {
  const Communicator& comm;
  DemConfig cfg;
  ContactLaw law;
  GridGeom grid;
  std::vector<BoxWall> boxes;
  double box_fz[kMaxBoxes] = {0, 0, 0, 0};
  int N = 0;
  double rmax = 0, halo = 0;
  std::vector<double> edge;  // ranks + 1
  std::vector<int> peers;    // the ranks whose slab lies within the halo of this one's, ascending
  // The static part of the bed, by global id (every rank).
  std::vector<double> g_radius, g_mass, g_inv_mass, g_inv_inertia;
  // Local: owned [0, n_own), ghosts [n_own, n_own + n_ghost), each in ascending global id.
  int n_own = 0, n_ghost = 0;
  std::vector<int> gid, ghost_owner;
  std::vector<double> radius, mass, inv_mass, inv_inertia, contact_force, max_overlap;
  std::vector<Vec3> x, v, w, f, t, disp, f_ext, f_hydro, t_hydro, box_force;
  std::vector<int> coordination;
  std::vector<int> hp[2];   // history partners (global ids), [i * kHistorySlots + slot]; current: hist
  std::vector<Vec3> hx[2];  // history springs
  int hist = 0;
  std::vector<int> keys, scratch, sids, cell_start, order;
  int overflow = 0;
  long long steps = 0;
  int wrapped = 0;
  bool ghosts_fresh = false;
  Traffic traffic;
  std::vector<int> owned_cache;

  Impl(const DemConfig& c, const Spheres& s, const Communicator& cm, std::vector<double> edges, double dx)
      : comm(cm), cfg(c), boxes(c.boxes), edge(std::move(edges)) {
    check_dem_config(c, s, "dem");
    if (int(edge.size()) != comm.size() + 1)
      throw InputError(fmt::format("dem: {} slab edges for {} ranks", edge.size(), comm.size()));
    law = make_contact_law(c.collision_time, c.restitution, c.friction, c.poisson);
    N = int(s.size());
    g_radius = s.radius;
    g_mass.resize(size_t(N)), g_inv_mass.resize(size_t(N)), g_inv_inertia.resize(size_t(N));
    for (int i = 0; i < N; ++i) {  // DemSystemT's expressions
      const double r = s.radius[size_t(i)];
      g_mass[size_t(i)] = s.density[size_t(i)] * (4.0 / 3.0) * kPi * r * r * r;
      g_inv_mass[size_t(i)] = 1.0 / g_mass[size_t(i)];
      g_inv_inertia[size_t(i)] = 1.0 / (0.4 * g_mass[size_t(i)] * r * r);
      rmax = std::max(rmax, r);
    }
    build_grid(std::max(c.cell_size, 2 * rmax));
    halo = std::max(2 * rmax, rmax + dx) + 0.1 * rmax;
    const int R = comm.size(), me = comm.rank();
    for (int r = 0; r < R; ++r)
      if (r != me && slabs_near(std::min(r, me), std::max(r, me))) peers.push_back(r);
    for (int i = 0; i < N; ++i)
      if (owner_of(s.position[size_t(i)]) == me) {
        const int l = n_own++;
        resize(n_own);
        gid[size_t(l)] = i;
        x[size_t(l)] = s.position[size_t(i)], v[size_t(l)] = s.velocity[size_t(i)];
        w[size_t(l)] = s.angular_velocity[size_t(i)];
        statics(l);
        for (int q = 0; q < kHistorySlots; ++q)
          hp[0][size_t(l) * kHistorySlots + size_t(q)] = hp[1][size_t(l) * kHistorySlots + size_t(q)] = kNoPartner;
      }
    set_planes(c.planes);
    // Forces at t = 0 (no motion yet, so the springs do not stretch), as DemSystemT's constructor.
    build_ghosts();
    forces(0.0);
    if (any_free_box()) update_box_forces();
    check_overflow();
  }

  // ---- geometry of the slabs ----
  double period() const { return cfg.hi.x - cfg.lo.x; }
  double wrap(double c) const {
    if (!cfg.periodic[0]) return c;
    const double L = period();
    return c - L * std::floor((c - cfg.lo.x) / L);
  }
  int owner_of(const Vec3& p) const {
    const double c = wrap(p.x);
    int lo = 0, hi = int(edge.size()) - 2;  // the last slab whose start is <= c (below the first: the first)
    while (lo < hi) {
      const int mid = (lo + hi + 1) / 2;
      if (edge[size_t(mid)] <= c) lo = mid;
      else hi = mid - 1;
    }
    return lo;
  }
  double slab_distance(double c, int s) const {
    c = wrap(c);
    auto d1 = [&](double y) { return std::max({0.0, edge[size_t(s)] - y, y - edge[size_t(s) + 1]}); };
    double d = d1(c);
    if (cfg.periodic[0]) d = std::min({d, d1(c - period()), d1(c + period())});
    return d;
  }
  // Slabs a < b within the halo of each other (one expression for both ranks: the relation is symmetric).
  bool slabs_near(int a, int b) const {
    double d = std::max(0.0, edge[size_t(b)] - edge[size_t(a) + 1]);
    if (cfg.periodic[0]) d = std::min(d, std::max(0.0, (edge[size_t(a)] + period()) - edge[size_t(b) + 1]));
    return d < halo;
  }
  int peer_index(int r) const {
    for (size_t p = 0; p < peers.size(); ++p)
      if (peers[p] == r) return int(p);
    return -1;
  }

  void build_grid(double cell) {
    grid = dem_cell_grid(cfg, cell);
    cell_start.assign(size_t(grid.cells()) + 1, 0);
  }

  // ---- the local arrays ----
  template <class F>
  void each_array(F&& fn) {
    fn(gid, 1), fn(radius, 1), fn(mass, 1), fn(inv_mass, 1), fn(inv_inertia, 1);
    fn(x, 1), fn(v, 1), fn(w, 1), fn(f, 1), fn(t, 1), fn(disp, 1), fn(f_ext, 1), fn(f_hydro, 1), fn(t_hydro, 1);
    fn(coordination, 1), fn(contact_force, 1), fn(max_overlap, 1), fn(box_force, kMaxBoxes);
    fn(hp[0], kHistorySlots), fn(hp[1], kHistorySlots), fn(hx[0], kHistorySlots), fn(hx[1], kHistorySlots);
  }
  void resize(int n) {
    each_array([&](auto& a, int s) { a.resize(size_t(n) * size_t(s)); });
    keys.resize(size_t(n)), scratch.resize(size_t(n)), sids.resize(size_t(n));
  }
  void move(int from, int to) {
    each_array([&](auto& a, int s) {
      std::copy(a.begin() + long(from) * s, a.begin() + long(from + 1) * s, a.begin() + long(to) * s);
    });
  }
  void permute_owned(const std::vector<int>& perm) {  // entry k takes entry perm[k]
    each_array([&](auto& a, int s) {
      auto b = a;
      for (size_t k = 0; k < perm.size(); ++k)
        std::copy(b.begin() + long(perm[k]) * s, b.begin() + long(perm[k] + 1) * s, a.begin() + long(k) * s);
    });
  }
  void statics(int l) {
    const size_t g = size_t(gid[size_t(l)]);
    radius[size_t(l)] = g_radius[g], mass[size_t(l)] = g_mass[g];
    inv_mass[size_t(l)] = g_inv_mass[g], inv_inertia[size_t(l)] = g_inv_inertia[g];
  }
  ParticleArrays arrays() {
    return ParticleArrays{x.data(), v.data(), w.data(), f.data(), t.data(), disp.data(), radius.data(), mass.data(),
                          inv_mass.data(), inv_inertia.data(), f_ext.data(), f_hydro.data(), t_hydro.data(),
                          coordination.data(), contact_force.data(), max_overlap.data()};
  }
  WallSet wall_set() const {
    WallSet ws;
    ws.nplanes = int(cfg.planes.size());
    for (int k = 0; k < ws.nplanes; ++k) ws.plane[k] = cfg.planes[size_t(k)];
    ws.nboxes = int(boxes.size());
    for (int k = 0; k < ws.nboxes; ++k)
      ws.box[k] = BoxGeom{boxes[size_t(k)].lo, boxes[size_t(k)].hi, Vec3{0, 0, boxes[size_t(k)].velocity_z}};
    return ws;
  }
  void set_planes(const std::vector<PlaneWall>& planes) {
    if (planes.size() > size_t(kMaxPlanes))
      throw InputError(fmt::format("dem: {} planes (at most {})", planes.size(), kMaxPlanes));
    cfg.planes = planes;
  }
  // Local index of global id g among the owned grains (first) or the ghosts; -1 when absent.
  int find_owned(int g) const {
    auto b = gid.begin(), e = gid.begin() + n_own;
    auto it = std::lower_bound(b, e, g);
    return it != e && *it == g ? int(it - gid.begin()) : -1;
  }
  int find_ghost(int g) const {
    auto b = gid.begin() + n_own, e = gid.begin() + n_own + n_ghost;
    auto it = std::lower_bound(b, e, g);
    return it != e && *it == g ? int(it - gid.begin()) : -1;
  }

  // ---- the whole state of an owned grain as a row (migration, gathers) ----
  static constexpr int kFull = 1 + 27 + 3 + 3 * kMaxBoxes + 4 * kHistorySlots;
  void pack_full(int i, double* o) const {
    *o++ = gid[size_t(i)];
    for (const std::vector<Vec3>* a : {&x, &v, &w, &f, &t, &disp, &f_ext, &f_hydro, &t_hydro}) o = put(o, (*a)[size_t(i)]);
    *o++ = coordination[size_t(i)], *o++ = contact_force[size_t(i)], *o++ = max_overlap[size_t(i)];
    for (int k = 0; k < kMaxBoxes; ++k) o = put(o, box_force[size_t(i) * kMaxBoxes + size_t(k)]);
    const size_t h = size_t(i) * kHistorySlots;
    for (int s = 0; s < kHistorySlots; ++s) *o++ = hp[hist][h + size_t(s)];
    // The springs of empty slots are left-overs of older evaluations, never read: written as zero.
    for (int s = 0; s < kHistorySlots; ++s)
      o = put(o, hp[hist][h + size_t(s)] == kNoPartner ? Vec3{} : hx[hist][h + size_t(s)]);
  }
  void unpack_full(const double* in, int i) {
    gid[size_t(i)] = int(*in++);
    for (std::vector<Vec3>* a : {&x, &v, &w, &f, &t, &disp, &f_ext, &f_hydro, &t_hydro}) in = get(in, (*a)[size_t(i)]);
    coordination[size_t(i)] = int(*in++), contact_force[size_t(i)] = *in++, max_overlap[size_t(i)] = *in++;
    for (int k = 0; k < kMaxBoxes; ++k) in = get(in, box_force[size_t(i) * kMaxBoxes + size_t(k)]);
    const size_t h = size_t(i) * kHistorySlots;
    for (int s = 0; s < kHistorySlots; ++s) hp[hist][h + size_t(s)] = int(*in++);
    for (int s = 0; s < kHistorySlots; ++s) in = get(in, hx[hist][h + size_t(s)]);
    statics(i);
  }

  // ---- messages ----
  // out[p] to peers[p], in[p] from peers[p]: the counts first, then the rows (an empty list sends nothing).
  void exchange_rows(const std::vector<std::vector<double>>& out, std::vector<std::vector<double>>& in,
                     double& bytes) const {
    const Clock::time_point t0 = Clock::now();
    const size_t P = peers.size();
    std::vector<long long> send_n(P), recv_n(P, 0);
    std::vector<Communicator::Send> s;
    std::vector<Communicator::Recv> r;
    for (size_t p = 0; p < P; ++p) {
      send_n[p] = (long long)out[p].size();
      s.push_back({peers[p], &send_n[p], sizeof(long long)});
      r.push_back({peers[p], &recv_n[p], sizeof(long long)});
    }
    comm.exchange(s, r);
    in.assign(P, {});
    s.clear(), r.clear();
    for (size_t p = 0; p < P; ++p) {
      in[p].resize(size_t(recv_n[p]));
      if (!out[p].empty()) s.push_back({peers[p], out[p].data(), out[p].size() * sizeof(double)});
      if (!in[p].empty()) r.push_back({peers[p], in[p].data(), in[p].size() * sizeof(double)});
      bytes += double(out[p].size() * sizeof(double) + sizeof(long long));
    }
    comm.exchange(s, r);
    const_cast<Traffic&>(traffic).exchange_s += since(t0);
  }
  // Every rank's rows at every rank, in rank order.
  std::vector<double> allgather(const std::vector<double>& mine) const {
    const std::vector<std::string> parts = comm.gather(to_bytes(mine), 0);
    std::string all;
    for (const std::string& p : parts) all += p;
    comm.broadcast(all, 0);
    return from_bytes(all);
  }
  // Rows of `width` doubles whose first is a global id, from every rank, at every rank in ascending id (stable:
  // rows of one id keep their rank's order).
  std::vector<double> gather_sorted(const std::vector<double>& rows, int width) const {
    const Clock::time_point t0 = Clock::now();
    const std::vector<std::string> parts = comm.gather(to_bytes(rows), 0);
    std::string all;
    if (comm.root()) {
      std::vector<double> cat;
      for (const std::string& p : parts) {
        const std::vector<double> v = from_bytes(p);
        cat.insert(cat.end(), v.begin(), v.end());
      }
      const size_t n = cat.size() / size_t(width);
      std::vector<size_t> idx(n);
      std::iota(idx.begin(), idx.end(), size_t(0));
      std::stable_sort(idx.begin(), idx.end(),
                       [&](size_t a, size_t b) { return cat[a * size_t(width)] < cat[b * size_t(width)]; });
      std::vector<double> sorted(cat.size());
      for (size_t k = 0; k < n; ++k)
        std::copy(cat.begin() + long(idx[k] * size_t(width)), cat.begin() + long((idx[k] + 1) * size_t(width)),
                  sorted.begin() + long(k * size_t(width)));
      all = to_bytes(sorted);
    }
    comm.broadcast(all, 0);
    const_cast<Traffic&>(traffic).gather_s += since(t0);
    return from_bytes(all);
  }
  // One row per grain, every grain once (ids 0..N-1): the whole system's values.
  std::vector<double> gather_all(const std::vector<double>& rows, int width) const {
    std::vector<double> a = gather_sorted(rows, width);
    if (a.size() != size_t(N) * size_t(width))
      throw std::logic_error(fmt::format("dem: the ranks own {} grains of {}", a.size() / size_t(width), N));
    for (int g = 0; g < N; ++g)
      if (int(a[size_t(g) * size_t(width)]) != g) throw std::logic_error(fmt::format("dem: grain {} owned twice or never", g));
    return a;
  }
  template <class F>
  std::vector<double> owned_rows(int width, const F& fill) const {
    std::vector<double> rows(static_cast<size_t>(n_own) * size_t(width));
    for (int i = 0; i < n_own; ++i) {
      rows[size_t(i) * size_t(width)] = gid[size_t(i)];
      fill(i, &rows[size_t(i) * size_t(width) + 1]);
    }
    return rows;
  }

  // ---- migration and ghosts ----
  void migrate() {
    const Clock::time_point t0 = Clock::now();
    const int me = comm.rank();
    std::vector<std::vector<double>> out(peers.size()), in;
    std::vector<int> dest(static_cast<size_t>(n_own));
    long long leaving = 0;
    for (int i = 0; i < n_own; ++i) {
      const int o = owner_of(x[size_t(i)]);
      dest[size_t(i)] = o;
      if (o == me) continue;
      const int p = peer_index(o);
      if (p < 0) {  // farther than the halo in one DEM step: the other ranks cannot be told in time
        std::fprintf(stderr, "caisson: dem step %lld: grain %d moved from rank %d's slab to rank %d's, farther than "
                     "the halo (%.4g) in one DEM step; the DEM is unstable\n", steps, gid[size_t(i)], me, o, halo);
        comm.abort(3);
      }
      std::vector<double>& row = out[size_t(p)];
      row.resize(row.size() + kFull);
      pack_full(i, row.data() + row.size() - kFull);
      ++leaving;
    }
    exchange_rows(out, in, traffic.migrate_bytes);
    n_ghost = 0;
    int k = 0;
    for (int i = 0; i < n_own; ++i)
      if (dest[size_t(i)] == me) {
        if (k != i) move(i, k);
        ++k;
      }
    size_t arriving = 0;
    for (const auto& r : in) arriving += r.size() / kFull;
    n_own = k;
    resize(n_own + int(arriving));
    for (const auto& r : in)
      for (size_t q = 0; q < r.size(); q += kFull) unpack_full(&r[q], n_own++);
    if (arriving > 0) {
      std::vector<int> perm(static_cast<size_t>(n_own));
      std::iota(perm.begin(), perm.end(), 0);
      std::sort(perm.begin(), perm.end(), [&](int a, int b) { return gid[size_t(a)] < gid[size_t(b)]; });
      permute_owned(perm);
    }
    traffic.migrated += leaving;
    traffic.migrate_s += since(t0);
  }

  static constexpr int kGhost = 10;  // id, x, v, w
  void build_ghosts() {
    const Clock::time_point t0 = Clock::now();
    std::vector<std::vector<double>> out(peers.size()), in;
    for (int i = 0; i < n_own; ++i)
      for (size_t p = 0; p < peers.size(); ++p)
        if (slab_distance(x[size_t(i)].x, peers[p]) < halo) {
          std::vector<double>& row = out[p];
          row.push_back(gid[size_t(i)]);
          double o[9];
          put(put(put(o, x[size_t(i)]), v[size_t(i)]), w[size_t(i)]);
          row.insert(row.end(), o, o + 9);
        }
    exchange_rows(out, in, traffic.ghost_bytes);
    struct G { int id, owner; const double* row; };
    std::vector<G> all;
    for (size_t p = 0; p < in.size(); ++p)
      for (size_t q = 0; q < in[p].size(); q += kGhost) all.push_back(G{int(in[p][q]), peers[p], &in[p][q]});
    std::sort(all.begin(), all.end(), [](const G& a, const G& b) { return a.id < b.id; });
    n_ghost = int(all.size());
    resize(n_own + n_ghost);
    ghost_owner.resize(size_t(n_ghost));
    for (int k = 0; k < n_ghost; ++k) {
      const int l = n_own + k;
      gid[size_t(l)] = all[size_t(k)].id;
      ghost_owner[size_t(k)] = all[size_t(k)].owner;
      const double* r = all[size_t(k)].row + 1;
      r = get(r, x[size_t(l)]);
      r = get(r, v[size_t(l)]);
      get(r, w[size_t(l)]);
      statics(l);
    }
    ghosts_fresh = true;
    ++traffic.ghost_exchanges;
    traffic.ghosts_sum += n_ghost;
    traffic.ghost_s += since(t0);
  }

  // ---- forces ----
  // The cell order of the local grains: by cell, ascending global id within a cell (owned and ghosts merged).
  void sort_by_cell() {
    const int n = n_own + n_ghost, cells = grid.cells();
    for (int k = 0; k < n; ++k) keys[size_t(k)] = grid.cell_of(x[size_t(k)]);
    order.resize(size_t(n));
    std::merge(gid.begin(), gid.begin() + n_own, gid.begin() + n_own, gid.begin() + n, order.begin());
    // order holds ids: turn them into local indices (ids are distinct)
    {
      int a = 0, b = n_own;
      for (int k = 0; k < n; ++k)
        order[size_t(k)] = (a < n_own && gid[size_t(a)] == order[size_t(k)]) ? a++ : b++;
    }
    std::fill(cell_start.begin(), cell_start.end(), 0);
    for (int k = 0; k < n; ++k) ++cell_start[size_t(keys[size_t(k)]) + 1];
    for (int c = 0; c < cells; ++c) cell_start[size_t(c) + 1] += cell_start[size_t(c)];
    for (int k = 0; k < n; ++k) {
      const int l = order[size_t(k)];
      sids[size_t(cell_start[size_t(keys[size_t(l)])]++)] = l;
    }
    for (int c = cells; c > 0; --c) cell_start[size_t(c)] = cell_start[size_t(c) - 1];
    cell_start[0] = 0;
  }
  ContactForces kernel(const ParticleArrays& p, double dt) {
    const int cur = hist;
    ContactForces k{p, sids.data(), cell_start.data(), hp[cur].data(), hx[cur].data(), hp[1 - cur].data(),
                    hx[1 - cur].data(), box_force.data(), &overflow, nullptr, grid, wall_set(), law, cfg.gravity,
                    cfg.fluid_density, dt};
    k.max_radius = rmax;
    k.wrapped = wrapped;
    k.partner_id = gid.data();
    return k;
  }
  void forces(double dt) {
    if (n_own + n_ghost > 0) {
      sort_by_cell();
      const ContactForces k = kernel(arrays(), dt);
      for_each(n_own, k);
    }
    hist = 1 - hist;
  }
  void forces_at_rest() {
    build_ghosts();
    forces(0.0);
  }
  void check_overflow() {
    if (comm.any(overflow != 0))
      throw InstabilityError(fmt::format(
          "dem step {}: a particle has more than {} contacts (history slots); overlaps are far too large", steps,
          kHistorySlots));
  }

  // ---- boxes ----
  bool any_free_box() const {
    for (auto& b : boxes)
      if (b.free_z) return true;
    return false;
  }
  // The force of the spheres on every box, summed over the grains in global id order (DemSystemT's serial sum in
  // particle order; grains without a box contact left out: they add zeros).
  std::array<Vec3, kMaxBoxes> box_sums() const {
    constexpr int width = 1 + 3 * kMaxBoxes;
    std::vector<double> rows;
    for (int i = 0; i < n_own; ++i) {
      bool any = false;
      for (int k = 0; k < kMaxBoxes; ++k) {
        const Vec3& b = box_force[size_t(i) * kMaxBoxes + size_t(k)];
        any = any || b.x != 0 || b.y != 0 || b.z != 0;
      }
      if (!any) continue;
      rows.push_back(gid[size_t(i)]);
      for (int k = 0; k < kMaxBoxes; ++k) {
        double o[3];
        put(o, box_force[size_t(i) * kMaxBoxes + size_t(k)]);
        rows.insert(rows.end(), o, o + 3);
      }
    }
    const std::vector<double> all = gather_sorted(rows, width);
    std::array<Vec3, kMaxBoxes> s{};
    for (size_t q = 0; q < all.size(); q += width)
      for (int k = 0; k < kMaxBoxes; ++k) {
        Vec3 b;
        get(&all[q + 1 + 3 * size_t(k)], b);
        s[size_t(k)] += b;
      }
    return s;
  }
  void update_box_forces() {
    const std::array<Vec3, kMaxBoxes> s = box_sums();
    for (size_t k = 0; k < boxes.size(); ++k) box_fz[k] = s[k].z;
  }
  void kick_boxes(double kick) {
    for (size_t k = 0; k < boxes.size(); ++k)
      if (boxes[k].free_z) boxes[k].velocity_z += kick * (box_fz[k] + boxes[k].applied_force_z) / boxes[k].mass;
  }
  void move_boxes(double kick, double dt) {
    kick_boxes(kick);
    for (auto& b : boxes) b.lo.z += dt * b.velocity_z, b.hi.z += dt * b.velocity_z;
  }

  // ---- the steps (DemSystemT::run_steps, with the exchanges) ----
  void run_steps(int n) {
    const double dt = cfg.dt;
    for (int s = 0; s < n; ++s) {
      const double kick = s == 0 ? 0.5 * dt : dt;
      const KickDrift kd{arrays(), kick, dt, grid, keys.data(), scratch.data()};
      for_each(n_own, kd, 512);
      wrapped = 1;
      move_boxes(kick, dt);
      migrate();
      build_ghosts();
      forces(dt);
      if (any_free_box()) update_box_forces();
      ++steps;
    }
    if (n > 0) {
      const Kick k{arrays(), 0.5 * dt};
      for_each(n_own, k, 512);
      kick_boxes(0.5 * dt);
      ghosts_fresh = false;  // their velocities lag the last half kick
      check_overflow();
    }
  }

  void adjust(std::vector<Vec3>& input, const std::vector<Vec3>& value, std::vector<Vec3>& total) {
    for (int i = 0; i < n_own; ++i) {
      const Vec3& nv = value[size_t(gid[size_t(i)])];
      total[size_t(i)] = total[size_t(i)] + (nv - input[size_t(i)]);
      input[size_t(i)] = nv;
    }
  }
  void require_size(size_t n, const char* what) const {
    if (n != size_t(N)) throw InputError(fmt::format("dem: {} for {} particles, expected {}", what, n, N));
  }

  // ---- state in and out ----
  DemState scalars() const {
    DemState s;
    s.steps = steps;
    s.wrapped = wrapped;
    s.boxes = boxes;
    for (int k = 0; k < kMaxBoxes; ++k) s.box_force_z[size_t(k)] = box_fz[k];
    s.gravity = cfg.gravity;
    s.planes = cfg.planes;
    return s;
  }
  // Rows of kFull (pack_full's layout) into the arrays of a DemState.
  void rows_to_state(const std::vector<double>& rows, DemState& s) const {
    const size_t n = rows.size() / kFull;
    s.radius.resize(n), s.position.resize(n), s.velocity.resize(n), s.angular_velocity.resize(n);
    s.force.resize(n), s.torque.resize(n), s.displacement.resize(n), s.external_force.resize(n);
    s.hydro_force.resize(n), s.hydro_torque.resize(n), s.coordination.resize(n), s.contact_force_sum.resize(n);
    s.max_overlap.resize(n), s.box_force.resize(n * kMaxBoxes), s.history_partner.resize(n * kHistorySlots);
    s.history_spring.resize(n * kHistorySlots);
    s.id.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const double* in = &rows[i * kFull];
      s.id[i] = int(*in++);
      s.radius[i] = g_radius[size_t(s.id[i])];
      for (std::vector<Vec3>* a : {&s.position, &s.velocity, &s.angular_velocity, &s.force, &s.torque,
                                   &s.displacement, &s.external_force, &s.hydro_force, &s.hydro_torque})
        in = get(in, (*a)[i]);
      s.coordination[i] = int(*in++), s.contact_force_sum[i] = *in++, s.max_overlap[i] = *in++;
      for (int k = 0; k < kMaxBoxes; ++k) in = get(in, s.box_force[i * kMaxBoxes + size_t(k)]);
      for (int q = 0; q < kHistorySlots; ++q) s.history_partner[i * kHistorySlots + size_t(q)] = int(*in++);
      for (int q = 0; q < kHistorySlots; ++q) in = get(in, s.history_spring[i * kHistorySlots + size_t(q)]);
    }
  }
  // The entries `take` of a DemState (ids: `ids[k]` the global id of entry take[k]) become the owned grains.
  void state_to_owned(const DemState& s, const std::vector<int>& take, const std::vector<int>& ids) {
    n_own = int(take.size());
    n_ghost = 0;
    resize(n_own);
    hist = 0;
    for (int l = 0; l < n_own; ++l) {
      const size_t e = size_t(take[size_t(l)]);
      gid[size_t(l)] = ids[size_t(l)];
      x[size_t(l)] = s.position[e], v[size_t(l)] = s.velocity[e], w[size_t(l)] = s.angular_velocity[e];
      f[size_t(l)] = s.force[e], t[size_t(l)] = s.torque[e], disp[size_t(l)] = s.displacement[e];
      f_ext[size_t(l)] = s.external_force[e], f_hydro[size_t(l)] = s.hydro_force[e];
      t_hydro[size_t(l)] = s.hydro_torque[e];
      coordination[size_t(l)] = s.coordination[e], contact_force[size_t(l)] = s.contact_force_sum[e];
      max_overlap[size_t(l)] = s.max_overlap[e];
      for (int k = 0; k < kMaxBoxes; ++k)
        box_force[size_t(l) * kMaxBoxes + size_t(k)] = s.box_force[e * kMaxBoxes + size_t(k)];
      for (int q = 0; q < kHistorySlots; ++q) {
        hp[0][size_t(l) * kHistorySlots + size_t(q)] = s.history_partner[e * kHistorySlots + size_t(q)];
        hx[0][size_t(l) * kHistorySlots + size_t(q)] = s.history_spring[e * kHistorySlots + size_t(q)];
      }
      statics(l);
    }
    set_planes(s.planes);
    cfg.gravity = s.gravity;
    boxes = s.boxes;
    for (int k = 0; k < kMaxBoxes; ++k) box_fz[k] = s.box_force_z[size_t(k)];
    overflow = 0;
    steps = s.steps;
    wrapped = s.wrapped;
    ghosts_fresh = false;
  }
  // DemSystemT::import_state's checks, for a state of n entries with global ids ids.
  void check_state(const DemState& s, const std::vector<int>& ids) const {
    const size_t n = ids.size();
    check_dem_state_sizes(s, n, kMaxBoxes, kHistorySlots, "this part");
    for (size_t i = 0; i < n; ++i) {
      if (ids[i] < 0 || ids[i] >= N) throw InputError(fmt::format("dem state: grain id {} (the bed has {})", ids[i], N));
      if (g_radius[size_t(ids[i])] != s.radius[i])
        throw InputError(fmt::format("dem state: particle {} has radius {:.17g}, this system's has {:.17g} (a state "
                                     "of another bed)", ids[i], s.radius[i], g_radius[size_t(ids[i])]));
    }
    if (s.boxes.size() != boxes.size())
      throw InputError(fmt::format("dem state: {} boxes, this system has {}", s.boxes.size(), boxes.size()));
    for (size_t k = 0; k < boxes.size(); ++k)
      if (s.boxes[k].free_z != boxes[k].free_z || (s.boxes[k].free_z && !(s.boxes[k].mass > 0)))
        throw InputError(fmt::format("dem state: box {} is {} along z, in this system {}", k,
                                     s.boxes[k].free_z ? "free" : "fixed", boxes[k].free_z ? "free" : "fixed"));
    for (int p : s.history_partner)
      if (p < box_partner(kMaxBoxes - 1) || p >= N)
        throw InputError(fmt::format("dem state: contact history names partner {}, not a particle or wall", p));
  }
};

// ---- DistributedDem ----

DistributedDem::DistributedDem(const DemConfig& c, const Spheres& s, const Communicator& comm,
                               std::vector<double> slab_edges, double dx)
    : m_(std::make_unique<Impl>(c, s, comm, std::move(slab_edges), dx)) {}
DistributedDem::~DistributedDem() = default;

void DistributedDem::advance(int steps) { m_->run_steps(steps); }
long long DistributedDem::step_count() const { return m_->steps; }

void DistributedDem::set_hydrodynamic(const std::vector<Vec3>& force, const std::vector<Vec3>& torque) {
  m_->require_size(force.size(), "hydrodynamic force");
  m_->require_size(torque.size(), "hydrodynamic torque");
  m_->adjust(m_->f_hydro, force, m_->f);
  m_->adjust(m_->t_hydro, torque, m_->t);
}
void DistributedDem::set_hydrodynamic_from(const double*, double, double) {
  throw CapabilityError("dem: a distributed DEM takes the coupling's partial sums (set_hydrodynamic_partials)");
}
DemArrays DistributedDem::arrays_on_backend() const {
  return DemArrays{size_t(m_->n_own + m_->n_ghost), m_->x.data(), m_->v.data(), m_->w.data(), m_->radius.data()};
}
void DistributedDem::set_external(const std::vector<Vec3>& force) {
  m_->require_size(force.size(), "external force");
  m_->adjust(m_->f_ext, force, m_->f);
}
void DistributedDem::set_gravity(const Vec3& g) {
  m_->cfg.gravity = g;
  m_->forces_at_rest();
}
void DistributedDem::set_box(int k, const BoxWall& b) {
  if (k < 0 || k >= int(m_->boxes.size())) throw InputError(fmt::format("dem: no box {}", k));
  m_->boxes[size_t(k)] = b;
  m_->forces_at_rest();
}
void DistributedDem::set_box_applied_force(int k, double force_z) {
  if (k < 0 || k >= int(m_->boxes.size())) throw InputError(fmt::format("dem: no box {}", k));
  m_->boxes[size_t(k)].applied_force_z = force_z;
}
void DistributedDem::set_planes(const std::vector<PlaneWall>& planes) { m_->set_planes(planes); }

Spheres DistributedDem::state() const {
  const Impl& m = *m_;
  const std::vector<double> a = m.gather_all(m.owned_rows(10, [&](int i, double* o) {
    put(put(put(o, m.x[size_t(i)]), m.v[size_t(i)]), m.w[size_t(i)]);
  }), 10);
  Spheres s;
  s.radius = m.g_radius;
  s.position.resize(size_t(m.N)), s.velocity.resize(size_t(m.N)), s.angular_velocity.resize(size_t(m.N));
  s.density.resize(size_t(m.N));
  for (int g = 0; g < m.N; ++g) {
    const double* r = &a[size_t(g) * 10 + 1];
    r = get(r, s.position[size_t(g)]);
    r = get(r, s.velocity[size_t(g)]);
    get(r, s.angular_velocity[size_t(g)]);
    s.density[size_t(g)] = m.g_mass[size_t(g)] / ((4.0 / 3.0) * kPi * std::pow(s.radius[size_t(g)], 3));
  }
  return s;
}
namespace {
template <class T, class F>
std::vector<T> gathered(const DistributedDem::Impl& m, int width, const F& fill) {
  const std::vector<double> a = m.gather_all(m.owned_rows(width, fill), width);
  std::vector<T> out(size_t(m.N));
  for (int g = 0; g < m.N; ++g) {
    const double* r = &a[size_t(g) * size_t(width) + 1];
    if constexpr (std::is_same_v<T, Vec3>) out[size_t(g)] = Vec3{r[0], r[1], r[2]};
    else out[size_t(g)] = T(r[0]);
  }
  return out;
}
}  // namespace
std::vector<Vec3> DistributedDem::forces() const {
  return gathered<Vec3>(*m_, 4, [&](int i, double* o) { put(o, m_->f[size_t(i)]); });
}
std::vector<Vec3> DistributedDem::displacements() const {
  return gathered<Vec3>(*m_, 4, [&](int i, double* o) { put(o, m_->disp[size_t(i)]); });
}
std::vector<int> DistributedDem::coordination() const {
  return gathered<int>(*m_, 2, [&](int i, double* o) { o[0] = m_->coordination[size_t(i)]; });
}
std::vector<double> DistributedDem::contact_force_sums() const {
  return gathered<double>(*m_, 2, [&](int i, double* o) { o[0] = m_->contact_force[size_t(i)]; });
}

std::vector<ContactRecord> DistributedDem::contacts() const {
  Impl& m = *m_;
  if (!m.ghosts_fresh) m.build_ghosts();
  // DemSystemT::contacts(): the contacts of the current state re-evaluated into scratch arrays.
  const int n = m.n_own + m.n_ghost;
  std::vector<ContactRecord> rec(static_cast<size_t>(n) * kHistorySlots);
  std::vector<Vec3> sf(static_cast<size_t>(n)), st(static_cast<size_t>(n)), sb(static_cast<size_t>(n) * kMaxBoxes), shx(static_cast<size_t>(n) * kHistorySlots);
  std::vector<int> sc(static_cast<size_t>(n)), shp(static_cast<size_t>(n) * kHistorySlots);
  std::vector<double> sfs(static_cast<size_t>(n)), smo(static_cast<size_t>(n));
  int sov = 0;
  ParticleArrays p = m.arrays();
  p.f = sf.data(), p.t = st.data(), p.coordination = sc.data(), p.contact_force = sfs.data(),
  p.max_overlap = smo.data();
  if (n > 0) {
    m.sort_by_cell();
    ContactForces k = m.kernel(p, 0.0);
    k.hist_partner_new = shp.data(), k.hist_xi_new = shx.data(), k.box_force = sb.data(), k.overflow = &sov;
    k.record = rec.data();
    for_each(m.n_own, k);
  }
  constexpr int width = 13;
  std::vector<double> rows;
  for (int i = 0; i < m.n_own; ++i)
    for (int s = 0; s < kHistorySlots; ++s) {
      const ContactRecord& c = rec[size_t(i) * kHistorySlots + size_t(s)];
      if (c.i < 0) continue;
      const int gi = m.gid[size_t(i)];
      if (!(c.j < 0 || gi < c.j)) continue;
      double o[width];
      o[0] = gi, o[1] = c.j;
      put(put(put(o + 2, c.point), c.normal_force), c.tangential_force);
      o[11] = c.overlap, o[12] = c.sliding;
      rows.insert(rows.end(), o, o + width);
    }
  const std::vector<double> all = m.gather_sorted(rows, width);
  std::vector<ContactRecord> out(all.size() / width);
  for (size_t k = 0; k < out.size(); ++k) {
    const double* r = &all[k * width];
    ContactRecord& c = out[k];
    c.i = int(r[0]), c.j = int(r[1]);
    get(get(get(r + 2, c.point), c.normal_force), c.tangential_force);
    c.overlap = r[11], c.sliding = int(r[12]);
  }
  return out;
}

DemSums DistributedDem::sums() const {
  Impl& m = *m_;
  const SumParticles sp{m.arrays()};
  const std::vector<double> a =
      m.gather_all(m.owned_rows(1 + kSumsWidth, [&](int i, double* o) { put_sums(o, sp(index_t(i))); }), 1 + kSumsWidth);
  DemSums total{};  // in global id order: DemSystemT's serial sum in particle order
  for (int g = 0; g < m.N; ++g) total += get_sums(&a[size_t(g) * (1 + kSumsWidth) + 1]);
  return total;
}
const BoxWall& DistributedDem::box(int k) const { return m_->boxes.at(size_t(k)); }
Vec3 DistributedDem::box_force(int k) const {
  if (k < 0 || k >= kMaxBoxes) throw InputError(fmt::format("dem: no box {}", k));
  return m_->box_sums()[size_t(k)];
}
DemWatch DistributedDem::watch() const {
  Impl& m = *m_;
  WatchParticles k{m.arrays(), m.cfg.lo, m.cfg.hi, {0, 0, 0}};
  for (int a = 0; a < 3; ++a) k.periodic[a] = m.cfg.periodic[size_t(a)] ? 1 : 0;
  DemWatch mine;
  for (int i = 0; i < m.n_own; ++i) {  // the ids are global (the reduction picks the lowest id on ties)
    DemWatch d = k(index_t(i));
    const int g = m.gid[size_t(i)];
    if (d.max_overlap_id >= 0) d.max_overlap_id = g;
    if (d.first_nonfinite >= 0) d.first_nonfinite = g;
    if (d.first_outside >= 0) d.first_outside = g;
    mine += d;
  }
  const std::vector<double> all = m.allgather({mine.max_overlap, double(mine.max_overlap_id), double(mine.nonfinite),
                                               double(mine.first_nonfinite), double(mine.outside),
                                               double(mine.first_outside)});
  DemWatch total;
  for (size_t q = 0; q + 6 <= all.size(); q += 6) {
    DemWatch d;
    d.max_overlap = all[q], d.max_overlap_id = int(all[q + 1]), d.nonfinite = int(all[q + 2]);
    d.first_nonfinite = int(all[q + 3]), d.outside = int(all[q + 4]), d.first_outside = int(all[q + 5]);
    total += d;
  }
  return total;
}

DemState DistributedDem::export_state() const {
  const Impl& m = *m_;
  const std::vector<double> a =
      m.gather_all(m.owned_rows(Impl::kFull, [&](int i, double* o) { m.pack_full(i, o - 1); }), Impl::kFull);
  DemState s = m.scalars();
  m.rows_to_state(a, s);
  s.id.clear();  // entry k is grain k
  return s;
}
void DistributedDem::import_state(const DemState& s) {
  Impl& m = *m_;
  if (!s.id.empty()) {
    for (size_t k = 0; k < s.id.size(); ++k)
      if (s.id[k] != int(k)) throw InputError("dem state: a part of the grains (ids), not the whole system");
  }
  std::vector<int> all(size_t(m.N));
  std::iota(all.begin(), all.end(), 0);
  if (s.radius.size() != size_t(m.N))
    throw InputError(fmt::format("dem state: {} values of radius, this system of {} particles needs {}",
                                 s.radius.size(), m.N, m.N));
  m.check_state(s, all);
  std::vector<int> take;
  for (int g = 0; g < m.N; ++g)
    if (m.owner_of(s.position[size_t(g)]) == m.comm.rank()) take.push_back(g);
  m.state_to_owned(s, take, take);
}

DemState DistributedDem::export_part() const {
  const Impl& m = *m_;
  std::vector<double> rows(size_t(m.n_own) * Impl::kFull);
  for (int i = 0; i < m.n_own; ++i) m.pack_full(i, &rows[size_t(i) * Impl::kFull]);
  DemState s = m.scalars();
  m.rows_to_state(rows, s);
  return s;
}
void DistributedDem::import_part(const DemState& s) {
  Impl& m = *m_;
  const std::vector<int>& ids = s.id;
  bool bad = false;
  std::string why;
  try {
    if (ids.size() != s.radius.size())
      throw InputError(fmt::format("dem state: {} grain ids for {} grains (not a part of a distributed run)",
                                   ids.size(), s.radius.size()));
    m.check_state(s, ids);
    for (size_t k = 0; k < ids.size(); ++k) {
      if (k > 0 && ids[k] <= ids[k - 1]) throw InputError("dem state: grain ids not ascending");
      if (m.owner_of(s.position[k]) != m.comm.rank())
        throw InputError(fmt::format("dem state: grain {} lies in rank {}'s slab, not this rank's ({}): a part of "
                                     "another decomposition", ids[k], m.owner_of(s.position[k]), m.comm.rank()));
    }
  } catch (const InputError& e) {
    bad = true;
    why = e.what();
  }
  const double total = m.comm.sum(double(ids.size()));
  if (m.comm.any(bad)) throw InputError(why.empty() ? "dem state: another rank's part does not fit" : why);
  if (total != double(m.N))
    throw InputError(fmt::format("dem state: the ranks' parts hold {} grains, the bed has {}", total, m.N));
  std::vector<int> take(ids.size());
  std::iota(take.begin(), take.end(), 0);
  m.state_to_owned(s, take, ids);
}

Spheres DistributedDem::local_spheres(std::vector<int>& ids) const {
  Impl& m = *m_;
  if (!m.ghosts_fresh) m.build_ghosts();
  const int n = m.n_own + m.n_ghost;
  ids.resize(size_t(n));
  std::merge(m.gid.begin(), m.gid.begin() + m.n_own, m.gid.begin() + m.n_own, m.gid.begin() + n, ids.begin());
  Spheres s;
  int a = 0, b = m.n_own;
  for (int k = 0; k < n; ++k) {
    const int l = (a < m.n_own && m.gid[size_t(a)] == ids[size_t(k)]) ? a++ : b++;
    s.add(m.x[size_t(l)], m.radius[size_t(l)], m.mass[size_t(l)] / ((4.0 / 3.0) * kPi * std::pow(m.radius[size_t(l)], 3)),
          m.v[size_t(l)], m.w[size_t(l)]);
  }
  return s;
}

void DistributedDem::set_hydrodynamic_partials(const std::vector<int>& ids, const std::vector<Vec3>& force,
                                               const std::vector<Vec3>& torque, double force_scale,
                                               double torque_scale) {
  Impl& m = *m_;
  const Clock::time_point t0 = Clock::now();
  const int me = m.comm.rank();
  std::vector<Vec3> own_f(size_t(m.n_own)), own_t(size_t(m.n_own));
  std::vector<std::vector<double>> out(m.peers.size()), in;
  for (size_t k = 0; k < ids.size(); ++k) {
    const int l = m.find_owned(ids[k]);
    if (l >= 0) {
      own_f[size_t(l)] = force[k], own_t[size_t(l)] = torque[k];
      continue;
    }
    const int gl = m.find_ghost(ids[k]);
    if (gl < 0) throw std::logic_error(fmt::format("dem: coupling sums for grain {}, neither owned nor a ghost here", ids[k]));
    const Vec3 &F = force[k], &T = torque[k];
    if (F.x == 0 && F.y == 0 && F.z == 0 && T.x == 0 && T.y == 0 && T.z == 0) continue;  // adds nothing
    std::vector<double>& row = out[size_t(m.peer_index(m.ghost_owner[size_t(gl - m.n_own)]))];
    row.push_back(ids[k]);
    double o[6];
    put(put(o, F), T);
    row.insert(row.end(), o, o + 6);
  }
  m.exchange_rows(out, in, m.traffic.partials_bytes);
  // Each grain's sum over the ranks that mapped it, in rank order (from +0: the first term exactly).
  std::vector<Vec3> sf(size_t(m.n_own)), st(size_t(m.n_own));
  for (int r = 0; r < m.comm.size(); ++r) {
    if (r == me) {
      for (int l = 0; l < m.n_own; ++l) sf[size_t(l)] += own_f[size_t(l)], st[size_t(l)] += own_t[size_t(l)];
      continue;
    }
    const int p = m.peer_index(r);
    if (p < 0) continue;
    const std::vector<double>& rows = in[size_t(p)];
    for (size_t q = 0; q < rows.size(); q += 7) {
      const int l = m.find_owned(int(rows[q]));
      if (l < 0) throw std::logic_error(fmt::format("dem: rank {} sent coupling sums for grain {}, not owned here", r, int(rows[q])));
      Vec3 F, T;
      get(get(&rows[q + 1], F), T);
      sf[size_t(l)] += F, st[size_t(l)] += T;
    }
  }
  for (int l = 0; l < m.n_own; ++l) {  // CoupledSystem::keep, then DemSystemT::set_hydrodynamic's adjustment
    const Vec3 nf = force_scale * sf[size_t(l)], nt = torque_scale * st[size_t(l)];
    m.f[size_t(l)] = m.f[size_t(l)] + (nf - m.f_hydro[size_t(l)]);
    m.t[size_t(l)] = m.t[size_t(l)] + (nt - m.t_hydro[size_t(l)]);
    m.f_hydro[size_t(l)] = nf;
    m.t_hydro[size_t(l)] = nt;
  }
  m.traffic.partials_s += since(t0);
}

const std::vector<int>& DistributedDem::owned_ids() const {
  m_->owned_cache.assign(m_->gid.begin(), m_->gid.begin() + m_->n_own);
  return m_->owned_cache;
}
std::vector<int> DistributedDem::ghost_ids() const {
  return std::vector<int>(m_->gid.begin() + m_->n_own, m_->gid.begin() + m_->n_own + m_->n_ghost);
}
void DistributedDem::refresh_ghosts() const { m_->build_ghosts(); }
double DistributedDem::halo() const { return m_->halo; }
int DistributedDem::owner_of(const Vec3& x) const { return m_->owner_of(x); }
double DistributedDem::slab_distance(double x, int rank) const { return m_->slab_distance(x, rank); }
int DistributedDem::rank() const { return m_->comm.rank(); }
const DistributedDem::Traffic& DistributedDem::traffic() const { return m_->traffic; }
const DemConfig& DistributedDem::config() const { return m_->cfg; }
size_t DistributedDem::size() const { return size_t(m_->N); }

std::unique_ptr<DemSystem> make_dem_distributed(const DemConfig& c, const Spheres& s, const Communicator& comm,
                                                std::vector<double> slab_edges, double dx) {
  return std::make_unique<DistributedDem>(c, s, comm, std::move(slab_edges), dx);
}

}  // namespace caisson
