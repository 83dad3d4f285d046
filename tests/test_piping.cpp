// Piping detector (sim/piping.hpp): the pressure condition on constructed dP histories, the path of mobilised
// grains in a constructed bed with a wall, the two combined (onset, latch), bad input, and the cost per update.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <tuple>
#include <utility>
#include <vector>
#include <gtest/gtest.h>
#include "core/error.hpp"
#include "sim/piping.hpp"

using namespace caisson;

namespace {

// The bed: a jittered simple-cubic lattice of spacing a (sphere diameters 2.7..3.3 mm), 34 x ny x 31 sites in a
// 0.111 m wide box (bed surface near z = 0.099 m), with the grains that would overlap the wall removed. The wall of
// CASES.md: 10 mm thick, centred, tip at z = 0.080 m. With a = 3.2 mm and jitter +-0.05 mm, lattice neighbours are
// always connected (|dc| <= 3.30 mm < 1.25 x 2.7 mm) and diagonal ones never (>= 4.38 mm > 1.25 x 3.3 mm).
constexpr double kA = 3.2e-3;
constexpr int kNx = 34, kNz = 31;
const WallGeometry kWall{0.0505, 0.0605, 0.080};

struct Bed {
  std::vector<Vec3> pos, disp;
  std::vector<double> rad;
  double period_y = 0;
  std::map<std::tuple<int, int, int>, int> site;  // lattice (i, j, k) -> grain id

  GrainSnapshot snap() const { return {&pos, &rad, &disp, period_y}; }
  int at(int i, int j, int k) const {
    auto it = site.find({i, j, k});
    EXPECT_NE(it, site.end()) << "no grain at lattice site " << i << " " << j << " " << k;
    return it == site.end() ? -1 : it->second;
  }
  void displace(int id, double diameters) { disp[std::size_t(id)] = {0, 0, diameters * 2 * rad[std::size_t(id)]}; }
  void remove(int id) {
    pos.erase(pos.begin() + id);
    disp.erase(disp.begin() + id);
    rad.erase(rad.begin() + id);
    for (auto it = site.begin(); it != site.end();) {
      if (it->second == id) it = site.erase(it);
      else { if (it->second > id) --it->second; ++it; }
    }
  }
};

Bed make_bed(int ny, unsigned seed = 7) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> radius(1.35e-3, 1.65e-3), jitter(-0.05e-3, 0.05e-3), unit(-1, 1);
  Bed b;
  b.period_y = ny * kA;
  for (int i = 0; i < kNx; ++i)
    for (int j = 0; j < ny; ++j)
      for (int k = 0; k < kNz; ++k) {
        const double r = radius(rng);
        const Vec3 p{(i + 0.5) * kA + jitter(rng), (j + 0.5) * kA + jitter(rng), (k + 0.5) * kA + jitter(rng)};
        if (p.x + r > kWall.x0 && p.x - r < kWall.x1 && p.z + r > kWall.z_tip) continue;  // overlaps the wall
        // Settled grains: a small random displacement, at most 0.1 diameters.
        Vec3 d{unit(rng), unit(rng), unit(rng)};
        const double n = norm(d);
        d = (n > 0 ? 0.1 * 2 * r * std::abs(unit(rng)) / n : 0.0) * d;
        b.site[{i, j, k}] = int(b.pos.size());
        b.pos.push_back(p);
        b.rad.push_back(r);
        b.disp.push_back(d);
      }
  return b;
}

// Lattice sites of the chain: under the wall tip (i = 16, x = 52.8 mm) along k = 23 (z = 75.2 mm) to i = 20
// (x = 65.6 mm, inside the bucket), then up to the top layer k = 30.
std::vector<std::tuple<int, int, int>> inside_chain(int j = 2) {
  std::vector<std::tuple<int, int, int>> c;
  for (int i = 16; i <= 20; ++i) c.push_back({i, j, 23});
  for (int k = 24; k <= 30; ++k) c.push_back({20, j, k});
  return c;
}
void displace_chain(Bed& b, const std::vector<std::tuple<int, int, int>>& chain, double diameters = 0.6) {
  for (auto [i, j, k] : chain) b.displace(b.at(i, j, k), diameters);
}

