// Scene loading: SI to lattice conversion, and one clear error per kind of bad input.
#include <gtest/gtest.h>
#include "core/error.hpp"
#include "core/scene.hpp"

using namespace caisson;

namespace {
const char* kGood = R"(
[scene]
name = "channel"
[domain]
size_m = [0.001, 0.016, 0.001]
periodic = [true, false, true]
[resolution]
dx_m = 0.001e0
tau = 0.8
[fluid]
density_kg_m3 = 1000.0
kinematic_viscosity_m2_s = 1e-6
body_acceleration_m_s2 = [1e-4, 0, 0]
[[boundary]]
face = "y+"
type = "velocity"
velocity_m_s = [0.0001, 0, 0]
[run]
steps = 10
)";

std::string error_of(const std::string& text, const std::vector<std::string>& sets = {}) {
  try {
    parse_scene(text, "bad.toml", sets);
  } catch (const InputError& e) {
    EXPECT_EQ(e.exit_code(), 2);
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}
std::string replace(std::string s, const std::string& a, const std::string& b) {
  auto p = s.find(a);
  EXPECT_NE(p, std::string::npos) << a;
  return s.replace(p, a.size(), b);
}
}  // namespace

TEST(Scene, ConvertsToLatticeUnits) {
  Scene s = parse_scene(kGood, "good.toml");
  const LatticeScene& L = s.lattice;
  EXPECT_EQ(L.nx, 1);
  EXPECT_EQ(L.ny, 16);
  EXPECT_EQ(L.nz, 1);
  EXPECT_DOUBLE_EQ(L.tau, 0.8);
  // tau = 0.8: nu_lattice = 0.1 = nu dt / dx^2 -> dt = 0.1 * 1e-6 / 1e-6 = 0.1 s
  EXPECT_NEAR(L.dt_s, 0.1, 1e-15);
  EXPECT_NEAR(L.nu, 0.1, 1e-15);
  // lattice acceleration = a dt^2 / dx
  EXPECT_NEAR(L.body_force.x, 1e-4 * 0.01 / 1e-3, 1e-15);
  EXPECT_NEAR(L.max_velocity, 1e-4 * 0.1 / 1e-3, 1e-15);
  EXPECT_NEAR(L.pressure_scale(), 1000.0 * 1e-6 / 0.01, 1e-12);
  EXPECT_EQ(s.total_steps(), 10);
}

TEST(Scene, OverridesGoThroughTheSameChecks) {
  Scene s = parse_scene(kGood, "good.toml", {"run.steps=25", "fluid.lattice=D3Q19"});
  EXPECT_EQ(s.steps, 25);
  EXPECT_EQ(s.fluid.lattice, LatticeKind::D3Q19);
  EXPECT_NE(error_of(kGood, {"resolution.tau=0.4"}).find("resolution.tau"), std::string::npos);
}

