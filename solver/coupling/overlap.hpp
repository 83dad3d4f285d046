#pragma once
// Fraction of a lattice cell covered by a solid (lattice units: cells are unit cubes, cell centres at
// integer + 1/2 in block coordinates).
//   sphere_fraction_linear: Jones & Williams (2017) linear approximation in the signed distance of the cell
//     centre to the sphere surface, with the offset V_a that makes the summed volume right (MODEL.md).
//   sphere_fraction_sampled: the reference, by sub-sampling the cell with s^3 points.
//   box_fraction: an axis-aligned box, exact (product of the three 1-D overlaps).
#include <cmath>
#include "backend/hd.hpp"

namespace caisson {

// The offset f_r = V_a - R + 1/2 of the linear approximation, for radius R > sqrt(1/2) (in cells).
CAISSON_HD inline double linear_fraction_offset(double R) {
  const double R2 = R * R, s = ::sqrt(R2 - 0.5);
  const double Va = (1.0 / 12.0 - R2) * ::atan(0.5 * s / (0.5 - R2)) + s / 3.0 +
                    (R2 - 1.0 / 12.0) * ::atan(0.5 / s) - (4.0 / 3.0) * R2 * R * ::atan(0.25 / (R * s));
  return Va - R + 0.5;
}

// eps = clamp(f_r - d, 0, 1) with d = |x - x_p| - R; `dist` is |x - x_p|.
CAISSON_HD inline double sphere_fraction_linear(double dist, double R, double offset) {
  const double e = offset - (dist - R);
  return e < 0 ? 0.0 : (e > 1 ? 1.0 : e);
}

// Reference: the share of s^3 regularly placed points of the cell (centre c) inside the sphere.
CAISSON_HD inline double sphere_fraction_sampled(double cx, double cy, double cz, double px, double py, double pz,
                                                 double R, int s) {
  const double R2 = R * R, h = 1.0 / s;
  int in = 0;
  for (int k = 0; k < s; ++k) {
    const double z = cz - 0.5 + (k + 0.5) * h - pz;
    for (int j = 0; j < s; ++j) {
      const double y = cy - 0.5 + (j + 0.5) * h - py;
      for (int i = 0; i < s; ++i) {
        const double x = cx - 0.5 + (i + 0.5) * h - px;
        in += (x * x + y * y + z * z <= R2);
      }
    }
  }
  return double(in) / (double(s) * s * s);
}

CAISSON_HD inline double interval_overlap(double c, double lo, double hi) {
  const double a = c - 0.5 > lo ? c - 0.5 : lo, b = c + 0.5 < hi ? c + 0.5 : hi;
  return b > a ? b - a : 0.0;
}

CAISSON_HD inline double box_fraction(double cx, double cy, double cz, const double* lo, const double* hi) {
  return interval_overlap(cx, lo[0], hi[0]) * interval_overlap(cy, lo[1], hi[1]) * interval_overlap(cz, lo[2], hi[2]);
}

}  // namespace caisson
