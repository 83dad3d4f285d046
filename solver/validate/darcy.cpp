// The Darcy oracle of darcy.hpp: cell-centred finite volumes, harmonic-mean transmissibilities, Eigen's
// SimplicialLDLT.
#include "validate/darcy.hpp"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>
#include <fmt/format.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "core/error.hpp"

namespace caisson {

namespace {

[[noreturn]] void bad(const std::string& what) { throw InputError("darcy: " + what); }

void require_finite(double v, const char* name) {
  if (!std::isfinite(v)) bad(fmt::format("{} = {} is not a finite number", name, v));
}

void validate(const DarcyGeometry& g, double k, double mu, double u, const DarcyOptions& o) {
  require_finite(g.width_m, "width_m");
  require_finite(g.height_m, "height_m");
  require_finite(g.bed_top_m, "bed_top_m");
  require_finite(g.wall_x0_m, "wall_x0_m");
  require_finite(g.wall_x1_m, "wall_x1_m");
  require_finite(g.wall_tip_m, "wall_tip_m");
  require_finite(u, "suction_m_s");
  if (g.width_m <= 0) bad(fmt::format("width_m = {} must be positive", g.width_m));
  if (g.height_m <= 0) bad(fmt::format("height_m = {} must be positive", g.height_m));
  if (g.bed_top_m < 0 || g.bed_top_m > g.height_m)
    bad(fmt::format("bed_top_m = {} is outside the domain [0, {}]", g.bed_top_m, g.height_m));
  if (g.wall_x0_m < 0 || g.wall_x0_m > g.width_m)
    bad(fmt::format("wall_x0_m = {} is outside the domain [0, {}]", g.wall_x0_m, g.width_m));
  if (g.wall_x1_m < 0 || g.wall_x1_m > g.width_m)
    bad(fmt::format("wall_x1_m = {} is outside the domain [0, {}]", g.wall_x1_m, g.width_m));
  if (g.wall_x1_m < g.wall_x0_m)
    bad(fmt::format("wall_x1_m = {} is left of wall_x0_m = {}", g.wall_x1_m, g.wall_x0_m));
  if (g.wall_tip_m < 0 || g.wall_tip_m > g.height_m)
    bad(fmt::format("wall_tip_m = {} is outside the domain [0, {}]", g.wall_tip_m, g.height_m));
  if (!(k > 0) || !std::isfinite(k)) bad(fmt::format("permeability = {} m^2 must be positive and finite", k));
  if (std::isinf(o.top_right_pressure_Pa))
    bad(fmt::format("top_right_pressure_Pa = {} must be finite (or NaN: the suction flux)", o.top_right_pressure_Pa));
  if (!(mu > 0) || !std::isfinite(mu)) bad(fmt::format("viscosity = {} Pa s must be positive and finite", mu));
  if (!(o.clear_permeability_factor > 0) || !std::isfinite(o.clear_permeability_factor))
    bad(fmt::format("clear_permeability_factor = {} must be positive and finite", o.clear_permeability_factor));
  if (!(o.monitor_height_fraction > 0) || o.monitor_height_fraction > 1)
    bad(fmt::format("monitor_height_fraction = {} must be in (0, 1]", o.monitor_height_fraction));
  if (o.nx < 0 || o.nz < 0) bad(fmt::format("grid nx = {}, nz = {} has a negative size", o.nx, o.nz));
  if ((o.nx == 0) != (o.nz == 0))
    bad(fmt::format("grid nx = {}, nz = {}: give both (or neither, with cell_m)", o.nx, o.nz));
  if (o.nx == 0 && !(o.cell_m > 0))
    bad(fmt::format("grid of zero cells: give nx and nz, or cell_m > 0 (cell_m = {})", o.cell_m));
}

}  // namespace

DarcyGrid darcy_grid(const DarcyGeometry& g, const DarcyOptions& o) {
  validate(g, 1.0, 1.0, 0.0, o);
  int nx = o.nx, nz = o.nz;
  if (nx == 0) {
    const double fx = std::round(g.width_m / o.cell_m), fz = std::round(g.height_m / o.cell_m);
    if (!(fx >= 1) || !(fz >= 1))
      bad(fmt::format("grid of zero cells: cell_m = {} is larger than the domain {} x {}", o.cell_m, g.width_m,
                      g.height_m));
    if (fx * fz > 5e7) bad(fmt::format("grid of {} x {} cells is too large (over 5e7)", fx, fz));
    nx = static_cast<int>(fx);
    nz = static_cast<int>(fz);
  }
  if (static_cast<double>(nx) * nz > 5e7) bad(fmt::format("grid of {} x {} cells is too large (over 5e7)", nx, nz));
  DarcyGrid grid;
  grid.nx = nx;
  grid.nz = nz;
  grid.dx_m = g.width_m / nx;
  grid.dz_m = g.height_m / nz;
  return grid;
}

bool DarcyGrid::wall(const DarcyGeometry& g, int i, int j) const {
  const double x = xc(i), z = zc(j);
  return x >= g.wall_x0_m && x <= g.wall_x1_m && z >= g.wall_tip_m;
}

namespace {

// The solver behind both entry points: `perm` holds the permeability of every cell of the grid (wall cells unused).
DarcyResult solve_on_grid(const DarcyGeometry& g, const DarcyGrid& grid, const std::vector<double>& perm, double mu,
                          double u_s, const DarcyOptions& o) {
  const int nx = grid.nx, nz = grid.nz;
  const double dx = grid.dx_m, dz = grid.dz_m;
  const std::int64_t ncell = static_cast<std::int64_t>(nx) * nz;
  auto xc = [&](int i) { return grid.xc(i); };
  auto id = [&](int i, int j) { return static_cast<std::int64_t>(j) * nx + i; };

  // Classification by cell centre; unknown number per fluid cell (-1 for wall cells).
  std::vector<int> unknown(ncell, -1);
  int n = 0;
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i)
      if (!grid.wall(g, i, j)) unknown[id(i, j)] = n++;
  if (n == 0) bad("the wall covers every cell");
  const bool pressure_right = std::isfinite(o.top_right_pressure_Pa);
  const double p_right_face = pressure_right ? o.top_right_pressure_Pa : 0.0;

