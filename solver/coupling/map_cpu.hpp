#pragma once
// CPU only (fluid_solver_impl.hpp includes it outside nvcc): MapSphereRows without atomics.
//
// The rows of the spheres' cubes are grouped by the z layer of the block they lie in (a counting sort, spheres in
// the order they are mapped, ascending ids); each OpenMP thread takes whole layers and maps every row of a layer
// itself, so no other thread writes the layer's cells and the slots are filled by plain increments (the atomic
// increments of the generic launch, and the cache lines the two threads passed to and fro, cost most of the
// mapping on the CPU). The cells mapped and their fractions are MapSphereRows' own; a cell's slots now come in
// ascending sphere id order whatever the number of threads, and the collision sorts them by id as before: the
// same step bit for bit.
#include <cmath>
#include <vector>
#include "coupling/psm.hpp"

namespace caisson {

struct LayerRows {  // the (sphere, z offset in its cube) pairs of every layer: list[start[z], start[z + 1])
  struct Entry {
    int p, lz;
  };
  std::vector<index_t> start;
  std::vector<Entry> list;
};

// Every row of the first `mapped` spheres (m.only's, or 0..mapped-1), as Exec::for_each(mapped * side^2, m) maps them.
inline void map_sphere_rows_by_layer(const MapSphereRows& m, index_t mapped, LayerRows& L) {
  const int nz = m.g.nz, side = m.side;
  // Block layer of z offset lz of sphere p's cube, or -1 outside the block (MapSphereRows' wrap and clip).
  auto layer = [&](int first, int lz) {
    int cz = first + lz;
    if (!wrap_cell(cz, m.s.nz, m.s.periodic[2])) return -1;
    cz -= m.g.oz;
    return cz >= 0 && cz < nz ? cz : -1;
  };
  auto first_of = [&](int p) { return int(std::ceil(m.s.x[p].z - m.s.r[p] - 1.5)); };
  L.start.assign(size_t(nz) + 1, 0);
  for (index_t k = 0; k < mapped; ++k) {
    const int p = m.only ? m.only[k] : int(k), first = first_of(p);
    if (m.moved.skip(m.s.x[p], p)) continue;  // the incremental mapping: the spheres that moved only
    for (int lz = 0; lz < side; ++lz) {
      const int z = layer(first, lz);
      if (z >= 0) ++L.start[size_t(z) + 1];
    }
  }
  for (int z = 0; z < nz; ++z) L.start[size_t(z) + 1] += L.start[size_t(z)];
  L.list.resize(size_t(L.start[size_t(nz)]));
  {
    std::vector<index_t> at(L.start.begin(), L.start.end() - 1);
    for (index_t k = 0; k < mapped; ++k) {
      const int p = m.only ? m.only[k] : int(k), first = first_of(p);
      if (m.moved.skip(m.s.x[p], p)) continue;
      for (int lz = 0; lz < side; ++lz) {
        const int z = layer(first, lz);
        if (z >= 0) L.list[size_t(at[size_t(z)]++)] = LayerRows::Entry{p, lz};
      }
    }
  }
  const LayerRows::Entry* list = L.list.data();
  const index_t* start = L.start.data();
#pragma omp parallel for schedule(dynamic, 1)
  for (int z = 0; z < nz; ++z)
    for (index_t e = start[z]; e < start[z + 1]; ++e) {
      // The layer's rows one after the other, its terms taken once (a row has 5 to 7 cells at 4.4 cells a diameter:
      // per row, the divisions and ceilings of its set-up cost about as much as its cells).
      const int p = list[e].p;
      MapSphereRows::Span w;
      if (!m.layer(p, list[e].lz, w)) continue;
      for (int ly = 0; ly < side; ++ly)
        if (m.row_of_layer(ly, w))
          for (int x = w.lo; x <= w.hi; ++x) m.cell<true>(p, w, x);
    }
}

}  // namespace caisson
