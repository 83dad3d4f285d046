#pragma once
// The colour map of the slice view (viridis, sampled at 9 points and interpolated linearly) and the fixed
// colours of the boundaries. Shared with the tests, which look for these colours in rendered frames.
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>

namespace caisson::gui {

struct Rgb { std::uint8_t r, g, b; };

template <size_t N>
inline Rgb sample_map(const std::array<Rgb, N>& k, double v) {  // v in [0, 1], linear between the stops
  v = (v == v ? std::clamp(v, 0.0, 1.0) : 0.0) * (k.size() - 1);  // NaN: the low end
  const int i = std::min(int(v), int(k.size()) - 2);
  const double w = v - i;
  auto mix = [&](std::uint8_t a, std::uint8_t b) { return std::uint8_t(a + (b - a) * w + 0.5); };
  return {mix(k[i].r, k[i + 1].r), mix(k[i].g, k[i + 1].g), mix(k[i].b, k[i + 1].b)};
}

inline Rgb colormap(double v) {  // v in [0, 1]
  static constexpr std::array<Rgb, 9> k{{{68, 1, 84}, {71, 44, 122}, {59, 81, 139}, {44, 113, 142}, {33, 144, 141},
                                          {39, 173, 129}, {92, 200, 99}, {170, 220, 50}, {253, 231, 37}}};
  return sample_map(k, v);
}

// The grains over the slice: dark red to light orange, at least 97 (sum of |dr|, |dg|, |db|) from every colour of
// the slice's map and 104 from the boundary, background and outline colours, so that a frame's grain pixels can
// be counted apart from the fluid's.
inline Rgb grain_colormap(double v) {
  static constexpr std::array<Rgb, 5> k{{{90, 0, 10}, {160, 10, 20}, {215, 50, 30}, {245, 110, 50}, {255, 180, 110}}};
  return sample_map(k, v);
}

// Background of the whole frame (what the tests call "empty"), and the boundary colours of the slice.
constexpr Rgb kBackground{18, 18, 24};
constexpr Rgb kWallColour{120, 120, 120};
constexpr Rgb kSuctionColour{0, 230, 255};
constexpr Rgb kVelocityColour{60, 90, 255};
constexpr Rgb kPressureColour{235, 0, 200};
constexpr Rgb kMarkerColour{255, 140, 0};  // applied suction changes on the plots
constexpr Rgb kWallForceMarkerColour{120, 200, 255};  // applied wall-force changes on the plots
constexpr Rgb kGrainOutline{30, 30, 30};    // the rim of each grain circle
constexpr Rgb kWallOutline{255, 255, 255};  // the bucket wall (and obstacles) outlined over the slice

}  // namespace caisson::gui
