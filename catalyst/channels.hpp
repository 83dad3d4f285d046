#pragma once
// Catalyst channels: each one translates one part of the simulation into a VTK data object, building
// only the fields a pipeline asked for. A new channel is one class (one file) and one line in
// channel_registry() (adaptor.cpp); the others stay untouched.
#include <functional>
#include <memory>
#include <string>
#include <vector>

class vtkDataObject;

namespace caisson {
class Simulation;
}

namespace caisson::catalyst {

struct FieldSpec {
  std::string name;
  int association;  // vtkDataObject::POINT, CELL or FIELD (what IsFieldNeeded is asked with)
};

class Channel {
 public:
  virtual ~Channel() = default;
  virtual std::string name() const = 0;
  virtual std::vector<FieldSpec> fields() const = 0;
  // Refresh the data object with the simulation's current state: the mesh and the named fields only
  // (fields not named are removed, so nothing stale reaches a pipeline). The object stays owned here.
  virtual vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& fields) = 0;
  // Whole extent for structured data (vtkCPInputDataDescription::SetWholeExtent); nullptr otherwise.
  virtual const int* whole_extent() const { return nullptr; }
};

using ChannelFactory = std::function<std::unique_ptr<Channel>(const Simulation&)>;
// Every channel the adaptor offers, in a fixed order.
const std::vector<ChannelFactory>& channel_registry();

// Under mpirun every rank hands Catalyst its own piece of each channel, and nothing is in two pieces. The grains
// of this rank's piece, as global ids (ascending): with the DEM distributed by slab (the CPU backend) the grains it
// owns (centre in its slab); with every grain on every rank (the CUDA backend, or CAISSON_MPI_REPLICATED_GRAINS)
// all of them on rank 0 and none elsewhere; in one process all of them. n: the DEM's global grain count.
std::vector<int> grain_piece(const Simulation& sim, size_t n);

// The channels (one file each).
std::unique_ptr<Channel> make_fluid_channel(const Simulation& sim);   // fluid_channel.cpp
std::unique_ptr<Channel> make_bucket_channel(const Simulation& sim);  // bucket_channel.cpp
std::unique_ptr<Channel> make_particles_channel(const Simulation& sim);  // particles_channel.cpp
std::unique_ptr<Channel> make_contacts_channel(const Simulation& sim);   // contacts_channel.cpp

}  // namespace caisson::catalyst