// Connected per the documented rule (minimum image in y).
bool connected(const Bed& b, int u, int v, double gap_fraction = 0.25) {
  const Vec3 d = b.pos[std::size_t(v)] - b.pos[std::size_t(u)];
  double dy = d.y;
  if (b.period_y > 0) dy -= b.period_y * std::round(dy / b.period_y);
  const double dist = std::sqrt(d.x * d.x + dy * dy + d.z * d.z);
  const double sum_r = b.rad[std::size_t(u)] + b.rad[std::size_t(v)];
  return dist - sum_r <= gap_fraction * sum_r;
}

void expect_valid_chain(const Bed& b, const std::vector<int>& path) {
  for (std::size_t s = 1; s < path.size(); ++s)
    EXPECT_TRUE(connected(b, path[s - 1], path[s])) << "path step " << s << " is not a connection";
}

const std::vector<Vec3> kNoVec;
const std::vector<double> kNoRad;
const GrainSnapshot kNoGrains{&kNoVec, &kNoRad, &kNoVec, 0};

// Feeds dP(t) at t = i * 0.01 s for i = 0..n-1 (no grains); returns pressure_condition() per sample.
std::vector<bool> pressure_history(const std::function<double(double)>& dP, int n, PipingDetector& det) {
  std::vector<bool> out;
  for (int i = 0; i < n; ++i) {
    det.update(i * 0.01, dP(i * 0.01), kWall, kNoGrains);
    out.push_back(det.pressure_condition());
  }
  return out;
}
int first_true(const std::vector<bool>& v) {
  for (std::size_t i = 0; i < v.size(); ++i)
    if (v[i]) return int(i);
  return -1;
}
// Rises to 100 Pa at t = 1 s, holds, and drops to `low` Pa at t = 1.5 s.
double rise_then(double t, double low) { return t < 1.0 ? 100 * t : (t < 1.5 - 1e-9 ? 100.0 : low); }

}  // namespace

// ---- condition 1: pressure ---------------------------------------------------------------------------------

TEST(PipingPressure, SustainedDropHoldsAfterHoldTime) {
  PipingDetector det;  // drop 10 %, hold 0.2 s
  const auto cond = pressure_history([](double t) { return rise_then(t, 80); }, 300, det);
  EXPECT_DOUBLE_EQ(det.peak_Pa(), 100.0);
  EXPECT_EQ(first_true(cond), 170) << "the drop starts at 1.50 s; 0.2 s later is 1.70 s";
  for (int i = 170; i < 300; ++i) EXPECT_TRUE(cond[std::size_t(i)]) << "i = " << i;
  EXPECT_FALSE(det.detected()) << "no grains, no piping";
}

TEST(PipingPressure, BriefDipDoesNotCount) {
  PipingDetector det;
  // 80 Pa for 0.15 s (1.50 .. 1.64 s), back to 100 Pa, and again 80 Pa for 0.15 s (2.00 .. 2.14 s): each dip is
  // its own run, neither lasts 0.2 s.
  auto dips = [](double t) {
    const bool dip = (t >= 1.5 - 1e-9 && t < 1.65 - 1e-9) || (t >= 2.0 - 1e-9 && t < 2.15 - 1e-9);
    return dip ? 80.0 : rise_then(t, 100);
  };
  const auto cond = pressure_history(dips, 400, det);
  EXPECT_EQ(first_true(cond), -1);
  // The same dip held for 0.25 s does count (the control: the test above can fail).
  PipingDetector det2;
  const auto cond2 = pressure_history(
      [](double t) { return t >= 1.5 - 1e-9 && t < 1.75 - 1e-9 ? 80.0 : rise_then(t, 100); }, 400, det2);
  EXPECT_EQ(first_true(cond2), 170);
  EXPECT_FALSE(cond2[175]) << "recovered at 1.75 s: the condition ends with the run";
}

