#include "domain/decomposition.hpp"
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

Decomposition decompose(std::array<int, 3> global, int ranks, int rank, int axis) {
  if (axis < 0 || axis > 2) throw InputError(fmt::format("decomposition: split axis {} is not 0, 1 or 2", axis));
  if (ranks < 1 || rank < 0 || rank >= ranks)
    throw InputError(fmt::format("decomposition: rank {} of {} ranks", rank, ranks));
  const int n = global[size_t(axis)];
  if (ranks > n)
    throw InputError(fmt::format("decomposition: {} ranks but only {} cells along {} (the split axis): use at most {} "
                                 "ranks or a finer grid", ranks, n, "xyz"[axis], n));
  Decomposition d;
  d.global = global;
  d.axis = axis;
  d.rank = rank;
  d.start.assign(size_t(ranks) + 1, 0);
  const int base = n / ranks, extra = n % ranks;
  for (int r = 0; r < ranks; ++r) d.start[size_t(r) + 1] = d.start[size_t(r)] + base + (r < extra ? 1 : 0);
  return d;
}

BlockGeometry Decomposition::block(int r) const {
  BlockGeometry g;
  g.nx = global[0], g.ny = global[1], g.nz = global[2];
  const int lo = start[size_t(r)], len = start[size_t(r) + 1] - lo;
  (axis == 0 ? g.nx : axis == 1 ? g.ny : g.nz) = len;
  (axis == 0 ? g.ox : axis == 1 ? g.oy : g.oz) = lo;
  return g;
}

int Decomposition::owner(int c) const {
  if (c < 0) return 0;
  if (c >= global[size_t(axis)]) return ranks() - 1;
  int lo = 0, hi = ranks() - 1;  // the last block whose start is <= c
  while (lo < hi) {
    const int mid = (lo + hi + 1) / 2;
    if (start[size_t(mid)] <= c) lo = mid;
    else hi = mid - 1;
  }
  return lo;
}

}  // namespace caisson
