// The channels as a pipeline sees them (tests/catalyst/probe_channels.py writes what reaches it):
// point counts, geometry, pressure range and wall force equal the solver's own figures; on a coupled scene the
// particle and contact counts and their fields equal the DEM's; and the fields the pipeline did not ask for are
// not prepared (after the first call, on which ParaView asks for all).
#include <gtest/gtest.h>
#include <unistd.h>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <vector>
#include "catalyst/adaptor.hpp"
#include "core/scene.hpp"
#include "sim/simulation.hpp"

using namespace caisson;
namespace fs = std::filesystem;

namespace {

// The few numbers of one JSON line the test needs ("key": value or "key": [a, b, c]).
std::vector<double> json_numbers(const std::string& line, const std::string& key) {
  size_t k = line.find("\"" + key + "\":");
  if (k == std::string::npos) return {};
  k += key.size() + 3;
  while (line[k] == ' ') ++k;
  std::vector<double> v;
  const bool list = line[k] == '[';
  if (list) ++k;
  while (true) {
    char* end = nullptr;
    v.push_back(std::strtod(line.c_str() + k, &end));
    k = size_t(end - line.c_str());
    if (!list || line[k] != ',') break;
    k += 2;
  }
  return v;
}
bool json_has(const std::string& line, const std::string& s) { return line.find(s) != std::string::npos; }

std::vector<std::string> read_lines(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> r;
  for (std::string l; std::getline(in, l);) r.push_back(l);
  return r;
}

}  // namespace

TEST(CatalystChannels, ValuesEqualTheSolversAndOnlyRequestedFieldsArePrepared) {
  const fs::path dir = fs::temp_directory_path() / ("caisson-catalyst-probe-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  Scene scene = load_scene(std::string(CAISSON_SOURCE_DIR) + "/tests/catalyst/small_bucket.toml");
  Simulation sim(scene, Backend::Cpu, Precision::Double);
  const BlockGeometry& g = sim.fluid().geometry();
  const LatticeScene& L = sim.scene().lattice;

  catalyst::Adaptor ad({{std::string(CAISSON_TEST_DIR) + "/probe_channels.py"}, dir.string()}, sim);  // step 0
  struct Expected { double pmin, pmax; Force3 F; };
  std::vector<Expected> expected;
  for (int call = 0; call < 2; ++call) {
    sim.run(60);
    const MacroFields m = sim.fluid().macroscopic();
    double pmin = std::numeric_limits<double>::infinity(), pmax = -pmin;
    for (int z = 0; z < g.nz; ++z)
      for (int y = 0; y < g.ny; ++y)
        for (int x = 0; x < g.nx; ++x) {
          const double p = (m.rho[g.index(x, y, z)] - 1.0) / 3.0 * L.pressure_scale();
          pmin = std::min(pmin, p), pmax = std::max(pmax, p);
        }
    expected.push_back({pmin, pmax, sim.fluid().boundary_force(kObstacleSlot)});
    ad.coprocess(sim);
  }
  ad.finalize();

  long long solid = 0;
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) solid += cell::type(sim.fluid().setup().flags[g.index(x, y, z)]) != cell::Fluid;
  ASSERT_GT(solid, 0);

  const auto rows = read_lines(dir / "probe.jsonl");
  ASSERT_EQ(rows.size(), 3u) << "one line per call: steps 0, 60, 120";
  for (size_t r = 0; r < rows.size(); ++r) {
    const std::string& row = rows[r];
    SCOPED_TRACE(row);
    EXPECT_EQ(json_numbers(row, "step").at(0), 60.0 * r);
    EXPECT_NEAR(json_numbers(row, "time").at(0), 60.0 * r * L.dt_s, 1e-12);
    EXPECT_EQ(json_numbers(row, "points").at(0), double(g.interior_cells()));
    EXPECT_EQ(json_numbers(row, "dims"), (std::vector<double>{double(g.nx), double(g.ny), double(g.nz)}));
    for (double s : json_numbers(row, "spacing")) EXPECT_NEAR(s, L.dx_m, 1e-15);
    for (double o : json_numbers(row, "origin")) EXPECT_NEAR(o, 0.5 * L.dx_m, 1e-15);
    EXPECT_EQ(json_numbers(row, "solid_sum").at(0), double(solid));
    EXPECT_EQ(json_numbers(row, "bucket_polys").at(0), 6.0 * scene.obstacles.size());
    const auto bb = json_numbers(row, "bucket_bounds");
    const ObstacleBox& o = scene.obstacles.at(0);
    EXPECT_EQ(bb, (std::vector<double>{o.min_m.x, o.max_m.x, o.min_m.y, o.max_m.y, o.min_m.z, o.max_m.z}));
    EXPECT_EQ(json_numbers(row, "particles_points").at(0), 0.0) << "no grains in this scene";
    EXPECT_EQ(json_numbers(row, "contacts_lines").at(0), 0.0);
    if (r == 0) continue;  // the first call (scripts not yet imported) carries every field
    EXPECT_TRUE(json_has(row, "\"fluid_arrays\": [\"pressure\", \"solid_fraction\"]"));
    EXPECT_TRUE(json_has(row, "\"bucket_field_arrays\": [\"force_N\"]"));
    const Expected& e = expected[r - 1];
    const double ptol = 1e-12 * std::max(1.0, std::abs(e.pmin));
    EXPECT_NEAR(json_numbers(row, "pressure_min").at(0), e.pmin, ptol);
    EXPECT_NEAR(json_numbers(row, "pressure_max").at(0), e.pmax, ptol);
    EXPECT_LT(e.pmin, e.pmax) << "the flow has developed a pressure field";
    const auto F = json_numbers(row, "force_N");
    const double fs = L.force_scale();
    ASSERT_EQ(F.size(), 3u);
    EXPECT_NEAR(F[0], e.F.x * fs, 1e-12 * std::abs(e.F.x * fs) + 1e-18);
    EXPECT_NEAR(F[1], e.F.y * fs, 1e-12 * std::abs(e.F.y * fs) + 1e-18);
    EXPECT_NEAR(F[2], e.F.z * fs, 1e-12 * std::abs(e.F.z * fs) + 1e-18);
  }

  // The adaptor's own count: what it built, per field.
  const catalyst::AdaptorStats& s = ad.stats();
  EXPECT_EQ(s.calls, 3);
  EXPECT_EQ(s.active_calls, 3);
  const auto& fl = s.channels.at("fluid").fields;
  EXPECT_EQ(fl.at("pressure"), 3);
  EXPECT_EQ(fl.at("solid_fraction"), 3);
  EXPECT_EQ(fl.at("velocity"), 1) << "asked for on the first call only (ParaView's default before import)";
  EXPECT_EQ(fl.at("density"), 1);
  const auto& bu = s.channels.at("bucket").fields;
  EXPECT_EQ(bu.at("force_N"), 3);
  EXPECT_EQ(bu.at("embedment_m"), 1);
  fs::remove_all(dir);
}

