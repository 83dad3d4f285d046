#pragma once
// Lattice velocity sets as constexpr tables, so that after loop unrolling every index is a
// compile-time constant (a run-time-indexed table spills the populations to local memory on the GPU).
// Ordering: 0 rest; then opposite pairs (q, q+1) for odd q: 6 faces, 12 edges, 8 corners (D3Q27 only).
// D3Q19 is the first 19 entries of D3Q27.
#include "backend/hd.hpp"

namespace caisson {

struct D3Q27Table {
  CAISSON_HD static constexpr int cx(int q) {
    constexpr int t[27] = {0, 1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, -1, 1};
    return t[q];
  }
  CAISSON_HD static constexpr int cy(int q) {
    constexpr int t[27] = {0, 0, 0, 1, -1, 0, 0, 1, -1, -1, 1, 0, 0, 0, 0, 1, -1, 1, -1, 1, -1, 1, -1, -1, 1, 1, -1};
    return t[q];
  }
  CAISSON_HD static constexpr int cz(int q) {
    constexpr int t[27] = {0, 0, 0, 0, 0, 1, -1, 0, 0, 0, 0, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, -1, 1, 1, -1, 1, -1};
    return t[q];
  }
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