  // Boundary faces. top_kind: 0 no flux, 1 p = 0, 2 suction (or p = top_right_pressure_Pa).
  auto top_kind = [&](int i) { return xc(i) < g.wall_x0_m ? 1 : (xc(i) > g.wall_x1_m ? 2 : 0); };
  auto t_top = [&](int i) { return dx * perm[id(i, nz - 1)] / (mu * 0.5 * dz); };
  auto t_bottom = [&](int i) { return dx * perm[id(i, 0)] / (mu * 0.5 * dz); };

  // Every fluid cell must connect to a p = 0 face, else the system is singular.
  {
    std::vector<char> seen(n, 0);
    std::vector<std::int64_t> stack;
    auto push = [&](int i, int j) {
      const int u = unknown[id(i, j)];
      if (u >= 0 && !seen[u]) {
        seen[u] = 1;
        stack.push_back(id(i, j));
      }
    };
    for (int i = 0; i < nx; ++i) {
      if (top_kind(i) == 1 || (pressure_right && top_kind(i) == 2)) push(i, nz - 1);
      if (o.bottom_pressure) push(i, 0);
    }
    if (stack.empty()) bad("no pressure (p = 0) boundary face: the wall covers the whole top left of it");
    while (!stack.empty()) {
      const std::int64_t c = stack.back();
      stack.pop_back();
      const int i = static_cast<int>(c % nx), j = static_cast<int>(c / nx);
      if (i > 0) push(i - 1, j);
      if (i + 1 < nx) push(i + 1, j);
      if (j > 0) push(i, j - 1);
      if (j + 1 < nz) push(i, j + 1);
    }
    int reached = 0;
    for (char v : seen) reached += v;
    if (reached != n)
      bad(fmt::format("{} of {} fluid cells are cut off from the pressure boundary (the wall reaches the "
                      "bottom?)", n - reached, n));
  }

