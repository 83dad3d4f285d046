#pragma once
// Partially saturated cells (Noble & Torczynski 1998), the coupling of MODEL.md, written once for both backends.
//
// Each step:
//   Exec::zero       count = 0 in every cell (and the tiles' marks)
//   MapSpheres       one thread per (sphere, cell of its bounding cube): covered fraction eps of fluid cells,
//                    appended to the cell's slots (kCellSolidSlots of them; more is counted as overflow)
//   MapBoxes         the same for the rigid boxes (the bucket wall), one thread per cell of the box's cover
//   (or, with a remap distance d > 0, the incremental mapping: only the spheres that moved more than d since they were
//   last mapped; see MovedFilter)
//   StreamCollidePsm the fluid step; in a covered cell
//                      f~ = f + (1 - B) (C_TRT + F_q) + sum_i B_i C_solid,i
//                    and the momentum each solid takes from the cell is added to its force and torque.
// Slots are sorted by solid id in the collision, so that the sums do not depend on the order in which the
// mapping threads wrote them: the CPU and GPU backends give the same numbers.
// The force and torque sums: on the GPU atomics (their order varies from run to run); on the CPU each OpenMP
// thread adds into its own slice of the sums, in the order of its cells (a static schedule), and the slices are
// added in thread order after the step: the same numbers in every run with the same number of threads, which a
// restarted run needs to continue bit for bit.
#include <climits>
#include <cmath>
#include <type_traits>
#if !defined(__CUDA_ARCH__)
#include <omp.h>
#endif
#include "backend/hd.hpp"
#include "core/vec3.hpp"
#include "coupling/options.hpp"
#include "coupling/overlap.hpp"
#include "fluid/kernels.hpp"

