#pragma once
// Half-precision storage of the populations (Precision::Half): IEEE 754 binary16, arithmetic in float.
//
// The populations are stored shifted by their weight (f - w_q, kernels.hpp) and, in half, scaled by 2^12 as well:
// the shifted values of a slow flow are 1e-6..1e-2, and binary16 is subnormal (its relative precision falling off)
// below 6.1e-5, so unscaled they would keep few digits; scaled, 2.4e-7 .. 16 lie in its normal range (11 significant
// bits, a relative rounding of 4.9e-4), which covers density changes up to about 50 (lattice units) and any Mach
// number the solver accepts. The scale is a power of two: scaling is exact, only the conversion rounds.
//
// Conversions round to nearest, ties to even, on both backends: the GPU with the hardware's conversion (cuda_fp16.h),
// the CPU with the bit manipulation below (the same results: tests/test_fluid.cpp checks every binary16 value and
// random floats against GCC's _Float16).
#include <cstdint>
#include <cstring>
#include "backend/hd.hpp"
#if defined(__CUDACC__)
#include <cuda_fp16.h>
#endif

namespace caisson {

// float -> binary16 bits, round to nearest even (overflow to infinity, NaN kept a quiet NaN).
CAISSON_HD inline std::uint16_t float_to_half_bits(float v) {
#if defined(__CUDA_ARCH__)
  return __half_as_ushort(__float2half_rn(v));
#else
  std::uint32_t x;
  std::memcpy(&x, &v, 4);
  const std::uint32_t sign = (x >> 16) & 0x8000u;
  x &= 0x7fffffffu;
  if (x >= 0x7f800000u) return std::uint16_t(sign | (x > 0x7f800000u ? 0x7e00u : 0x7c00u));
  if (x >= 0x477ff000u) return std::uint16_t(sign | 0x7c00u);  // 65520 and up round to infinity
  const std::uint32_t e = x >> 23;
  if (e < 113) {  // below 2^-14: a subnormal half (or zero)
    if (e < 102) return std::uint16_t(sign);  // below 2^-25: rounds to zero
    const std::uint32_t m = (x & 0x7fffffu) | 0x800000u, s = 126 - e;  // value = m 2^(e - 150) = (m >> s) 2^-24
    std::uint32_t r = m >> s;
    const std::uint32_t rem = m & ((1u << s) - 1), halfway = 1u << (s - 1);
    if (rem > halfway || (rem == halfway && (r & 1u))) ++r;
    return std::uint16_t(sign | r);
  }
  std::uint32_t h = ((e - 112) << 10) | ((x >> 13) & 0x3ffu);
  const std::uint32_t rem = x & 0x1fffu;
  if (rem > 0x1000u || (rem == 0x1000u && (h & 1u))) ++h;  // a carry moves into the exponent, as it should
  return std::uint16_t(sign | h);
#endif
}

// binary16 bits -> float (exact).
CAISSON_HD inline float half_bits_to_float(std::uint16_t h) {
#if defined(__CUDA_ARCH__)
  return __half2float(__ushort_as_half(h));
#else
  const std::uint32_t sign = std::uint32_t(h & 0x8000u) << 16, e = (h >> 10) & 0x1fu, m = h & 0x3ffu;
  std::uint32_t x;
  if (e == 0) {
    const float v = float(m) * 5.9604644775390625e-8f;  // m 2^-24, exact
    std::memcpy(&x, &v, 4);
    x |= sign;
  } else if (e == 31) {
    x = sign | 0x7f800000u | (m ? 0x400000u | (m << 13) : 0u);  // a NaN comes back quiet, as the hardware gives it
  } else {
    x = sign | ((e + 112) << 23) | (m << 13);
  }
  float v;
  std::memcpy(&v, &x, 4);
  return v;
#endif
}

// float -> binary16 bits with stochastic rounding: up with probability (v - lower) / (upper - lower), from the random
// bits r (their low 13), so that the rounding is unbiased: in a steady flow the rounding errors of round-to-nearest
// repeat step after step and add up to a bias (4 % in a Poiseuille channel, tests/test_fluid.cpp), stochastic ones
// average out. Below the normal range (|v| < 2^-14, values below 3.7e-9 after the storage's scale) to nearest.
// Two ways to the same bits for every input (tests/test_fluid.cpp, Half.StochasticRoundingTwoWaysAgree; all 2^32 floats
// checked once, session 19): the GPU's, float_to_half_bits_dithered (a handful of integer operations and the
// hardware's conversion), and the CPU's, float_to_half_bits_stochastic's own bit assembly (the CPU's conversion to
// nearest is the longer bit manipulation above, which the assembly needs only outside the normal range).
//
// In binary16's normal range below 2^16 the 13 random bits are added to the 13 bits of v that binary16 drops, which
// are then cleared: the value left is a binary16 value (or 2^16, which rounds to infinity), so the conversion to
// nearest that follows is exact; outside that range (zero, subnormal, 2^16 and up, Inf, NaN) v itself goes to nearest.
CAISSON_HD inline std::uint16_t float_to_half_bits_dithered(float v, std::uint32_t r) {
  std::uint32_t x;
#if defined(__CUDA_ARCH__)
  x = __float_as_uint(v);
#else
  std::memcpy(&x, &v, 4);
#endif
  const std::uint32_t a = x & 0x7fffffffu;
  const bool normal = a - 0x38800000u < 0x0f000000u;  // 2^-14 <= |v| < 2^16
  const std::uint32_t keep = normal ? 0xffffe000u : 0xffffffffu;
  const std::uint32_t y = (x + (r & ~keep)) & keep;  // no carry into the sign: a + r < 2^31 in that range
#if defined(__CUDA_ARCH__)
  return float_to_half_bits(__uint_as_float(y));
#else
  float w;
  std::memcpy(&w, &y, 4);
  return float_to_half_bits(w);
#endif
}
CAISSON_HD inline std::uint16_t float_to_half_bits_stochastic(float v, std::uint32_t r) {
#if defined(__CUDA_ARCH__)
  return float_to_half_bits_dithered(v, r);
#else
  std::uint32_t x;
  std::memcpy(&x, &v, 4);
  const std::uint32_t sign = (x >> 16) & 0x8000u, a = x & 0x7fffffffu;
  if (a < 0x38800000u || a >= 0x7f800000u) return float_to_half_bits(v);  // subnormal, zero, Inf, NaN
  const std::uint32_t up = a + (r & 0x1fffu);  // then truncate: up by one unit with the dropped bits' probability
  if (up >= 0x47800000u) return std::uint16_t(sign | 0x7c00u);  // 65536 and up: infinity
  return std::uint16_t(sign | ((up >> 13) - 0x1c000u));  // (the exponent rebiased from 127 to 15, the top 10 bits)
#endif
}

// The random bits of the roundings that the collision of cell i writes at step t: one hash of the cell and the step
// (a 32-bit integer finaliser, MurmurHash3's), the same on both backends and for any thread layout, so a run is
// deterministic and a restarted run continues bit for bit; population q's 13 bits are the top bits of that hash,
// xored with a constant of q, times an odd constant. One hash a cell and two integer operations a population (before:
// two hashes a population, about 600 integer instructions a D3Q27 cell: half storage was bound by them).
CAISSON_HD inline std::uint32_t mix32(std::uint32_t h) {
  h ^= h >> 16; h *= 0x85ebca6bu; h ^= h >> 13; h *= 0xc2b2ae35u; h ^= h >> 16;
  return h;
}
CAISSON_HD inline std::uint32_t cell_key(std::int64_t i, std::uint32_t step) {
  return mix32(std::uint32_t(i) * 0x9e3779b1u + mix32(step + 0x632be5abu));
}
CAISSON_HD inline std::uint32_t population_bits(std::uint32_t key, int q) {
  return ((key ^ (std::uint32_t(q) * 0x7f4a7c15u)) * 0x9e3779b1u) >> 19;
}

// A population in half storage: the value times 2^12 in binary16; reads and writes convert (float arithmetic).
struct Half {
  static constexpr float kScale = 4096.0f, kInvScale = 1.0f / 4096.0f;
  std::uint16_t bits;
  Half() = default;
  CAISSON_HD explicit Half(float v) : bits(float_to_half_bits(v * kScale)) {}
  CAISSON_HD explicit Half(double v) : Half(float(v)) {}
  CAISSON_HD operator float() const { return half_bits_to_float(bits) * kInvScale; }
  // What the collision writes: stochastic rounding with the random bits r (their low 13: population_bits).
  CAISSON_HD static Half stochastic(float v, std::uint32_t r) {
    Half h;
    h.bits = float_to_half_bits_stochastic(v * kScale, r);
    return h;
  }
};

// A collided population to its storage: to nearest for float and double, stochastically for Half with the random bits
// of the cell's key (cell_key, computed once a cell and only for Half).
template <class T>
struct StoreAs {
  CAISSON_HD static std::uint32_t key(std::int64_t, std::uint32_t) { return 0; }
  template <class R>
  CAISSON_HD static T make(R v, std::uint32_t, int) { return T(v); }
};
template <>
struct StoreAs<Half> {
  CAISSON_HD static std::uint32_t key(std::int64_t i, std::uint32_t step) { return cell_key(i, step); }
  CAISSON_HD static Half make(float v, std::uint32_t key, int q) { return Half::stochastic(v, population_bits(key, q)); }
};
static_assert(sizeof(Half) == 2, "Half is two bytes");

}  // namespace caisson
