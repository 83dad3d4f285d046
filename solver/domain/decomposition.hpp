#pragma once
// The global grid split into one block per rank along one axis (slabs). Every rank knows every block (cheap:
// one start per rank), so each can find the owner of any cell and build its halo messages without asking.
//
// The split axis is x: the bucket scenes fill the lower ~75% of z with grains and put the wall mid-x, so z-slabs
// would give some ranks all the grains and others none, and y is periodic and a few grain diameters thin. x-slabs
// give every rank the same number of fluid cells and the same share of the bed (the bed spans all of x); the
// wall adds a little to the one or two ranks it sits on.
#include <array>
#include <vector>
#include "domain/block.hpp"

namespace caisson {

struct Decomposition {
  std::array<int, 3> global{{0, 0, 0}};  // cells of the whole domain
  int axis = 0;                          // the split axis
  int rank = 0;                          // the block this process holds
  std::vector<int> start{0, 0};          // ranks() + 1 entries: first cell of each block along axis, then global

  int ranks() const { return int(start.size()) - 1; }
  bool split() const { return ranks() > 1; }
  BlockGeometry block(int r) const;      // block r with its global offset
  BlockGeometry block() const { return block(rank); }
  // The rank holding global coordinate c along the split axis; c = -1 and c = global are the halo of the first
  // and the last block.
  int owner(int c) const;
};

// One block per rank, as even as the cells allow (the first global % ranks blocks one cell more). InputError
// when there are more ranks than cells along the axis.
Decomposition decompose(std::array<int, 3> global, int ranks, int rank, int axis = 0);
// The whole grid as one block (a run of one process).
inline Decomposition single_block(std::array<int, 3> global) { return decompose(global, 1, 0); }

}  // namespace caisson