namespace caisson {

// The CPU's OpenMP threads (the slices of the force sums); 1 in nvcc's device pass, which does not see OpenMP.
inline int host_threads() {
#if !defined(__CUDA_ARCH__)
  return omp_get_max_threads();
#else
  return 1;
#endif
}

constexpr int kCellSolidSlots = 4;
constexpr int kMaxSolidBoxes = 4;


struct SolidBox {  // axis-aligned rigid box (lattice units), translating with velocity v
  double lo[3] = {0, 0, 0}, hi[3] = {0, 0, 0}, v[3] = {0, 0, 0};
};

// A sphere's kinematics in float, for the coupled collision in float (R = float; packed a step by PackSolidKin):
// its velocity, its spin, and its centre x split into the cell corner below it, b = floor(x), and h = 1/2 - (x - b).
// A cell i's lever to the centre, i + 1/2 - x, is then (i - b) + h: an integer, exact in float, plus h, one rounding
// (h itself is rounded once, by at most 3e-8 of a cell). The collision reads three 16-byte words a sphere instead of
// nine doubles and converts none of them (its float lever and velocity were the doubles' rounded: the same to a few
// float ulps).
struct alignas(16) SolidKin {
  float v[3], hx;
  float w[3], hy;
  float b[3], hz;
};
static_assert(sizeof(SolidKin) == 48, "SolidKin: three 16-byte words");
struct PackSolidKin {
  const Vec3 *x, *v, *w;
  SolidKin* out;
  CAISSON_HD void operator()(index_t i) const {
    const Vec3 xp = x[i], vp = v[i], wp = w[i];
    SolidKin k;
    const double b[3] = {floor(xp.x), floor(xp.y), floor(xp.z)};
    k.v[0] = float(vp.x), k.v[1] = float(vp.y), k.v[2] = float(vp.z);
    k.w[0] = float(wp.x), k.w[1] = float(wp.y), k.w[2] = float(wp.z);
    k.b[0] = float(b[0]), k.b[1] = float(b[1]), k.b[2] = float(b[2]);
    k.hx = float(0.5 - (xp.x - b[0])), k.hy = float(0.5 - (xp.y - b[1])), k.hz = float(0.5 - (xp.z - b[2]));
    out[i] = k;
  }
};

// What the kernels see of the solids (device pointers). Solid ids: spheres 0..nspheres-1, then the boxes.
struct SolidArrays {
  int nspheres = 0, nboxes = 0;
  const Vec3* x = nullptr;
  const Vec3* v = nullptr;
  const Vec3* w = nullptr;
  const SolidKin* kin = nullptr;   // the spheres' kinematics in float (PackSolidKin), or none: from x, v, w
  const double* r = nullptr;
  const double* offset = nullptr;  // linear-approximation offset f_r of each sphere
  SolidBox box[kMaxSolidBoxes];
  double* force = nullptr;         // 6 per solid: force x, y, z, torque x, y, z (lattice units)
  index_t force_slice = 0;         // CPU: doubles per thread slice of force (6 per solid); 0: atomics (GPU)
  int nx = 0, ny = 0, nz = 0;      // size of the global grid (wrap of periodic axes; the block's when alone)
  int periodic[3] = {0, 0, 0};
};

// Sphere state from DEM units to lattice units on the backend (a SolidSource): x L, v V, omega W.
struct ScaleSolids {
  const Vec3 *x, *v, *w;
  Vec3 *lx, *lv, *lw;
  double L, V, W;
  CAISSON_HD void operator()(index_t i) const {
    lx[i] = L * x[i];
    lv[i] = V * v[i];
    lw[i] = W * w[i];
  }
};

// Cells are grouped in tiles of kTileCells consecutive cell indices (a GPU launch block of 256 threads is one tile):
// the mapping marks every tile that holds a covered cell, so that the fluid step can run the plain kernel on the
// tiles no solid touches and the coupled kernel on the others only.
constexpr int kTileShift = 8;
constexpr index_t kTileCells = index_t(1) << kTileShift;
CAISSON_HD inline index_t tile_count(index_t cells) { return (cells + kTileCells - 1) >> kTileShift; }

// A cell's count of solids is a byte (a quarter of the bytes an int moved: zeroed, counted up by the mapping's atomics
// and read by the coupled kernel every step, 1.4 GB a paper-size C3 step with ints). A cell counts the solids that
// cover part of it: far fewer than 255 (spheres that do not overlap, at most kMaxSolidBoxes boxes); more than
// kCellSolidSlots are counted as overflow (MappingStats) and left out.
struct CellSolids {  // slot k of cell i at [k * n + i]
  std::uint8_t* count = nullptr;  // the allocation a multiple of 4 bytes (the GPU's atomics on the 32-bit words)
  int* id = nullptr;
  float* eps = nullptr;
  index_t n = 0;
  std::uint8_t* tile = nullptr;  // 1 for a tile with a covered cell (cleared with the counts)
};

// Several threads may mark one tile; they all write 1 (relaxed atomic stores on the CPU: no data race).
CAISSON_HD CAISSON_FORCEINLINE void mark_tile(std::uint8_t* t) {
#if defined(__CUDA_ARCH__)
  *t = 1;
#else
  __atomic_store_n(t, std::uint8_t(1), __ATOMIC_RELAXED);
#endif
}


// OWNED: the caller's thread is the only one that writes cell i (the CPU's mapping by layers): no atomic.
template <bool OWNED = false>
CAISSON_HD CAISSON_FORCEINLINE void add_cell_solid(const CellSolids& c, index_t i, int id, double eps) {
  const int k = OWNED ? c.count[i]++ : atomic_increment(&c.count[i]);
  if (k == 0 && c.tile) mark_tile(c.tile + (i >> kTileShift));
  if (k < kCellSolidSlots) {
    c.id[k * c.n + i] = id;
    c.eps[k * c.n + i] = float(eps);
  }
}

// Wraps a cell coordinate along a periodic axis; returns false when it lies outside a closed one.
CAISSON_HD inline bool wrap_cell(int& c, int n, int periodic) {
  if (periodic) {
    if (c < 0) c += n;  // one period off (every mapping's case) without the division
    else if (c >= n) c -= n;
    if (c < 0 || c >= n) {
      c %= n;
      if (c < 0) c += n;
    }
    return true;
  }
  return c >= 0 && c < n;
}

// Cell i (a cell of the block within R + 1 of sphere p's centre, at offset d and distance dist from it): its covered
// fraction appended to its slots when the cell is fluid and the fraction not zero. Both sphere mappings end here.
template <bool OWNED = false>
CAISSON_HD CAISSON_FORCEINLINE void map_sphere_cell(const SolidArrays& s, const CellSolids& c, const std::uint8_t* flags,
                                                    int samples, index_t i, int p, double R, double dx, double dy,
                                                    double dz, double dist) {
  if (cell::type(flags[i]) != cell::Fluid) return;
  const double eps = samples > 0 ? sphere_fraction_sampled(dx, dy, dz, 0, 0, 0, R, samples)
                                 : sphere_fraction_linear(dist, R, s.offset[p]);
  if (eps > 0) add_cell_solid<OWNED>(c, i, p, eps);
}

// The incremental mapping (a remap distance d > 0: coupling.remap_distance_cells; FluidSolverT::map_solids). A sphere
// is mapped again only once its centre lies more than d from where it was last mapped (at[p]); the other spheres keep
// their cells' slots. A mapping is then
//   ForgetSpheres   the moved spheres' slots in the cells around their former centres: fraction 0, the cell marked
//   CompactCells    the marked cells' slots without those, the count less them
//   MapSpheres      (or MapSphereRows) of the moved spheres only, at their new centres
//   SettleMoved     at[p] = x[p] for the moved spheres
// after which every cell's slots are those the mapping of every sphere at at[] gives, in another order (which the
// collision's sort by id takes out): the geometry of each sphere is the one at a centre within d of its own, its
// velocity and spin (the solid's velocity in the cell, the torque's arm) the current ones.
struct MovedFilter {
  const Vec3* at = nullptr;  // each sphere's centre when it was last mapped; null: every sphere is mapped
  double d2 = 0;             // d^2 (lattice units)
  CAISSON_HD bool skip(const Vec3& x, int p) const {
    if (!at) return false;
    const Vec3 a = at[p];
    const double dx = x.x - a.x, dy = x.y - a.y, dz = x.z - a.z;
    return !(dx * dx + dy * dy + dz * dz > d2);
  }
};

// FORGET = false: MapSpheres, the mapping; true: ForgetSpheres, the moved spheres' slots in the same cells around
// their former centres (moved.at) set to fraction 0 and the cells marked in dirty (a bit a cell) for CompactCells.
template <bool FORGET>
struct MapSpheresT {
  SolidArrays s;
  CellSolids c;
  const std::uint8_t* flags;
  BlockGeometry g;
  int side;     // edge of the cube in cells, floor(2 R_max + 2) + 1 (the same for all spheres: the largest)
  int samples;  // 0: linear approximation; s > 0: s^3 sub-samples per cell (the reference)
  const int* only = nullptr;  // the spheres to map, when not all (a block of several: those whose cube reaches it)
  MovedFilter moved{};        // the incremental mapping: the spheres that moved only
  unsigned* dirty = nullptr;  // ForgetSpheres: the cells whose slots it changed (bit i & 31 of word i >> 5)
  // Cells of a column along z a thread maps, one after the other (chunks(): a column's threads); neighbouring threads
  // keep neighbouring cells along x, so that a warp's stores stay together.
  int chunk = 1;
  // lanes > 0: `lanes` threads a sphere instead (launched over spheres x lanes), each taking every lanes-th cell of
  // the cube, neighbouring lanes neighbouring cells along x: the incremental mapping, whose launches go over every
  // sphere and find few that moved (12.5 million threads for C3's cubes otherwise, nearly all of them leaving at once).
  int lanes = 0;
  // listed (the GPU's incremental mapping, CAISSON_MAP_LIST): the spheres to map are listed[0 .. *listed_count), a
  // list ListMoved built on the backend (no count copied to the host), and the launch's `stride` threads take the cells
  // of their cubes in turn (work item w: sphere listed[w / side^3], cell w % side^3), so that a few moved spheres' cells
  // are spread over many threads and the launch's size does not depend on the number of spheres.
  const int* listed = nullptr;
  const unsigned* listed_count = nullptr;
  unsigned stride = 0;
  CAISSON_HD int chunks() const { return (side + chunk - 1) / chunk; }
  // The threads of one launch: for `mapped` spheres
  CAISSON_HD index_t threads(index_t mapped) const {
    return lanes > 0 ? mapped * lanes : mapped * side * side * chunks();
  }
  CAISSON_HD void operator()(index_t k) const {
    if (listed) return by_list(k);
    if (lanes > 0) return by_lanes(k);
    // 32-bit division (64-bit division costs several times more on both backends); the launch checks the range.
    const unsigned plane = unsigned(side) * unsigned(side), per = plane * unsigned(chunks());
    const int p = only ? only[unsigned(k) / per] : int(unsigned(k) / per);
    const unsigned l = unsigned(k) % per;
    const int lx = int(l % unsigned(side)), ly = int(l / unsigned(side) % unsigned(side)),
              lz = int(l / plane) * chunk;
    sphere(p, [&](const Vec3& xp, double R) {
      const int end = lz + chunk < side ? lz + chunk : side;
      for (int z = lz; z < end; ++z) cell(p, xp, R, lx, ly, z);
    });
  }
  CAISSON_HD void by_lanes(index_t k) const {
    const int p = only ? only[unsigned(k) / unsigned(lanes)] : int(unsigned(k) / unsigned(lanes));
    sphere(p, [&](const Vec3& xp, double R) {
      const unsigned plane = unsigned(side) * unsigned(side), cube = plane * unsigned(side);
      for (unsigned l = unsigned(k) % unsigned(lanes); l < cube; l += unsigned(lanes))
        cell(p, xp, R, int(l % unsigned(side)), int(l / unsigned(side) % unsigned(side)), int(l / plane));
    });
  }
  CAISSON_HD void by_list(index_t k) const {
    const unsigned plane = unsigned(side) * unsigned(side), cube = plane * unsigned(side);
    const unsigned work = *listed_count * cube;  // (the solver checks that every sphere's cube fits in 32 bits)
    for (unsigned w = unsigned(k); w < work; w += stride) {
      const int p = listed[w / cube];  // a moved sphere: no test
      const unsigned l = w % cube;
      cell(p, FORGET ? moved.at[p] : s.x[p], s.r[p], int(l % unsigned(side)), int(l / unsigned(side) % unsigned(side)),
           int(l / plane));
    }
  }
  // Sphere p's cells by `cells(centre, radius)`, unless the filter leaves it: at its current centre, or to forget
  // it (FORGET) at the centre it was last mapped at.
  template <class F>
  CAISSON_HD CAISSON_FORCEINLINE void sphere(int p, F&& cells) const {
    const Vec3 xs = s.x[p];
    if (moved.skip(xs, p)) return;
    cells(FORGET ? moved.at[p] : xs, s.r[p]);
  }
  // Cell (lx, ly, lz) of sphere p's cube.
  CAISSON_HD CAISSON_FORCEINLINE void cell(int p, const Vec3& xp, double R, int lx, int ly, int lz) const {
    // Cube starts at the first cell whose centre (integer + 1/2) is at least x_p - R - 1 along each axis: the cells
    // within R + 1 of the centre (all that can hold a fraction) lie in floor(2 R + 2) + 1 cells from there.
    int cx = int(::ceil(xp.x - R - 1.5)) + lx;
    int cy = int(::ceil(xp.y - R - 1.5)) + ly;
    int cz = int(::ceil(xp.z - R - 1.5)) + lz;
    const double dx = cx + 0.5 - xp.x, dy = cy + 0.5 - xp.y, dz = cz + 0.5 - xp.z;
    // About half the cube lies beyond R + 1: those cells leave before the square root (the margin keeps every cell
    // whose rounded distance could still pass the test below: the same cells as before).
    const double d2 = dx * dx + dy * dy + dz * dz, reach = R + 1.0;
    if (d2 > reach * reach * (1.0 + 1e-9)) return;
    const double dist = ::sqrt(d2);
    if (dist > reach) return;
    // Wrapped in the global grid, then this block's cells only (a sphere whose cube straddles a face between
    // blocks is mapped by every block it reaches, each onto its own cells).
    if (!wrap_cell(cx, s.nx, s.periodic[0]) || !wrap_cell(cy, s.ny, s.periodic[1]) ||
        !wrap_cell(cz, s.nz, s.periodic[2]))
      return;
    cx -= g.ox, cy -= g.oy, cz -= g.oz;
    if (!g.interior(cx, cy, cz)) return;
    if constexpr (FORGET) forget_cell(g.index(cx, cy, cz), p);
    else map_sphere_cell(s, c, flags, samples, g.index(cx, cy, cz), p, R, dx, dy, dz, dist);
  }
  // Sphere p's slots of cell i (one, or two where a periodic axis shorter than the cube wraps it onto itself) to 0.
  // Only this thread writes them, and no thread adds a slot meanwhile.
  CAISSON_HD CAISSON_FORCEINLINE void forget_cell(index_t i, int p) const {
    if (cell::type(flags[i]) != cell::Fluid) return;
    const int n = c.count[i] < kCellSolidSlots ? c.count[i] : kCellSolidSlots;
    for (int k = 0; k < n; ++k)
      if (c.id[k * c.n + i] == p) {
        c.eps[k * c.n + i] = 0.0f;
        atomic_or(dirty + (i >> 5), 1u << unsigned(i & 31));
      }
  }
};
using MapSpheres = MapSpheresT<false>;
using ForgetSpheres = MapSpheresT<true>;

// The cells ForgetSpheres marked, one thread a word of 32: their slots of fraction 0 left out (the others keep their
// order), the count less them; the word cleared for the next mapping. A count above kCellSolidSlots (overflow: the
// solids beyond the slots were left out) keeps its excess.
struct CompactCells {
  CellSolids c;
  unsigned* dirty;
  index_t words;  // of dirty
  static constexpr int kWords = 8;  // words a thread (launched over (words + 7) / 8)
  CAISSON_HD void operator()(index_t t) const {
    for (index_t w = t * kWords; w < t * kWords + kWords && w < words; ++w) word(w);
  }
  CAISSON_HD void word(index_t w) const {
    const unsigned bits = dirty[w];
    if (bits == 0) return;
    dirty[w] = 0;
    for (int b = 0; b < 32; ++b) {
      if (!(bits & (1u << unsigned(b)))) continue;
      const index_t i = w * 32 + b;
      const int n = c.count[i], stored = n < kCellSolidSlots ? n : kCellSolidSlots;
      int kept = 0;
      for (int k = 0; k < stored; ++k) {
        const float e = c.eps[k * c.n + i];
        if (e == 0.0f) continue;
        if (kept != k) c.id[kept * c.n + i] = c.id[k * c.n + i], c.eps[kept * c.n + i] = e;
        ++kept;
      }
      c.count[i] = std::uint8_t(kept + (n - stored));
    }
  }
};

// The spheres the filter keeps (that moved), listed in `list` in any order; `count` their number (zero before).
struct ListMoved {
  const Vec3* x;
  MovedFilter moved;
  int* list;
  unsigned* count;
  CAISSON_HD void operator()(index_t k) const {
    if (moved.skip(x[k], int(k))) return;
    list[atomic_add_integer(count, 1u)] = int(k);
  }
};

// After the moved spheres' mapping: their centres as now mapped; `mapped` counts them (the spheres mapped so far).
struct SettleMoved {
  const Vec3* x;
  Vec3* at;
  double d2;
  unsigned long long* mapped;
  const int* only = nullptr;  // the spheres to look at, when not all
  CAISSON_HD void operator()(index_t k) const {
    const int p = only ? only[k] : int(k);
    if (MovedFilter{at, d2}.skip(x[p], p)) return;
    at[p] = x[p];
    atomic_add_integer(mapped, 1ull);
  }
};

// The same cells as MapSpheres, one thread per (sphere, row along x of its cube): the row's cells within R + 1 of the
// centre follow from one square root, so the cells of the cube outside that sphere (about two thirds of it) are
// never visited. The cells mapped and their fractions are MapSpheres' own. The CPU's mapping; on the GPU the longer,
// uneven threads lose to MapSpheres' many short ones (3.8-4.0 against 1.64 ms a paper-size C3 step on an H100).
struct MapSphereRows {
  SolidArrays s;
  CellSolids c;
  const std::uint8_t* flags;
  BlockGeometry g;
  int side;     // as MapSpheres
  int samples;  // as MapSpheres
  const int* only = nullptr;  // as MapSpheres
  MovedFilter moved{};        // as MapSpheres
  CAISSON_HD void operator()(index_t k) const {
    const unsigned rows = unsigned(side) * unsigned(side);
    const int p = only ? only[unsigned(k) / rows] : int(unsigned(k) / rows);
    if (moved.skip(s.x[p], p)) return;
    row<false>(p, int(unsigned(k) % rows));
  }
  // A row of sphere p's cube as the mapping walks it: the sphere's and the layer's terms (layer()), then the row's
  // (row_of_layer(): the cells that may lie within R + reach of the centre, x from lo to hi, global and not yet
  // wrapped, at block (y, z) = (cy, cz)). The CPU maps a layer's rows one after the other (map_cpu.hpp).
  struct Span {
    Vec3 xp;
    double R, reach, dy, dz;
    double inner2;  // cells with d^2 up to this lie where the linear fraction is 1 for any rounding (-1: none)
    int x_first, y_first, cy, cz, lo, hi;
  };
  // Layer lz (z offset in the cube) of sphere p: false when it lies outside a closed z or this block.
  CAISSON_HD CAISSON_FORCEINLINE bool layer(int p, int lz, Span& w) const {
    w.xp = s.x[p];
    w.R = s.r[p];
    // The cells that can take a fraction lie within R + reach of the centre: R + 1 (the cube's bound), and with the
    // linear approximation, whose fraction is zero from |x - x_p| >= R + f_r on (f_r about 0.4 cells), within
    // R + f_r + 1e-6 (the margin far above the rounding of the distance). Only cells whose fraction is zero are
    // left out: the cells mapped, their fractions and their order are those of the whole R + 1.
    w.reach = samples > 0 ? 1.0 : ::fmin(1.0, s.offset[p] + 1e-6);
    // eps = clamp(f_r - (dist - R), 0, 1) is 1 from dist <= R + f_r - 1 in: within that less 5e-13 of it, far above
    // the rounding of the root, the cell's fraction is 1 without the root (the same value: the clamp's 1).
    const double a = samples > 0 ? 0.0 : w.R + s.offset[p] - 1.0;
    w.inner2 = a <= 0 ? -1.0 : a * a * (1.0 - 1e-12);
    w.x_first = int(::ceil(w.xp.x - w.R - 1.5));
    w.y_first = int(::ceil(w.xp.y - w.R - 1.5));
    int cz = int(::ceil(w.xp.z - w.R - 1.5)) + lz;
    w.dz = cz + 0.5 - w.xp.z;
    // Wrapped in the global grid, then this block's cells only (as MapSpheres).
    if (!wrap_cell(cz, s.nz, s.periodic[2])) return false;
    cz -= g.oz;
    if (cz < 0 || cz >= g.nz) return false;
    w.cz = cz;
    return true;
  }
  // Row ly (y offset in the cube) of the layer in w: false when none of its cells is near enough, or it lies outside
  // a closed y or this block.
  CAISSON_HD CAISSON_FORCEINLINE bool row_of_layer(int ly, Span& w) const {
    int cy = w.y_first + ly;
    w.dy = cy + 0.5 - w.xp.y;
    const double h2 = (w.R + w.reach) * (w.R + w.reach) - w.dy * w.dy - w.dz * w.dz;
    if (h2 < 0) return false;
    if (!wrap_cell(cy, s.ny, s.periodic[1])) return false;
    cy -= g.oy;
    if (cy < 0 || cy >= g.ny) return false;
    w.cy = cy;
    // Cells of the cube's row whose centre may lie within R + reach: |x + 1/2 - x_p| <= sqrt(h2), with 1e-9 cells of
    // margin for the rounding of the root (far above it; reach itself has 1e-6 over the fraction's zero); the
    // distance test of cell() decides, as in MapSpheres. (A whole cell of margin each side, before, made about a
    // third of the cells visited at 4.4 cells a diameter, all of them left out by that test.)
    const double hx = ::sqrt(h2);
    w.lo = max_int(w.x_first, int(::ceil(w.xp.x - hx - 0.5 - 1e-9)));
    w.hi = min_int(w.x_first + side - 1, int(::floor(w.xp.x + hx - 0.5 + 1e-9)));
    return true;
  }
  // Cell x (global, not yet wrapped) of the row: dist is MapSpheres' expression (the same rounding).
  template <bool OWNED>
  CAISSON_HD CAISSON_FORCEINLINE void cell(int p, const Span& w, int x) const {
    const double dx = x + 0.5 - w.xp.x;
    const double d2 = dx * dx + w.dy * w.dy + w.dz * w.dz;
    double dist = 0;  // inside R + f_r - 1: the fraction's 1 (sphere_fraction_linear of 0)
    if (!(d2 <= w.inner2)) {
      dist = ::sqrt(d2);
      if (dist > w.R + 1.0) return;
    }
    int cx = x;
    if (!wrap_cell(cx, s.nx, s.periodic[0])) return;
    cx -= g.ox;
    if (cx < 0 || cx >= g.nx) return;
    map_sphere_cell<OWNED>(s, c, flags, samples, g.index(cx, w.cy, w.cz), p, w.R, dx, w.dy, w.dz, dist);
  }
  // Row l of sphere p's cube (y offset l % side, z offset l / side). OWNED: no other thread writes the row's cells.
  template <bool OWNED>
  CAISSON_HD CAISSON_FORCEINLINE void row(int p, int l) const {
    Span w;
    if (!layer(p, l / side, w) || !row_of_layer(l % side, w)) return;
    for (int x = w.lo; x <= w.hi; ++x) cell<OWNED>(p, w, x);
  }
  CAISSON_HD static int max_int(int a, int b) { return a > b ? a : b; }
  CAISSON_HD static int min_int(int a, int b) { return a < b ? a : b; }
};

struct MapBoxes {  // one box: every cell of [lo, hi) (whole cells, clipped to the block; block coordinates)
  SolidArrays s;
  CellSolids c;
  const std::uint8_t* flags;
  BlockGeometry g;
  int b;
  int x0, y0, z0, wx, wy;  // first cell and extent of the cover
  CAISSON_HD void operator()(index_t k) const {
    const int x = x0 + int(k % wx), y = y0 + int((k / wx) % wy), z = z0 + int(k / (index_t(wx) * wy));
    const index_t i = g.index(x, y, z);
    if (cell::type(flags[i]) != cell::Fluid) return;
    const SolidBox& B = s.box[b];
    const double eps = box_fraction(x + g.ox + 0.5, y + g.oy + 0.5, z + g.oz + 0.5, B.lo, B.hi);
    if (eps > 0) add_cell_solid(c, i, s.nspheres + b, eps);
  }
};

// Mapping statistics: covered volume, cells with more solids than slots (overflow), the most in one cell.
struct MappingStats {
  double volume = 0, covered_cells = 0, overflow_cells = 0, max_per_cell = 0;
  CAISSON_HD MappingStats& operator+=(const MappingStats& o) {
    volume += o.volume; covered_cells += o.covered_cells; overflow_cells += o.overflow_cells;
    max_per_cell = max_per_cell > o.max_per_cell ? max_per_cell : o.max_per_cell;
    return *this;
  }
};
struct MappingStatsOf {
  CellSolids c;
  CAISSON_HD MappingStats operator()(index_t i) const {
    MappingStats m;
    const int n = c.count[i];
    if (n == 0) return m;
    m.covered_cells = 1;
    m.max_per_cell = n;
    m.overflow_cells = n > kCellSolidSlots;
    for (int k = 0; k < kCellSolidSlots; ++k)
      if (k < n) m.volume += c.eps[k * c.n + i];
    return m;
  }
};

// a[k] of a cell's four slots by selects: a run-time index into a per-thread array would put the array in local
// memory on the GPU (loops over the slots that are not unrolled, to keep one copy of their code, read through this).
template <class V>
CAISSON_HD CAISSON_FORCEINLINE V slot_of(const V* a, int k) {
  return k == 0 ? a[0] : (k == 1 ? a[1] : (k == 2 ? a[2] : a[3]));
}

template <class R>
CAISSON_HD CAISSON_FORCEINLINE void sort_slot_pair(int* id, R* e, int a, int b) {
  if (id[b] < id[a]) {
    const int t = id[a]; id[a] = id[b]; id[b] = t;
    const R u = e[a]; e[a] = e[b]; e[b] = u;
  }
}

// The plain fluid step on the tiles that no solid touches (the coupled kernel below takes the others, only_tiles).
template <class L, class T, bool LES, bool FORCE>
struct StreamCollideFreeTiles : StreamCollide<L, T, LES, FORCE> {
  using Base = StreamCollide<L, T, LES, FORCE>;
  const std::uint8_t* tile;
  CAISSON_HD void operator()(index_t i) const {
    if (tile[i >> kTileShift]) return;
    Base::operator()(i);
  }
};

// The fluid step with the coupling: StreamCollide where no solid covers the cell.
// OP: the solid operator fixed at compile time (a SolidOperator's value; the kernel then holds that operator's code
// only, a third of the instructions: the GPU's instruction cache), or -1 for the run-time choice `op` (the CPU).
//
// The solids' terms in moment form. Each solid k of a cell (weight B_k, velocity v_k at the cell centre) adds to
// population q a term that is linear in B_k and, through the equilibrium at v_k, quadratic in v_k. Summed over the
// solids they need only B = sum B_k, V = sum B_k v_k and M = sum B_k v_k v_k^T (with tr M = sum B_k |v_k|^2):
//   sum_k B_k feq_q(rho, v_k) = w_q (B drho + rho (4.5 c_q.M.c_q - 1.5 tr M)) + 3 w_q rho c_q.V   (shifted storage)
// so a pair of directions costs the same whatever the number of solids (before: every term once per slot). And the
// momentum solid k takes from the cell, -sum_q B_k (C_q - C_qbar) c_q over the pairs, is -B_k (G + a rho v_k): G a sum
// over the pairs of the cell's populations and equilibrium alone (the same for every solid), the v_k part summed in
// closed form with sum_pairs w_q c_q c_q^T = I/6 (a = 1 for the superposition and Noble-Torczynski operators, 2 for
// bounce-back). The same terms as one slot at a time, regrouped: the numbers agree to round-off.
// XV: experiments compiled in (bits; 0 everywhere but in the C3 configuration's variants, fluid_solver_impl.hpp):
//   kOneLaunch, the plain collision of the unmarked tiles in this kernel (plain_others); kEarlySlot, the first slot's
//   solid and fraction loaded with the count, before the populations (in flight together, not one after the other).
// Compile-time so that the default kernel's code stays as it is (a run-time switch moved its spills).
//   kPsmSlots (with a parity compiled in): the populations' addresses from the step's AaSlots (kernels.hpp), set by
//   the solver (CAISSON_PSM_SLOTS).
//   kPsmPrefetch (with kPsmSlots): each cell first asks the L2 for the populations and flag of the cell `prefetch`
//   cells further on (CAISSON_PSM_PREFETCH), which a block started later will load: the coupled kernel waits on its
//   loads at a quarter occupancy (Nsight Compute, session 18: 46% of its stalls), and a load the L2 holds returns
//   sooner than one from memory. A hint only: the same values.
//   kPsmStaged (with kPsmSlots): the populations staged through shared memory, a tile ahead (the launcher's
//   for_each_staged: while a block computes one tile, the next tile's loads are in flight; CAISSON_PSM_STAGED).
constexpr int kPsmOneLaunch = 1, kPsmEarlySlot = 2, kPsmEven = 4, kPsmOdd = 8, kPsmSlots = 16, kPsmPrefetch = 32,
              kPsmStaged = 64;
template <class L, class T, bool LES, bool FORCE, int OP = -1, int XV = 0>
struct StreamCollidePsm : StreamCollide<L, T, LES, FORCE> {
  using Base = StreamCollide<L, T, LES, FORCE>;
  using R = typename Base::R;
  using Base::f, Base::flags, Base::g, Base::n, Base::odd, Base::p, Base::bt;
  using Lattice = L;
  static constexpr bool kLes = LES, kForce = FORCE;
  CellSolids c;
  SolidArrays s;
  int weighting;  // PsmWeighting
  int op_;        // SolidOperator, when OP is -1
  const std::uint8_t* only_tiles = nullptr;  // when set: the cells of the marked tiles only (the others are left)
  int warp_sums = 0;  // GPU: sum the forces over a warp's cells of one solid before the atomics (add_forces)
  // GPU: 1, a warp in which any cell is covered takes the covered cells' collision for all its cells; 2, every cell
  // of the kernel does (the plain collision's code is then never run here: the instruction cache holds one path).
  // 0 here; the solver passes CAISSON_PSM_WARP_UNIFORM, 2 by default (fluid_solver_impl.hpp).
  int warp_uniform = 0;
  // XV & kOneLaunch, with only_tiles: the cells of the unmarked tiles take the plain collision here instead of being
  // left (the free tiles' kernel is then not launched; CAISSON_PSM_ONE_LAUNCH).
  static constexpr bool plain_others = (XV & kPsmOneLaunch) != 0;
  static constexpr bool early_slot = (XV & kPsmEarlySlot) != 0;  // CAISSON_PSM_EARLY_SLOT
  // XV & kPsmEven or kPsmOdd: the step's parity compiled in (the AA pattern's loads and stores of one parity only)
  static constexpr bool fixed_parity = (XV & (kPsmEven | kPsmOdd)) != 0;  // CAISSON_PSM_PARITY
  CAISSON_HD int parity() const { return (XV & kPsmOdd) ? 1 : ((XV & kPsmEven) ? 0 : odd); }
  static constexpr bool slots_given = (XV & kPsmSlots) != 0;
  static_assert(!slots_given || fixed_parity, "kPsmSlots: the slots of one parity");
  AaSlots<L::Q> slots{};  // with slots_given: aa_slots(g, n, parity())
  static constexpr bool prefetch_ahead = (XV & kPsmPrefetch) != 0;
  static_assert(!prefetch_ahead || slots_given, "kPsmPrefetch: with the slots given");
  index_t prefetch = 0, prefetch_end = 0;  // with prefetch_ahead: the distance in cells; the cells i < prefetch_end do
  static constexpr bool staged_tiles = (XV & kPsmStaged) != 0;
  static_assert(!staged_tiles || slots_given, "kPsmStaged: with the slots given");
  // with staged_tiles: the cells whose links all lie in the arrays (every fluid cell's do); stage() takes the
  // nearest of them for any other cell (its values are not used: only a fluid cell loads populations)
  index_t stage_lo = 0, stage_hi = 0;