TEST(PipingPressure, SlowFivePercentDeclineDoesNotCount) {
  PipingDetector det;
  // From 100 Pa at 1 s down to 95 Pa at 6 s, then level.
  const auto cond = pressure_history([](double t) { return t < 1 ? 100 * t : (t < 6 ? 100 - (t - 1) : 95.0); }, 800,
                                     det);
  EXPECT_EQ(first_true(cond), -1);
  EXPECT_NEAR(det.peak_Pa(), 100.0, 1e-9);
  // A slow decline past 10 %: 100 - 2.001 (t - 1) Pa crosses 90 Pa at 5.9975 s; the condition holds from 6.2 s.
  PipingDetector det2;
  const auto cond2 = pressure_history([](double t) { return t < 1 ? 100 * t : 100 - 2.001 * (t - 1); }, 800, det2);
  EXPECT_EQ(first_true(cond2), 620);
}

TEST(PipingPressure, NoiseBelowMinimumPeakIgnored) {
  PipingDetector det;  // min_peak 1 Pa
  const auto cond = pressure_history([](double t) { return t < 0.5 ? 0.8 * t : 0.0; }, 200, det);
  EXPECT_EQ(first_true(cond), -1);
  PipingCriterion c;
  c.min_peak_Pa = 0.1;
  PipingDetector det2(c);
  const auto cond2 = pressure_history([](double t) { return t < 0.5 ? 0.8 * t : 0.0; }, 200, det2);
  EXPECT_EQ(first_true(cond2), 70) << "with a lower guard the same history counts (0.50 s + 0.2 s)";
}

// ---- condition 2: the path of mobilised grains --------------------------------------------------------------

TEST(PipingPath, ChainUnderTipToInsideSurfaceFound) {
  Bed b = make_bed(6);
  ASSERT_GT(b.pos.size(), 6000u);
  const auto chain = inside_chain();
  PathDiagnostics d;
  EXPECT_TRUE(mobilised_path({}, kWall, b.snap(), &d).empty()) << "settled bed: nothing mobilised";
  EXPECT_EQ(d.mobilised, 0);
  EXPECT_NEAR(d.mean_diameter_m, 3.0e-3, 0.03e-3);
  // Top layer k = 30: centres 97.6 mm, tops 98.95 .. 99.25 mm.
  EXPECT_GT(d.surface_z_m, 0.0988);
  EXPECT_LT(d.surface_z_m, 0.0994);

  displace_chain(b, chain);
  const auto path = mobilised_path({}, kWall, b.snap(), &d);
  std::printf("  path:");
  for (int id : path) std::printf(" %d (x %.1f z %.1f mm)", id, 1e3 * b.pos[std::size_t(id)].x, 1e3 * b.pos[std::size_t(id)].z);
  std::printf("\n  mobilised %d, tip zone %d, surface zone %d, surface z %.2f mm\n", d.mobilised, d.tip_zone,
              d.surface_zone, 1e3 * d.surface_z_m);
  EXPECT_EQ(d.mobilised, int(chain.size()));
  // Tip zone: z <= 80 + 6 mm, x <= 60.5 + 6 mm: the chain up to (20, 26) (z 84.8 mm). Surface zone: z >= 93.2 mm:
  // (20, 29) and (20, 30). The shortest chain runs from the last tip-zone grain to the first surface-zone grain.
  EXPECT_EQ(d.tip_zone, 8);
  EXPECT_EQ(d.surface_zone, 2);
  ASSERT_EQ(path.size(), 4u);
  EXPECT_EQ(path.front(), b.at(20, 2, 26));
  EXPECT_EQ(path.back(), b.at(20, 2, 29));
  expect_valid_chain(b, path);
}

