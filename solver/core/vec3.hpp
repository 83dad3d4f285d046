#pragma once
#include <cmath>
#include "backend/hd.hpp"

namespace caisson {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  CAISSON_HD double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  CAISSON_HD double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  CAISSON_HD Vec3& operator+=(const Vec3& o) { x += o.x; y += o.y; z += o.z; return *this; }
};
CAISSON_HD inline Vec3 operator+(Vec3 a, const Vec3& b) { return a += b; }
CAISSON_HD inline Vec3 operator-(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
CAISSON_HD inline Vec3 operator*(double s, const Vec3& a) { return {s * a.x, s * a.y, s * a.z}; }
CAISSON_HD inline double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline double norm(const Vec3& a) { return std::sqrt(dot(a, a)); }

}  // namespace caisson