// The coupled scene (356 grains): what reaches the pipeline in the particles and contacts channels equals the
// DEM's own state at that step (counts exactly, sums to 1e-12 relative), the hydrodynamic force is in newtons
// (its mean magnitude equals the monitors' mean_hydro_force_N, which the DEM reduces from the force it was given),
// no contact line crosses the periodic depth, and only the requested fields were built.
TEST(CatalystChannels, GrainsAndContactsEqualTheDemsAndOnlyRequestedFieldsArePrepared) {
  const fs::path dir = fs::temp_directory_path() / ("caisson-catalyst-grains-" + std::to_string(getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  Scene scene = load_scene(std::string(CAISSON_TEST_DIR) + "/small_coupled.toml");
  Simulation sim(scene, Backend::Cpu, Precision::Double);
  ASSERT_TRUE(sim.has_particles());
  const DemSystem& dem = *sim.grains();
  ASSERT_GT(dem.size(), 300u);

  catalyst::Adaptor ad({{std::string(CAISSON_TEST_DIR) + "/probe_channels.py"}, dir.string()}, sim);  // step 0
  struct Expected {
    double n, contacts, radius_sum, coordination_sum, normal_sum, sliding, mobilised, hydro_mean_monitor, max_reach;
    Vec3 position_sum, hydro_sum;
  };
  std::vector<Expected> expected;
  for (int call = 0; call < 2; ++call) {
    sim.run(40);
    Expected e{};
    const Spheres s = dem.state();
    const std::vector<int> z = dem.coordination();
    const std::vector<Vec3> d = dem.displacements();
    const std::vector<ContactRecord> c = dem.contacts();
    e.n = double(s.size());
    e.contacts = double(c.size());
    double rmax = 0;
    for (size_t i = 0; i < s.size(); ++i) {
      e.position_sum += s.position[i];
      e.radius_sum += s.radius[i];
      e.coordination_sum += z[i];
      e.hydro_sum += sim.coupling()->hydro_force()[i];
      e.mobilised += norm(d[i]) >= sim.piping().criterion().mobilised_fraction * 2 * s.radius[i];
      rmax = std::max(rmax, s.radius[i]);
    }
    e.max_reach = 2 * rmax;  // a contact line is at most the sum of two radii long
    for (const ContactRecord& k : c) e.normal_sum += norm(k.normal_force), e.sliding += k.sliding;
    e.hydro_mean_monitor = sim.monitors().mean_hydro_force_N;
    expected.push_back(e);
    ad.coprocess(sim);
  }
  ad.finalize();

  const auto rows = read_lines(dir / "probe.jsonl");
  ASSERT_EQ(rows.size(), 3u) << "one line per call: steps 0, 40, 80";
  auto near = [](double a, double b) { return std::abs(a - b) <= 1e-12 * std::max(std::abs(a), std::abs(b)) + 1e-300; };
  for (size_t r = 0; r < rows.size(); ++r) {
    const std::string& row = rows[r];
    SCOPED_TRACE(row);
    EXPECT_EQ(json_numbers(row, "particles_points").at(0), double(dem.size()));
    EXPECT_EQ(json_numbers(row, "particles_verts").at(0), double(dem.size())) << "one vertex per grain";
    EXPECT_EQ(json_numbers(row, "contacts_points").at(0), 2 * json_numbers(row, "contacts_lines").at(0));
    // The wall box as the DEM holds it.
    const auto bb = json_numbers(row, "bucket_bounds");
    EXPECT_EQ(bb, (std::vector<double>{scene.wall.min_m.x, scene.wall.max_m.x, scene.wall.min_m.y,
                                       scene.wall.max_m.y, scene.wall.min_m.z, scene.wall.max_m.z}));
    if (r == 0) continue;  // the first call (scripts not yet imported) carries every field
    const Expected& e = expected[r - 1];
    EXPECT_TRUE(json_has(row, "\"particle_arrays\": [\"coordination\", \"hydro_force\", \"id\", \"mobilised\", \"radius\"]"));
    EXPECT_TRUE(json_has(row, "\"contact_arrays\": [\"normal_force\", \"sliding\"]"));
    EXPECT_EQ(json_numbers(row, "particles_points").at(0), e.n);
    EXPECT_EQ(json_numbers(row, "contacts_lines").at(0), e.contacts) << "every contact of the DEM, walls included";
    EXPECT_GT(e.contacts, e.n) << "a settled bed: more contacts than grains";
    const auto x = json_numbers(row, "position_sum");
    ASSERT_EQ(x.size(), 3u);
    EXPECT_TRUE(near(x[0], e.position_sum.x) && near(x[1], e.position_sum.y) && near(x[2], e.position_sum.z));
    EXPECT_TRUE(near(json_numbers(row, "radius_sum").at(0), e.radius_sum));
    EXPECT_EQ(json_numbers(row, "coordination_sum").at(0), e.coordination_sum);
    EXPECT_EQ(json_numbers(row, "ids_in_order").at(0), 1.0);
    EXPECT_EQ(json_numbers(row, "mobilised_sum").at(0), e.mobilised);
    const auto h = json_numbers(row, "hydro_sum");
    ASSERT_EQ(h.size(), 3u);
    EXPECT_TRUE(near(h[0], e.hydro_sum.x) && near(h[1], e.hydro_sum.y) && near(h[2], e.hydro_sum.z));
    // Newtons: the same mean magnitude as the monitors' (SI) figure, and the flow has loaded the grains.
    EXPECT_NEAR(json_numbers(row, "hydro_abs_mean").at(0), e.hydro_mean_monitor, 1e-12 * e.hydro_mean_monitor);
    EXPECT_GT(e.hydro_mean_monitor, 0.0);
    EXPECT_TRUE(near(json_numbers(row, "normal_force_sum").at(0), e.normal_sum));
    EXPECT_EQ(json_numbers(row, "sliding_sum").at(0), e.sliding);
    EXPECT_LE(json_numbers(row, "longest_line").at(0), e.max_reach * (1 + 1e-9))
        << "a contact line longer than two radii: drawn across the periodic depth";
  }

  const catalyst::AdaptorStats& st = ad.stats();
  const auto& pf = st.channels.at("particles").fields;
  for (const char* f : {"radius", "hydro_force", "coordination", "id", "mobilised"}) EXPECT_EQ(pf.at(f), 3) << f;
  for (const char* f : {"velocity", "displacement", "contact_force_sum"}) EXPECT_EQ(pf.at(f), 1) << f;
  const auto& cf = st.channels.at("contacts").fields;
  EXPECT_EQ(cf.at("normal_force"), 3);
  EXPECT_EQ(cf.at("sliding"), 3);
  EXPECT_EQ(cf.at("tangential_force"), 1);
  EXPECT_EQ(cf.at("wall"), 1);
  EXPECT_EQ(st.channels.at("particles").prepared, 3);
  EXPECT_EQ(st.channels.at("contacts").prepared, 3);
  fs::remove_all(dir);
}
