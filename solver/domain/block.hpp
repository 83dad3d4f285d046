#pragma once
// A block of the domain: nx*ny*nz interior cells and one halo layer on every side. The domain is a set of
// blocks from the start (one for now); MPI later gives each rank its own blocks without a rewrite.
// Halo cells hold either a boundary condition (outside a non-periodic face) or a ghost copy of another
// block's (or, for periodic axes, this block's) cells.
#include <cstdint>
#include "backend/hd.hpp"

namespace caisson {

struct BlockGeometry {
  int nx = 0, ny = 0, nz = 0;  // interior cells
  int ox = 0, oy = 0, oz = 0;  // global index of interior cell (0,0,0)
  CAISSON_HD index_t sx() const { return nx + 2; }
  CAISSON_HD index_t sxy() const { return index_t(nx + 2) * (ny + 2); }
  CAISSON_HD index_t cells() const { return sxy() * (nz + 2); }  // including the halo
  CAISSON_HD index_t interior_cells() const { return index_t(nx) * ny * nz; }
  // Interior coordinates run 0..n-1; the halo is at -1 and n.
  CAISSON_HD index_t index(int x, int y, int z) const { return (index_t(z + 1) * (ny + 2) + (y + 1)) * sx() + (x + 1); }
  CAISSON_HD void coords(index_t i, int& x, int& y, int& z) const {
    x = int(i % sx()) - 1;
    y = int((i / sx()) % (ny + 2)) - 1;
    z = int(i / sxy()) - 1;
  }
  // The same by 32-bit division where the index fits (every block that fits a device: 2^32 cells would need 400 GB);
  // a 64-bit division is several times dearer on both backends (the coupled kernel takes a covered cell's coordinates).
  CAISSON_HD void coords32(index_t i, int& x, int& y, int& z) const {
    if (i >= (index_t(1) << 32)) return coords(i, x, y, z);
    const unsigned u = unsigned(i), w = unsigned(sx()), row = u / w;
    x = int(u - row * w) - 1;
    y = int(row % unsigned(ny + 2)) - 1;
    z = int(row / unsigned(ny + 2)) - 1;
  }
  CAISSON_HD bool interior(int x, int y, int z) const { return x >= 0 && x < nx && y >= 0 && y < ny && z >= 0 && z < nz; }
  // Offset of the neighbour along a lattice velocity.
  CAISSON_HD index_t offset(int cx, int cy, int cz) const { return cx + cy * sx() + cz * sxy(); }
};

// Per-cell flag byte: bits 0-2 the cell type, bit 3 "fluid cell with a boundary neighbour",
// bits 4-7 the boundary-condition slot (index into BoundaryTable) for boundary cells.
namespace cell {
enum Type : std::uint8_t { Fluid = 0, Wall = 1, FreeSlip = 2, Velocity = 3, Pressure = 4, Ghost = 5 };
constexpr std::uint8_t kTypeMask = 0x7;
constexpr std::uint8_t kNearBoundary = 0x8;
CAISSON_HD inline int type(std::uint8_t f) { return f & kTypeMask; }
CAISSON_HD inline int slot(std::uint8_t f) { return f >> 4; }
CAISSON_HD inline std::uint8_t make(int type, int slot) { return std::uint8_t(type | (slot << 4)); }
// Cells whose stored populations stream normally: fluid and ghost copies.
CAISSON_HD inline bool streams(std::uint8_t f) { int t = type(f); return t == Fluid || t == Ghost; }
}  // namespace cell

// Boundary values, small enough to travel by value with every launch (so steering a velocity costs nothing).
struct BoundarySlot {
  float ux = 0, uy = 0, uz = 0;  // wall / inlet velocity (lattice)
  float rho = 1;                 // prescribed density (pressure boundary; also the moving-wall density)
  int normal_axis = 0;           // free-slip: the axis normal to the wall
};
struct BoundaryTable {
  static constexpr int kSlots = 16;
  BoundarySlot slot[kSlots];
};

}  // namespace caisson
