#pragma once
// The fluid solver on one block, for any lattice, storage precision and backend (chosen at run time;
// the kernels are compiled for each combination).
#include <memory>
#include <vector>
#include "backend/backend.hpp"
#include "domain/setup.hpp"
#include "coupling/psm.hpp"
#include "fluid/kernels.hpp"
#include "parallel/communicator.hpp"

namespace caisson {

struct MacroFields {  // host copy, one value per cell of the block including the halo (lattice units)
  BlockGeometry g;
  std::vector<double> rho, ux, uy, uz;
};

// Solids of the coupling on the host (lattice units): spheres, then boxes. Ids follow this order.
struct SolidSet {
  std::vector<Vec3> x, v, w;
  std::vector<double> r;
  std::vector<SolidBox> boxes;
  size_t spheres() const { return r.size(); }
  void add_sphere(const Vec3& c, double radius, const Vec3& vel = {}, const Vec3& omega = {}) {
    x.push_back(c), r.push_back(radius), v.push_back(vel), w.push_back(omega);
  }
};
// Solids straight from arrays on the fluid's backend (device pointers on CUDA, e.g. a DEM on the same backend:
// DemSystem::arrays_on_backend), in the DEM's units with the factors to lattice units; the boxes on the host, in
// lattice units. The spheres' state never passes through the host. Radii are read (and checked) once per array.
struct SolidSource {
  size_t n = 0;  // spheres
  const Vec3* x = nullptr;
  const Vec3* v = nullptr;
  const Vec3* w = nullptr;
  const double* r = nullptr;
  double length = 1, velocity = 1, rate = 1;  // lattice value = factor * DEM value (position and radius, velocity, spin)
  std::vector<SolidBox> boxes;
};
// The mappings so far: how many, how many of them mapped every sphere (the others: an incremental mapping, which maps
// the spheres that moved more than the remap distance), and the spheres all of them mapped.
struct MappingWork {
  long long mappings = 0, full = 0, spheres = 0;
};
// The incremental mapping's state: each sphere's centre where it was last mapped, the boxes of the last mapping of
// every sphere (lo, hi: 6 values a box) and the mappings since then; empty when the next mapping maps every sphere. A
// checkpoint keeps it, so that a restarted run maps the spheres where the run it continues had them.
struct MappingState {
  std::vector<Vec3> centres;
  std::vector<double> boxes;
  long long since_full = 0;
};
// A host copy of the cells' solids (psm.hpp, CellSolids): slot k of cell i at [k n + i], count[i] of them (for tests).
struct MappedCells {
  index_t n = 0;
  std::vector<std::uint8_t> count;
  std::vector<int> id;
  std::vector<float> eps;
};
struct SolidForces {  // of the fluid on each solid during the last step (lattice units), spheres then boxes
  std::vector<Vec3> force, torque;
};

// In-situ output: which fields of the interior cells to export, and the factors from lattice units to SI.
struct FieldExport {
  bool velocity = false, density = false, pressure = false;
  double velocity_scale = 1, density_scale = 1, pressure_scale = 1;  // pressure = (rho - 1) * pressure_scale
};
struct ExportedFields {  // host arrays (pinned on CUDA), owned by the solver, valid until the next export
  size_t cells = 0;                  // interior cells, x fastest (VTK image order)
  const double* velocity = nullptr;  // 3 per cell, interleaved; null when not asked for
  const double* density = nullptr;
  const double* pressure = nullptr;
};

class FluidSolver {
 public:
  virtual ~FluidSolver() = default;
  static std::unique_ptr<FluidSolver> create(const FluidSetup& setup, Backend backend, Precision precision);

  virtual void step() = 0;                       // one fused stream-collide step (+ halo exchange)
  virtual void run(long long steps) { for (long long k = 0; k < steps; ++k) step(); }
  virtual long long time_step() const = 0;       // number of steps done
  virtual void synchronize() = 0;