  // staged_tiles: cell i's populations copied to dst[q * stride], and then its step from them.
  CAISSON_HD CAISSON_FORCEINLINE void stage(index_t i, T* dst, int stride) const {
    if constexpr (staged_tiles) {
      const index_t j = i < stage_lo ? stage_lo : (i > stage_hi ? stage_hi : i);
      prefetch_l2(flags + j);  // this cell's flag, count and first slot, read when its step comes
      prefetch_l2(c.count + j);
      prefetch_l2(c.id + j);
      prefetch_l2(c.eps + j);
CAISSON_UNROLL
      for (int q = 0; q < L::Q; ++q) copy_async(dst + q * stride, f + (j + slots.load[q]));
    }
  }
  CAISSON_HD void staged(index_t i, const T* src, int stride) const { step<true>(i, src, stride); }

  // A covered cell's coordinates by double-precision reciprocals of the block's row length and rows a layer (set by
  // set_coord_reciprocals; 0: BlockGeometry::coords32's 32-bit divisions). row = floor((u + 1/2) / w) as
  // u (1/w) + 1/(2w): the exact quotient's fraction lies at least 1/(2w) from an integer, and the computed one is off
  // by at most about (u / w) 2^-52 (the reciprocals' and the result's roundings), less than 1/(2w) for any u < 2^51:
  // the floor is the exact quotient (Coupling.CellCoordinatesByReciprocals). A GPU divides 32-bit integers in about
  // 16 instructions; this takes a conversion, a double FMA and a conversion back (the coupled kernel's covered cells,
  // session 23).
  double inv_sx = 0, half_inv_sx = 0, inv_rows = 0, half_inv_rows = 0;
  void set_coord_reciprocals() {
    const double w = double(g.sx()), h = double(g.ny + 2);
    inv_sx = 1.0 / w, half_inv_sx = 0.5 / w, inv_rows = 1.0 / h, half_inv_rows = 0.5 / h;
  }
  CAISSON_HD CAISSON_FORCEINLINE void cell_coords(index_t i, int& x, int& y, int& z) const {
    if (inv_sx == 0 || i >= (index_t(1) << 32)) return g.coords32(i, x, y, z);
    const unsigned u = unsigned(i), w = unsigned(g.sx()), h = unsigned(g.ny + 2);
    const unsigned row = unsigned(double(u) * inv_sx + half_inv_sx);
    const unsigned layer = unsigned(double(row) * inv_rows + half_inv_rows);
    x = int(u - row * w) - 1;
    y = int(row - layer * h) - 1;
    z = int(layer) - 1;
  }
  CAISSON_HD const AaSlots<L::Q>* slots_or_null() const { return slots_given ? &slots : nullptr; }
  CAISSON_HD int op() const { return OP >= 0 ? OP : op_; }

