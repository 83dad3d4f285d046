// Piping detection: the pressure drop and the path of mobilised grains under the wall tip (piping.hpp).
#include "sim/piping.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <fmt/format.h>
#include <string>
#include "core/error.hpp"

namespace caisson {

namespace {

void require_nonnegative(double v, const char* name) {
  if (!std::isfinite(v) || v < 0)
    throw InputError(fmt::format("piping criterion: {} = {} must be finite and >= 0", name, v));
}

bool finite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

void validate_wall(const WallGeometry& w) {
  if (!std::isfinite(w.x0) || !std::isfinite(w.x1) || !std::isfinite(w.z_tip))
    throw InputError(fmt::format("piping: wall x0 = {}, x1 = {}, z_tip = {} must be finite", w.x0, w.x1, w.z_tip));
  if (!(w.x1 > w.x0))
    throw InputError(fmt::format("piping: wall x1 = {} must be greater than x0 = {}", w.x1, w.x0));
}

void validate_snapshot(const GrainSnapshot& g) {
  if (!g.position || !g.radius || !g.displacement)
    throw InputError(fmt::format("piping: grain snapshot has a null vector (position {}, radius {}, displacement {})",
                                 g.position ? "set" : "null", g.radius ? "set" : "null",
                                 g.displacement ? "set" : "null"));
  const std::size_t n = g.position->size();
  if (g.radius->size() != n || g.displacement->size() != n)
    throw InputError(fmt::format("piping: grain snapshot size mismatch: {} positions, {} radii, {} displacements", n,
                                 g.radius->size(), g.displacement->size()));
  if (!std::isfinite(g.period_y) || g.period_y < 0)
    throw InputError(fmt::format("piping: period_y = {} must be finite and >= 0 (0: not periodic)", g.period_y));
  for (std::size_t i = 0; i < n; ++i) {
    const double r = (*g.radius)[i];
    if (!std::isfinite(r) || r <= 0) throw InputError(fmt::format("piping: grain {} has radius {} (must be > 0)", i, r));
    if (!finite((*g.position)[i])) throw InputError(fmt::format("piping: grain {} has a position that is not finite", i));
    if (!finite((*g.displacement)[i]))
      throw InputError(fmt::format("piping: grain {} has a displacement that is not finite", i));
  }
}

// A uniform cell grid over a set of points; y optionally periodic. Cells at least `h` wide, so that every pair
// closer than h lies in the same or adjacent cells.
class CellGrid {
 public:
  CellGrid(const std::vector<Vec3>& p, double h, double period_y) : period_(period_y) {
    const std::size_t m = p.size();
    lo_ = p[0];
    Vec3 hi = p[0];
    for (const Vec3& q : p) {
      lo_.x = std::min(lo_.x, q.x); hi.x = std::max(hi.x, q.x);
      lo_.y = std::min(lo_.y, q.y); hi.y = std::max(hi.y, q.y);
      lo_.z = std::min(lo_.z, q.z); hi.z = std::max(hi.z, q.z);
    }
    // Bound the cell count (a few grains flung far away must not allocate a huge grid): widen the cells.
    const double max_cells = std::max(1024.0, 4.0 * double(m));
    for (;;) {
      const double cx = std::floor((hi.x - lo_.x) / h) + 1, cz = std::floor((hi.z - lo_.z) / h) + 1;
      const double cy = period_ > 0 ? std::max(1.0, std::floor(period_ / h)) : std::floor((hi.y - lo_.y) / h) + 1;
      if (cx * cy * cz <= max_cells) {
        nx_ = int(cx); ny_ = int(cy); nz_ = int(cz);
        break;
      }
      h *= 2;
    }
    h_ = h;
    hy_ = period_ > 0 ? period_ / ny_ : h;
    cell_of_.resize(m);
    start_.assign(std::size_t(nx_) * ny_ * nz_ + 1, 0);
    for (std::size_t i = 0; i < m; ++i) {
      cell_of_[i] = cell(p[i]);
      ++start_[cell_of_[i] + 1];
    }
    for (std::size_t c = 1; c < start_.size(); ++c) start_[c] += start_[c - 1];
    items_.resize(m);
    std::vector<int> fill(start_.begin(), start_.end() - 1);
    for (std::size_t i = 0; i < m; ++i) items_[fill[cell_of_[i]]++] = int(i);
  }

