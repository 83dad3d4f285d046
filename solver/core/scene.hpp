#pragma once
// A scene: one TOML file in SI units, validated and converted to lattice units here and only here.
#include <array>
#include <optional>
#include <string>
#include <vector>
#include "core/scene_particles.hpp"
#include "coupling/options.hpp"
#include "core/vec3.hpp"

namespace toml { inline namespace v3 { class table; } }

namespace caisson {

enum class LatticeKind { D3Q19, D3Q27 };
enum class CollisionKind { TRT, SRT };
enum class BcType { NoSlip, FreeSlip, Velocity, Pressure };
// Domain faces: 0 x-, 1 x+, 2 y-, 3 y+, 4 z-, 5 z+.
enum class Face { XMinus = 0, XPlus, YMinus, YPlus, ZMinus, ZPlus };

std::string to_string(LatticeKind l);
std::string to_string(CollisionKind c);
std::string to_string(BcType b);
std::string to_string(Face f);

struct BoundarySpec {
  Face face = Face::XMinus;
  BcType type = BcType::NoSlip;
  Vec3 velocity_m_s;         // Velocity: the wall / inlet velocity
  double pressure_Pa = 0.0;  // Pressure: gauge pressure relative to the reference density
  bool suction = false;      // Velocity: driven by [suction], outward along the face normal
  bool limited = false;      // a patch of the face only: cells whose centres lie in [from_m, to_m]
  Vec3 from_m, to_m;
};

// Suction inside the bucket (CASES.md): u = Q / A_bucket * alpha, A_bucket = pi r^2; optional linear ramp.
struct SuctionSpec {
  bool enabled = false;
  double velocity_m_s = 0.0;    // the target suction velocity
  double alpha = 0.63;          // calibration factor between Q and u
  double bucket_radius_m = 0.05;
  double ramp_s = 0.0;          // linear ramp from 0 to the target over this time (0: none)
  double velocity_from_flow_rate(double q_l_min) const;
  double flow_rate_from_velocity(double u) const;
};

// Instability watchdog (checked every every_steps by one reduction over the fluid and one over the grains).
struct WatchdogSpec {
  bool enabled = true;
  long long every_steps = 100;
  double max_mach = 0.1;
  double density_min = 0.9, density_max = 1.1;  // lattice density (rho0 = 1)
  double max_overlap_fraction = 0.1;  // grains: overlap / smaller diameter of the pair (own diameter at a wall)
};

struct ObstacleBox {  // an axis-aligned no-slip box inside the fluid
  Vec3 min_m, max_m;
};

// [wall]: the bucket wall segment (CASES.md), a rigid box the grains touch (a DEM box) and the fluid flows round;
// min_m, max_m, mode = "fixed" | "free", and for a free wall force_N, mass_kg or density_kg_m3. Fixed: the fluid sees it as a no-slip obstacle (cells whose centre lies inside, as [[obstacle]]). Free: it has
// one vertical degree of freedom, pushed down by force_N (F_segment; no gravity acts on it) and resisted by the
// grains and the fluid; the fluid sees it through the coupling (a moving box of partially saturated cells).
struct WallSpec {
  bool present = false;
  Vec3 min_m, max_m;        // the box at the start
  bool free = false;
  double force_N = 0;       // free: downward force on the segment
  double mass_kg = 0;       // free: mass of the segment (default: density_kg_m3 x volume)
  double density_kg_m3 = 7850;
  double tip_m() const { return min_m.z; }
};

// [coupling]: the partially saturated cells method (coupling/psm.hpp), for scenes with particles or a coupled
// wall. solid_operator: "noble-torczynski" (default), "superposition" (MODEL.md) or "bounce-back" (fixed solids
// only); weighting: "tau" (B = eps (tau - 1/2) / ((1 - eps) + tau - 1/2), default) or "eps" (B = eps);
// overlap_samples: 0 for the linear approximation, s > 0 for s^3 sub-samples per cell; remap_distance_cells: 0 maps
// every grain every step; d > 0 maps a grain again only once its centre has moved more than d cells from where it was
// last mapped (its geometry lags by at most d, its velocity and spin do not; coupling/psm.hpp, MovedFilter).
struct CouplingSpec {
  SolidOperator solid_operator = SolidOperator::NobleTorczynski;
  PsmWeighting weighting = PsmWeighting::Tau;
  int overlap_samples = 0;
  double remap_distance_cells = 0;
};

struct FluidSpec {
  double density_kg_m3 = 1000.0;
  double kinematic_viscosity_m2_s = 1e-6;
  LatticeKind lattice = LatticeKind::D3Q27;
  CollisionKind collision = CollisionKind::TRT;
  double magic = 3.0 / 16.0;
  bool les = false;
  double smagorinsky_constant = 0.1;
  Vec3 body_acceleration_m_s2;  // body force per unit mass on the fluid
  Vec3 initial_velocity_m_s;
  double initial_pressure_Pa = 0.0;
};

// The lattice quantities derived from the SI scene (dx = dt = 1, rho0 = 1 inside the solver).
struct LatticeScene {
  int nx = 0, ny = 0, nz = 0;
  double dx_m = 0, dt_s = 0, rho_kg_m3 = 0;
  double tau = 0, nu = 0;             // relaxation time, viscosity (lattice)
  Vec3 body_force;                    // force density (lattice)
  Vec3 initial_velocity;              // lattice
  double initial_density = 1.0;
  double max_velocity = 0;            // the largest velocity the scene prescribes (lattice)
  double mach() const;                // max_velocity / c_s
  // Scales: velocity dx/dt, force rho dx^4/dt^2, pressure rho dx^2/dt^2.
  double velocity_scale() const { return dx_m / dt_s; }
  double pressure_scale() const { return rho_kg_m3 * dx_m * dx_m / (dt_s * dt_s); }
  double force_scale() const { return rho_kg_m3 * dx_m * dx_m * dx_m * dx_m / (dt_s * dt_s); }
  double density_from_pressure(double p_Pa) const { return 1.0 + 3.0 * p_Pa / pressure_scale(); }
  int cell_of(double x_m) const;      // cell whose centre is nearest, clamped outside by the caller
};

struct Scene {
  std::string file;         // where it came from ("<string>" when parsed from text)
  std::string name;
  std::string description;

