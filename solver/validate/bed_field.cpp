// The bed's porosity and permeability fields for the heterogeneous Darcy oracle (bed_field.hpp).
#include "validate/bed_field.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "core/error.hpp"
#include "coupling/overlap.hpp"

namespace caisson {

namespace {

[[noreturn]] void bad(const std::string& what) { throw InputError("bed field: " + what); }

void check_spheres(const std::vector<Vec3>& c, const std::vector<double>& r) {
  if (c.size() != r.size()) bad(fmt::format("{} centres but {} radii", c.size(), r.size()));
  for (size_t k = 0; k < r.size(); ++k)
    if (!(r[k] > 0) || !std::isfinite(r[k]) || !std::isfinite(c[k].x) || !std::isfinite(c[k].z))
      bad(fmt::format("sphere {}: radius {} m at ({}, {}, {}) m", k, r[k], c[k].x, c[k].y, c[k].z));
}

// 8-point Gauss-Legendre on [-1, 1].
constexpr double kPi = 3.14159265358979323846;
constexpr double kGaussNode[8] = {-0.9602898564975363, -0.7966664774136267, -0.5255324099163290,
                                  -0.1834346424956498, 0.1834346424956498,  0.5255324099163290,
                                  0.7966664774136267,  0.9602898564975363};
constexpr double kGaussWeight[8] = {0.1012285362903763, 0.2223810344533745, 0.3137066458778873,
                                    0.3626837833783620, 0.3626837833783620, 0.3137066458778873,
                                    0.2223810344533745, 0.1012285362903763};

}  // namespace

std::vector<double> solid_fraction_exact(const DarcyGrid& grid, const std::vector<Vec3>& centre,
                                         const std::vector<double>& radius, double depth_m) {
  check_spheres(centre, radius);
  if (!(depth_m > 0)) bad(fmt::format("depth {} m must be positive", depth_m));
  const int nx = grid.nx, nz = grid.nz;
  const double dx = grid.dx_m, dz = grid.dz_m;
  std::vector<double> vol(static_cast<size_t>(nx) * nz, 0.0);
  for (size_t s = 0; s < centre.size(); ++s) {
    const double R = radius[s], cx = centre[s].x, cz = centre[s].z;
    if (2 * R > depth_m * (1 + 1e-12)) bad(fmt::format("sphere {} of diameter {} m is wider than the depth {} m", s, 2 * R, depth_m));
    const int i0 = std::max(0, int(std::floor((cx - R) / dx))), i1 = std::min(nx - 1, int(std::floor((cx + R) / dx)));
    const int j0 = std::max(0, int(std::floor((cz - R) / dz))), j1 = std::min(nz - 1, int(std::floor((cz + R) / dz)));
    for (int i = i0; i <= i1; ++i) {
      const double a = std::max(i * dx, cx - R), b = std::min((i + 1) * dx, cx + R);
      if (!(b > a)) continue;
      const double mid = 0.5 * (a + b), half = 0.5 * (b - a);
      for (int q = 0; q < 8; ++q) {
        const double x = mid + half * kGaussNode[q];
        const double rho2 = R * R - (x - cx) * (x - cx);
        if (!(rho2 > 0)) continue;
        const double rho = std::sqrt(rho2);
        // integral of the chord 2 sqrt(rho^2 - t^2) over t: G(t) = t sqrt(rho^2 - t^2) + rho^2 asin(t / rho)
        // (at the chord's ends exactly +-rho2 pi / 2: rho2 - rho * rho may round to 1e-16 rho2, whose square root
        // would add 1e-8 of the volume)
        auto G = [&](double t) {
          if (t >= rho) return 0.5 * kPi * rho2;
          if (t <= -rho) return -0.5 * kPi * rho2;
          return t * std::sqrt(std::max(0.0, rho2 - t * t)) + rho2 * std::asin(t / rho);
        };
        for (int j = j0; j <= j1; ++j) {
          const double ta = std::max(j * dz - cz, -rho), tb = std::min((j + 1) * dz - cz, rho);
          if (!(tb > ta)) continue;
          vol[static_cast<size_t>(j) * nx + i] += half * kGaussWeight[q] * (G(tb) - G(ta));
        }
      }
    }
  }
  for (double& v : vol) v = std::clamp(v / (depth_m * dx * dz), 0.0, 1.0);
  return vol;
}

std::vector<double> solid_fraction_mapped(const DarcyGrid& grid, const std::vector<Vec3>& centre,
                                          const std::vector<double>& radius, const MappedLattice& L,
                                          long long* overflow_cells) {
  check_spheres(centre, radius);
  if (!(L.h_m > 0) || L.nx <= 0 || L.ny <= 0 || L.nz <= 0)
    bad(fmt::format("lattice of {} x {} x {} cells of {} m", L.nx, L.ny, L.nz, L.h_m));
  const size_t n3 = static_cast<size_t>(L.nx) * L.ny * L.nz;
  std::vector<double> eps(n3, 0.0);
  std::vector<int> count(n3, 0);
  for (size_t s = 0; s < centre.size(); ++s) {
    const double R = radius[s] / L.h_m;
    if (!(R > std::sqrt(0.5)))
      bad(fmt::format("sphere {}: radius {} cells is below sqrt(1/2), where the linear fraction is undefined", s, R));
    const double off = linear_fraction_offset(R);
    const double px = centre[s].x / L.h_m, py = centre[s].y / L.h_m, pz = centre[s].z / L.h_m;
    for (int z = int(std::floor(pz - R - 1.5)); z <= int(std::ceil(pz + R + 1.5)); ++z) {
      if (z < 0 || z >= L.nz) continue;
      for (int y = int(std::floor(py - R - 1.5)); y <= int(std::ceil(py + R + 1.5)); ++y) {
        const int yy = ((y % L.ny) + L.ny) % L.ny;
        for (int x = int(std::floor(px - R - 1.5)); x <= int(std::ceil(px + R + 1.5)); ++x) {
          if (x < 0 || x >= L.nx) continue;
          const double ddx = x + 0.5 - px, ddy = y + 0.5 - py, ddz = z + 0.5 - pz;
          const double dist = std::sqrt(ddx * ddx + ddy * ddy + ddz * ddz);
          if (dist > R + 1.0) continue;
          const double e = sphere_fraction_linear(dist, R, off);
          if (!(e > 0)) continue;
          const size_t c = (static_cast<size_t>(z) * L.ny + yy) * L.nx + x;
          eps[c] += double(float(e));   // the coupling stores eps as float
          ++count[c];
        }
      }
    }
  }
  long long over = 0;
  std::vector<double> column(static_cast<size_t>(L.nx) * L.nz, 0.0);
  for (int z = 0; z < L.nz; ++z)
    for (int y = 0; y < L.ny; ++y)
      for (int x = 0; x < L.nx; ++x) {
        const size_t c = (static_cast<size_t>(z) * L.ny + y) * L.nx + x;
        over += count[c] > 4;
        column[static_cast<size_t>(z) * L.nx + x] += std::min(1.0, eps[c]) / L.ny;
      }
  if (overflow_cells) *overflow_cells = over;
  std::vector<double> out(static_cast<size_t>(grid.nx) * grid.nz, 0.0);
  for (int j = 0; j < grid.nz; ++j)
    for (int i = 0; i < grid.nx; ++i) {
      const int x = std::clamp(int(std::floor(grid.xc(i) / L.h_m)), 0, L.nx - 1);
      const int z = std::clamp(int(std::floor(grid.zc(j) / L.h_m)), 0, L.nz - 1);
      out[static_cast<size_t>(j) * grid.nx + i] = std::clamp(column[static_cast<size_t>(z) * L.nx + x], 0.0, 1.0);
    }
  return out;
}

std::vector<double> window_average(const std::vector<double>& f, const DarcyGeometry& g, const DarcyGrid& grid,
                                   double window_m) {
  const int nx = grid.nx, nz = grid.nz;
  if (f.size() != static_cast<size_t>(nx) * nz) bad(fmt::format("field of {} values for {} x {} cells", f.size(), nx, nz));
  if (!(window_m > 0)) bad(fmt::format("window {} m must be positive", window_m));
  const double dx = grid.dx_m, dz = grid.dz_m, hw = 0.5 * window_m;
  const int ri = int(std::ceil(hw / dx)) + 1, rj = int(std::ceil(hw / dz)) + 1;
  std::vector<char> fluid(f.size());
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) fluid[static_cast<size_t>(j) * nx + i] = !grid.wall(g, i, j);
  // weight of the neighbour at offset d (cells) along an axis of cell h: the part of it inside [-hw, hw]
  auto weight = [](int d, double h, double half) {
    const double lo = std::max((d - 0.5) * h, -half), hi = std::min((d + 0.5) * h, half);
    return hi > lo ? (hi - lo) / h : 0.0;
  };
  std::vector<double> wx(2 * ri + 1), wz(2 * rj + 1);
  for (int d = -ri; d <= ri; ++d) wx[d + ri] = weight(d, dx, hw);
  for (int d = -rj; d <= rj; ++d) wz[d + rj] = weight(d, dz, hw);
  std::vector<double> out(f);
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) {
      if (!fluid[static_cast<size_t>(j) * nx + i]) continue;
      double sw = 0, sf = 0;
      for (int b = std::max(0, j - rj); b <= std::min(nz - 1, j + rj); ++b)
        for (int a = std::max(0, i - ri); a <= std::min(nx - 1, i + ri); ++a) {
          const size_t c = static_cast<size_t>(b) * nx + a;
          if (!fluid[c]) continue;
          const double w = wx[a - i + ri] * wz[b - j + rj];
          sw += w;
          sf += w * f[c];
        }
      out[static_cast<size_t>(j) * nx + i] = sf / sw;
    }
  return out;
}

double kozeny_carman_shape(double phi) { return phi * phi * phi / ((1 - phi) * (1 - phi)); }

std::vector<double> kozeny_carman_permeability(const std::vector<double>& porosity, double k_ref, double phi_ref,
                                               double k_clear) {
  if (!(k_ref > 0) || !(phi_ref > 0 && phi_ref < 1) || !(k_clear >= k_ref))
    bad(fmt::format("reference k = {} m^2 at porosity {}, k_clear = {} m^2", k_ref, phi_ref, k_clear));
  const double shape_ref = kozeny_carman_shape(phi_ref);
  std::vector<double> k(porosity.size());
  for (size_t c = 0; c < porosity.size(); ++c) {
    const double phi = porosity[c];
    if (!(phi >= 0)) bad(fmt::format("porosity {} in cell {}", phi, c));
    k[c] = phi >= 1 ? k_clear : std::min(k_clear, k_ref * kozeny_carman_shape(phi) / shape_ref);
    if (!(k[c] > 0)) k[c] = k_ref * 1e-12;   // a fully solid cell: practically closed, still a regular system
  }
  return k;
}

}  // namespace caisson