  // What the force sums need of a covered cell after its collision.
  struct Covered {
    int id[kCellSolidSlots];  // the solids, ascending (INT_MAX in unused slots)
    R B[kCellSolidSlots];     // their weights
    R gx, gy, gz, rho;        // G and the density (above)
    int x, y, z;              // the cell's coordinates in the block (once: a division per axis)
#if !defined(__CUDA_ARCH__)
    // CPU: each solid's velocity at the cell centre and lever arm as solid_sums found them, for the force sums (the
    // GPU finds them again there: registers cost it more than the arithmetic)
    R v[kCellSolidSlots][3];
    R r[kCellSolidSlots][3];
#endif
  };

  // One load and one store for every cell, the plain collision or the covered cell's between them: one copy of the
  // loads with their boundary branches in the kernel instead of two (the plain cell's StreamCollide and the covered
  // cell's), for the GPU's instruction cache (Nsight Compute, session 8: 6.3 of 11.3 cycles per instruction waiting
  // for an instruction fetch). The arithmetic is StreamCollide's and collide()'s: the same numbers.
  //
  // A warp whose cells are part covered and part not would run both collisions one after the other (the lanes of the
  // other kind idle): in a bed nearly every warp of 32 cells along x holds pore and grain cells. With warp_uniform such
  // a warp runs the covered collision on all its cells: for a cell no solid covers (B = 0) it is the plain collision,
  // the solids' terms all zero (Noble-Torczynski's regrouped form: the plain collision to round-off; the common form:
  // the fluid share written as t - B (t - f), which is t exactly at B = 0). With warp_uniform 2 every cell of the
  // covered tiles does, the warps with no covered cell too.
  CAISSON_HD void operator()(index_t i) const { step<false>(i, nullptr, 0); }
  template <bool STAGED>
  CAISSON_HD CAISSON_FORCEINLINE void step(index_t i, const T* src, int stride) const {
    if constexpr (prefetch_ahead) {
      if (i < prefetch_end) {
        const index_t j = i + prefetch;
        prefetch_l2(flags + j);
CAISSON_UNROLL
        for (int q = 0; q < L::Q; ++q) prefetch_l2(f + (j + slots.load[q]));
      }
    }
    // An unmarked tile has no covered cell (its counts are zero): left, or with plain_others the plain collision.
    bool marked = true;
    if constexpr (plain_others) {
      marked = !only_tiles || only_tiles[i >> kTileShift];
    } else {
      if (only_tiles && !only_tiles[i >> kTileShift]) return;
    }
    const int nc = marked ? c.count[i] : 0;  // zero outside fluid cells (the mapping skips them)
    const std::uint8_t fl = flags[i];
    Covered cv;
    int id0 = 0;
    float e0 = 0;
    if constexpr (early_slot) {
      if (marked) id0 = c.id[i], e0 = c.eps[i];
    }
    if (cell::type(fl) == cell::Fluid) {
      R fq[L::Q];
      load_populations<L, T, R, 0, fixed_parity, STAGED>(f, flags, g, n, i, fl, parity(), bt, fq, slots_or_null(), src,
                                                         stride);
#if defined(__CUDA_ARCH__)
      // (marked is the same for a block's cells: a block of the GPU's launch is one tile)
      const bool covered =
          marked && (warp_uniform == 2 || (warp_uniform ? __any_sync(__activemask(), nc != 0) : nc != 0));
#else
      const bool covered = nc != 0;
#endif
      if (!covered) {
        collide_trt<L, R, LES, FORCE>(fq, p);
      } else {
        cell_coords(i, cv.x, cv.y, cv.z);
        collide(i, nc, fq, cv, id0, e0);
      }
      store_populations<L, T, R>(f, g, n, i, parity(), fq, p.step, slots_or_null());
#if !defined(__CUDA_ARCH__)
      if (nc != 0) add_forces(nc, cv);
#endif
    }
#if defined(__CUDA_ARCH__)
    add_forces(nc, cv);  // every lane: the warp sums (none in an unmarked tile: nc is 0)
#endif
  }

