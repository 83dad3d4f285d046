// The world of a build without MPI: one rank.
#include "parallel/communicator.hpp"

namespace caisson {
const Communicator& world_communicator(int*, char***) { return serial_communicator(); }
void finalize_world() {}
bool mpi_built() { return false; }
}  // namespace caisson