TEST(PipingPath, GapInChainBreaksPath) {
  Bed b = make_bed(6);
  displace_chain(b, inside_chain());
  ASSERT_FALSE(mobilised_path({}, kWall, b.snap()).empty());
  b.remove(b.at(20, 2, 27));  // between the tip zone and the surface zone
  PathDiagnostics d;
  EXPECT_TRUE(mobilised_path({}, kWall, b.snap(), &d).empty());
  EXPECT_EQ(d.mobilised, int(inside_chain().size()) - 1);
  EXPECT_GT(d.tip_zone, 0);
  EXPECT_GT(d.surface_zone, 0);
  // The same with the grain present but only 0.4 diameters displaced (not mobilised).
  Bed b2 = make_bed(6);
  displace_chain(b2, inside_chain());
  b2.displace(b2.at(20, 2, 27), 0.4);
  EXPECT_TRUE(mobilised_path({}, kWall, b2.snap()).empty());
  b2.displace(b2.at(20, 2, 27), 0.5);  // exactly the threshold: mobilised
  EXPECT_FALSE(mobilised_path({}, kWall, b2.snap()).empty());
}

TEST(PipingPath, ChainOnlyOutsideIsNoPath) {
  Bed b = make_bed(6);
  // Under the tip (i = 18, x 59.2 mm) out to the left (i = 13, x 41.6 mm) and up to the outside surface.
  std::vector<std::tuple<int, int, int>> chain;
  for (int i = 18; i >= 13; --i) chain.push_back({i, 2, 23});
  for (int k = 24; k <= 30; ++k) chain.push_back({13, 2, k});
  displace_chain(b, chain);
  PathDiagnostics d;
  EXPECT_TRUE(mobilised_path({}, kWall, b.snap(), &d).empty());
  EXPECT_EQ(d.mobilised, int(chain.size()));
  EXPECT_GT(d.tip_zone, 0);
  EXPECT_EQ(d.surface_zone, 0);
}

TEST(PipingPath, ChainAcrossPeriodicBoundaryConnected) {
  Bed b = make_bed(6);
  // Up at j = 4 to k = 27 (above the tip zone), across y: j = 5, then j = 0 (the periodic neighbour of 5), then up
  // at j = 0 to the surface.
  std::vector<std::tuple<int, int, int>> chain;
  for (int i = 16; i <= 20; ++i) chain.push_back({i, 4, 23});
  for (int k = 24; k <= 27; ++k) chain.push_back({20, 4, k});
  chain.push_back({20, 5, 27});
  for (int k = 27; k <= 30; ++k) chain.push_back({20, 0, k});
  displace_chain(b, chain);
  const auto path = mobilised_path({}, kWall, b.snap());
  ASSERT_EQ(path.size(), 6u);
  EXPECT_EQ(path.front(), b.at(20, 4, 26));
  EXPECT_EQ(path[3], b.at(20, 0, 27));
  EXPECT_EQ(path.back(), b.at(20, 0, 29));
  expect_valid_chain(b, path);
  // Unwrapped y (the j = 0 part one period further on) is the same chain.
  Bed shifted = b;
  for (int k = 27; k <= 30; ++k) shifted.pos[std::size_t(shifted.at(20, 0, k))].y += shifted.period_y;
  EXPECT_EQ(mobilised_path({}, kWall, shifted.snap()), path);
  // Without the periodicity the chain is broken at the boundary (the control).
  Bed open = b;
  open.period_y = 0;
  EXPECT_TRUE(mobilised_path({}, kWall, open.snap()).empty());
}

TEST(PipingPath, SurfaceRobustToSuspendedGrains) {
  Bed b = make_bed(6);
  displace_chain(b, inside_chain());
  PathDiagnostics d0;
  ASSERT_FALSE(mobilised_path({}, kWall, b.snap(), &d0).empty());
  // 10 grains (0.4 % of those inside) lifted into suspension 20 mm above the bed: the 98th percentile surface stays.
  for (int i = 22; i < 32; ++i) b.pos[std::size_t(b.at(i, 1, 30))].z += 0.020;
  PathDiagnostics d;
  EXPECT_FALSE(mobilised_path({}, kWall, b.snap(), &d).empty());
  EXPECT_NEAR(d.surface_z_m, d0.surface_z_m, 0.1e-3);
  // With the highest top as the surface (percentile 1) the lifted grains move it and the path is lost.
  PipingCriterion c;
  c.surface_percentile = 1.0;
  EXPECT_TRUE(mobilised_path(c, kWall, b.snap(), &d).empty());
  EXPECT_GT(d.surface_z_m, 0.115);
}

