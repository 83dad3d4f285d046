// The x-slab decomposition and the halo exchange between blocks without MPI: R "ranks" as R threads of one
// process, each with its own block and solver, talking through an in-process communicator (mailboxes per pair).
// Built in every configuration (label unit), so a build without MPI checks the exchange too. The fluid of the
// blocks equals the single block's bit for bit (the CPU's per-cell path, as in test_mpi.cpp).
#include <gtest/gtest.h>
#include <condition_variable>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <thread>
#include "core/error.hpp"
#include "core/scene.hpp"
#include "domain/decomposition.hpp"
#include "domain/setup.hpp"
#include "fluid/fluid_solver.hpp"
#include "scalar_path.hpp"

using namespace caisson;

namespace {

const std::string kScenes = std::string(CAISSON_SOURCE_DIR) + "/data/scenes/";

// The shared state of R threads: one FIFO of messages per (from, to) pair, and a barrier for the collectives.
struct Group {
  explicit Group(int n) : size(n), slots(size_t(n)) {}
  int size;
  std::mutex m;
  std::condition_variable cv;
  std::map<std::pair<int, int>, std::deque<std::string>> mail;
  long long generation = 0;
  int waiting = 0;
  std::vector<std::vector<double>> slots;
  void barrier() {
    std::unique_lock<std::mutex> l(m);
    const long long g = generation;
    if (++waiting == size) {
      waiting = 0;
      ++generation;
      cv.notify_all();
    } else {
      cv.wait(l, [&] { return generation != g; });
    }
  }
};

class ThreadCommunicator final : public Communicator {
 public:
  ThreadCommunicator(Group& g, int rank) : g_(g), rank_(rank) {}
  int rank() const override { return rank_; }
  int size() const override { return g_.size; }
  int local_rank() const override { return rank_; }
  void sum(double* v, size_t n) const override { reduce(v, n, [](double a, double b) { return a + b; }); }
  void max(double* v, size_t n) const override { reduce(v, n, [](double a, double b) { return a > b ? a : b; }); }
  void min(double* v, size_t n) const override { reduce(v, n, [](double a, double b) { return a < b ? a : b; }); }
  bool any(bool v) const override {
    double x = v ? 1 : 0;
    max(&x, 1);
    return x > 0;
  }
  bool any_failed(bool failed, double, int, const std::string&) const override { return any(failed); }
  void broadcast(std::string&, int) const override { throw std::logic_error("not used by these tests"); }
  std::vector<std::string> gather(const std::string&, int) const override {
    throw std::logic_error("not used by these tests");
  }
  void barrier() const override { g_.barrier(); }
  void exchange(const std::vector<Send>& sends, const std::vector<Recv>& recvs) const override {
    {
      std::lock_guard<std::mutex> l(g_.m);
      for (const Send& s : sends)
        g_.mail[{rank_, s.peer}].emplace_back(static_cast<const char*>(s.data), s.bytes);
    }
    g_.cv.notify_all();
    for (const Recv& r : recvs) {
      std::unique_lock<std::mutex> l(g_.m);
      auto& q = g_.mail[{r.peer, rank_}];
      g_.cv.wait(l, [&] { return !q.empty(); });
      if (q.front().size() != r.bytes) throw std::logic_error("exchange: a message of another size than expected");
      std::memcpy(r.data, q.front().data(), r.bytes);
      q.pop_front();
    }
  }
  std::string describe() const override { return "threads"; }
  [[noreturn]] void abort(int code) const override { std::exit(code); }

 private:
  template <class F>
  void reduce(double* v, size_t n, F op) const {
    g_.slots[size_t(rank_)].assign(v, v + n);
    g_.barrier();
    for (size_t k = 0; k < n; ++k) {
      double a = g_.slots[0][k];
      for (int r = 1; r < g_.size; ++r) a = op(a, g_.slots[size_t(r)][k]);
      v[k] = a;
    }
    g_.barrier();
  }
  Group& g_;
  int rank_;
};

// Interior cells of block r differing (bitwise) from the same cells of the single block.
long long differing(const FluidSolver& mine, const FluidSolver& whole) {
  const BlockGeometry& g = mine.geometry();
  const BlockGeometry& G = whole.geometry();
  const std::vector<double> a = mine.populations(), b = whole.populations();
  long long bad = 0;
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x)
        for (int q = 0; q < mine.q(); ++q)
          if (std::memcmp(&a[size_t(q * g.cells() + g.index(x, y, z))],
                          &b[size_t(q * G.cells() + G.index(x + g.ox, y + g.oy, z + g.oz))], sizeof(double))) {
            ++bad;
            break;
          }
  return bad;
}