  // The collision of a covered cell, pair of directions by pair: each pair's populations are collided, relaxed by the
  // fluid share and given the solids' terms at once, so that no second copy of the populations is kept (the copy
  // doubled the registers of the D3Q27 kernel, 174 instead of about 100, and the GPU ran a quarter of the threads).
  CAISSON_HD CAISSON_FORCEINLINE void collide(index_t i, int nc, R* fq, Covered& cv, int id0, float e0) const {
    const R Bsum = solid_weights(i, nc, cv, early_slot, id0, e0);
    // The moments with the half shift of the force that acts here, (1 - B) F; the collision's rates.
    // (the moments' sums without products by the lattice's zero components: the same values, fewer instructions)
    const TrtState<R> st = trt_state<L, R, LES, FORCE, true>(fq, p, R(1) - Bsum);
    SolidSums<R> m;
    solid_sums(nc, cv, m);
    solid_collision(fq, p, st, Bsum, m, cv.gx, cv.gy, cv.gz);
    cv.rho = st.rho;
  }

  // The sums over the solids of a cell that the collision needs (the moment form above).
  template <class W>
  struct SolidSums {
    W Vx, Vy, Vz, Mxx, Myy, Mzz, Mxy, Mxz, Myz;
  };

  // The covered cell's solids in cv (ids ascending, their weights B_k after the weighting rule) and their summed
  // weight B (returned; at most 1: the weights scaled down where the solids' fractions add up to more). With have0 the
  // first slot's solid and fraction are id0 and e0 (loaded before).
  CAISSON_HD CAISSON_FORCEINLINE R solid_weights(index_t i, int nc, Covered& cv, bool have0 = false, int id0 = 0,
                                                 float e0 = 0) const {
    static_assert(kCellSolidSlots == 4, "the sorting network below is for four slots");
    int* id = cv.id;
    R* B = cv.B;
CAISSON_UNROLL
    for (int k = 0; k < kCellSolidSlots; ++k) {
      const bool early = k == 0 && have0;
      id[k] = k < nc ? (early ? id0 : c.id[k * c.n + i]) : INT_MAX;
      B[k] = k < nc ? R(early ? e0 : c.eps[k * c.n + i]) : R(0);
    }
    sort_slot_pair(id, B, 0, 1); sort_slot_pair(id, B, 2, 3); sort_slot_pair(id, B, 0, 2);
    sort_slot_pair(id, B, 1, 3); sort_slot_pair(id, B, 1, 2);
    const R tm = p.tau - R(0.5);
    R Bsum = 0;
CAISSON_UNROLL
    for (int k = 0; k < kCellSolidSlots; ++k) {
      if (weighting == int(PsmWeighting::Tau)) B[k] = B[k] * tm / ((R(1) - B[k]) + tm);
      Bsum += B[k];
    }
    if (Bsum > R(1)) {
CAISSON_UNROLL
      for (int k = 0; k < kCellSolidSlots; ++k) B[k] /= Bsum;
      Bsum = R(1);
    }
    return Bsum;
  }