// The cell grid against a direct O(N^2) search: random clouds of mobilised grains, periodic in y.
TEST(PipingPath, MatchesBruteForceSearch) {
  int found = 0, trials = 40;
  for (int s = 0; s < trials; ++s) {
    std::mt19937 rng(1000 + s);
    std::uniform_real_distribution<double> ux(0.035, 0.085), uy(-0.005, 0.025), uz(0.060, 0.100), ur(1.35e-3, 1.65e-3);
    Bed b;
    b.period_y = 0.021;
    const int n = 500;
    for (int i = 0; i < n; ++i) {
      b.pos.push_back({ux(rng), uy(rng), uz(rng)});
      b.rad.push_back(ur(rng));
      b.disp.push_back({0, 0, 1.0});
    }
    PathDiagnostics d;
    const auto path = mobilised_path({}, kWall, b.snap(), &d);
    // Reference: BFS over all pairs with the zones of the documented rule.
    double sum_d = 0;
    std::vector<double> tops;
    for (int i = 0; i < n; ++i) {
      sum_d += 2 * b.rad[std::size_t(i)];
      if (b.pos[std::size_t(i)].x > kWall.x1) tops.push_back(b.pos[std::size_t(i)].z + b.rad[std::size_t(i)]);
    }
    std::sort(tops.begin(), tops.end());
    const double zs = tops[std::size_t(std::ceil(0.98 * double(tops.size())) - 1)];
    const double r = 2 * sum_d / n;
    auto src = [&](int i) {
      const Vec3& p = b.pos[std::size_t(i)];
      return p.x >= kWall.x0 - r && p.x <= kWall.x1 + r && std::abs(p.z - kWall.z_tip) <= r;
    };
    auto dst = [&](int i) { const Vec3& p = b.pos[std::size_t(i)]; return p.x > kWall.x1 && p.z >= zs - r; };
    std::vector<int> dist(std::size_t(n), -1), q;
    for (int i = 0; i < n; ++i)
      if (src(i)) { dist[std::size_t(i)] = 1; q.push_back(i); }
    int best = -1;
    for (std::size_t h = 0; h < q.size() && best < 0; ++h) {
      if (dst(q[h])) { best = dist[std::size_t(q[h])]; break; }
      for (int v = 0; v < n; ++v)
        if (dist[std::size_t(v)] < 0 && connected(b, q[h], v)) { dist[std::size_t(v)] = dist[std::size_t(q[h])] + 1; q.push_back(v); }
    }
    ASSERT_NEAR(d.surface_z_m, zs, 1e-15);
    if (best < 0) {
      EXPECT_TRUE(path.empty()) << "seed " << s;
    } else {
      ++found;
      ASSERT_EQ(int(path.size()), best) << "seed " << s << ": not a shortest chain";
      EXPECT_TRUE(src(path.front())) << "seed " << s;
      EXPECT_TRUE(dst(path.back())) << "seed " << s;
      expect_valid_chain(b, path);
    }
  }
  std::printf("  %d of %d random clouds have a path\n", found, trials);
  EXPECT_GT(found, 0);
  EXPECT_LT(found, trials);
}

// ---- both conditions: detection, onset, latch ---------------------------------------------------------------

namespace {
// Samples every 0.01 s to t = 4 s: dP(t); the chain displaced from t >= chain_from_s (never when < 0).
PipingDetector run_scene(const std::function<double(double)>& dP, double chain_from_s, int samples = 400,
                         std::vector<bool>* detected = nullptr) {
  Bed b = make_bed(6);
  const Bed settled = b;
  Bed moved = b;
  displace_chain(moved, inside_chain());
  PipingDetector det;
  for (int i = 0; i < samples; ++i) {
    const double t = i * 0.01;
    const bool chain = chain_from_s >= 0 && t >= chain_from_s - 1e-9;
    det.update(t, dP(t), kWall, chain ? moved.snap() : settled.snap());
    if (detected) detected->push_back(det.detected());
  }
  return det;
}
}  // namespace