  // The discrete problem in flux form: for fluid cell c, sum over its links T (p_c - p_other) + outflow_c = 0,
  // with p_other = 0 across Dirichlet faces. Links between fluid cells are stored once (each T shared by both
  // cells, so the scheme conserves mass exactly).
  struct Link {
    int u, v;
    double t;
  };
  struct Face {
    int u;
    double t, p;   // transmissibility to the face, the face's pressure
    bool right;    // a top face right of the wall (top_right_pressure_Pa)
  };
  std::vector<Link> links;
  std::vector<Face> dirichlet;
  links.reserve(static_cast<std::size_t>(n) * 2);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(n);
  double outflow = 0;
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) {
      const int u = unknown[id(i, j)];
      if (u < 0) continue;
      const double kc = perm[id(i, j)];
      auto link = [&](int i2, int j2, double face, double dist) {   // harmonic mean of the two permeabilities
        const int v = unknown[id(i2, j2)];
        if (v >= 0) links.push_back({u, v, face / (mu * (0.5 * dist / kc + 0.5 * dist / perm[id(i2, j2)]))});
      };
      if (i + 1 < nx) link(i + 1, j, dz, dx);
      if (j + 1 < nz) link(i, j + 1, dx, dz);
      if (j == nz - 1) {
        const int kind = top_kind(i);
        if (kind == 1) dirichlet.push_back({u, t_top(i), 0.0, false});
        if (kind == 2 && pressure_right) {
          dirichlet.push_back({u, t_top(i), p_right_face, true});
          b[u] += t_top(i) * p_right_face;
        } else if (kind == 2) {
          b[u] -= u_s * dx;
          outflow += u_s * dx;
        }
      }
      if (j == 0 && o.bottom_pressure) dirichlet.push_back({u, t_bottom(i), 0.0, false});
    }
  Eigen::SparseMatrix<double> A(n, n);
  {
    std::vector<Eigen::Triplet<double>> trip;
    trip.reserve(links.size() * 4 + dirichlet.size());
    for (const Link& l : links) {
      trip.emplace_back(l.u, l.u, l.t);
      trip.emplace_back(l.v, l.v, l.t);
      trip.emplace_back(l.u, l.v, -l.t);
      trip.emplace_back(l.v, l.u, -l.t);
    }
    for (const Face& f : dirichlet) trip.emplace_back(f.u, f.u, f.t);
    A.setFromTriplets(trip.begin(), trip.end());
  }
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(A);
  if (ldlt.info() != Eigen::Success) throw InstabilityError("darcy: the sparse LDLT factorisation failed");

  // Solving A p = b once is not accurate enough for an oracle. With the permeability contrast (k_clear / k), the
  // pressure in the clear fluid is nearly uniform: the differences that carry the flux there are ~1e-4 of p
  // itself. The stored diagonal of A, the rounded sum of its links, then differs from that sum by ~1e-16 of it,
  // which acts as a spurious leak of strength 1e-16 T_clear p per cell and moves dP by ~1e-8 (relative); rounding
  // p to double alone leaves a relative residual near 1e-9. So the LDLT factorisation serves as the preconditioner
  // of an iterative refinement in which the solution is kept in long double and the residual is evaluated in the
  // flux form above (differences p_c - p_other, no diagonal) in long double: it converges to the solution of
  // the conservative discrete problem with the transmissibilities as rounded, to ~1e-13.
  Eigen::VectorXd res(n);
  std::vector<long double> pl(n, 0.0L);
  auto residual = [&]() {
    std::vector<long double> acc(b.data(), b.data() + n);
    for (const Link& l : links) {
      const long double f = static_cast<long double>(l.t) * (pl[l.u] - pl[l.v]);
      acc[l.u] -= f;
      acc[l.v] += f;
    }
    for (const Face& f : dirichlet) acc[f.u] -= static_cast<long double>(f.t) * pl[f.u];   // (b holds t p_face)
    long double norm2 = 0;
    for (int q = 0; q < n; ++q) {
      res[q] = static_cast<double>(acc[q]);
      norm2 += acc[q] * acc[q];
    }
    return std::sqrt(norm2);
  };
  long double rnorm = residual();
  for (int it = 0; it < 20; ++it) {
    const Eigen::VectorXd dp = ldlt.solve(res);
    if (ldlt.info() != Eigen::Success) throw InstabilityError("darcy: the sparse LDLT solve failed");
    long double dnorm2 = 0, pnorm2 = 0;
    for (int q = 0; q < n; ++q) {
      pl[q] += dp[q];
      dnorm2 += static_cast<long double>(dp[q]) * dp[q];
      pnorm2 += pl[q] * pl[q];
    }
    rnorm = residual();
    if (dnorm2 <= 1e-34L * pnorm2) break;   // corrections below 1e-17 of the solution
  }