  // V = sum B_k v_k and M = sum B_k v_k v_k^T of the solids' velocities at the cell centre.
  CAISSON_HD CAISSON_FORCEINLINE void solid_sums(int nc, Covered& cv, SolidSums<R>& m) const {
    R Vx = 0, Vy = 0, Vz = 0, Mxx = 0, Myy = 0, Mzz = 0, Mxy = 0, Mxz = 0, Myz = 0;
    // Unrolled: the loop's carried sums cost the GPU kernel registers (capped at 80, ptxas spilled 92 bytes a thread
    // with the loop, 36 unrolled; the same arithmetic in the same order).
CAISSON_UNROLL
    for (int k = 0; k < kCellSolidSlots; ++k) {
      if (k >= nc) break;
      R vx, vy, vz;
#if defined(__CUDA_ARCH__)
      solid_velocity(slot_of(cv.id, k), cv, vx, vy, vz);
#else
      solid_velocity(cv.id[k], cv, vx, vy, vz, cv.r[k][0], cv.r[k][1], cv.r[k][2]);
      cv.v[k][0] = vx, cv.v[k][1] = vy, cv.v[k][2] = vz;
#endif
      const R Bk = slot_of(cv.B, k);
      const R bx = Bk * vx, by = Bk * vy, bz = Bk * vz;
      Vx += bx; Vy += by; Vz += bz;
      Mxx += bx * vx; Myy += by * vy; Mzz += bz * vz;
      Mxy += bx * vy; Mxz += bx * vz; Myz += by * vz;
    }
    m = SolidSums<R>{Vx, Vy, Vz, Mxx, Myy, Mzz, Mxy, Mxz, Myz};
  }

  // c.M.c of the solids' sums for a lattice direction c (components -1, 0, 1): no products.
  template <class W>
  CAISSON_HD CAISSON_FORCEINLINE static W c_M_c(int cx, int cy, int cz, const SolidSums<W>& m) {
    const W d = add_c(add_c(add_c(W(0), cx * cx, m.Mxx), cy * cy, m.Myy), cz * cz, m.Mzz);
    return d + W(2) * cdot(cx * cy, cx * cz, cy * cz, m.Mxy, m.Mxz, m.Myz);
  }

  // The collision with the solids' terms, from the cell's TRT state st, summed weight B and sums m, in the arithmetic
  // W: R for one cell, or on the CPU's row path (fluid/cpu_rows.hpp) a vector of cells' lanes (a cell no solid covers
  // has B = 0 and m = 0: the plain collision). G, the populations' part of the momentum the solids take, in gx, gy, gz.
  // Noble-Torczynski's operator by its regrouped form (solid_collision_nt), the others by the common one.
  template <class W>
  CAISSON_HD CAISSON_FORCEINLINE void solid_collision(W* fq, const CollisionParams<W>& p, const TrtState<W>& st, W Bsum,
                                                      const SolidSums<W>& m, W& gx, W& gy, W& gz) const {
    if (op() == int(SolidOperator::NobleTorczynski)) return solid_collision_nt(fq, st, Bsum, m, gx, gy, gz);
    solid_collision_common(fq, p, st, Bsum, m, gx, gy, gz);
  }
  // Every operator's terms as written: the fluid's TRT increments relaxed by (1 - B), then each operator's solid
  // terms (Noble-Torczynski's too: the reference of its regrouped form, Coupling.RegroupedNobleTorczynski).
  template <class W>
  CAISSON_HD CAISSON_FORCEINLINE void solid_collision_common(W* fq, const CollisionParams<W>& p, const TrtState<W>& st,
                                                             W Bsum, const SolidSums<W>& m, W& gx, W& gy,
                                                             W& gz) const {
    constexpr int Q = L::Q;
    const int op = this->op();
    const W rho = st.rho, ux = st.ux, uy = st.uy, uz = st.uz, drho = st.drho, usq = st.usq;
    const W trM = m.Mxx + m.Myy + m.Mzz;
    const W relax = W(1) + W(-1) / p.tau;  // 1 - 1/tau
    {  // the rest population
      const W f0 = fq[0];
      const W t = f0 + trt_rest<L, W, FORCE>(f0, st);
      W out = t - Bsum * (t - f0);  // f0 + (1 - B) (t - f0), exactly t where B = 0
      const W w0 = W(L::w(0));
      const W eq_f = w0 * (drho - W(1.5) * rho * usq);
      const W es = w0 * (Bsum * drho - W(1.5) * rho * trM);  // sum_k B_k feq_0(v_k)
      if (op == int(SolidOperator::Superposition)) out += es - Bsum * f0 + Bsum * relax * (f0 - eq_f);
      else if (op == int(SolidOperator::NobleTorczynski)) out += es - Bsum * eq_f;
      fq[0] = out;
    }
    gx = W(0), gy = W(0), gz = W(0);
CAISSON_UNROLL
    for (int q = 1; q < Q; q += 2) {
      const int qb = q + 1;
      const int cx = L::cx(q), cy = L::cy(q), cz = L::cz(q);
      const W f0q = fq[q], f0b = fq[qb];
      W sym, anti;
      trt_pair<L, W, FORCE, true>(q, f0q, f0b, st, sym, anti);
      const W tq = f0q + (sym + anti), tb = f0b + (sym - anti);
      W oq = tq - Bsum * (tq - f0q), ob = tb - Bsum * (tb - f0b);  // as the rest population
      const W w = W(L::w(q));
      const W cu = cdot(cx, cy, cz, ux, uy, uz);
      // The fluid's equilibrium along q and its opposite (symmetric and antisymmetric parts, shifted storage), and
      // the solids' summed: c.M.c from M's components (c's components are -1, 0, 1).
      const W fs = w * (drho + rho * (W(4.5) * cu * cu - W(1.5) * usq)), fa = w * rho * W(3) * cu;
      const W cV = cdot(cx, cy, cz, m.Vx, m.Vy, m.Vz);
      const W cMc = c_M_c(cx, cy, cz, m);
      const W es = w * (Bsum * drho + rho * (W(4.5) * cMc - W(1.5) * trM)), ea = w * rho * W(3) * cV;
      W gq;  // this pair's part of G (along c_q)
      if (op == int(SolidOperator::Superposition)) {
        oq += (es + ea) - Bsum * f0q + Bsum * relax * (f0q - (fs + fa));
        ob += (es - ea) - Bsum * f0b + Bsum * relax * (f0b - (fs - fa));
        gq = (relax - W(1)) * (f0q - f0b) - W(2) * relax * fa;
      } else if (op == int(SolidOperator::NobleTorczynski)) {
        oq += Bsum * (f0b - f0q - (fs - fa)) + (es + ea);
        ob += Bsum * (f0q - f0b - (fs + fa)) + (es - ea);
        gq = W(2) * (f0b - f0q + fa);
      } else {
        oq += Bsum * (f0b - f0q) + W(2) * ea;
        ob += Bsum * (f0q - f0b) - W(2) * ea;
        gq = W(2) * (f0b - f0q);
      }
      gx = add_c(gx, cx, gq); gy = add_c(gy, cy, gq); gz = add_c(gz, cz, gq);
      fq[q] = oq;
      fq[qb] = ob;
    }
  }

