// Grains on the GPU against the CPU reference: the same kernels, the same contact order (stable sort by
// cell, then id), so a 1000-sphere pour agrees to 1e-5 over 1000 steps (only FMA contraction and the
// order of floating-point sums inside nvcc's code differ).
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <gtest/gtest.h>
#include "core/error.hpp"
#include "grains/bed.hpp"
#include "grains/dem_system.hpp"
#include "grain_pour.hpp"
#include "scoped_env.hpp"

using namespace caisson;

namespace {
struct Pour {
  DemConfig c;
  Spheres s;
};
Pour pour(long long n) {
  Pour p;
  pour_bed(n, p.c, p.s);
  return p;
}
// The two backends advanced side by side, 10 x 100 steps: the differences at the end (state_difference, the CPU's
// scales) and the contacts sampled.
struct Agreement : StateDifference {
  long long contacts = 0;
};
Agreement advance_both(DemSystem& cpu, DemSystem& gpu) {
  long long contacts = 0;
  for (int k = 0; k < 10; ++k) {
    cpu.advance(100);
    gpu.advance(100);
    contacts += (long long)cpu.contacts().size();
  }
  Agreement g;
  static_cast<StateDifference&>(g) = state_difference(cpu, gpu);
  g.contacts = contacts;
  return g;
}
}  // namespace

// The cell walk (CAISSON_DEM_LIST=0; the default list below).
TEST(GrainsGpu, PourMatchesCpu) {
  ASSERT_TRUE(cuda_device_available());
  ScopedEnv walk{{"CAISSON_DEM_LIST", "0"}};
  Pour p = pour(1000);
  auto cpu = DemSystem::create(p.c, p.s, Backend::Cpu);
  auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
  const Agreement g = advance_both(*cpu, *gpu);
  std::printf("  1000 steps, %lld contacts sampled: max |dx| %.3e of largest displacement %.3e; |dv| %.3e of %.3e; "
              "|dw| %.3e of %.3e\n", g.contacts, g.dx, g.xs, g.dv, g.vs, g.dw, g.ws);
  EXPECT_GT(g.contacts, 1000);
  EXPECT_LT(g.dx, 1e-5 * g.xs);
  EXPECT_LT(g.dv, 1e-5 * g.vs);
  EXPECT_LT(g.dw, 1e-5 * g.ws);
  EXPECT_EQ(cpu->coordination(), gpu->coordination());
}

// The neighbour list (CAISSON_DEM_LIST=0.1) on the GPU against the CPU's list: the pour above, to the same
// tolerances, with the list built again now and then on both; on each of the GPU's contact kernels
// (CAISSON_DEM_WARP): the per-particle functor (0) and the group kernel with 8 and 16 lanes a particle. The
// list is the default (CAISSON_DEM_LIST unset) since session 28; 0.1 is its skin then too.
TEST(GrainsGpu, PourWithNeighbourListMatchesCpu) {
  ASSERT_TRUE(cuda_device_available());
  Pour p = pour(1000);
  for (const char* lanes : {"0", "8", "16"}) {
    SCOPED_TRACE(std::string("CAISSON_DEM_WARP=") + lanes);
    setenv("CAISSON_DEM_LIST", "0.1", 1);
    setenv("CAISSON_DEM_WARP", lanes, 1);  // read by the CUDA system only
    auto cpu = DemSystem::create(p.c, p.s, Backend::Cpu);
    auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
    unsetenv("CAISSON_DEM_LIST");
    unsetenv("CAISSON_DEM_WARP");
    const Agreement g = advance_both(*cpu, *gpu);
    const long long cpu_builds = cpu->neighbour_list_builds(), gpu_builds = gpu->neighbour_list_builds();
    std::printf("  lanes %s: 1000 steps, %lld contacts sampled, list builds: CPU %lld, GPU %lld; max |dx| %.3e of "
                "largest displacement %.3e; |dv| %.3e of %.3e; |dw| %.3e of %.3e\n", lanes, g.contacts, cpu_builds,
                gpu_builds, g.dx, g.xs, g.dv, g.vs, g.dw, g.ws);
    EXPECT_GT(g.contacts, 1000);
    EXPECT_GT(cpu_builds, 5);
    EXPECT_LT(cpu_builds, 1000 / 4);
    EXPECT_GT(gpu_builds, 5);
    EXPECT_LT(gpu_builds, 1000 / 4);
    EXPECT_LT(g.dx, 1e-5 * g.xs);
    EXPECT_LT(g.dv, 1e-5 * g.vs);
    EXPECT_LT(g.dw, 1e-5 * g.ws);
    EXPECT_EQ(cpu->coordination(), gpu->coordination());
  }
}

