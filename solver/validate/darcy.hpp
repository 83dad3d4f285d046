#pragma once
// A Darcy-flow oracle for the suction-bucket scenes, independent of the lattice Boltzmann solver.
//
// Steady 2-D Darcy flow in x (width) and z (height) (the scenes are periodic in y, so the mean flow is 2-D):
//   q = -(k/mu) grad p,  div q = 0   (gravity removed: its hydrostatic part cancels in a differential pressure
//                                     taken at equal heights).
// Domain [0, W] x [0, H]. A porous bed of permeability k fills z < bed_top; above it the clear fluid is modelled as
// a porous medium of permeability clear_permeability_factor * k. The bucket wall is an impermeable box
// x in [wall_x0, wall_x1], z in [wall_tip, H] hanging from the top.
// Boundaries: top left of the wall (x < wall_x0): p = 0; top right of the wall (x > wall_x1): prescribed outward
// (upward) Darcy velocity u_s, the suction; everything else, the wall faces included: no flux (optionally the
// bottom z = 0 at p = 0 too, for 1-D checks).
//
// Discretisation: cell-centred finite volumes on a uniform nx x nz grid (dx = W/nx, dz = H/nz), two-point fluxes
// with harmonic-mean face transmissibilities, Dirichlet faces at half a cell from the centre. The SPD system is
// factorised with Eigen's SimplicialLDLT (a direct solver) and the solution refined with that factorisation, the
// residual taken in flux form in long double: with the 1e4 permeability contrast a single double solve is only
// good to ~1e-8 in dP, the refined one to ~1e-15 (see darcy.cpp). Cells are classified by their centre: a cell is wall when
// its centre lies inside the closed wall box, and bed (permeability k) when its centre is below bed_top, else clear
// fluid. On the top row, a fluid cell whose centre is left of wall_x0 has the p = 0 face, one right of wall_x1 the
// suction face, one in between (only when the wall has zero height) a no-flux face. So the effective geometry is
// the given one snapped to the grid; grids whose faces fall on every geometric edge reproduce it exactly (for the
// seed scene, W = 0.111, H = 0.1305, x0 = 0.0505, x1 = 0.0605, tip 0.080, bed 0.100: cells of 0.5/n mm).
//
// Everything is per unit depth in y: fluxes in m^2/s. dP is linear in u_s and in mu/k, so the LBM comparison can
// use the geometric factor dP k / (mu u_s) (a length, m) from darcy_geometric_factor().
#include <limits>
#include <vector>

namespace caisson {

struct DarcyGeometry {
  double width_m = 0, height_m = 0;   // W (x), H (z)
  double bed_top_m = 0;               // porous bed for z < bed_top (0 <= bed_top <= H)
  double wall_x0_m = 0, wall_x1_m = 0;  // wall box in x (0 <= x0 <= x1 <= W); x0 == x1: no wall cells
  double wall_tip_m = 0;              // wall box from z = tip up to H (0 <= tip <= H); tip == H: no wall cells
};

struct DarcyOptions {
  int nx = 0, nz = 0;                 // the grid; when both are 0, from cell_m: n = round(length / cell_m)
  double cell_m = 0;
  double clear_permeability_factor = 1e4;   // k_clear / k for the fluid above the bed
  double monitor_height_fraction = 0.95;    // dP is sampled in the row whose cells contain z = this * H
  bool bottom_pressure = false;             // also p = 0 on the whole bottom face (1-D checks)
  // NaN: the top faces right of the wall carry the suction flux u_s. A number: they hold this pressure instead
  // (Dirichlet; parallel-conductance checks), and outflow_m2_s is the flux that leaves through them.
  double top_right_pressure_Pa = std::numeric_limits<double>::quiet_NaN();
};

// The grid solve_darcy uses for a geometry and options (cell (i, j): x column i, z row j, index j * nx + i).
struct DarcyGrid {
  int nx = 0, nz = 0;
  double dx_m = 0, dz_m = 0;
  double xc(int i) const { return (i + 0.5) * dx_m; }
  double zc(int j) const { return (j + 0.5) * dz_m; }
  bool wall(const DarcyGeometry& g, int i, int j) const;   // the cell's centre lies in the closed wall box
};
DarcyGrid darcy_grid(const DarcyGeometry& g, const DarcyOptions& o);

struct DarcyResult {
  // dP = p_left - p_right in the monitor row, in the fluid cells adjacent to the wall on both sides (the last
  // cell whose centre is left of wall_x0, the first right of wall_x1); positive under suction. NaN for a side
  // that has no such cell (wall at the domain edge).
  double dP_Pa = 0, p_left_Pa = 0, p_right_Pa = 0;
  double inflow_m2_s = 0;    // net flux into the domain through the p = 0 faces (per unit depth)
  double outflow_m2_s = 0;   // flux out through the suction faces = u_s * (their total length)
  double residual = 0;       // |flux imbalance| / |b| over the fluid cells after refinement (rounding level)
  int nx = 0, nz = 0;
  double dx_m = 0, dz_m = 0;
  int monitor_row = 0, left_column = -1, right_column = -1;   // where dP was sampled
  std::vector<double> pressure;   // Pa at cell centres, index k * nx + i (z row k, x column i); NaN in wall cells
};

// Solves the Darcy problem. Throws InputError (core/error.hpp) naming the problem for a geometry outside the
// domain, a non-positive permeability, viscosity or permeability factor, no grid (zero cells) or one over 5e7
// cells, and a configuration whose fluid is not all connected to a pressure boundary (the system is singular).
DarcyResult solve_darcy(const DarcyGeometry& g, double permeability_m2, double viscosity_Pa_s, double suction_m_s,
                        const DarcyOptions& o);

// The same with a permeability per cell (the heterogeneous oracle): permeability_m2[j * nx + i] on the grid of
// darcy_grid(g, o), wall cells ignored; g.bed_top_m and o.clear_permeability_factor are not used (the field carries
// the clear fluid too). The homogeneous solve_darcy is this with k below bed_top and k * factor above, bit for bit.
// Throws InputError for a field of the wrong size or a fluid cell whose permeability is not positive and finite.
DarcyResult solve_darcy_field(const DarcyGeometry& g, const std::vector<double>& permeability_m2,
                              double viscosity_Pa_s, double suction_m_s, const DarcyOptions& o);

// The geometric factor dP k / (mu u_s) in m (solve_darcy with k = mu = u_s = 1); throws InputError when dP is
// undefined (no fluid cell on one side of the wall).
double darcy_geometric_factor(const DarcyGeometry& g, const DarcyOptions& o);

}  // namespace caisson
