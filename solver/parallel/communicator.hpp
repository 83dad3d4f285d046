#pragma once
// The ranks of a distributed run as the solver sees them: a small interface with a serial implementation (one
// rank, always built) and an MPI one (mpi_communicator.cpp, built only with CAISSON_ENABLE_MPI). Everything above
// the domain talks to this interface, so no #ifdef MPI appears outside this folder.
#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace caisson {

class Communicator {
 public:
  virtual ~Communicator() = default;
  virtual int rank() const = 0;
  virtual int size() const = 0;
  bool root() const { return rank() == 0; }
  // The rank among those on this host (one GPU per rank: the device is local_rank % devices).
  virtual int local_rank() const = 0;

  // In-place all-reductions, every rank gets the result. The sum is MPI's (the order over ranks is the
  // library's, fixed for a given rank count and placement).
  virtual void sum(double* v, size_t n) const = 0;
  virtual void max(double* v, size_t n) const = 0;
  virtual void min(double* v, size_t n) const = 0;
  double sum(double v) const { sum(&v, 1); return v; }
  double max(double v) const { max(&v, 1); return v; }
  // Logical or over ranks (an error on one rank stops all of them at the same point).
  virtual bool any(bool v) const = 0;
  // any() after a failure that may be this rank's alone (a Catalyst pipeline that raised): a rank with `failed`
  // waits at most wait_s seconds for the others to join; they may be held in a collective of their own that this
  // rank left (ParaView's compositing), and then every rank is ended with exit_code and `note` (where the outputs
  // are) is printed. The others wait as in any().
  virtual bool any_failed(bool failed, double wait_s, int exit_code, const std::string& note) const = 0;
  // Bytes of root to every rank.
  virtual void broadcast(std::string& bytes, int root) const = 0;
  // Every rank's bytes at root (in rank order); the other ranks get an empty list.
  virtual std::vector<std::string> gather(const std::string& mine, int root) const = 0;
  virtual void barrier() const = 0;

  // Point-to-point exchange with the neighbours: every send goes to its peer, every receive (sized by the
  // caller, who knows what comes) from its peer; a peer may be this rank. Messages between one pair of ranks
  // are matched in list order.
  struct Send { int peer; const void* data; size_t bytes; };
  struct Recv { int peer; void* data; size_t bytes; };
  virtual void exchange(const std::vector<Send>& sends, const std::vector<Recv>& recvs) const = 0;

  virtual std::string describe() const = 0;  // "serial" or "MPI, 4 ranks (Open MPI ...)"
  // Ends every rank with this exit code (an error met by some ranks only would leave the others waiting).
  [[noreturn]] virtual void abort(int code) const = 0;
};

// The one-rank communicator (every collective is the identity).
const Communicator& serial_communicator();

// MPI_COMM_WORLD when this build has MPI (initialising MPI on the first call), else the serial one. A process
// started without mpirun is a world of one rank. finalize_world() ends MPI at exit of main.
const Communicator& world_communicator(int* argc, char*** argv);
void finalize_world();
bool mpi_built();

}  // namespace caisson