TEST(GrainsGpu, FreeBoxAndSubCyclingMatchCpu) {
  ASSERT_TRUE(cuda_device_available());
  Pour p = pour(300);
  BoxWall w;
  w.lo = {0.01, 0.0, 0.004};
  w.hi = {0.02, 0.03, 0.03};
  w.free_z = true;
  w.mass = 1e-3;
  w.applied_force_z = -5e-3;
  p.c.boxes.push_back(w);
  auto cpu = DemSystem::create(p.c, p.s, Backend::Cpu);
  auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
  std::vector<Vec3> f(p.s.size(), Vec3{1e-5, 0, 2e-5}), t(p.s.size(), Vec3{0, 1e-9, 0});
  cpu->set_hydrodynamic(f, t);
  gpu->set_hydrodynamic(f, t);
  for (int k = 0; k < 50; ++k) cpu->advance(4), gpu->advance(4);
  EXPECT_NEAR(cpu->box(0).lo.z, gpu->box(0).lo.z, 1e-9);
  const Spheres a = cpu->state(), b = gpu->state();
  double dx = 0;
  for (size_t i = 0; i < a.size(); ++i) dx = std::max(dx, length(a.position[i] - b.position[i]));
  EXPECT_LT(dx, 1e-9);
}

// ---- The steps as a CUDA graph (dem_impl.hpp: CAISSON_DEM_GRAPH) against every kernel launched on its own ----
namespace caisson {
struct DemGraphCounts {  // grains_cuda.cu: graphs captured and launched in this process (a hook for these tests)
  long long captures = 0, launches = 0;
};
DemGraphCounts dem_graph_counts();
}  // namespace caisson