  virtual void set_body_force(const Vec3& f) = 0;
  virtual void set_boundary(int slot, const BoundarySlot& b) = 0;
  virtual const BoundarySlot& boundary(int slot) const = 0;

  // Coupling (partially saturated cells): map the solids onto the cells for the steps that follow; the
  // next step() runs the coupled collision and sums the force and torque on each solid. An empty set
  // returns to the plain fluid kernel.
  virtual void set_solids(const SolidSet& s) = 0;
  virtual void set_solids(const SolidSource& s) = 0;
  virtual SolidForces solid_forces() const = 0;
  virtual SolidForces solid_forces(size_t first, size_t count) const = 0;  // host copy of those solids only
  // The sums of the last step on the backend: 6 per solid (force x, y, z, torque x, y, z), spheres then boxes.
  virtual const double* solid_force_sums() const = 0;
  virtual MappingStats mapping_stats() const = 0;  // of the current mapping
  virtual MappingWork mapping_work() const = 0;
  virtual MappedCells mapped_cells() const = 0;
  virtual MappingState mapping_state() const = 0;
  // Restores it: the next set_solids first maps every sphere at these centres, then as the run it continues.
  virtual void set_mapping_state(const MappingState& m) = 0;
  virtual bool coupled() const = 0;

  virtual MacroFields macroscopic() const = 0;
  // Only the fields asked for, computed on the backend and copied once into host memory the solver keeps (pinned on
  // CUDA): what a Catalyst pipeline reads without a further copy. Nothing is computed or moved for a field not asked.
  virtual ExportedFields export_fields(const FieldExport& e) const = 0;
  virtual FluidSums sums() const = 0;                  // over all fluid cells
  virtual FluidSums sums(const CellBox& box) const = 0;
  virtual Force3 boundary_force(int slot) const = 0;   // force of the fluid on a boundary slot (lattice)
  // The same less the force of the fluid at rest (rho0 = 1, every link less its 2 w_q), summed without that large
  // part: a small net force (the bucket wall's) keeps its digits, and sums over blocks in another order agree.
  virtual Force3 boundary_force_less_rest(int slot) const = 0;
  virtual WatchStats watch() const = 0;                // worst cells, for the instability watchdog

  // Raw state, for checkpoints and tests: populations (shifted, in the AA layout of the current parity).
  virtual std::vector<double> populations() const = 0;
  virtual void set_populations(const std::vector<double>& f, long long time_step) = 0;
  // Start (step 0) from the equilibrium of the given density and velocity fields (one value per cell).
  virtual void set_equilibrium(const MacroFields& m) = 0;

  virtual const BlockGeometry& geometry() const = 0;
  virtual const FluidSetup& setup() const = 0;
  virtual Backend backend() const = 0;
  virtual Precision precision() const = 0;
  virtual int q() const = 0;
  virtual double bytes_per_cell_step() const = 0;  // minimum bytes one step moves per fluid cell
  virtual size_t device_bytes() const = 0;          // memory held on the backend

  // A block of a distributed grid (setup().send_fill etc. not empty) exchanges its halo with the other ranks
  // after every step through this communicator (the serial one until set).
  void set_communicator(const Communicator& c) { comm_ = &c; }
  const Communicator& communicator() const { return *comm_; }
  // Time spent in the exchange with other ranks (packing, messages, unpacking) since the start, seconds.
  double halo_seconds() const { return halo_seconds_; }
  double halo_copy_seconds() const { return halo_copy_seconds_; }  // of which packing and unpacking

 protected:
  const Communicator* comm_ = &serial_communicator();
  double halo_seconds_ = 0, halo_copy_seconds_ = 0;
};

// Factories for each backend (fluid_cpu.cpp, fluid_cuda.cu).
std::unique_ptr<FluidSolver> make_fluid_solver_cpu(const FluidSetup& setup, Precision precision);
std::unique_ptr<FluidSolver> make_fluid_solver_cuda(const FluidSetup& setup, Precision precision);

}  // namespace caisson
