// MPI_COMM_WORLD behind the Communicator interface (built only with CAISSON_ENABLE_MPI).
#include <mpi.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>
#include <stdexcept>
#include <string>
#include <vector>
#include "parallel/communicator.hpp"

namespace caisson {

namespace {

void check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + what + " failed");
}

class MpiCommunicator final : public Communicator {
 public:
  MpiCommunicator() {
    check(MPI_Comm_rank(MPI_COMM_WORLD, &rank_), "MPI_Comm_rank");
    check(MPI_Comm_size(MPI_COMM_WORLD, &size_), "MPI_Comm_size");
    MPI_Comm local;
    check(MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &local),
          "MPI_Comm_split_type");
    check(MPI_Comm_rank(local, &local_rank_), "MPI_Comm_rank (host)");
    MPI_Comm_free(&local);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  int local_rank() const override { return local_rank_; }
  void sum(double* v, size_t n) const override { reduce(v, n, MPI_SUM); }
  void max(double* v, size_t n) const override { reduce(v, n, MPI_MAX); }
  void min(double* v, size_t n) const override { reduce(v, n, MPI_MIN); }
  bool any(bool v) const override {
    int x = v ? 1 : 0;
    check(MPI_Allreduce(MPI_IN_PLACE, &x, 1, MPI_INT, MPI_LOR, MPI_COMM_WORLD), "MPI_Allreduce");
    return x != 0;
  }
  bool any_failed(bool failed, double wait_s, int exit_code, const std::string& note) const override {
    int x = failed ? 1 : 0;
    MPI_Request req;
    check(MPI_Iallreduce(MPI_IN_PLACE, &x, 1, MPI_INT, MPI_LOR, MPI_COMM_WORLD, &req), "MPI_Iallreduce");
    if (!failed) {
      check(MPI_Wait(&req, MPI_STATUS_IGNORE), "MPI_Wait");
      return x != 0;
    }
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(wait_s);
    for (int done = 0;;) {
      check(MPI_Test(&req, &done, MPI_STATUS_IGNORE), "MPI_Test");
      if (done) return true;
      if (std::chrono::steady_clock::now() > end) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    std::fprintf(stderr,
                 "caisson: rank %d: after this rank's failure the other ranks did not reach the agreement within %g s "
                 "(held in a collective this rank left); ending every rank%s%s\n",
                 rank_, wait_s, note.empty() ? "" : "; ", note.c_str());
    std::fflush(stderr);
    abort(exit_code);
  }
  void broadcast(std::string& bytes, int root) const override {
    long long n = (long long)bytes.size();
    check(MPI_Bcast(&n, 1, MPI_LONG_LONG, root, MPI_COMM_WORLD), "MPI_Bcast");
    bytes.resize(size_t(n));
    if (n > 0) check(MPI_Bcast(bytes.data(), int(n), MPI_CHAR, root, MPI_COMM_WORLD), "MPI_Bcast");
  }
  std::vector<std::string> gather(const std::string& mine, int root) const override {
    int n = int(mine.size());
    std::vector<int> sizes(static_cast<size_t>(size_)), displ(static_cast<size_t>(size_));
    check(MPI_Gather(&n, 1, MPI_INT, sizes.data(), 1, MPI_INT, root, MPI_COMM_WORLD), "MPI_Gather");
    std::string all;
    if (rank_ == root) {
      int at = 0;
      for (int r = 0; r < size_; ++r) displ[size_t(r)] = at, at += sizes[size_t(r)];
      all.resize(size_t(at));
    }
    check(MPI_Gatherv(mine.data(), n, MPI_CHAR, all.data(), sizes.data(), displ.data(), MPI_CHAR, root,
                      MPI_COMM_WORLD), "MPI_Gatherv");
    std::vector<std::string> out;
    if (rank_ == root)
      for (int r = 0; r < size_; ++r) out.push_back(all.substr(size_t(displ[size_t(r)]), size_t(sizes[size_t(r)])));
    return out;
  }
  void barrier() const override { check(MPI_Barrier(MPI_COMM_WORLD), "MPI_Barrier"); }
  void exchange(const std::vector<Send>& sends, const std::vector<Recv>& recvs) const override {
    constexpr int kTag = 9;  // the halo; messages of one pair match in order (MPI does not overtake)
    std::vector<MPI_Request> req;
    req.reserve(sends.size() + recvs.size());
    for (const Recv& r : recvs) {
      req.emplace_back();
      check(MPI_Irecv(r.data, int(r.bytes), MPI_BYTE, r.peer, kTag, MPI_COMM_WORLD, &req.back()), "MPI_Irecv");
    }
    for (const Send& s : sends) {
      req.emplace_back();
      check(MPI_Isend(s.data, int(s.bytes), MPI_BYTE, s.peer, kTag, MPI_COMM_WORLD, &req.back()), "MPI_Isend");
    }
    check(MPI_Waitall(int(req.size()), req.data(), MPI_STATUSES_IGNORE), "MPI_Waitall");
  }
  std::string describe() const override {
    char v[MPI_MAX_LIBRARY_VERSION_STRING];
    int len = 0;
    MPI_Get_library_version(v, &len);
    std::string lib(v, size_t(len));
    lib = lib.substr(0, lib.find(','));
    return "MPI, " + std::to_string(size_) + " rank" + (size_ == 1 ? "" : "s") + " (" + lib + ")";
  }
  [[noreturn]] void abort(int code) const override {
    MPI_Abort(MPI_COMM_WORLD, code);
    std::exit(code);
  }

 private:
  void reduce(double* v, size_t n, MPI_Op op) const {
    if (n) check(MPI_Allreduce(MPI_IN_PLACE, v, int(n), MPI_DOUBLE, op, MPI_COMM_WORLD), "MPI_Allreduce");
  }
  int rank_ = 0, size_ = 1, local_rank_ = 0;
};

// Launched by mpirun (Open MPI, or another launcher with PMI): a plain start stays serial and never pays
// MPI's start-up.
bool launched_by_mpirun() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

}  // namespace

const Communicator& world_communicator(int* argc, char*** argv) {
  if (!launched_by_mpirun()) return serial_communicator();
  static const MpiCommunicator* world = [&] {
    int inited = 0;
    MPI_Initialized(&inited);
    if (!inited) check(MPI_Init(argc, argv), "MPI_Init");
    return new MpiCommunicator();
  }();
  return *world;
}

void finalize_world() {
  int inited = 0, done = 0;
  MPI_Initialized(&inited);
  MPI_Finalized(&done);
  if (inited && !done) MPI_Finalize();
}

bool mpi_built() { return true; }

}  // namespace caisson