namespace {
// The pour above, 4000 spheres raised 0.2 mm, with a fixed box (velocity 0) on the floor under a third of it, its
// top 0.05 mm below the lowest spheres: sphere, plane and box contacts within the first steps.
Pour graph_bed() {
  Pour p = pour(4000);
  for (auto& x : p.s.position) x.z += 2e-4;
  BoxWall w;
  w.lo = {0.01, -0.001, -0.002};
  w.hi = {0.02, 0.031, 1.5e-4};
  p.c.boxes.push_back(w);
  return p;
}
struct GraphRun {
  DemState state;
  std::vector<ContactRecord> contacts;
  DemSums sums;
  Vec3 box_force;
  caisson::DemGraphCounts counts;  // during the run
  long long builds = 0;            // the neighbour list's (0 without)
};
// Three calls (37, 38, 37 steps: after each call's first step, pairs of steps, and an odd one left after the second
// call's pairs); regravity: a new gravity before the second and third calls (graphs captured again).
GraphRun run_graph_bed(const Pour& p, const char* graph, bool regravity) {
  setenv("CAISSON_DEM_GRAPH", graph, 1);
  auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
  unsetenv("CAISSON_DEM_GRAPH");
  const caisson::DemGraphCounts before = caisson::dem_graph_counts();
  const int steps[3] = {37, 38, 37};
  for (int k = 0; k < 3; ++k) {
    if (regravity && k > 0) gpu->set_gravity(Vec3{0.5 * k, 0, -9.81 - 2.0 * k});
    gpu->advance(steps[k]);
  }
  GraphRun r;
  r.state = gpu->export_state();
  r.contacts = gpu->contacts();
  r.sums = gpu->sums();
  r.box_force = gpu->box_force(0);
  const caisson::DemGraphCounts after = caisson::dem_graph_counts();
  r.counts = {after.captures - before.captures, after.launches - before.launches};
  r.builds = gpu->neighbour_list_builds();
  return r;
}
template <class T>
bool same_bytes(const std::vector<T>& a, const std::vector<T>& b) {  // bit for bit (Vec3, double, int: no padding)
  return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), sizeof(T) * a.size()) == 0);
}
bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool same_bits(const Vec3& a, const Vec3& b) { return same_bits(a.x, b.x) && same_bits(a.y, b.y) && same_bits(a.z, b.z); }
void expect_identical(const GraphRun& a, const GraphRun& b) {
  EXPECT_EQ(a.state.steps, b.state.steps);
  EXPECT_TRUE(same_bytes(a.state.position, b.state.position));
  EXPECT_TRUE(same_bytes(a.state.velocity, b.state.velocity));
  EXPECT_TRUE(same_bytes(a.state.angular_velocity, b.state.angular_velocity));
  EXPECT_TRUE(same_bytes(a.state.force, b.state.force));
  EXPECT_TRUE(same_bytes(a.state.torque, b.state.torque));
  EXPECT_TRUE(same_bytes(a.state.displacement, b.state.displacement));
  EXPECT_TRUE(same_bytes(a.state.coordination, b.state.coordination));
  EXPECT_TRUE(same_bytes(a.state.contact_force_sum, b.state.contact_force_sum));
  EXPECT_TRUE(same_bytes(a.state.max_overlap, b.state.max_overlap));
  EXPECT_TRUE(same_bytes(a.state.box_force, b.state.box_force));
  EXPECT_TRUE(same_bytes(a.state.history_partner, b.state.history_partner));
  EXPECT_TRUE(same_bytes(a.state.history_spring, b.state.history_spring));
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  size_t differ = 0;
  for (size_t c = 0; c < a.contacts.size(); ++c) {
    const ContactRecord &x = a.contacts[c], &y = b.contacts[c];
    if (x.i != y.i || x.j != y.j || !same_bits(x.point, y.point) || !same_bits(x.normal_force, y.normal_force) ||
        !same_bits(x.tangential_force, y.tangential_force) || !same_bits(x.overlap, y.overlap) ||
        x.sliding != y.sliding)
      ++differ;
  }
  EXPECT_EQ(differ, 0u) << "contact records differ";
  EXPECT_EQ(std::memcmp(&a.sums, &b.sums, sizeof a.sums), 0) << "sums differ";  // doubles only
  EXPECT_TRUE(same_bits(a.box_force, b.box_force));
}
}  // namespace

TEST(GrainsGpu, GraphMatchesKernelByKernel) {
  ASSERT_TRUE(cuda_device_available());
  ScopedEnv walk{{"CAISSON_DEM_LIST", "0"}};  // (the list's graphs: GraphMatchesWithNeighbourList)
  const Pour p = graph_bed();
  const GraphRun plain = run_graph_bed(p, "0", false), graph = run_graph_bed(p, "1", false);
  size_t walls = 0, box = 0;
  for (auto& c : plain.contacts) walls += c.j < 0, box += c.j == box_partner(0);
  std::printf("  4000 spheres, 112 steps: %zu contacts (%zu with walls, %zu with the box); graphs: %lld captured, "
              "%lld launched\n", plain.contacts.size(), walls, box, graph.counts.captures, graph.counts.launches);
  EXPECT_GT(plain.contacts.size(), 200u);
  EXPECT_GT(walls, 10u);
  EXPECT_GT(box, 0u);
  EXPECT_EQ(plain.counts.captures, 0);
  EXPECT_EQ(plain.counts.launches, 0);
  // 18 pairs a call; slot by the history index at the pair's start: the third call finds the second's graph.
  EXPECT_EQ(graph.counts.captures, 2);
  EXPECT_EQ(graph.counts.launches, 54);
  expect_identical(plain, graph);
}

