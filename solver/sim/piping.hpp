#pragma once
// Piping detection for the suction-bucket scenes (CASES.md "Suction bucket scenes").
//
// Suction inside the bucket (right of the wall, x > x1) draws fluid down outside the wall, round its tip and up
// inside. Piping is a channel of mobilised grains under the wall tip that joins the outside to the inside and
// short-circuits the seepage path, so the differential pressure dP (outside minus inside, Pa) falls from its peak.
//
// The criterion (every threshold is a field of PipingCriterion; defaults in brackets):
//
//  1. Pressure. P_peak is the running maximum of dP over all samples so far. A sample is "low" when
//     P_peak >= min_peak_Pa [1 Pa; only a guard against noise at the start] and dP <= (1 - drop_fraction) P_peak
//     [drop_fraction 0.10]. The pressure condition holds at a sample when it and every sample since the first
//     sample of its run of consecutive low samples are low and that run spans at least hold_s [0.2 s]
//     (time of this sample minus time of the run's first sample; within 1e-9 relative for rounding). A single
//     sample that is not low ends the run, so a brief dip that recovers, or a slow decline that stays above
//     (1 - drop_fraction) P_peak, never counts.
//  2. Grains. A grain is mobilised when |accumulated displacement| >= mobilised_fraction x its diameter [0.5].
//     Two mobilised grains are connected when their surface gap |c_i - c_j| - (r_i + r_j) is at most
//     contact_gap_fraction x the mean of their diameters (= r_i + r_j) [0.25]; overlapping grains are connected.
//     D_mean is the mean diameter over all grains of the snapshot.
//     Tip zone: centre in x in [x0 - r, x1 + r] and z in [z_tip - r, z_tip + r], r = tip_zone_diameters D_mean [2].
//     Inside bed surface z_s: the surface_percentile [0.98] quantile (nearest rank) of the grain tops z + radius
//     over the grains with x > x1 - robust against a few grains lifted into suspension, and one number for the
//     whole inside (the bed there is level to within a grain). Inside surface zone: centre x > x1 and
//     z >= z_s - surface_zone_diameters D_mean [2] (grains above z_s are in it too).
//     The path condition holds when a chain of connected mobilised grains joins a mobilised grain of the tip zone
//     to a mobilised grain of the inside surface zone (one grain in both zones is a chain of one).
//     y is periodic with period period_y (minimum image; period_y = 0: not periodic). The neighbour search uses a
//     uniform cell grid over the mobilised grains: O(N) per sample.
//  3. Piping is detected at the first sample at which both conditions hold. The onset time is the time of the
//     first sample of the run of low samples that satisfied condition 1 (the start of the sustained drop), not the
//     detection time. Detection is latched: later samples (dP recovering, grains settling) do not undo it.
#include <limits>
#include <vector>
#include "core/vec3.hpp"

namespace caisson {

struct PipingCriterion {
  double min_peak_Pa = 1.0;           // condition 1: the peak must reach this before a drop can count
  double drop_fraction = 0.10;        // condition 1: low when dP <= (1 - drop_fraction) * P_peak; in (0, 1)
  double hold_s = 0.2;                // condition 1: the low run must last this long
  double mobilised_fraction = 0.5;    // condition 2: |displacement| >= this * diameter
  double contact_gap_fraction = 0.25; // condition 2: gap <= this * mean diameter of the pair
  double tip_zone_diameters = 2.0;    // condition 2: half-size of the tip zone in mean diameters
  double surface_zone_diameters = 2.0;// condition 2: depth of the inside surface zone in mean diameters
  double surface_percentile = 0.98;   // condition 2: quantile of z + radius (x > x1) taken as the bed surface; (0, 1]
  // Throws InputError naming the field when a value is negative, not finite or out of its range.
  void validate() const;
};

// The bucket wall segment, SI units: it spans x in [x0, x1] (outside left, inside right) and its tip is at z_tip.
struct WallGeometry {
  double x0 = 0, x1 = 0, z_tip = 0;
};

// The grains at one monitor sample, SI units, not owned. position: centres (y may be unwrapped); radius;
// displacement: accumulated since the start. The three vectors have the same size.
struct GrainSnapshot {
  const std::vector<Vec3>* position = nullptr;
  const std::vector<double>* radius = nullptr;
  const std::vector<Vec3>* displacement = nullptr;
  double period_y = 0;  // > 0: y is periodic with this period; 0: not periodic
};

// What the grain part saw (diagnostics; also filled when no path is found).
struct PathDiagnostics {
  int mobilised = 0;           // mobilised grains
  int tip_zone = 0;            // mobilised grains in the tip zone
  int surface_zone = 0;        // mobilised grains in the inside surface zone
  double mean_diameter_m = 0;  // D_mean over all grains
  double surface_z_m = std::numeric_limits<double>::quiet_NaN();  // inside bed surface z_s (NaN: no grain inside)
};

// Condition 2 alone: the ids (indices into the snapshot) of the grains of a shortest chain (fewest grains) from a
// mobilised tip-zone grain to a mobilised inside-surface-zone grain, in order from the tip; empty when none.
// Throws InputError for bad criterion, wall or snapshot (null vectors, sizes that differ, radius <= 0, values not
// finite, period_y < 0).
std::vector<int> mobilised_path(const PipingCriterion& c, const WallGeometry& wall, const GrainSnapshot& grains,
                                PathDiagnostics* diagnostics = nullptr);

class PipingDetector {
 public:
  explicit PipingDetector(PipingCriterion c = {});  // validates c

  // One monitor sample (times strictly increasing, dP finite); returns detected().
  bool update(double time_s, double dP_Pa, const WallGeometry& wall, const GrainSnapshot& grains);

  bool detected() const { return detected_; }                 // latched
  double onset_time_s() const { return onset_s_; }            // start of the sustained drop; NaN until detected
  double detection_time_s() const { return detected_at_s_; }  // the sample that detected; NaN until detected
  // Diagnostics of the last sample.
  double peak_Pa() const { return peak_; }                    // running maximum of dP (-inf before any sample)
  bool pressure_condition() const { return pressure_ok_; }
  bool path_condition() const { return !path_.empty(); }
  int mobilised_count() const { return diag_.mobilised; }
  int path_length() const { return int(path_.size()); }
  const std::vector<int>& path() const { return path_; }
  const PathDiagnostics& path_diagnostics() const { return diag_; }
  const PipingCriterion& criterion() const { return c_; }

  // Checkpoint/restart: everything the detector carries between samples (the criterion is the scene's).
  struct State {
    double last_time_s, peak_Pa, run_start_s;
    bool pressure_ok, detected;
    double onset_s, detected_at_s;
    std::vector<int> path;
    PathDiagnostics diagnostics;
  };
  State export_state() const;
  void import_state(const State& s);

 private:
  PipingCriterion c_;
  static constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
  double last_time_ = kNaN;
  double peak_ = -std::numeric_limits<double>::infinity();
  double run_start_ = kNaN;  // first sample of the current run of low samples; NaN when not in one
  bool pressure_ok_ = false;
  bool detected_ = false;
  double onset_s_ = kNaN, detected_at_s_ = kNaN;
  std::vector<int> path_;
  PathDiagnostics diag_;
};

}  // namespace caisson
