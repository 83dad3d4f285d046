#pragma once
// The bed as the heterogeneous Darcy oracle sees it (validate/darcy.hpp, solve_darcy_field): a porosity per Darcy
// cell from the grains' geometry (never from a flow solution), a window average over about one grain diameter, and
// a permeability per cell by Kozeny-Carman's shape carried from a measured reference:
//   k(phi) = k_ref * [phi^3 / (1 - phi)^2] / [phi_ref^3 / (1 - phi_ref)^2],   at most k_clear.
// The scenes are periodic and thin in y, so every field is a mean over the whole depth (2-D in x and z).
//
// Two solid fractions of the same spheres:
//   solid_fraction_exact:  the spheres' exact volume inside each Darcy cell (x-z rectangle, whole depth): the z
//                          integral of the chord 2 sqrt(R^2 - dx^2 - dz^2) analytic, the x integral by 8-point
//                          Gauss-Legendre on the part of the cell the sphere spans (exact for the whole sphere:
//                          the summed volume of a sphere is 4/3 pi R^3 to round-off; per cell within ~1e-4).
//   solid_fraction_mapped: what the lattice Boltzmann coupling maps (coupling/psm.hpp): in every lattice cell of
//                          edge h the linear covered fraction eps of each sphere (coupling/overlap.hpp), summed over
//                          the spheres and clamped to 1 as the collision does, averaged over y; each Darcy cell takes
//                          the value of the lattice column that holds its centre. (The slot limit of 4 solids a
//                          cell is not applied: the overflow is counted.)
#include <vector>

#include "core/vec3.hpp"
#include "validate/darcy.hpp"

namespace caisson {

// Solid fraction of every cell of `grid` (index j * nx + i), clamped to [0, 1]; spheres periodic in y with period
// depth_m (at least the largest diameter).
std::vector<double> solid_fraction_exact(const DarcyGrid& grid, const std::vector<Vec3>& centre_m,
                                         const std::vector<double>& radius_m, double depth_m);

struct MappedLattice {
  double h_m = 0;          // lattice cell edge
  int nx = 0, ny = 0, nz = 0;  // lattice cells (origin at 0; periodic in y)
};
// `overflow_cells` (optional) receives the number of lattice cells with more than 4 spheres.
std::vector<double> solid_fraction_mapped(const DarcyGrid& grid, const std::vector<Vec3>& centre_m,
                                          const std::vector<double>& radius_m, const MappedLattice& lattice,
                                          long long* overflow_cells = nullptr);

// Mean of f over a square window of side window_m centred on each cell (each neighbour weighted by the part of it
// inside the window), over the cells that are neither wall nor outside the domain: the window is cut by the
// domain's faces and the wall, not filled with solid. Wall cells keep their value.
std::vector<double> window_average(const std::vector<double>& f, const DarcyGeometry& g, const DarcyGrid& grid,
                                   double window_m);

// Kozeny-Carman's shape phi^3 / (1 - phi)^2.
double kozeny_carman_shape(double phi);

// k(phi) as above for every cell, min(k, k_clear); phi >= 1 gives k_clear.
std::vector<double> kozeny_carman_permeability(const std::vector<double>& porosity, double k_ref, double phi_ref,
                                               double k_clear);

}  // namespace caisson