TEST(GrainsGpu, GraphRecapturedOnNewGravity) {
  ASSERT_TRUE(cuda_device_available());
  ScopedEnv walk{{"CAISSON_DEM_LIST", "0"}};  // (the list's graphs: GraphMatchesWithNeighbourList)
  const Pour p = graph_bed();
  const GraphRun plain = run_graph_bed(p, "0", true), graph = run_graph_bed(p, "1", true);
  std::printf("  graphs: %lld captured, %lld launched\n", graph.counts.captures, graph.counts.launches);
  EXPECT_EQ(graph.counts.captures, 3);  // the second call's pair starts on the first's slot, with a new gravity
  EXPECT_EQ(graph.counts.launches, 54);
  expect_identical(plain, graph);
  // and the gravity did change the result
  const GraphRun same = run_graph_bed(p, "1", false);
  EXPECT_FALSE(same_bytes(same.state.position, graph.state.position));
}

TEST(GrainsGpu, GraphMatchesWithFunctorAndRadixSort) {
  ASSERT_TRUE(cuda_device_available());
  ScopedEnv walk{{"CAISSON_DEM_LIST", "0"}};  // (the list's graphs: GraphMatchesWithNeighbourList)
  setenv("CAISSON_DEM_WARP", "0", 1);
  setenv("CAISSON_DEM_SORT", "radix", 1);
  const Pour p = graph_bed();
  const GraphRun plain = run_graph_bed(p, "0", true), graph = run_graph_bed(p, "1", true);
  unsetenv("CAISSON_DEM_WARP");
  unsetenv("CAISSON_DEM_SORT");
  EXPECT_EQ(graph.counts.captures, 3);
  expect_identical(plain, graph);
}

// With the neighbour list the replayed steps also hold its check (in KickDrift) and its sort and build (the rebuild
// requests alternate with the steps' parity, on the device), the sort and build as the body of an IF node on the
// request (CAISSON_DEM_GRAPH_IF, unset: on) or as kernels that return at once without one (0): the same results bit
// for bit as kernel by kernel, and the same builds, some of them in replayed steps. Both contact kernels (the functor,
// CAISSON_DEM_WARP=0, and 16 lanes), both sorts.
TEST(GrainsGpu, GraphMatchesWithNeighbourList) {
  ASSERT_TRUE(cuda_device_available());
  const Pour p = graph_bed();
  for (const char* lanes : {"0", "16"})
    for (const char* sort : {"count", "radix"})
      for (const char* cond : {"1", "0"}) {
        SCOPED_TRACE(std::string("CAISSON_DEM_WARP=") + lanes + " CAISSON_DEM_SORT=" + sort +
                     " CAISSON_DEM_GRAPH_IF=" + cond);
        setenv("CAISSON_DEM_WARP", lanes, 1);
        setenv("CAISSON_DEM_SORT", sort, 1);
        setenv("CAISSON_DEM_GRAPH_IF", cond, 1);
        setenv("CAISSON_DEM_LIST", "0.1", 1);
        const GraphRun plain = run_graph_bed(p, "0", true), graph = run_graph_bed(p, "1", true);
        for (const char* v : {"CAISSON_DEM_WARP", "CAISSON_DEM_SORT", "CAISSON_DEM_GRAPH_IF", "CAISSON_DEM_LIST"})
          unsetenv(v);
        std::printf("  lanes %s, %s sort, IF node %s: %lld list builds in 112 steps\n", lanes, sort, cond,
                    graph.builds);
        EXPECT_EQ(graph.counts.captures, 3);
        expect_identical(plain, graph);
        EXPECT_EQ(plain.builds, graph.builds);
        // Five evaluations are not replayed (the first, each call's first step, the second call's odd last one):
        // more than five builds, so that replayed steps built too; far fewer than the steps.
        EXPECT_GT(graph.builds, 5);
        EXPECT_LT(graph.builds, 112 / 2);
      }
}

