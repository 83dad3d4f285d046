#pragma once
// CPU only (fluid_solver_impl.hpp includes it outside nvcc): the fused stream-collide step of kernels.hpp
// vectorised across the cells of an x-row.
//
// The scalar functor (StreamCollide) does one cell at a time and is compute-bound on the CPU. Here each row
// (fixed y, z) is split into runs of plain fluid cells (type Fluid, no boundary neighbour); a run is done in
// chunks of V cells (V: one vector register, with AVX-512 16 floats or 8 doubles; then chunks of V/2), the other
// cells (near a boundary, boundary and ghost cells, the tails of the runs) by the scalar functor.
// In a chunk the populations are held as fq[q] = V lanes: on both AA parities the V values of one population lie
// contiguously in x (slot q or opposite(q), at an offset fixed per q), so the loads and stores are plain vector
// loads and stores. The collision is collide_trt itself, instantiated on Lanes<R, V> (GCC vector types): the same
// formulas in the same order. The results agree with the scalar path's to round-off, not bit for bit: GCC contracts
// different multiply-adds into FMAs in the two (tests/test_fluid.cpp, RowPathEqualsScalarPath).
// In-place safety: the AA pattern reads exactly the slots a cell writes, so the chunk may load all its cells
// before storing any, and rows may run in any order (OpenMP, static schedule over the rows).
// CAISSON_CPU_SCALAR=1 in the environment (read when a solver is made) forces the scalar functor everywhere.
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <type_traits>
#include <utility>
#include <vector>
#include "fluid/kernels.hpp"