TEST(PipingDetect, OnlyWhenBothHold) {
  std::vector<bool> hist;
  const auto both = run_scene([](double t) { return rise_then(t, 80); }, 0.0, 400, &hist);
  EXPECT_TRUE(both.detected());
  EXPECT_NEAR(both.onset_time_s(), 1.50, 1e-9) << "onset = start of the sustained drop";
  EXPECT_NEAR(both.detection_time_s(), 1.70, 1e-9);
  EXPECT_EQ(first_true(hist), 170);

  const auto no_drop = run_scene([](double t) { return rise_then(t, 100); }, 0.0);
  EXPECT_FALSE(no_drop.detected());
  EXPECT_TRUE(no_drop.path_condition());
  EXPECT_TRUE(std::isnan(no_drop.onset_time_s()));

  const auto no_path = run_scene([](double t) { return rise_then(t, 80); }, -1);
  EXPECT_FALSE(no_path.detected());
  EXPECT_TRUE(no_path.pressure_condition());
  EXPECT_FALSE(no_path.path_condition());
  EXPECT_EQ(no_path.path_length(), 0);
}

TEST(PipingDetect, PathAfterDropOnsetIsStartOfDrop) {
  const auto det = run_scene([](double t) { return rise_then(t, 80); }, 2.0);
  EXPECT_TRUE(det.detected());
  EXPECT_NEAR(det.detection_time_s(), 2.00, 1e-9);
  EXPECT_NEAR(det.onset_time_s(), 1.50, 1e-9);
  EXPECT_EQ(det.path_length(), 4);
  EXPECT_EQ(det.mobilised_count(), int(inside_chain().size()));
}

TEST(PipingDetect, OnsetIsStartOfTheSustainedRun) {
  // A brief dip at 1.20 .. 1.29 s, then the sustained drop at 1.50 s.
  const auto det = run_scene([](double t) { return t >= 1.2 - 1e-9 && t < 1.3 - 1e-9 ? 70.0 : rise_then(t, 80); }, 0.0);
  EXPECT_TRUE(det.detected());
  EXPECT_NEAR(det.onset_time_s(), 1.50, 1e-9);
}

TEST(PipingDetect, LatchedAfterRecovery) {
  Bed b = make_bed(6);
  const Bed settled = b;
  displace_chain(b, inside_chain());
  PipingDetector det;
  for (int i = 0; i < 500; ++i) {
    const double t = i * 0.01;
    // Drop at 1.5 s, back up to 120 Pa from 2.5 s; the grains settle back (no path) from 2.5 s.
    const double dP = t < 2.5 - 1e-9 ? rise_then(t, 80) : 120.0;
    det.update(t, dP, kWall, t < 2.5 - 1e-9 ? b.snap() : settled.snap());
    if (t >= 1.7 - 1e-9) EXPECT_TRUE(det.detected()) << "t = " << t;
    else EXPECT_FALSE(det.detected()) << "t = " << t;
  }
  EXPECT_TRUE(det.detected());
  EXPECT_NEAR(det.onset_time_s(), 1.50, 1e-9);
  EXPECT_FALSE(det.pressure_condition());
  EXPECT_FALSE(det.path_condition());
  EXPECT_DOUBLE_EQ(det.peak_Pa(), 120.0);
}

// ---- bad input ----------------------------------------------------------------------------------------------

namespace {
void expect_input_error(const std::function<void()>& f, const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no InputError (expected one naming '" << needle << "')";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << "message: " << e.what();
    EXPECT_EQ(e.exit_code(), 2);
  }
}
}  // namespace