  // Calls f(j) for every point j in the cells around point i (i itself included).
  template <class F>
  void for_each_near(int i, F&& f) const {
    const int c = cell_of_[i];
    const int ix = c / (ny_ * nz_), iy = (c / nz_) % ny_, iz = c % nz_;
    int ys[3], nys = 0;
    if (period_ > 0) {
      if (ny_ >= 3) { ys[0] = (iy + ny_ - 1) % ny_; ys[1] = iy; ys[2] = (iy + 1) % ny_; nys = 3; }
      else for (int y = 0; y < ny_; ++y) ys[nys++] = y;
    } else {
      for (int y = std::max(0, iy - 1); y <= std::min(ny_ - 1, iy + 1); ++y) ys[nys++] = y;
    }
    for (int x = std::max(0, ix - 1); x <= std::min(nx_ - 1, ix + 1); ++x)
      for (int k = 0; k < nys; ++k)
        for (int z = std::max(0, iz - 1); z <= std::min(nz_ - 1, iz + 1); ++z) {
          const int cc = (x * ny_ + ys[k]) * nz_ + z;
          for (int s = start_[cc]; s < start_[cc + 1]; ++s) f(items_[s]);
        }
  }

 private:
  int clampi(double v, int n) const { return v <= 0 ? 0 : (v >= n - 1 ? n - 1 : int(v)); }
  int cell(const Vec3& q) const {
    const int ix = clampi(std::floor((q.x - lo_.x) / h_), nx_);
    const int iz = clampi(std::floor((q.z - lo_.z) / h_), nz_);
    int iy;
    if (period_ > 0) {
      const double yw = q.y - period_ * std::floor(q.y / period_);  // wrapped into [0, period)
      iy = clampi(std::floor(yw / hy_), ny_);
    } else {
      iy = clampi(std::floor((q.y - lo_.y) / h_), ny_);
    }
    return (ix * ny_ + iy) * nz_ + iz;
  }

  double period_;
  Vec3 lo_;
  double h_ = 0, hy_ = 0;
  int nx_ = 1, ny_ = 1, nz_ = 1;
  std::vector<int> cell_of_, start_, items_;
};

}  // namespace

void PipingCriterion::validate() const {
  require_nonnegative(min_peak_Pa, "min_peak_Pa");
  require_nonnegative(drop_fraction, "drop_fraction");
  if (!(drop_fraction > 0 && drop_fraction < 1))
    throw InputError(fmt::format("piping criterion: drop_fraction = {} must be in (0, 1)", drop_fraction));
  require_nonnegative(hold_s, "hold_s");
  require_nonnegative(mobilised_fraction, "mobilised_fraction");
  require_nonnegative(contact_gap_fraction, "contact_gap_fraction");
  require_nonnegative(tip_zone_diameters, "tip_zone_diameters");
  require_nonnegative(surface_zone_diameters, "surface_zone_diameters");
  if (!std::isfinite(surface_percentile) || !(surface_percentile > 0 && surface_percentile <= 1))
    throw InputError(fmt::format("piping criterion: surface_percentile = {} must be in (0, 1]", surface_percentile));
}

std::vector<int> mobilised_path(const PipingCriterion& c, const WallGeometry& wall, const GrainSnapshot& g,
                                PathDiagnostics* diagnostics) {
  c.validate();
  validate_wall(wall);
  validate_snapshot(g);
  PathDiagnostics d;
  const auto& pos = *g.position;
  const auto& rad = *g.radius;
  const auto& disp = *g.displacement;
  const std::size_t n = pos.size();
  auto finish = [&](std::vector<int> path) {
    if (diagnostics) *diagnostics = d;
    return path;
  };
  if (n == 0) return finish({});

  // Mean diameter and the inside bed surface (a quantile of the grain tops right of the wall).
  double sum_d = 0;
  std::vector<double> tops;
  for (std::size_t i = 0; i < n; ++i) {
    sum_d += 2 * rad[i];
    if (pos[i].x > wall.x1) tops.push_back(pos[i].z + rad[i]);
  }
  d.mean_diameter_m = sum_d / double(n);
  if (!tops.empty()) {
    const double rank = std::ceil(c.surface_percentile * double(tops.size())) - 1;  // nearest rank, 0-based
    const std::size_t k = std::size_t(std::clamp(rank, 0.0, double(tops.size() - 1)));
    std::nth_element(tops.begin(), tops.begin() + std::ptrdiff_t(k), tops.end());
    d.surface_z_m = tops[k];
  }
  const double r_tip = c.tip_zone_diameters * d.mean_diameter_m;
  const double z_surface_min = d.surface_z_m - c.surface_zone_diameters * d.mean_diameter_m;  // NaN: no inside

  // The mobilised grains and their zones.
  std::vector<int> mob;
  std::vector<Vec3> mp;
  std::vector<char> is_source, is_target;
  double r_max = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double dd = 2 * rad[i];
    if (!(norm(disp[i]) >= c.mobilised_fraction * dd)) continue;
    const Vec3& p = pos[i];
    const bool tip = p.x >= wall.x0 - r_tip && p.x <= wall.x1 + r_tip && p.z >= wall.z_tip - r_tip &&
                     p.z <= wall.z_tip + r_tip;
    const bool surf = p.x > wall.x1 && p.z >= z_surface_min;  // false when z_surface_min is NaN
    mob.push_back(int(i));
    mp.push_back(p);
    is_source.push_back(tip);
    is_target.push_back(surf);
    d.tip_zone += tip;
    d.surface_zone += surf;
    r_max = std::max(r_max, rad[i]);
  }
  d.mobilised = int(mob.size());
  if (d.tip_zone == 0 || d.surface_zone == 0) return finish({});

