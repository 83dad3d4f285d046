#pragma once
// Lattice velocity sets as constexpr tables, so that after loop unrolling every index is a
// compile-time constant (a run-time-indexed table spills the populations to local memory on the GPU).
// Ordering: 0 rest; then opposite pairs (q, q+1) for odd q: 6 faces, 12 edges, 8 corners (D3Q27 only).
// D3Q19 is the first 19 entries of D3Q27.
#include "backend/hd.hpp"

namespace caisson {

#define CAISSON_D3Q27_CX 0, 1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, -1, 1
#define CAISSON_D3Q27_CY 0, 0, 0, 1, -1, 0, 0, 1, -1, -1, 1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1, -1, 1, 1, -1
#define CAISSON_D3Q27_CZ 0, 0, 0, 0, 0, 1, -1, 0, 0, 0, 0, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, 1, -1

// On the host the tables live at namespace scope: where a loop is not fully unrolled (the coupled kernel's loop
// over solid slots), a function-local table would be rebuilt on the stack at every call; GCC did not inline them
// (9% of a coupled CPU step in perf). On the device the local constexpr table folds after unrolling.
namespace lattice_tables {
inline constexpr int cx[27] = {CAISSON_D3Q27_CX};
inline constexpr int cy[27] = {CAISSON_D3Q27_CY};
inline constexpr int cz[27] = {CAISSON_D3Q27_CZ};
}  // namespace lattice_tables

struct D3Q27Table {
#if defined(__CUDA_ARCH__)
#define CAISSON_TABLE(name, list) { constexpr int t[27] = {list}; return t[q]; }
#else
#define CAISSON_TABLE(name, list) { return lattice_tables::name[q]; }
#endif
  CAISSON_HD CAISSON_FORCEINLINE static constexpr int cx(int q) CAISSON_TABLE(cx, CAISSON_D3Q27_CX)
  CAISSON_HD CAISSON_FORCEINLINE static constexpr int cy(int q) CAISSON_TABLE(cy, CAISSON_D3Q27_CY)
  CAISSON_HD CAISSON_FORCEINLINE static constexpr int cz(int q) CAISSON_TABLE(cz, CAISSON_D3Q27_CZ)
#undef CAISSON_TABLE
};

template <int Q_>
struct Lattice {
  static_assert(Q_ == 19 || Q_ == 27, "D3Q19 or D3Q27");
  static constexpr int Q = Q_;
  CAISSON_HD static constexpr int cx(int q) { return D3Q27Table::cx(q); }
  CAISSON_HD static constexpr int cy(int q) { return D3Q27Table::cy(q); }
  CAISSON_HD static constexpr int cz(int q) { return D3Q27Table::cz(q); }
  CAISSON_HD static constexpr int c(int q, int axis) { return axis == 0 ? cx(q) : (axis == 1 ? cy(q) : cz(q)); }
  CAISSON_HD static constexpr int opposite(int q) { return q == 0 ? 0 : ((q & 1) ? q + 1 : q - 1); }
  CAISSON_HD static constexpr double w(int q) {
    if (Q_ == 27) return q == 0 ? 8.0 / 27 : (q < 7 ? 2.0 / 27 : (q < 19 ? 1.0 / 54 : 1.0 / 216));
    return q == 0 ? 1.0 / 3 : (q < 7 ? 1.0 / 18 : 1.0 / 36);
  }
  // The velocity whose component along `axis` is reversed (specular reflection at a free-slip wall).
  CAISSON_HD static constexpr int mirror(int q, int axis) {
    int x = cx(q) * (axis == 0 ? -1 : 1), y = cy(q) * (axis == 1 ? -1 : 1), z = cz(q) * (axis == 2 ? -1 : 1);
    for (int p = 0; p < Q_; ++p)
      if (cx(p) == x && cy(p) == y && cz(p) == z) return p;
    return -1;
  }
};

using D3Q19 = Lattice<19>;
using D3Q27 = Lattice<27>;

}  // namespace caisson