TEST(PipingInput, BadCriterionNamesTheField) {
  const std::vector<std::pair<double PipingCriterion::*, const char*>> fields = {
      {&PipingCriterion::min_peak_Pa, "min_peak_Pa"},
      {&PipingCriterion::drop_fraction, "drop_fraction"},
      {&PipingCriterion::hold_s, "hold_s"},
      {&PipingCriterion::mobilised_fraction, "mobilised_fraction"},
      {&PipingCriterion::contact_gap_fraction, "contact_gap_fraction"},
      {&PipingCriterion::tip_zone_diameters, "tip_zone_diameters"},
      {&PipingCriterion::surface_zone_diameters, "surface_zone_diameters"},
      {&PipingCriterion::surface_percentile, "surface_percentile"}};
  for (auto [member, name] : fields) {
    PipingCriterion c;
    c.*member = -0.5;
    expect_input_error([&] { PipingDetector d(c); }, name);
    c.*member = std::nan("");
    expect_input_error([&] { PipingDetector d(c); }, name);
  }
  PipingCriterion c;
  c.drop_fraction = 1.0;
  expect_input_error([&] { PipingDetector d(c); }, "drop_fraction");
  c = {};
  c.surface_percentile = 0;
  expect_input_error([&] { mobilised_path(c, kWall, kNoGrains); }, "surface_percentile");
}

TEST(PipingInput, BadSnapshotWallAndSamples) {
  Bed b = make_bed(2);
  std::vector<double> short_rad(b.rad.begin(), b.rad.end() - 1);
  expect_input_error([&] { mobilised_path({}, kWall, {&b.pos, &short_rad, &b.disp, b.period_y}); }, "size mismatch");
  std::vector<Vec3> short_disp(b.disp.begin() + 1, b.disp.end());
  expect_input_error([&] { mobilised_path({}, kWall, {&b.pos, &b.rad, &short_disp, b.period_y}); }, "size mismatch");
  expect_input_error([&] { mobilised_path({}, kWall, {&b.pos, nullptr, &b.disp, b.period_y}); }, "null");
  expect_input_error([&] { mobilised_path({}, kWall, {&b.pos, &b.rad, &b.disp, -0.02}); }, "period_y");
  Bed z = b;
  z.rad[5] = 0;
  expect_input_error([&] { mobilised_path({}, kWall, z.snap()); }, "grain 5 has radius");
  Bed nan_pos = b;
  nan_pos.pos[3].z = std::nan("");
  expect_input_error([&] { mobilised_path({}, kWall, nan_pos.snap()); }, "grain 3 has a position");
  expect_input_error([&] { mobilised_path({}, {0.06, 0.05, 0.08}, b.snap()); }, "x1");

  PipingDetector det;
  det.update(1.0, 10, kWall, kNoGrains);
  expect_input_error([&] { det.update(1.0, 10, kWall, kNoGrains); }, "not after the previous");
  expect_input_error([&] { det.update(0.5, 10, kWall, kNoGrains); }, "not after the previous");
  expect_input_error([&] { det.update(2.0, std::nan(""), kWall, kNoGrains); }, "dP");
  // A throwing sample leaves the detector as it was.
  EXPECT_DOUBLE_EQ(det.peak_Pa(), 10.0);
  EXPECT_NO_THROW(det.update(1.5, 12, kWall, kNoGrains));
}

// ---- cost (printed, not asserted) ---------------------------------------------------------------------------

TEST(PipingCost, TimePerUpdateFor1e4Grains) {
  Bed b = make_bed(10);  // 34 x 10 x 31 sites less the wall: about 1.0e4 grains, like the scenes
  displace_chain(b, inside_chain());
  PipingDetector det;
  const int reps = 200;
  auto time_updates = [&](const GrainSnapshot& g, double t0) {
    const auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < reps; ++i) det.update(t0 + i * 0.01, 50.0, kWall, g);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() / reps;
  };
  const double typical = time_updates(b.snap(), 0.0);
  EXPECT_EQ(det.path_length(), 4);
  Bed all = b;  // the worst case: every grain mobilised
  for (auto& d : all.disp) d = {0, 0, 1.0};
  const double worst = time_updates(all.snap(), 10.0);
  EXPECT_EQ(det.mobilised_count(), int(all.pos.size()));
  EXPECT_TRUE(det.path_condition());
  std::printf("  %zu grains: %.3f ms per update (a chain of %zu mobilised), %.3f ms (all mobilised)\n",
              b.pos.size(), 1e3 * typical, inside_chain().size(), 1e3 * worst);
}