  // Noble and Torczynski's operator, the same terms as solid_collision's regrouped per pair into the symmetric and the
  // antisymmetric increment (one term each for f_q and f_qbar):
  //   f~_q = f_q + s + a,  f~_qbar = f_qbar + s - a,  with
  //   s = (1 - B) TRT_sym + sum_k B_k feq_sym(v_k) - B feq_sym(u) = (1 - B) TRT_sym + w rho (4.5 (c.M.c - B (c.u)^2) - T)
  //   a = (1 - B) TRT_anti + B (f_qbar - f_q + feq_anti(u)) + 3 w rho c.V,   T = 1.5 (tr M - B |u|^2)
  // (the density parts of the solids' and the fluid's equilibria cancel in s; the rest population likewise). The
  // (1 - B) of the TRT terms is taken into the rates (and Guo's factors): (1 - B) lambda once a cell instead of once a
  // term. G, the populations' part of the solids' momentum, is 2 sum_q c_q (f_qbar - f_q + feq_anti(u)): the factor 2
  // once, at the end (exact). At B = 0 s and a are the plain TRT increments; the pairs below compute them gathered
  // by P and M (at B = 0 the plain collision to round-off).
  template <class W>
  CAISSON_HD CAISSON_FORCEINLINE void solid_collision_nt(W* fq, const TrtState<W>& st, W Bsum, const SolidSums<W>& m,
                                                         W& gx, W& gy, W& gz) const {
    constexpr int Q = L::Q;
    const W rho = st.rho;
    TrtState<W> sc = st;  // the TRT increments scaled by (1 - B)
    const W fluid = W(1) - Bsum;
    sc.lp = fluid * st.lp, sc.lm = fluid * st.lm, sc.gp = fluid * st.gp, sc.gm = fluid * st.gm;
    const W rT = rho * (W(1.5) * ((m.Mxx + m.Myy + m.Mzz) - Bsum * st.usq)), r45 = W(4.5) * rho;  // rho T, 4.5 rho
    {  // the rest population: s = (1 - B) TRT_rest - w0 rho T
      const W f0 = fq[0];
      fq[0] = f0 + (trt_rest<L, W, FORCE>(f0, sc) - W(L::w(0)) * rT);
    }
    // The pairs: trt_pair's terms expanded (feq_s = w (drho + rho (4.5 cu^2 - 1.5 usq)), feq_anti = 3 w rho cu, with
    // cu = c_q . u) and gathered with s and a by the pair's sum P = f_q + f_qbar and difference M = f_q - f_qbar:
    //   f~_q = hp + hm,  f~_qbar = hp - hm,
    //   hp = P / 2 + s = (1 + lp) / 2 P + w (K0 + 4.5 rho (c.M.c - (lp + B) cu^2)),  K0 = lp (1.5 rho usq - drho) - rho T
    //   hm = M / 2 + a = ((1 + lm) / 2 - B) M + 3 w rho (c.V + (B - lm) cu)
    // (lp, lm: the rates scaled by 1 - B; Guo's terms, with a force, added as trt_pair has them), and the pair's part of
    // G, halved, d = (f_qbar - f_q) + feq_anti = 3 w rho cu - M. The same terms as trt_pair's sym and anti with s and a
    // (Coupling.RegroupedNobleTorczynski: to round-off), in fewer operations: the PTX of C3's configuration (D3Q27,
    // float, no force) has 357 float operations for the covered cell's moments and collision, against 557 with s and
    // a formed as written (docs/PERFORMANCE.md, session 23). The populations themselves are no longer needed once P
    // and M are formed (the moments formed them: moments<LEAN>).
    const W lp = sc.lp, lm = sc.lm;
    const W Ap = W(0.5) + W(0.5) * lp, Am = (W(0.5) + W(0.5) * lm) - Bsum;
    const W K0 = lp * (W(1.5) * rho * st.usq - st.drho) - rT, cB = lp + Bsum, bl = Bsum - lm;
    gx = W(0), gy = W(0), gz = W(0);
CAISSON_UNROLL
    for (int q = 1; q < Q; q += 2) {
      const int qb = q + 1;
      const int cx = L::cx(q), cy = L::cy(q), cz = L::cz(q);
      const W P = fq[q] + fq[qb], M = fq[q] - fq[qb];
      const W w = W(L::w(q));
      const W cu = cdot(cx, cy, cz, st.ux, st.uy, st.uz);
      const W wr3 = w * rho * W(3);
      const W cV = cdot(cx, cy, cz, m.Vx, m.Vy, m.Vz);
      const W cMc = c_M_c(cx, cy, cz, m);
      W hp = Ap * P + w * (K0 + r45 * (cMc - cB * (cu * cu)));
      W hm = Am * M + wr3 * (cV + bl * cu);
      if constexpr (FORCE) {
        const W cF = cdot(cx, cy, cz, st.fx, st.fy, st.fz);
        hp = hp + sc.gp * w * (W(9) * cu * cF - W(3) * st.uF);
        hm = hm + sc.gm * w * W(3) * cF;
      }
      const W d = wr3 * cu - M;
      fq[q] = hp + hm;
      fq[qb] = hp - hm;
      gx = add_c(gx, cx, d); gy = add_c(gy, cy, d); gz = add_c(gz, cz, d);
    }
    gx = W(2) * gx, gy = W(2) * gy, gz = W(2) * gz;
  }