namespace caisson {

// Bytes of one chunk's population: one vector register.
#if defined(__AVX512F__)
constexpr int kRowBytes = 64;
#elif defined(__AVX__)
constexpr int kRowBytes = 32;
#else
constexpr int kRowBytes = 16;
#endif

inline bool cpu_rows_enabled() {
  const char* e = std::getenv("CAISSON_CPU_SCALAR");
  return !(e && *e && *e != '0');
}

CAISSON_FORCEINLINE bool plain_fluid(std::uint8_t fl) {
  return cell::type(fl) == cell::Fluid && !(fl & cell::kNearBoundary);
}

// V values of the arithmetic type R, one per cell of a chunk, as a GCC vector: collide_trt<L, Lanes<R, V>> is
// the scalar collision's source with every operation done on all V lanes at once (plain vector instructions,
// contracted to FMAs wherever the scalar code is). Only what collide_trt uses is defined.
template <class R, int V>
struct Lanes {
  typedef R vec __attribute__((vector_size(sizeof(R) * V)));
  vec v;
  Lanes() = default;
  // Broadcast. s - (+0) is s for every s (also -0), where +0 + s would turn -0 into +0.
  CAISSON_FORCEINLINE Lanes(int s) : v(R(s) - vec{}) {}
  CAISSON_FORCEINLINE Lanes(float s) : v(R(s) - vec{}) {}
  CAISSON_FORCEINLINE Lanes(double s) : v(R(s) - vec{}) {}
  CAISSON_FORCEINLINE explicit Lanes(vec x) : v(x) {}
  friend CAISSON_FORCEINLINE Lanes operator+(const Lanes& a, const Lanes& b) { return Lanes(a.v + b.v); }
  friend CAISSON_FORCEINLINE Lanes operator-(const Lanes& a, const Lanes& b) { return Lanes(a.v - b.v); }
  friend CAISSON_FORCEINLINE Lanes operator-(const Lanes& a) { return Lanes(-a.v); }
  friend CAISSON_FORCEINLINE Lanes operator*(const Lanes& a, const Lanes& b) { return Lanes(a.v * b.v); }
  friend CAISSON_FORCEINLINE Lanes operator/(const Lanes& a, const Lanes& b) { return Lanes(a.v / b.v); }
  CAISSON_FORCEINLINE Lanes& operator+=(const Lanes& b) { v += b.v; return *this; }
  CAISSON_FORCEINLINE Lanes& operator-=(const Lanes& b) { v -= b.v; return *this; }
  // Correctly rounded in every lane, as the scalar sqrt (for float: sqrtf(x) equals float(sqrt(double(x)))).
  friend CAISSON_FORCEINLINE Lanes sqrt(const Lanes& a) {
    Lanes r;
    for (int l = 0; l < V; ++l) r.v[l] = __builtin_sqrt(a.v[l]);
    return r;
  }
};

template <class W, class R>
CAISSON_FORCEINLINE CollisionParams<W> broadcast(const CollisionParams<R>& p) {
  CollisionParams<W> w;
  w.tau = W(p.tau);
  w.lambda_plus = W(p.lambda_plus);
  w.lambda_minus = W(p.lambda_minus);
  w.magic = W(p.magic);
  w.trt = p.trt;
  w.smag_c2 = W(p.smag_c2);
  w.fx = W(p.fx); w.fy = W(p.fy); w.fz = W(p.fz);
  w.step = p.step;
  return w;
}

// Elements ahead that a chunk prefetches (4 chunks of 16 floats); CAISSON_CPU_PREFETCH=0 turns it off.
constexpr index_t kRowPrefetch = 4 * kRowBytes / 4;
inline bool cpu_prefetch_enabled() {
  const char* e = std::getenv("CAISSON_CPU_PREFETCH");
  return !(e && *e == '0');
}

// The populations of the V cells of a chunk starting at cell i0 into fq (fq[q].v[lane]), as StreamCollide loads
// those of one cell, and back.
template <int V, bool ODD, bool PREFETCH, class L, class T, bool LES, bool FORCE>
CAISSON_FORCEINLINE void load_chunk(const StreamCollide<L, T, LES, FORCE>& k, index_t i0,
                                    Lanes<typename Arith<T>::type, V>* fq) {
  using R = typename Arith<T>::type;
  const T* const f = k.f;
  const index_t n = k.n;
CAISSON_UNROLL
  for (int q = 0; q < L::Q; ++q) {
    const T* src = ODD ? f + L::opposite(q) * n + i0 - k.g.offset(L::cx(q), L::cy(q), L::cz(q)) : f + q * n + i0;
    // The same slot a few chunks on (the next rows follow in memory): Q streams in and out at once are more than
    // the hardware prefetcher follows. Read for writing: the AA step writes back exactly the slots it reads.
    if (PREFETCH) __builtin_prefetch(src + kRowPrefetch, 1, 3);
    if constexpr (std::is_same_v<T, R>) {
      std::memcpy(&fq[q].v, src, sizeof(fq[q].v));
    } else {
      for (int l = 0; l < V; ++l) fq[q].v[l] = R(src[l]);
    }
  }
}
template <int V, bool ODD, class L, class T, bool LES, bool FORCE>
CAISSON_FORCEINLINE void store_chunk(const StreamCollide<L, T, LES, FORCE>& k, index_t i0,
                                     const Lanes<typename Arith<T>::type, V>* fq) {
  using R = typename Arith<T>::type;
  T* const f = k.f;
  const index_t n = k.n;
  std::uint32_t key[V];  // half storage's random bits (StoreAs): one key a cell
  if constexpr (!std::is_same_v<T, R>)
    for (int l = 0; l < V; ++l) key[l] = StoreAs<T>::key(i0 + l, k.p.step);
CAISSON_UNROLL
  for (int q = 0; q < L::Q; ++q) {
    T* dst = ODD ? f + q * n + i0 + k.g.offset(L::cx(q), L::cy(q), L::cz(q)) : f + L::opposite(q) * n + i0;
    if constexpr (std::is_same_v<T, R>) {
      std::memcpy(dst, &fq[q].v, sizeof(fq[q].v));
    } else {
      for (int l = 0; l < V; ++l) dst[l] = StoreAs<T>::make(fq[q].v[l], key[l], q);
    }
  }
}

// One chunk of V plain fluid cells starting at cell i0: load, collide_trt, store, as StreamCollide does per cell.
template <int V, bool ODD, bool PREFETCH, class L, class T, bool LES, bool FORCE>
CAISSON_FORCEINLINE void stream_collide_chunk(const StreamCollide<L, T, LES, FORCE>& k,
                                              const CollisionParams<Lanes<typename Arith<T>::type, V>>& p,
                                              index_t i0) {
  Lanes<typename Arith<T>::type, V> fq[L::Q];
  load_chunk<V, ODD, PREFETCH>(k, i0, fq);
  collide_trt<L, Lanes<typename Arith<T>::type, V>, LES, FORCE>(fq, p);
  store_chunk<V, ODD>(k, i0, fq);
}

// One chunk of V fluid cells of the coupled step (a StreamCollidePsm, coupling/psm.hpp), some of them covered: each
// covered cell's solids (weights and the sums over its solids) gathered lane by lane, then the covered collision on all
// V lanes at once (a lane no solid covers has B = 0: the plain collision), then each covered cell's force sums in
// the order of the cells, as the functor does them cell by cell (the same order into the thread's slice).
template <int V, bool ODD, bool PREFETCH, class Psm>
CAISSON_FORCEINLINE void stream_collide_chunk_covered(const Psm& k, const CollisionParams<Lanes<typename Psm::R, V>>& p,
                                                      index_t i0) {
  using R = typename Psm::R;
  using W = Lanes<R, V>;
  using L = typename Psm::Lattice;
  const auto& base = static_cast<const typename Psm::Base&>(k);
  W fq[L::Q];
  load_chunk<V, ODD, PREFETCH>(base, i0, fq);
  typename Psm::Covered cv[V];
  typename Psm::template SolidSums<R> one;
  typename Psm::template SolidSums<W> m;
  W Bsum;
  int nc[V];
  for (int l = 0; l < V; ++l) {
    const index_t i = i0 + l;
    nc[l] = k.c.count[i];
    one = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    R B = 0;
    if (nc[l] != 0) {
      k.cell_coords(i, cv[l].x, cv[l].y, cv[l].z);
      B = k.solid_weights(i, nc[l], cv[l]);
      k.solid_sums(nc[l], cv[l], one);
    }
    Bsum.v[l] = B;
    m.Vx.v[l] = one.Vx, m.Vy.v[l] = one.Vy, m.Vz.v[l] = one.Vz;
    m.Mxx.v[l] = one.Mxx, m.Myy.v[l] = one.Myy, m.Mzz.v[l] = one.Mzz;
    m.Mxy.v[l] = one.Mxy, m.Mxz.v[l] = one.Mxz, m.Myz.v[l] = one.Myz;
  }
  // (LEAN: the moments from the pairs' sums and differences, which the regrouped collision takes too: as the
  // scalar path's collide())
  const TrtState<W> st = trt_state<L, W, Psm::kLes, Psm::kForce, true>(fq, p, W(1) - Bsum);
  W gx, gy, gz;
  k.solid_collision(fq, p, st, Bsum, m, gx, gy, gz);
  store_chunk<V, ODD>(base, i0, fq);
  for (int l = 0; l < V; ++l) {
    if (nc[l] == 0) continue;
    cv[l].gx = gx.v[l], cv[l].gy = gy.v[l], cv[l].gz = gz.v[l], cv[l].rho = st.rho.v[l];
    k.add_forces(nc[l], cv[l]);
  }
}

// The chunk at i0: plain, or (COUPLED: cell is the coupled step's functor) with covered cells when a solid covers any.
template <int V, bool ODD, bool PREFETCH, bool COUPLED, class L, class T, bool LES, bool FORCE, class Cell>
CAISSON_FORCEINLINE void run_chunk(const StreamCollide<L, T, LES, FORCE>& k, const Cell& cell,
                                   const CollisionParams<Lanes<typename Arith<T>::type, V>>& p, index_t i0) {
  if constexpr (COUPLED) {
    bool any = false;
    for (int l = 0; l < V; ++l) any |= cell.c.count[i0 + l] != 0;
    if (any) return stream_collide_chunk_covered<V, ODD, PREFETCH>(cell, p, i0);
  }
  stream_collide_chunk<V, ODD, PREFETCH>(k, p, i0);
}

// The halo exchange done inside the step, row by row, while the rows are in cache. Each copy of a population
// goes right after the row of the cell whose step last writes its source slot; nothing else reads or writes the
// source or the destination slot during the step (the AA pattern: a cell's reads and writes are its own slots),
// so this equals the separate HaloExchange pass after the step.
//   fill (after an even step): ghost h <- all populations of its image, which the even step writes in place:
//     after the image's row.
//   give_back (after an odd step): image <- population q of ghost h, written by the odd step of cell h - c_q:
//     after that cell's row.
struct RowCopy {
  index_t dst, src;
  int len;
  std::uint32_t mask;
};
struct RowCopies {
  std::vector<index_t> start;  // copies of row r: list[start[r], start[r + 1])
  std::vector<RowCopy> list;
  bool empty() const { return list.empty(); }
};

template <class L>
RowCopies row_copies(const std::vector<HaloCopy>& halo, const BlockGeometry& g, bool give_back) {
  const index_t sx = g.sx(), rows = g.cells() / sx;
  std::vector<std::pair<index_t, RowCopy>> one;  // (row, copy of one cell)
  for (const HaloCopy& c : halo) {
    if (!give_back) {
      one.push_back({c.src / sx, RowCopy{c.dst, c.src, 1, c.mask}});
      continue;
    }
    for (int q = 0; q < L::Q; ++q)
      if (c.mask & (1u << q))
        one.push_back({(c.src - g.offset(L::cx(q), L::cy(q), L::cz(q))) / sx, RowCopy{c.dst, c.src, 1, 1u << q}});
  }
  std::stable_sort(one.begin(), one.end(), [](const auto& a, const auto& b) {
    if (a.first != b.first) return a.first < b.first;
    if (a.second.mask != b.second.mask) return a.second.mask < b.second.mask;
    return a.second.src < b.second.src;
  });
  RowCopies out;
  out.start.assign(rows + 1, 0);
  for (size_t k = 0; k < one.size(); ++k) {
    const index_t r = one[k].first;
    const RowCopy& c = one[k].second;
    RowCopy* last = out.list.empty() ? nullptr : &out.list.back();
    // runs of consecutive cells with the same populations, within one row
    if (k > 0 && one[k - 1].first == r && last && last->mask == c.mask && last->dst + last->len == c.dst &&
        last->src + last->len == c.src)
      ++last->len;
    else
      out.list.push_back(c), ++out.start[r + 1];
  }
  for (index_t r = 0; r < rows; ++r) out.start[r + 1] += out.start[r];
  return out;
}

template <class L, class T>
CAISSON_FORCEINLINE void do_row_copies(T* f, index_t n, const RowCopies& c, index_t r) {
  for (index_t k = c.start[r]; k < c.start[r + 1]; ++k) {
    const RowCopy& e = c.list[k];
    for (int q = 0; q < L::Q; ++q) {
      if (!(e.mask & (1u << q))) continue;
      T* d = f + q * n + e.dst;
      const T* s = f + q * n + e.src;
      for (int j = 0; j < e.len; ++j) d[j] = s[j];
    }
  }
}

// Runs of plain_fluid cells in chunks. `cell(i)`: the step of one cell that is not in a chunk (k itself for the plain
// step; with COUPLED the coupled step's functor, whose chunks with covered cells go through
// stream_collide_chunk_covered).
template <bool ODD, bool COUPLED, class L, class T, bool LES, bool FORCE, class Cell>
void stream_collide_rows_parity(const StreamCollide<L, T, LES, FORCE>& k, const RowCopies* halo, const Cell& cell) {
  using R = typename Arith<T>::type;
  constexpr int V = int(kRowBytes / sizeof(R));
  const index_t sx = k.g.sx(), rows = k.n / sx;
  const CollisionParams<Lanes<R, V>> pv = broadcast<Lanes<R, V>>(k.p);
  const CollisionParams<Lanes<R, V / 2>> ph = broadcast<Lanes<R, V / 2>>(k.p);
  if (halo && halo->empty()) halo = nullptr;
  const std::uint8_t* flags = k.flags;
  const auto plain = [flags](index_t i) { return plain_fluid(flags[i]); };
  static const bool prefetch = cpu_prefetch_enabled();
#pragma omp parallel for schedule(static)
  for (index_t r = 0; r < rows; ++r) {
    const index_t end = (r + 1) * sx;
    index_t i = r * sx;
    while (i < end) {
      if (!plain(i)) {
        cell(i);
        ++i;
        continue;
      }
      index_t j = i + 1;
      while (j < end && plain(j)) ++j;
      if (prefetch)
        for (; i + V <= j; i += V) run_chunk<V, ODD, true, COUPLED>(k, cell, pv, i);
      else
        for (; i + V <= j; i += V) run_chunk<V, ODD, false, COUPLED>(k, cell, pv, i);
      for (; i + V / 2 <= j; i += V / 2) run_chunk<V / 2, ODD, false, COUPLED>(k, cell, ph, i);
      for (; i < j; ++i) cell(i);
    }
    if (halo) do_row_copies<L, T>(k.f, k.n, *halo, r);
  }
}

// The whole step: every cell of the block (halo included), as Exec::for_each(n, k) would do it, then the halo
// copies of this parity (`halo`: the fill list's copies after an even step, the give-back list's after an odd one).
template <class L, class T, bool LES, bool FORCE>
void stream_collide_rows(const StreamCollide<L, T, LES, FORCE>& k, const RowCopies* halo) {
  if (k.odd) stream_collide_rows_parity<true, false>(k, halo, k);
  else stream_collide_rows_parity<false, false>(k, halo, k);
}

// The coupled step (a StreamCollidePsm, coupling/psm.hpp) the same way: runs of plain fluid cells in chunks, those
// with covered cells through the covered collision on all lanes, every other cell through the coupled functor (the
// force sums into the thread's slice, in the order of the cells either way). No halo copies here: the coupled step
// does them in a pass of their own.
template <class Psm>
void stream_collide_rows_coupled(const Psm& k) {
  const auto& base = static_cast<const typename Psm::Base&>(k);
  if (k.odd) stream_collide_rows_parity<true, true>(base, nullptr, k);
  else stream_collide_rows_parity<false, true>(base, nullptr, k);
}

}  // namespace caisson
