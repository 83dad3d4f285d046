// The channels as a pipeline sees them (tests/catalyst/probe_channels.py writes what reaches it):
// point counts, geometry, pressure range and wall force equal the solver's own figures, and the fields
// the pipeline did not ask for are not prepared (after the first call, on which ParaView asks for all).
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