  // The momentum the cell gives to each of its solids, -B_k (G + a rho v_k), and its torque about the sphere's centre,
  // added to the solid's sums: on the CPU into the thread's slice; on the GPU by atomics, with warp_sums first summed
  // over the warp's consecutive cells of the same solid (a grain covers runs of about its diameter in cells along x),
  // so that one lane adds a run's sum: far fewer atomics on the same few addresses.
  CAISSON_HD CAISSON_FORCEINLINE void add_forces(int nc, const Covered& cv) const {
    const R a = op() == int(SolidOperator::BounceBack) ? R(2) : R(1);
#if defined(__CUDA_ARCH__)
    constexpr unsigned kFull = 0xffffffffu;
    if (warp_sums == 2 && __activemask() == kFull) return warp_sums_of<R>(nc, cv, a);
    if (warp_sums == 1 && __activemask() == kFull) return warp_sums_of<double>(nc, cv, a);
#endif
    for (int k = 0; k < kCellSolidSlots; ++k) {  // not unrolled (as above)
      if (k >= nc) break;
      double v[6];
      contribution(cv, k, a, v);
      deposit(slot_of(cv.id, k), v);
    }
  }
#if defined(__CUDA_ARCH__)
  // The warp sums of add_forces in S: double (warp_sums 1), or the collision's precision R (warp_sums 2: in float half
  // the shuffles; each cell's force is a float expression already, and a run adds at most 32 of them).
  template <class S>
  __device__ CAISSON_FORCEINLINE void warp_sums_of(int nc, const Covered& cv, R a) const {
    constexpr unsigned kFull = 0xffffffffu;
    const int lane = int(threadIdx.x & 31);
    for (int k = 0; k < kCellSolidSlots && __any_sync(kFull, k < nc); ++k) {
      S v[6] = {0, 0, 0, 0, 0, 0};
      const int key = k < nc ? slot_of(cv.id, k) : -1;
      if (key >= 0) contribution(cv, k, a, v);
      // Runs of equal keys: a run starts where the key differs from the lane before; the lane at a run's start
      // ends with the sum over [start, end) (shifts by 1, 2, 4, 8, 16, each adding only from inside the run).
      const int before = __shfl_up_sync(kFull, key, 1);
      const bool start = lane == 0 || before != key;
      const unsigned starts = __ballot_sync(kFull, start);
      const unsigned later = starts & ~((2u << lane) - 1u);  // run starts after this lane (none for lane 31)
      const int end = later ? __ffs(later) - 1 : 32;
CAISSON_UNROLL
      for (int d = 1; d < 32; d <<= 1) {
CAISSON_UNROLL
        for (int j = 0; j < 6; ++j) {
          const S o = __shfl_down_sync(kFull, v[j], d);
          if (lane + d < end) v[j] += o;
        }
      }
      if (start && key >= 0) {
        double w[6];
CAISSON_UNROLL
        for (int j = 0; j < 6; ++j) w[j] = double(v[j]);
        deposit(key, w);
      }
    }
  }
#endif
  // Slot k's force (3) and torque (3; zero for a box) in v.
  template <class S>
  CAISSON_HD CAISSON_FORCEINLINE void contribution(const Covered& cv, int k, R a, S* v) const {
    const int sid = slot_of(cv.id, k);
    R vx, vy, vz;
#if defined(__CUDA_ARCH__)
    R rx, ry, rz;  // the lever once, for the velocity and the torque
    solid_velocity(sid, cv, vx, vy, vz, rx, ry, rz);
#else
    vx = cv.v[k][0], vy = cv.v[k][1], vz = cv.v[k][2];
    const R rx = cv.r[k][0], ry = cv.r[k][1], rz = cv.r[k][2];
#endif
    // the force and the torque in the collision's precision R (a float expression in float; the sums over cells and
    // the solids' totals in double)
    const R b = -slot_of(cv.B, k), arho = a * cv.rho;
    const R fx = b * (cv.gx + arho * vx), fy = b * (cv.gy + arho * vy), fz = b * (cv.gz + arho * vz);
    v[0] = S(fx), v[1] = S(fy), v[2] = S(fz);
    v[3] = v[4] = v[5] = S(0);
    if (sid < s.nspheres) {
      v[3] = S(ry * fz - rz * fy);
      v[4] = S(rz * fx - rx * fz);
      v[5] = S(rx * fy - ry * fx);
    }
  }
  CAISSON_HD CAISSON_FORCEINLINE void deposit(int sid, const double* v) const {
    double* out = s.force + 6 * index_t(sid);
#if !defined(__CUDA_ARCH__)
    if (s.force_slice > 0) {  // CPU: this thread's own slice, no other thread writes it
      out += s.force_slice * index_t(omp_get_thread_num());
      for (int j = 0; j < 6; ++j) out[j] += v[j];
      return;
    }
#endif
    for (int j = 0; j < 3; ++j) atomic_add(out + j, v[j]);
    if (sid < s.nspheres)
      for (int j = 3; j < 6; ++j) atomic_add(out + j, v[j]);
  }
  // Global coordinates of the covered cell's centre (as the solids').
  CAISSON_HD CAISSON_FORCEINLINE void centre(const Covered& cv, double& xc, double& yc, double& zc) const {
    xc = cv.x + g.ox + 0.5, yc = cv.y + g.oy + 0.5, zc = cv.z + g.oz + 0.5;
  }
  // Velocity of solid sid at the covered cell's centre: U + Omega x r for a sphere (r by minimum image along periodic
  // axes), the box's translation for a box; with the lever r (zero for a box). In float with the spheres' kinematics
  // packed (s.kin, SolidKin): float arithmetic only. Else the lever's difference of positions in double (the positions
  // are), the lever and the velocity then in the collision's precision R (in float the double arithmetic rounded
  // once: session 23).
  CAISSON_HD CAISSON_FORCEINLINE void solid_velocity(int sid, const Covered& cv, R& vx, R& vy, R& vz) const {
    R rx, ry, rz;
    solid_velocity(sid, cv, vx, vy, vz, rx, ry, rz);
  }
  CAISSON_HD CAISSON_FORCEINLINE void solid_velocity(int sid, const Covered& cv, R& vx, R& vy, R& vz, R& rx, R& ry,
                                                     R& rz) const {
    rx = ry = rz = R(0);
    if (sid < s.nspheres) {
      R wx, wy, wz;
      if constexpr (std::is_same_v<R, float>) {
        if (s.kin) {
          Kin4 a, b, c;
          load_kin(sid, a, b, c);
          rx = lever_r(float(cv.x + g.ox) - c.x, a.w, s.nx, s.periodic[0]);
          ry = lever_r(float(cv.y + g.oy) - c.y, b.w, s.ny, s.periodic[1]);
          rz = lever_r(float(cv.z + g.oz) - c.z, c.w, s.nz, s.periodic[2]);
          wx = b.x, wy = b.y, wz = b.z;
          vx = a.x + wy * rz - wz * ry;
          vy = a.y + wz * rx - wx * rz;
          vz = a.z + wx * ry - wy * rx;
          return;
        }
      }
      double xc, yc, zc, dx, dy, dz;
      centre(cv, xc, yc, zc);
      lever(sid, xc, yc, zc, dx, dy, dz);
      rx = R(dx), ry = R(dy), rz = R(dz);
      const Vec3 vp = s.v[sid], wp = s.w[sid];
      wx = R(wp.x), wy = R(wp.y), wz = R(wp.z);
      vx = R(vp.x) + wy * rz - wz * ry;
      vy = R(vp.y) + wz * rx - wx * rz;
      vz = R(vp.z) + wx * ry - wy * rx;
    } else {
      const SolidBox& bx = s.box[sid - s.nspheres];
      vx = R(bx.v[0]); vy = R(bx.v[1]); vz = R(bx.v[2]);
    }
  }
  // Sphere sid's packed kinematics (SolidKin) as three 16-byte words: {v, hx}, {w, hy}, {b, hz}
  struct Kin4 {
    float x, y, z, w;
  };
  CAISSON_HD CAISSON_FORCEINLINE void load_kin(int sid, Kin4& a, Kin4& b, Kin4& c) const {
#if defined(__CUDA_ARCH__)
    const float4* k = reinterpret_cast<const float4*>(s.kin + sid);
    const float4 ta = __ldg(k), tb = __ldg(k + 1), tc = __ldg(k + 2);
    a = Kin4{ta.x, ta.y, ta.z, ta.w}, b = Kin4{tb.x, tb.y, tb.z, tb.w}, c = Kin4{tc.x, tc.y, tc.z, tc.w};
#else
    const SolidKin& k = s.kin[sid];
    a = Kin4{k.v[0], k.v[1], k.v[2], k.hx};
    b = Kin4{k.w[0], k.w[1], k.w[2], k.hy};
    c = Kin4{k.b[0], k.b[1], k.b[2], k.hz};
#endif
  }
  // The packed lever along one axis: di = i - b (an integer, exact) plus h, by minimum image along a periodic axis
  // (the period added to the integer part, so that the lever is still rounded once)
  CAISSON_HD static float lever_r(float di, float h, int len, int periodic) {
    const float d = di + h;
    if (!periodic) return d;
    const float hl = 0.5f * float(len);
    return d > hl ? (di - float(len)) + h : (d < -hl ? (di + float(len)) + h : d);
  }

  // r = x_cell - x_p of sphere sid (minimum image along periodic axes)
  CAISSON_HD void lever(int sid, double xc, double yc, double zc, double& rx, double& ry, double& rz) const {
    const Vec3 xp = s.x[sid];
    rx = min_image(xc - xp.x, s.nx, s.periodic[0]);
    ry = min_image(yc - xp.y, s.ny, s.periodic[1]);
    rz = min_image(zc - xp.z, s.nz, s.periodic[2]);
  }

  CAISSON_HD static double min_image(double d, int len, int periodic) {
    if (!periodic) return d;
    const double h = 0.5 * len;
    return d > h ? d - len : (d < -h ? d + len : d);
  }
};

}  // namespace caisson