// The neighbour list's functor with its history and list slot-major on the GPU (CAISSON_DEM_SLOT_MAJOR, unset: on;
// ContactForces::slot_n) against rows (0): the same steps bit for bit, the same state in rows (export_state
// transposes), and the state of either continued in either layout (import_state transposes) the same again.
TEST(GrainsGpu, SlotMajorLayoutMatchesRows) {
  ASSERT_TRUE(cuda_device_available());
  const Pour p = graph_bed();
  auto with = [](int sm) {  // (the cell walk's functor keeps rows: the switch changes nothing there)
    setenv("CAISSON_DEM_WARP", "0", 1);
    setenv("CAISSON_DEM_LIST", "0.1", 1);
    setenv("CAISSON_DEM_SLOT_MAJOR", sm ? "1" : "0", 1);
  };
  auto unset = [] {
    for (const char* v : {"CAISSON_DEM_WARP", "CAISSON_DEM_LIST", "CAISSON_DEM_SLOT_MAJOR"}) unsetenv(v);
  };
  GraphRun r[2];
  for (int sm = 0; sm < 2; ++sm) {
    with(sm);
    r[sm] = run_graph_bed(p, "1", true);
    unset();
  }
  expect_identical(r[0], r[1]);
  EXPECT_TRUE(same_bytes(r[0].state.neighbour_list, r[1].state.neighbour_list));
  EXPECT_TRUE(same_bytes(r[0].state.neighbour_count, r[1].state.neighbour_count));
  EXPECT_EQ(r[0].builds, r[1].builds);
  long long springs = 0, listed = 0;  // lasting contacts, whose springs the layouts carry; the listed partners
  for (size_t k = 0; k < r[0].state.history_partner.size(); ++k)
    springs += r[0].state.history_partner[k] >= 0 && length(r[0].state.history_spring[k]) > 0;
  for (int m : r[0].state.neighbour_count) listed += m;
  EXPECT_GT(springs, 1000);
  EXPECT_GT(listed, (long long)p.s.size());  // (5638 for the 4000 grains)
  // Each run's state continued in either layout, 21 steps: the same as the rows' state continued in rows.
  DemState c[2][2];  // [state's layout][system's]
  for (int from = 0; from < 2; ++from)
    for (int sm = 0; sm < 2; ++sm) {
      with(sm);
      auto g = DemSystem::create(p.c, p.s, Backend::Cuda);
      unset();
      g->import_state(r[from].state);
      g->advance(21);
      c[from][sm] = g->export_state();
    }
  for (int from = 0; from < 2; ++from)
    for (int sm = 0; sm < 2; ++sm) {
      SCOPED_TRACE("state of layout " + std::to_string(from) + " continued in layout " + std::to_string(sm));
      const DemState &a = c[0][0], &b = c[from][sm];
      EXPECT_EQ(a.steps, b.steps);
      EXPECT_TRUE(same_bytes(a.position, b.position));
      EXPECT_TRUE(same_bytes(a.velocity, b.velocity));
      EXPECT_TRUE(same_bytes(a.angular_velocity, b.angular_velocity));
      EXPECT_TRUE(same_bytes(a.history_partner, b.history_partner));
      EXPECT_TRUE(same_bytes(a.history_spring, b.history_spring));
      EXPECT_TRUE(same_bytes(a.neighbour_list, b.neighbour_list));
      EXPECT_TRUE(same_bytes(a.neighbour_count, b.neighbour_count));
    }
}

TEST(GrainsGpu, GraphSwitchRejectsOtherValues) {
  ASSERT_TRUE(cuda_device_available());
  const Pour p = pour(100);
  setenv("CAISSON_DEM_GRAPH", "yes", 1);
  try {
    auto gpu = DemSystem::create(p.c, p.s, Backend::Cuda);
    ADD_FAILURE() << "CAISSON_DEM_GRAPH=yes accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("CAISSON_DEM_GRAPH"), std::string::npos) << e.what();
  }
  unsetenv("CAISSON_DEM_GRAPH");
}