// The scene on R threads for `steps` steps against the single block: differing cells over all blocks.
long long run_split(const Scene& scene, int R, long long steps, Precision p = Precision::Double) {
  ScalarCpuPath scalar;
  const LatticeScene& L = scene.lattice;
  auto whole = FluidSolver::create(make_fluid_setup(scene), Backend::Cpu, p);
  whole->run(steps);
  Group group(R);
  std::vector<long long> bad(static_cast<size_t>(R), 0);
  std::vector<std::string> errors(static_cast<size_t>(R));
  std::vector<std::thread> ranks;
  for (int r = 0; r < R; ++r)
    ranks.emplace_back([&, r] {
      try {
        ThreadCommunicator comm(group, r);
        auto block = FluidSolver::create(make_fluid_setup(scene, decompose({{L.nx, L.ny, L.nz}}, R, r)), Backend::Cpu, p);
        block->set_communicator(comm);
        block->run(steps);
        bad[size_t(r)] = differing(*block, *whole);
      } catch (const std::exception& e) {
        errors[size_t(r)] = e.what();
      }
    });
  for (auto& t : ranks) t.join();
  long long total = 0;
  for (int r = 0; r < R; ++r) {
    EXPECT_EQ(errors[size_t(r)], "") << "rank " << r;
    total += bad[size_t(r)];
  }
  return total;
}

}  // namespace

TEST(Decomposition, SlabsOwnersAndBadRankCounts) {
  const Decomposition d = decompose({{10, 3, 4}}, 3, 1);
  EXPECT_EQ(d.start, (std::vector<int>{0, 4, 7, 10}));
  EXPECT_EQ(d.block().ox, 4);
  EXPECT_EQ(d.block().nx, 3);
  EXPECT_EQ(d.block().ny, 3);
  EXPECT_EQ(d.owner(-1), 0);
  EXPECT_EQ(d.owner(3), 0);
  EXPECT_EQ(d.owner(4), 1);
  EXPECT_EQ(d.owner(9), 2);
  EXPECT_EQ(d.owner(10), 2);
  EXPECT_THROW(decompose({{3, 8, 8}}, 4, 0), InputError);
  EXPECT_THROW(decompose({{8, 8, 8}}, 2, 2), InputError);
  const Scene s = load_scene(kScenes + "poiseuille.toml");  // 1 x 16 x 1 cells
  try {
    make_fluid_setup(s, decompose({{1, 16, 1}}, 1, 0));
    decompose({{s.lattice.nx, s.lattice.ny, s.lattice.nz}}, 2, 0);
    FAIL() << "2 ranks over 1 cell";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "decomposition: 2 ranks but only 1 cells along x (the split axis): use at most 1 ranks or "
                           "a finer grid");
  }
}

// With one block the lists are the single block's: the same fill and return copies, no messages.
TEST(Decomposition, OneBlockIsTheSingleBlock) {
  const Scene s = load_scene(kScenes + "bucket_fluid.toml");
  const FluidSetup a = make_fluid_setup(s), b = make_box_setup(s.lattice.nx, s.lattice.ny, s.lattice.nz, s.periodic,
                                                               s.fluid.lattice);
  EXPECT_TRUE(a.send_fill.empty() && a.recv_fill.empty() && a.send_return.empty() && a.recv_return.empty());
  EXPECT_EQ(a.fill_ghosts.size(), b.fill_ghosts.size());
  EXPECT_EQ(a.return_ghosts.size(), b.return_ghosts.size());
}

// Periodic x (the wrap between the last and the first block), 2, 3 and 4 blocks (two cells a block at 4).
TEST(Decomposition, ThreadsPeriodicChannelBitForBit) {
  const Scene s = load_scene(kScenes + "poiseuille.toml", {"domain.size_m=[0.008, 0.016, 0.003]"});
  for (int R : {2, 3, 4}) {
    EXPECT_EQ(run_split(s, R, 51), 0) << R << " blocks";
    EXPECT_EQ(run_split(s, R, 40, Precision::Float), 0) << R << " blocks, float";
  }
}

// The bucket geometry (the wall mid-x cut by a face between blocks, patches of z+ split), 2 and 3 blocks.
TEST(Decomposition, ThreadsBucketFluidBitForBit) {
  const Scene s = load_scene(kScenes + "bucket_fluid.toml", {"suction.ramp_s=0.01"});
  for (int R : {2, 3}) EXPECT_EQ(run_split(s, R, 41), 0) << R << " blocks";
}