  // Breadth-first search from every tip-zone grain at once: the first surface-zone grain reached ends a shortest
  // chain.
  const int m = int(mob.size());
  const double reach_factor = 1 + c.contact_gap_fraction;  // connected: |dc| <= (1 + f) (r_i + r_j)
  const double period = g.period_y;
  CellGrid grid(mp, reach_factor * 2 * r_max, period);
  std::vector<int> parent(std::size_t(m), -2);  // -2 unvisited, -1 a source
  std::vector<int> queue;
  queue.reserve(std::size_t(m));
  auto chain_to = [&](int t) {
    std::vector<int> path;
    for (int u = t; u >= 0; u = parent[std::size_t(u)]) path.push_back(mob[std::size_t(u)]);
    std::reverse(path.begin(), path.end());
    return path;
  };
  for (int i = 0; i < m; ++i)
    if (is_source[std::size_t(i)]) {
      parent[std::size_t(i)] = -1;
      if (is_target[std::size_t(i)]) return finish(chain_to(i));
      queue.push_back(i);
    }
  for (std::size_t head = 0; head < queue.size(); ++head) {
    const int u = queue[head];
    const Vec3& pu = mp[std::size_t(u)];
    const double ru = rad[std::size_t(mob[std::size_t(u)])];
    int found = -1;
    grid.for_each_near(u, [&](int v) {
      if (found >= 0 || parent[std::size_t(v)] != -2) return;
      const Vec3& pv = mp[std::size_t(v)];
      const double dx = pv.x - pu.x, dz = pv.z - pu.z;
      double dy = pv.y - pu.y;
      if (period > 0) dy -= period * std::round(dy / period);
      const double reach = reach_factor * (ru + rad[std::size_t(mob[std::size_t(v)])]);
      if (dx * dx + dy * dy + dz * dz > reach * reach) return;
      parent[std::size_t(v)] = u;
      if (is_target[std::size_t(v)]) found = v;
      else queue.push_back(v);
    });
    if (found >= 0) return finish(chain_to(found));
  }
  return finish({});
}

PipingDetector::PipingDetector(PipingCriterion c) : c_(c) { c_.validate(); }

bool PipingDetector::update(double time_s, double dP_Pa, const WallGeometry& wall, const GrainSnapshot& grains) {
  if (!std::isfinite(time_s)) throw InputError(fmt::format("piping: sample time {} s is not finite", time_s));
  if (!std::isnan(last_time_) && !(time_s > last_time_))
    throw InputError(fmt::format("piping: sample time {} s is not after the previous sample ({} s)", time_s,
                                 last_time_));
  if (!std::isfinite(dP_Pa)) throw InputError(fmt::format("piping: dP = {} Pa at t = {} s is not finite", dP_Pa, time_s));
  // The grain part first: if it throws, the detector's state is left as it was.
  PathDiagnostics diag;
  std::vector<int> path = mobilised_path(c_, wall, grains, &diag);
  path_ = std::move(path);
  diag_ = diag;
  last_time_ = time_s;

  peak_ = std::max(peak_, dP_Pa);
  const bool low = peak_ >= c_.min_peak_Pa && dP_Pa <= (1 - c_.drop_fraction) * peak_;
  if (!low) run_start_ = kNaN;
  else if (std::isnan(run_start_)) run_start_ = time_s;
  pressure_ok_ = low && (time_s - run_start_) + 1e-9 * c_.hold_s >= c_.hold_s;

  if (!detected_ && pressure_ok_ && !path_.empty()) {
    detected_ = true;
    onset_s_ = run_start_;
    detected_at_s_ = time_s;
  }
  return detected_;
}

PipingDetector::State PipingDetector::export_state() const {
  return State{last_time_, peak_, run_start_, pressure_ok_, detected_, onset_s_, detected_at_s_, path_, diag_};
}

void PipingDetector::import_state(const State& s) {
  last_time_ = s.last_time_s;
  peak_ = s.peak_Pa;
  run_start_ = s.run_start_s;
  pressure_ok_ = s.pressure_ok;
  detected_ = s.detected;
  onset_s_ = s.onset_s;
  detected_at_s_ = s.detected_at_s;
  path_ = s.path;
  diag_ = s.diagnostics;
}

}  // namespace caisson