TEST(Scene, UnknownKeyNamesFileLineAndKey) {
  std::string e = error_of(replace(kGood, "tau = 0.8", "tau = 0.8\ntua = 0.9"));
  EXPECT_NE(e.find("bad.toml:10:"), std::string::npos) << e;
  EXPECT_NE(e.find("resolution.tua"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
}
TEST(Scene, WrongTypeIsNamed) {
  std::string e = error_of(replace(kGood, "density_kg_m3 = 1000.0", "density_kg_m3 = \"water\""));
  EXPECT_NE(e.find("fluid.density_kg_m3"), std::string::npos) << e;
  EXPECT_NE(e.find("expected a number"), std::string::npos) << e;
}
TEST(Scene, MissingKeyIsNamed) {
  std::string e = error_of(replace(kGood, "kinematic_viscosity_m2_s = 1e-6", ""));
  EXPECT_NE(e.find("fluid.kinematic_viscosity_m2_s"), std::string::npos) << e;
  EXPECT_NE(e.find("missing"), std::string::npos) << e;
}
TEST(Scene, TauAtOrBelowHalfIsRejected) {
  std::string e = error_of(replace(kGood, "tau = 0.8", "tau = 0.5"));
  EXPECT_NE(e.find("resolution.tau"), std::string::npos) << e;
  EXPECT_NE(e.find("0.5"), std::string::npos) << e;
}
TEST(Scene, MachAboveLimitIsRejected) {
  std::string e = error_of(replace(kGood, "velocity_m_s = [0.0001, 0, 0]", "velocity_m_s = [0.001, 0, 0]"));
  EXPECT_NE(e.find("Mach"), std::string::npos) << e;
  EXPECT_NE(e.find("boundary"), std::string::npos) << e;
}
TEST(Scene, BoxOutsideDomainIsRejected) {
  std::string e = error_of(std::string(kGood) + "[[obstacle]]\nmin_m = [0, 0, 0]\nmax_m = [0.001, 0.02, 0.001]\n");
  EXPECT_NE(e.find("obstacle[0].max_m"), std::string::npos) << e;
  EXPECT_NE(e.find("outside the domain"), std::string::npos) << e;
}
TEST(Scene, SyntaxErrorHasLine) {
  std::string e = error_of("[scene]\nname = \"x\"\n[domain\n");
  EXPECT_NE(e.find("bad.toml:3:"), std::string::npos) << e;
}
TEST(Scene, BoundaryOnPeriodicAxisIsRejected) {
  std::string e = error_of(replace(kGood, "face = \"y+\"", "face = \"x+\""));
  EXPECT_NE(e.find("periodic"), std::string::npos) << e;
}
TEST(Scene, ShippedScenesLoad) {
  for (const char* f : {"demo.toml", "poiseuille.toml", "bucket_fluid.toml", "bucket_small.toml", "c1.toml", "c2.toml",
                        "c3.toml", "c4.toml", "c5.toml", "c5_pushed.toml", "bed_demo.toml", "bed_seed.toml",
                        "bed_small.toml"}) {
    Scene s = load_scene(std::string(CAISSON_SOURCE_DIR) + "/data/scenes/" + f);
    EXPECT_GT(s.total_steps(), 0) << f;
    EXPECT_GT(s.lattice.tau, 0.5) << f;
  }
}
// The resolved scene of a bucket (wall, grains, coupling) reads back to the same scene.
TEST(Scene, ResolvedBucketSceneRoundTrips) {
  Scene a = load_scene(std::string(CAISSON_SOURCE_DIR) + "/data/scenes/c5.toml");
  Scene b = parse_scene(scene_to_toml(a), "resolved.toml");
  EXPECT_EQ(a.lattice.nx, b.lattice.nx);
  EXPECT_DOUBLE_EQ(a.lattice.dt_s, b.lattice.dt_s);
  EXPECT_EQ(b.wall.free, true);
  EXPECT_DOUBLE_EQ(a.wall.force_N, b.wall.force_N);
  EXPECT_DOUBLE_EQ(a.wall.mass_kg, b.wall.mass_kg);
  EXPECT_EQ(a.particles.bed_file, b.particles.bed_file);
  EXPECT_EQ(a.particles.dem.substeps, b.particles.dem.substeps);
  EXPECT_DOUBLE_EQ(a.particles.dem.collision_time_s, b.particles.dem.collision_time_s);
  EXPECT_EQ(a.coupling.weighting, b.coupling.weighting);
  EXPECT_GT(a.coupling.remap_distance_cells, 0.0);
  EXPECT_EQ(a.coupling.remap_distance_cells, b.coupling.remap_distance_cells);
  EXPECT_EQ(a.output_every, b.output_every);
  EXPECT_EQ(a.monitors, b.monitors);
}
TEST(Scene, RemapDistanceIsChecked) {
  for (const char* v : {"coupling.remap_distance_cells=-0.01", "coupling.remap_distance_cells=0.7"}) {
    const std::string e = error_of(kGood, {v});
    EXPECT_NE(e.find("coupling.remap_distance_cells"), std::string::npos) << e;
    EXPECT_NE(e.find("0.5 cells"), std::string::npos) << e;
  }
}
TEST(Scene, WallModeIsCheckedByName) {
  const std::string c1 = std::string(CAISSON_SOURCE_DIR) + "/data/scenes/c1.toml";
  try {
    load_scene(c1, {"wall.mode=loose"});
    FAIL() << "accepted wall.mode = loose";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("wall.mode"), std::string::npos) << e.what();
  }
  try {
    load_scene(c1, {"wall.force_N=1.0"});
    FAIL() << "accepted a force on a fixed wall";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("wall.force_N"), std::string::npos) << e.what();
  }
}
TEST(Scene, ResolvedSceneRoundTrips) {
  Scene a = parse_scene(kGood, "good.toml");
  Scene b = parse_scene(scene_to_toml(a), "resolved.toml");
  EXPECT_EQ(a.lattice.nx, b.lattice.nx);
  EXPECT_EQ(a.lattice.ny, b.lattice.ny);
  EXPECT_DOUBLE_EQ(a.lattice.tau, b.lattice.tau);
  EXPECT_DOUBLE_EQ(a.lattice.body_force.x, b.lattice.body_force.x);
  EXPECT_EQ(a.boundaries.size(), b.boundaries.size());
}