  DarcyResult r;
  r.nx = nx;
  r.nz = nz;
  r.dx_m = dx;
  r.dz_m = dz;
  r.outflow_m2_s = outflow;
  long double bnorm2 = 0;   // (a loop, not b.norm(): GCC 12 warns inside Eigen's AVX-512 reduction)
  for (int q = 0; q < n; ++q) bnorm2 += static_cast<long double>(b[q]) * b[q];
  const long double bnorm = std::sqrt(bnorm2);
  r.residual = static_cast<double>(bnorm > 0 ? rnorm / bnorm : rnorm);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  r.pressure.assign(ncell, nan);
  for (std::int64_t c = 0; c < ncell; ++c)
    if (unknown[c] >= 0) r.pressure[c] = static_cast<double>(pl[unknown[c]]);
  long double inflow = 0, out_right = 0;
  for (const Face& f : dirichlet) {
    const long double q = static_cast<long double>(f.t) * (static_cast<long double>(f.p) - pl[f.u]);
    if (f.right) out_right -= q;
    else inflow += q;
  }
  r.inflow_m2_s = static_cast<double>(inflow);
  if (pressure_right) r.outflow_m2_s = static_cast<double>(out_right);

  // The monitor row and the fluid cells next to the wall in it.
  int row = static_cast<int>(std::floor(o.monitor_height_fraction * g.height_m / dz));
  if (row > nz - 1) row = nz - 1;
  if (row < 0) row = 0;
  r.monitor_row = row;
  for (int i = 0; i < nx; ++i) {
    if (xc(i) < g.wall_x0_m) r.left_column = i;
    if (xc(i) > g.wall_x1_m && r.right_column < 0) r.right_column = i;
  }
  r.p_left_Pa = r.left_column >= 0 ? r.pressure[id(r.left_column, row)] : nan;
  r.p_right_Pa = r.right_column >= 0 ? r.pressure[id(r.right_column, row)] : nan;
  r.dP_Pa = r.p_left_Pa - r.p_right_Pa;
  return r;
}

}  // namespace

DarcyResult solve_darcy(const DarcyGeometry& g, double k, double mu, double u_s, const DarcyOptions& o) {
  validate(g, k, mu, u_s, o);
  const DarcyGrid grid = darcy_grid(g, o);
  const double k_clear = k * o.clear_permeability_factor;
  std::vector<double> perm(static_cast<std::size_t>(grid.nx) * grid.nz);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) perm[static_cast<std::size_t>(j) * grid.nx + i] = grid.zc(j) < g.bed_top_m ? k : k_clear;
  return solve_on_grid(g, grid, perm, mu, u_s, o);
}

DarcyResult solve_darcy_field(const DarcyGeometry& g, const std::vector<double>& permeability_m2, double mu,
                              double u_s, const DarcyOptions& o) {
  validate(g, 1.0, mu, u_s, o);
  const DarcyGrid grid = darcy_grid(g, o);
  if (permeability_m2.size() != static_cast<std::size_t>(grid.nx) * grid.nz)
    bad(fmt::format("permeability field of {} values for a grid of {} x {} cells", permeability_m2.size(), grid.nx,
                    grid.nz));
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      const double k = permeability_m2[static_cast<std::size_t>(j) * grid.nx + i];
      if (!grid.wall(g, i, j) && (!(k > 0) || !std::isfinite(k)))
        bad(fmt::format("permeability = {} m^2 in cell ({}, {}) must be positive and finite", k, i, j));
    }
  return solve_on_grid(g, grid, permeability_m2, mu, u_s, o);
}

double darcy_geometric_factor(const DarcyGeometry& g, const DarcyOptions& o) {
  const DarcyResult r = solve_darcy(g, 1.0, 1.0, 1.0, o);
  if (!std::isfinite(r.dP_Pa)) bad("dP is undefined: no fluid cell on one side of the wall");
  return r.dP_Pa;
}

}  // namespace caisson