  // [domain]
  Vec3 size_m;
  std::array<bool, 3> periodic{{false, false, false}};

  // [resolution]: how dx and dt are chosen (the rule is printed by `caisson info`).
  std::string dx_rule, dt_rule;

  FluidSpec fluid;
  std::vector<BoundarySpec> boundaries;  // faces not named and not periodic are no-slip
  std::vector<ObstacleBox> obstacles;
  WallSpec wall;                         // [wall]
  SuctionSpec suction;
  WatchdogSpec watchdog;
  ParticleSpec particles;  // [particles], [dem], [bed] (core/scene_particles.hpp)
  CouplingSpec coupling;   // [coupling]

  // [run] and [output]
  long long steps = 0;           // 0: use time_s
  double time_s = 0.0;
  long long output_every = 100;  // output.every_steps
  std::vector<std::string> monitors;

  LatticeScene lattice;
  long long total_steps() const;
  // Every rigid box the grains meet: the obstacles, then the wall (its start position).
  std::vector<ObstacleBox> solid_boxes() const;
};

// Parse and validate; throws InputError ("file:line: key: problem") on any defect.
Scene load_scene(const std::string& path, const std::vector<std::string>& overrides = {});
Scene parse_scene(const std::string& text, const std::string& name_for_errors,
                  const std::vector<std::string>& overrides = {});
// The resolved scene as TOML (what `run` writes into the run directory).
std::string scene_to_toml(const Scene& s);
// `caisson info`: SI and lattice values, the rules, memory per cell and in total, kernels that run.
std::string describe_scene(const Scene& s, const std::string& backend, const std::string& precision);
// How often the grains are mapped, in words, for a remap distance d (cells): every step (d = 0), or once moved d.
std::string describe_remap(double remap_distance_cells);

}  // namespace caisson
