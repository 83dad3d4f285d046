#pragma once
// The DEM distributed over the ranks of a communicator by x-slabs (CPU backend): each rank OWNS the grains whose
// centre lies in its slab of the grid (domain/decomposition.hpp; the periodic wrap of x included), integrates them
// and keeps their contact history; before every force evaluation it receives GHOST copies (position, velocity,
// angular velocity) of the other ranks' grains within the halo distance of its slab, and a grain that leaves the
// slab migrates to its new owner with its whole state, contact history included.
//
// Every grain keeps the global id it has in the bed (its index in the Spheres given to the constructor): the
// history names partners by global id, and the outputs list grains in global id order. The local arrays hold the
// owned grains in ascending global id, then the ghosts in ascending global id; the contact search walks the same
// global cell grid as one process and the candidates of a cell in ascending global id (the owned and ghost lists
// merged), so every contact is evaluated from the same numbers in the same order as the single-process DemSystem:
// the same forces bit for bit, given the same hydrodynamic forces.
//
// Halo: max(2 r_max, r_max + dx) + 0.1 r_max from the slab's faces. 2 r_max is the contact reach (the ghosts are
// rebuilt every DEM step, so the skin only has to absorb rounding); r_max + dx covers the coupling's mapping (a
// slab's cells within R + 1 cells of a centre can take a fraction: the centre within R + 1/2 cells of the slab).
//
// As a DemSystem it is the whole system: size() is the global count, and every host copy (state, forces, sums,
// contacts, export_state, ...) is gathered from all ranks in global id order and returned on every rank (these are
// collective: every rank calls them). The per-step work (integration, contacts, the coupling's mapping) is
// distributed; what stays replicated is the static part of the bed (every rank reads the bed file and keeps each
// grain's radius and mass: 4 doubles a grain) and the walls. Per-rank checkpoints use export_part / import_part.
#include <memory>
#include <vector>
#include "grains/dem_system.hpp"
#include "parallel/communicator.hpp"

namespace caisson {

class DistributedDem final : public DemSystem {
 public:
  // slab_edges: ranks + 1 x coordinates (DEM units), the x-slab of rank r is [slab_edges[r], slab_edges[r + 1]);
  // the first is the domain's lo.x and the last its hi.x. dx: the coupling's cell size (0: no fluid mapping).
  // Collective (every rank passes the same configuration and the whole bed).
  DistributedDem(const DemConfig& c, const Spheres& s, const Communicator& comm, std::vector<double> slab_edges,
                 double dx);
  ~DistributedDem() override;

  // ---- DemSystem: the whole system (collective where marked in the file comment) ----
  void advance(int steps) override;
  long long step_count() const override;
  void set_hydrodynamic(const std::vector<Vec3>& force, const std::vector<Vec3>& torque) override;  // global
  void set_hydrodynamic_from(const double* sums, double force_scale, double torque_scale) override;  // unsupported
  DemArrays arrays_on_backend() const override;  // this rank's local arrays (owned, then ghosts)
  void set_external(const std::vector<Vec3>& force) override;  // global
  void set_gravity(const Vec3& g) override;
  void set_box(int k, const BoxWall& b) override;
  void set_box_applied_force(int k, double force_z) override;
  void set_planes(const std::vector<PlaneWall>& planes) override;
  Spheres state() const override;
  std::vector<Vec3> forces() const override;
  std::vector<Vec3> displacements() const override;
  std::vector<int> coordination() const override;
  std::vector<double> contact_force_sums() const override;
  std::vector<ContactRecord> contacts() const override;
  DemSums sums() const override;
  const BoxWall& box(int k) const override;
  Vec3 box_force(int k) const override;
  DemWatch watch() const override;
  DemState export_state() const override;        // the whole state, gathered (entry k is grain k)
  void import_state(const DemState& s) override;  // the whole state: each rank takes the grains it owns
  const DemConfig& config() const override;
  size_t size() const override;
  Backend backend() const override { return Backend::Cpu; }
  const std::vector<int>* owned_grain_ids() const override { return &owned_ids(); }

  // ---- Distributed ----
  // This rank's grains only, with their global ids (DemState::id): a per-rank checkpoint. import_part takes a
  // part exported by this rank of a run of the same rank count (the grains it owned then); collective.
  DemState export_part() const;
  void import_part(const DemState& s);

  // The owned and ghost grains (owned first), and their global ids: owned + ghosts, ascending global id. The
  // ghosts are brought up to date first (collective).
  Spheres local_spheres(std::vector<int>& ids) const;
  // The coupling's partial sums of this rank's cells for the grains `ids` (those of local_spheres, in any order):
  // each grain's owner adds the partial sums of every rank that mapped it, in rank order, and holds
  // force_scale * sum (torque_scale * sum) as its hydrodynamic force (torque). Collective.
  void set_hydrodynamic_partials(const std::vector<int>& ids, const std::vector<Vec3>& force,
                                 const std::vector<Vec3>& torque, double force_scale, double torque_scale);

  const std::vector<int>& owned_ids() const;  // ascending
  std::vector<int> ghost_ids() const;          // ascending (after refresh_ghosts)
  void refresh_ghosts() const;                 // collective
  double halo() const;
  int owner_of(const Vec3& x) const;           // the rank whose slab holds this centre
  double slab_distance(double x, int rank) const;  // distance along x to the slab of rank (periodic images)
  int rank() const;

  // Time and traffic of the distribution since the start (this rank): the ghost exchange (choosing, packing, the
  // messages), the migration, the return of the coupling's partial sums to the owners, the gathers of the outputs.
  struct Traffic {
    double ghost_s = 0, migrate_s = 0, partials_s = 0, gather_s = 0;
    double exchange_s = 0;  // of the first three, the time in Communicator::exchange (messages, waiting for peers)
    double ghost_bytes = 0, migrate_bytes = 0, partials_bytes = 0;  // sent
    long long ghost_exchanges = 0, migrated = 0, ghosts_sum = 0;    // ghosts_sum: ghosts received, summed
  };
  const Traffic& traffic() const;

  struct Impl;  // dem_distributed.cpp

 private:
  std::unique_ptr<Impl> m_;
};

std::unique_ptr<DemSystem> make_dem_distributed(const DemConfig& c, const Spheres& s, const Communicator& comm,
                                                std::vector<double> slab_edges, double dx);

}  // namespace caisson
