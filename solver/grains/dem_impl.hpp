#pragma once
// DemSystem for one executor. Included by grains_cpu.cpp (CpuExec) and grains_cuda.cu (CudaExec), each of
// which first defines CellSort<Exec>: sort (cell key, particle id) pairs by key, stably (ids ascending
// within a cell), so that both backends visit contacts in the same order and agree to round-off.
// The CPU's CellSort is a counting sort that also yields the cells' first indices (sort_cells: no CellStart
// kernel), and on the CPU advance() runs its kernels through BalancedLoop<CpuExec> (grains_cpu.cpp): the same
// sorted order and the same per-particle results as the generic path, for any number of threads.
// On CUDA a step is about seven small kernels (KickDrift; CountCells, CUB's scan, ScatterByCell, SortCellIds; the
// contacts), and a 1e4-grain bed's step is short (52.4 us on an H100, session 7), so the gaps between launches
// count. run_steps therefore replays the steps after a call's first as a CUDA graph of two steps (StepGraph,
// grains_cuda.cu) where nothing baked into it changes on the host between steps: no free box (its force is a
// reduction read back every step), no box moving. CAISSON_DEM_GRAPH=0 launches every kernel as before; the graph
// launches the same kernels with the same arguments in the same order, so both give the same results bit for bit
// (test_grains_gpu). With the neighbour list the graph holds the list's sort and build as a conditional node on the
// build request (forces, StepGraph::capture_if): 21.1 against 23.6 us a step at 10^4 grains on an H200 (session 26).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <string>
#include <type_traits>
#include <fmt/format.h>
#include "backend/buffer.hpp"
#include "core/error.hpp"
#include "grains/dem_system.hpp"
#include "grains/kernels.hpp"

namespace caisson {

template <class Exec>
struct CellSort;  // CPU: void sort_cells(const int* keys, int* ids_out, int* cell_start, int n, int cells)
                  // CUDA: sort (CUB's radix sort of (key, id) pairs) and count_sort, each with its temporary storage
                  // passed in and a query of its size (grains_cuda.cu)
template <class Exec>
struct ContactLaunch;  // CUDA only: void run(const ContactForces& k, index_t n, int lanes, int min_blocks) (contact_groups.cuh)
template <class Exec>
struct StepGraph;  // CUDA only: bool matches(slot, key, bytes); void capture(slot, key, bytes, steps); void launch(slot)
struct NoStepGraph {};  // the CPU's stand-in for the member (empty)
template <class Exec>
struct BalancedLoop;  // CPU only: void session(const F& body); void for_each(index_t n, index_t grain, const F& f)

template <class Exec>
class DemSystemT final : public DemSystem {
 public:
  DemSystemT(const DemConfig& c, const Spheres& s) : cfg_(c), n_(static_cast<int>(s.size())), boxes_(c.boxes) {
    check_dem_config(c, s, "dem");
    law_ = make_contact_law(c.collision_time, c.restitution, c.friction, c.poisson);
    std::vector<double> m(n_), im(n_), iI(n_);
    double rmax = 0, rmin = n_ > 0 ? s.radius[0] : 0;
    for (int i = 0; i < n_; ++i) {
      const double r = s.radius[i];
      m[i] = s.density[i] * (4.0 / 3.0) * 3.14159265358979323846 * r * r * r;
      im[i] = 1.0 / m[i];
      iI[i] = 1.0 / (0.4 * m[i] * r * r);  // solid sphere
      rmax = std::max(rmax, r);
      rmin = std::min(rmin, r);
    }
    rmax_ = rmax;
    choose_list(rmin, rmax);
    if constexpr (Exec::backend == Backend::Cuda) {
      contact_lanes_ = contact_lanes_from_env(n_, list_skin_ > 0);
      graph_on_ = dem_graph_from_env();
      graph_if_ = off_on_from_env("CAISSON_DEM_GRAPH_IF", 1) && StepGraph<Exec>::conditional_nodes();
    }
    contact_batch_ = contact_batch_from_env();
    contact_filter_ = contact_filter_from_env();
    if constexpr (Exec::backend == Backend::Cuda) {
      contact_min_blocks_ = contact_min_blocks_from_env(list_skin_ > 0);
      contact_prefetch_ = contact_prefetch_from_env();
      // (the list's functor is launched as ContactPath: launch_contacts)
      slot_major_ = contact_lanes_ == 0 && list_skin_ > 0 && off_on_from_env("CAISSON_DEM_SLOT_MAJOR", 1);
    }
    // With the list, cells of the largest diameter plus the skin, so that the build's 27 cells hold every partner
    // within its reach (BuildNeighbourList).
    build_grid(std::max(c.cell_size, 2 * rmax + list_skin_));
    radius_.upload(s.radius);
    mass_.upload(m);
    inv_mass_.upload(im);
    inv_inertia_.upload(iI);
    x_.upload(s.position);
    v_.upload(s.velocity);
    w_.upload(s.angular_velocity);
    const std::vector<Vec3> zero(n_);
    for (auto* b : {&f_, &t_, &disp_, &f_ext_, &f_hydro_, &t_hydro_}) b->upload(zero);
    coordination_.resize(n_);
    contact_force_.resize(n_);
    max_overlap_.resize(n_);
    box_force_.resize(index_t(n_) * kMaxBoxes);  // the slots past the boxes stay zero: the contacts write the boxes'
    launch(box_force_.size(), ZeroVectors{box_force_.data()});
    const std::vector<int> empty(size_t(n_) * kHistorySlots, kNoPartner);
    hp_[0].upload(empty);
    hp_[1].upload(empty);
    hx_[0].upload(std::vector<Vec3>(empty.size()));
    hx_[1].upload(std::vector<Vec3>(empty.size()));
    keys_.resize(n_), ids_.resize(n_), skeys_.resize(n_), sids_.resize(n_);
    cell_start_.resize(grid_.cells() + 1);
    overflow_.upload(std::vector<int>{0, 0});
    if (list_skin_ > 0) {
      list_.resize(index_t(n_) * list_slots_);
      list_count_.resize(n_);
      x_ref_.resize(n_);
      list_flags_.upload(std::vector<int>{0, 0, 0});
    }
    set_planes(c.planes);
    // Forces at t = 0 (no motion yet, so the springs do not stretch), with the neighbour list's first build.
    if (n_ > 0) launch(n_, CellKeys{x_.data(), grid_, keys_.data(), ids_.data()});
    forces(0.0, true);
    if (any_free_box()) update_box_forces();
    check_overflow();
  }

  void run_steps(int steps) {
    const double dt = cfg_.dt;
    // The closing half kick of one step and the opening half kick of the next use the same force:
    // fused into one kick of dt (leapfrog form of velocity Verlet).
    int s = 0;
    if (steps > 0) {
      step(0.5 * dt, dt);
      s = 1;
    }
    if constexpr (Exec::backend == Backend::Cuda) {
      const int pairs = (steps - s) / 2;
      if (pairs > 0 && graph_usable()) {
        replay_pairs(pairs);
        s += 2 * pairs;
      }
    }
    for (; s < steps; ++s) step(dt, dt);
    if (steps > 0) {
      if (n_ > 0) launch(n_, Kick{arrays(), 0.5 * dt});
      kick_boxes(0.5 * dt);
    }
  }

  void advance(int steps) override {
    if constexpr (Exec::backend == Backend::Cpu) {
      if (n_ >= kCpuParallelMin) {
        // One OpenMP team for all the steps: one thread runs them and hands each kernel out in chunks; a thread
        // that has lost its core (a shared machine) delays nothing it has not started.
        BalancedLoop<Exec>::session([&] { run_steps(steps); });
        if (steps > 0) check_overflow();
        return;
      }
    }
    run_steps(steps);
    if (steps > 0) check_overflow();
  }
  long long step_count() const override { return steps_; }

  void set_hydrodynamic(const std::vector<Vec3>& f, const std::vector<Vec3>& t) override {
    require_size(f.size(), "hydrodynamic force");
    require_size(t.size(), "hydrodynamic torque");
    // The total force of the last evaluation changes with the input: keep F consistent for the next kick.
    adjust_force(f_hydro_, f, f_);
    adjust_force(t_hydro_, t, t_);
    inputs_ = 1;
  }
  void set_hydrodynamic_from(const double* sums, double force_scale, double torque_scale) override {
    if (n_ > 0)
      launch(n_, ReplaceHydro{f_hydro_.data(), t_hydro_.data(), f_.data(), t_.data(), sums, force_scale, torque_scale});
    inputs_ = 1;
  }
  DemArrays arrays_on_backend() const override {
    return DemArrays{size_t(n_), x_.data(), v_.data(), w_.data(), radius_.data()};
  }
  void set_external(const std::vector<Vec3>& f) override {
    require_size(f.size(), "external force");
    adjust_force(f_ext_, f, f_);
    inputs_ = 1;
  }
  void set_gravity(const Vec3& g) override {
    cfg_.gravity = g;
    forces_at_rest();
  }
  void set_box(int k, const BoxWall& b) override {
    if (k < 0 || k >= int(boxes_.size())) throw InputError(fmt::format("dem: no box {}", k));
    boxes_[k] = b;
    forces_at_rest();
  }
  void set_box_applied_force(int k, double force_z) override {
    if (k < 0 || k >= int(boxes_.size())) throw InputError(fmt::format("dem: no box {}", k));
    boxes_[k].applied_force_z = force_z;
  }
  void set_planes(const std::vector<PlaneWall>& planes) override {
    if (planes.size() > size_t(kMaxPlanes))
      throw InputError(fmt::format("dem: {} planes (at most {})", planes.size(), kMaxPlanes));
    cfg_.planes = planes;
  }

  Spheres state() const override {
    Spheres s;
    radius_.download(s.radius);
    x_.download(s.position);
    v_.download(s.velocity);
    w_.download(s.angular_velocity);
    std::vector<double> m;
    mass_.download(m);
    s.density.resize(n_);
    for (int i = 0; i < n_; ++i)
      s.density[i] = m[i] / ((4.0 / 3.0) * 3.14159265358979323846 * std::pow(s.radius[i], 3));
    return s;
  }
  std::vector<Vec3> forces() const override { return f_.download(); }
  std::vector<Vec3> displacements() const override { return disp_.download(); }
  std::vector<int> coordination() const override { return coordination_.download(); }
  std::vector<double> contact_force_sums() const override { return contact_force_.download(); }

  std::vector<ContactRecord> contacts() const override {
    // Re-evaluates the contacts of the current state into scratch arrays (state and history untouched).
    Buffer<ContactRecord, Exec> rec(index_t(n_) * kHistorySlots);
    Buffer<Vec3, Exec> sf(n_), st(n_), sb(index_t(n_) * kMaxBoxes), shx(index_t(n_) * kHistorySlots);
    Buffer<int, Exec> sc(n_), shp(index_t(n_) * kHistorySlots), sov(1);
    Buffer<double, Exec> sfs(n_), smo(n_);
    ParticleArrays p = const_cast<DemSystemT*>(this)->arrays();
    p.f = sf.data(), p.t = st.data(), p.coordination = sc.data(), p.contact_force = sfs.data(),
    p.max_overlap = smo.data();
    if (n_ > 0) {
      ContactForces k = kernel(p, 0.0);
      launch(sb.size(), ZeroVectors{sb.data()});
      k.hist_partner_new = shp.data(), k.hist_xi_new = shx.data(), k.box_force = sb.data(), k.overflow = sov.data();
      k.record = rec.data();
      launch_contacts(k);
    }
    std::vector<ContactRecord> all = rec.download(), out;
    for (auto& c : all)
      if (c.i >= 0 && (c.j < 0 || c.i < c.j)) out.push_back(c);
    return out;
  }

  DemSums sums() const override {
    return reduce<DemSums>(n_, SumParticles{const_cast<DemSystemT*>(this)->arrays()});
  }
  const BoxWall& box(int k) const override { return boxes_.at(k); }
  Vec3 box_force(int k) const override {
    if constexpr (Exec::backend == Backend::Cpu) {
      if (k < 0 || k >= kMaxBoxes) throw InputError(fmt::format("dem: no box {}", k));
      return cpu_box_force(k);
    }
    BoxForces b = reduce<BoxForces>(n_, SumBoxForces{box_force_.data()});
    return b.f[k];
  }
  DemWatch watch() const override {
    WatchParticles k{const_cast<DemSystemT*>(this)->arrays(), cfg_.lo, cfg_.hi, {0, 0, 0}};
    for (int a = 0; a < 3; ++a) k.periodic[a] = cfg_.periodic[a] ? 1 : 0;
    return reduce<DemWatch>(n_, k);
  }

  DemState export_state() const override {
    DemState s;
    s.steps = steps_;
    s.wrapped = wrapped_;
    radius_.download(s.radius);
    x_.download(s.position);
    v_.download(s.velocity);
    w_.download(s.angular_velocity);
    f_.download(s.force);
    t_.download(s.torque);
    disp_.download(s.displacement);
    f_ext_.download(s.external_force);
    f_hydro_.download(s.hydro_force);
    t_hydro_.download(s.hydro_torque);
    coordination_.download(s.coordination);
    contact_force_.download(s.contact_force_sum);
    max_overlap_.download(s.max_overlap);
    box_force_.download(s.box_force);
    hp_[hist_].download(s.history_partner);
    hx_[hist_].download(s.history_spring);
    to_rows(s.history_partner, kHistorySlots);
    to_rows(s.history_spring, kHistorySlots);
    if (list_skin_ > 0) {  // (the slots past a particle's count hold an earlier build's partners: cleared)
      list_.download(s.neighbour_list);
      to_rows(s.neighbour_list, list_slots_);
      list_count_.download(s.neighbour_count);
      x_ref_.download(s.neighbour_reference);
      for (size_t i = 0; i < s.neighbour_count.size(); ++i)
        for (int k = s.neighbour_count[i]; k < list_slots_; ++k) s.neighbour_list[i * list_slots_ + size_t(k)] = -1;
    }
    s.boxes = boxes_;
    for (int k = 0; k < kMaxBoxes; ++k) s.box_force_z[k] = box_fz_[k];
    s.gravity = cfg_.gravity;
    s.planes = cfg_.planes;
    return s;
  }

  void import_state(const DemState& s) override {
    const size_t n = size_t(n_);
    for (size_t k = 0; k < s.id.size(); ++k)
      if (s.id[k] != int(k))
        throw InputError("dem state: a part of a distributed run's grains (one rank's), not a whole system");
    check_dem_state_sizes(s, n, kMaxBoxes, kHistorySlots, "this system");
    const std::vector<double> r = radius_.download();
    for (size_t i = 0; i < n; ++i)
      if (r[i] != s.radius[i])
        throw InputError(fmt::format("dem state: particle {} has radius {:.17g}, this system's has {:.17g} (a state "
                                     "of another bed)", i, s.radius[i], r[i]));
    if (s.boxes.size() != boxes_.size())
      throw InputError(fmt::format("dem state: {} boxes, this system has {}", s.boxes.size(), boxes_.size()));
    for (size_t k = 0; k < boxes_.size(); ++k)
      if (s.boxes[k].free_z != boxes_[k].free_z || (s.boxes[k].free_z && !(s.boxes[k].mass > 0)))
        throw InputError(fmt::format("dem state: box {} is {} along z, in this system {}", k,
                                     s.boxes[k].free_z ? "free" : "fixed", boxes_[k].free_z ? "free" : "fixed"));
    for (int p : s.history_partner)
      if (p < box_partner(kMaxBoxes - 1) || p >= n_)
        throw InputError(fmt::format("dem state: contact history names partner {}, not a particle or wall", p));
    // A neighbour list in the state is taken as it is where this system keeps one (and left where it does not),
    // restrided to this system's slots (`given` of them a particle in the state: states before session 28 have 32).
    const bool list_given = list_skin_ > 0 && !s.neighbour_count.empty();
    std::vector<int> listed;
    if (list_given) {
      const size_t given = n > 0 ? s.neighbour_list.size() / n : 0;
      if (s.neighbour_count.size() != n || s.neighbour_reference.size() != n || given == 0 ||
          s.neighbour_list.size() != n * given)
        throw InputError(fmt::format("dem state: a neighbour list of {} counts, {} positions and {} partners, this "
                                     "system's has {}, {} and a multiple of {}", s.neighbour_count.size(),
                                     s.neighbour_reference.size(), s.neighbour_list.size(), n, n, n));
      listed.assign(n * size_t(list_slots_), -1);
      for (size_t i = 0; i < n; ++i) {
        const int m = s.neighbour_count[i];
        if (m < 0 || size_t(m) > given || m > list_slots_)
          throw InputError(fmt::format("dem state: particle {} has {} listed neighbours (0 to {})", i, m,
                                       std::min(given, size_t(list_slots_))));
        for (int k = 0; k < m; ++k) {
          const int j = s.neighbour_list[i * given + size_t(k)];
          if (j < 0 || j >= n_ || size_t(j) == i)
            throw InputError(fmt::format("dem state: particle {} lists neighbour {}, not another particle", i, j));
          listed[i * size_t(list_slots_) + size_t(k)] = j;
        }
      }
    }
    set_planes(s.planes);
    cfg_.gravity = s.gravity;
    boxes_ = s.boxes;
    for (int k = 0; k < kMaxBoxes; ++k) box_fz_[k] = s.box_force_z[k];
    x_.upload(s.position);
    v_.upload(s.velocity);
    w_.upload(s.angular_velocity);
    f_.upload(s.force);
    t_.upload(s.torque);
    disp_.upload(s.displacement);
    f_ext_.upload(s.external_force);
    f_hydro_.upload(s.hydro_force);
    t_hydro_.upload(s.hydro_torque);
    inputs_ = 1;
    coordination_.upload(s.coordination);
    contact_force_.upload(s.contact_force_sum);
    max_overlap_.upload(s.max_overlap);
    {  // the slots past this system's boxes zero, as the contacts leave them
      std::vector<Vec3> bf = s.box_force;
      for (size_t i = 0; i < n; ++i)
        for (size_t k = boxes_.size(); k < size_t(kMaxBoxes); ++k) bf[i * kMaxBoxes + k] = Vec3{};
      box_force_.upload(bf);
    }
    hist_ = 0;
    hp_[0].upload(from_rows(s.history_partner, kHistorySlots));
    hx_[0].upload(from_rows(s.history_spring, kHistorySlots));
    overflow_.upload(std::vector<int>{0, 0});
    steps_ = s.steps;
    wrapped_ = s.wrapped;
    // The cell order of the current positions, as the last force evaluation left it (contacts() reads it; every
    // step sorts again before its forces), and the neighbour list: the state's (the run continues bit for bit), or,
    // from a state without one, built from these positions (the same contacts as the run that wrote the state, in the
    // order of this build: at round-off from it). A step's check asks for a build by the flag of its parity, which
    // the step before it cleared: both cleared here.
    if (list_given) {
      list_.upload(from_rows(listed, list_slots_));
      list_count_.upload(s.neighbour_count);
      x_ref_.upload(s.neighbour_reference);
      std::vector<int> flags = list_flags_.download();
      flags[0] = flags[1] = 0;
      list_flags_.upload(flags);
    }
    if (n_ > 0) {
      launch(n_, CellKeys{x_.data(), grid_, keys_.data(), ids_.data()});
      sort_by_cell();
      if (!list_given) build_list(kernel(arrays(), 0.0), true);
    }
  }

  long long neighbour_list_builds() const override {
    if (list_skin_ <= 0) return 0;
    return list_flags_.download()[2];
  }
  int list_slots() const override { return list_slots_; }

  const DemConfig& config() const override { return cfg_; }
  size_t size() const override { return size_t(n_); }
  Backend backend() const override { return Exec::backend; }

 private:
  // Small systems on the CPU run serially: an OpenMP fork costs more than their whole step.
  static constexpr index_t kCpuParallelMin = 4096;
  static constexpr int kCudaBlock = 64;
  // One kernel over n indices; on the CPU in chunks of `grain` indices handed out dynamically (BalancedLoop).
  template <class F>
  static void launch(index_t n, const F& f, index_t grain = 512) {
    if constexpr (Exec::backend == Backend::Cpu) {
      if (n < kCpuParallelMin) {
        for (index_t i = 0; i < n; ++i) f(i);
        return;
      }
      BalancedLoop<Exec>::for_each(n, grain, f);
    } else {
      (void)grain;
      // 64 threads a block: a 1e4-grain bed fills 157 blocks, enough for every multiprocessor of an H100 (at 256,
      // 40 blocks left most of them idle); the threads of the contact kernel are long and uneven anyway.
      Exec::for_each(n, f, kCudaBlock);
    }
  }
  template <class R, class F>
  static R reduce(index_t n, const F& f) {
    if constexpr (Exec::backend == Backend::Cpu) {
      if (n < kCpuParallelMin) {
        R total{};
        for (index_t i = 0; i < n; ++i) total += f(i);
        return total;
      }
    }
    return Exec::template reduce<R>(n, f);
  }

  void build_grid(double cell) { grid_ = dem_cell_grid(cfg_, cell); }
  // to_rows: a slot-major array of this system's layout ([s * n + i], slot_major_) as rows ([i * slots + s]), in
  // place; from_rows: rows in this system's layout. Rows stay as they are. transposed: [r * cols + c] as
  // [c * rows + r].
  template <class T>
  static std::vector<T> transposed(const std::vector<T>& a, size_t rows, size_t cols) {
    std::vector<T> t(a.size());
    for (size_t r = 0; r < rows; ++r)
      for (size_t c = 0; c < cols; ++c) t[c * rows + r] = a[r * cols + c];
    return t;
  }
  template <class T>
  void to_rows(std::vector<T>& a, int slots) const {
    if (slot_major_) a = transposed(a, size_t(slots), size_t(n_));
  }
  template <class T>
  std::vector<T> from_rows(const std::vector<T>& a, int slots) const {
    return slot_major_ ? transposed(a, size_t(n_), size_t(slots)) : a;
  }

  // One step: kick (0.5 dt for a call's first, then dt) and drift, the forces at the new positions.
  void step(double kick, double dt) {
    if (n_ > 0) {
      const KickDrift kd = kick_drift(kick, dt, hist_);
      if constexpr (Exec::backend == Backend::Cuda)
        if (recording_) put_key_bytes(recording_->kick_drift[recording_step_], kd);
      launch(n_, kd);
    }
    step_host_begin(kick, dt);
    forces(dt);
    if (any_free_box()) update_box_forces();
    ++steps_;
  }
  // What a step does on the host before its forces; with ++steps_ all that a replayed step does on the host (the
  // history index that forces() flips comes back after a pair; update_box_forces never runs where graphs replay).
  void step_host_begin(double kick, double dt) {
    wrapped_ = 1;  // KickDrift put every position into the periodic range
    move_boxes(kick, dt);
  }
  // With the list, its check for the step whose history index at the start is `parity`.
  KickDrift kick_drift(double kick, double dt, int parity) {
    KickDrift kd{arrays(), kick, dt, grid_, keys_.data(), ids_.data()};
    if (list_skin_ > 0) {
      kd.x_ref = x_ref_.data();
      kd.list_flags = list_flags_.data();
      kd.half_skin2 = 0.25 * list_skin_ * list_skin_;
      kd.parity = parity;
    }
    return kd;
  }

  // ---- CUDA graphs of the steps (CAISSON_DEM_GRAPH) ----
  // A replayed graph launches the kernels with the arguments they had at capture, so everything baked into it is in
  // the key below, compared byte for byte before each call's replays: the kernels' argument structs of both steps
  // (every buffer pointer, the grid, the walls, gravity, the contact law, dt, the history buffers of each step, ...),
  // CUB's temporary storage and its size, the count buffer, the sizes and launch shapes (the neighbour list's kernels
  // take the contact kernel's arguments, buffers allocated once, the skin, and the history index at the step's start,
  // which the slot fixes: the key covers them too). Whatever changes between
  // calls (set_gravity, set_planes, set_box, import_state, a reallocated buffer or a regrown scratch) shows up in
  // it and the pair is captured again; nothing needs a hook. The key is recorded while capturing (what the steps
  // actually launched) and compared with the one built for the next replay.
  struct GraphKey {
    unsigned char kick_drift[2][sizeof(KickDrift)];
    unsigned char contacts[2][sizeof(ContactForces)];
    const void* sort_temp[2];
    size_t sort_temp_bytes[2];
    const void* cell_count;
    const void* sorted_keys;
    int n, block, lanes, count_sort, key_bits, cells;
  };
  static_assert(std::has_unique_object_representations_v<GraphKey>, "no padding: the key is compared with memcmp");
  template <class T>
  static void put_key_bytes(unsigned char* dst, const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    std::memcpy(dst, &v, sizeof(T));
    if constexpr (std::is_same_v<T, ContactForces>) {
      // Its padding (between the int `wrapped` and the pointer after it) holds whatever was there: zeroed, so that
      // equal arguments give equal bytes. (KickDrift has none: pointers, doubles, the grid and two ints. Padding
      // elsewhere would cost captures, not correctness: test_grains_gpu counts them.)
      const size_t a = offsetof(ContactForces, wrapped) + sizeof(int), b = offsetof(ContactForces, partner_id);
      if (b > a) std::memset(dst + a, 0, b - a);
    }
  }
  bool graph_usable() const {
    if (!graph_on_ || n_ == 0 || any_free_box()) return false;
    for (auto& b : boxes_)
      if (b.velocity_z != 0) return false;
    return true;
  }
  // The key of the next pair of steps (kick dt each; the history index hist_ at the first, 1 - hist_ at the second).
  // Grows what the steps would grow (the count buffer, the scratch), so that nothing allocates while capturing.
  GraphKey graph_key(double dt) {
    GraphKey k;
    std::memset(&k, 0, sizeof k);
    ensure_cell_count();
    const size_t need = sort_temp_bytes();
    void* temp = sort_temp(need);
    for (int h = 0; h < 2; ++h) {
      put_key_bytes(k.kick_drift[h], kick_drift(dt, dt, h == 0 ? hist_ : 1 - hist_));
      put_key_bytes(k.contacts[h], kernel(arrays(), dt, h == 0 ? hist_ : 1 - hist_));
      k.sort_temp[h] = temp;
      k.sort_temp_bytes[h] = need;
    }
    k.cell_count = count_sort_ ? cell_count_.data() : nullptr;
    k.sorted_keys = skeys_.data();
    k.n = n_, k.block = kCudaBlock, k.lanes = contact_lanes_;
    k.count_sort = count_sort_ ? 1 : 0, k.key_bits = key_bits(), k.cells = int(grid_.cells());
    return k;
  }
  // `pairs` pairs of steps (kick dt) as replays of one graph; the pair is captured first when its key differs from
  // the graph's (the capture runs the steps' host part; the launches run their kernels).
  void replay_pairs(int pairs) {
    const double dt = cfg_.dt;
    const int slot = hist_;
    const GraphKey key = graph_key(dt);
    if (!graph_.matches(slot, &key, sizeof key)) {
      GraphKey seen = key;  // the scalars as built; the argument bytes as the steps record them
      graph_.capture(slot, &seen, sizeof seen, [&] {
        recording_ = &seen;
        try {
          for (int h = 0; h < 2; ++h) {
            recording_step_ = h;
            step(dt, dt);
          }
        } catch (...) {
          recording_ = nullptr;
          throw;
        }
        recording_ = nullptr;
      });
      graph_.launch(slot);
      --pairs;
    }
    for (int p = 0; p < pairs; ++p) {
      for (int h = 0; h < 2; ++h) {
        step_host_begin(dt, dt);
        ++steps_;
      }
      graph_.launch(slot);
    }
  }

  ParticleArrays arrays() {
    return ParticleArrays{x_.data(), v_.data(), w_.data(), f_.data(), t_.data(), disp_.data(), radius_.data(),
                          mass_.data(), inv_mass_.data(), inv_inertia_.data(), f_ext_.data(), f_hydro_.data(),
                          t_hydro_.data(), coordination_.data(), contact_force_.data(), max_overlap_.data()};
  }

  WallSet wall_set() const {
    WallSet w;
    w.nplanes = int(cfg_.planes.size());
    for (int k = 0; k < w.nplanes; ++k) w.plane[k] = cfg_.planes[k];
    w.nboxes = int(boxes_.size());
    for (int k = 0; k < w.nboxes; ++k) w.box[k] = BoxGeom{boxes_[k].lo, boxes_[k].hi, Vec3{0, 0, boxes_[k].velocity_z}};
    return w;
  }

  ContactForces kernel(const ParticleArrays& p, double dt) const { return kernel(p, dt, hist_); }
  // The same with the history index cur current.
  ContactForces kernel(const ParticleArrays& p, double dt, int cur) const {
    auto* self = const_cast<DemSystemT*>(this);
    ContactForces k{p, self->sids_.data(), self->cell_start_.data(), self->hp_[cur].data(), self->hx_[cur].data(),
                    self->hp_[1 - cur].data(), self->hx_[1 - cur].data(), self->box_force_.data(),
                    self->overflow_.data(), nullptr, grid_, wall_set(), law_, cfg_.gravity, cfg_.fluid_density, dt};
    k.max_radius = rmax_;
    k.wrapped = wrapped_;
    k.batch = contact_batch_;
    k.inputs = inputs_;
    k.prefetch = contact_prefetch_;
    if (slot_major_) k.slot_n = n_;
    if (list_skin_ > 0) k.list = self->list_.data(), k.list_count = self->list_count_.data(), k.list_slots = list_slots_;
    return k;
  }

  // Sort by cell and find the cells' first particles. With the neighbour list only the list's build reads them: a
  // step whose check asked for no build (and no build forced: always) skips the sort, on the CPU by the request
  // itself, on the GPU in the counting sort's kernels, launched as Strided's threads (the request is on the device;
  // CUB's scan of the zero counts then leaves cell_start zero, read by nothing until the next build's sort), so the
  // same list, contacts and results bit for bit. CUB's radix sort (CAISSON_DEM_SORT=radix) always sorts.
  void sort_by_cell(bool always = true) {
    const int* request = list_skin_ > 0 && !always ? list_flags_.data() + hist_ : nullptr;
    if constexpr (Exec::backend == Backend::Cpu) {
      if (request && !*request) return;
      CellSort<Exec>::sort_cells(keys_.data(), sids_.data(), cell_start_.data(), n_, grid_.cells());
    } else {
      const size_t need = sort_temp_bytes();
      void* temp = sort_temp(need);
      if (recording_) {
        recording_->sort_temp[recording_step_] = temp;
        recording_->sort_temp_bytes[recording_step_] = need;
      }
      if (count_sort_) {
        ensure_cell_count();
        CellSort<Exec>::count_sort(keys_.data(), cell_count_.data(), skeys_.data(), sids_.data(), cell_start_.data(),
                                   n_, int(grid_.cells()), kCudaBlock, temp, need, request);
        return;
      }
      CellSort<Exec>::sort(keys_.data(), ids_.data(), skeys_.data(), sids_.data(), n_, key_bits(), temp, need);
      launch(grid_.cells() + 1, CellStart{skeys_.data(), n_, cell_start_.data()});
    }
  }
  // CUDA: the bytes of CUB's temporary storage for the sort, and the storage: the backend's device scratch (grown on
  // demand and kept; never null: a null pointer CUB takes for a size query).
  size_t sort_temp_bytes() {
    if (count_sort_)
      return CellSort<Exec>::count_sort_temp_bytes(cell_count_.data(), cell_start_.data(), int(grid_.cells()));
    return CellSort<Exec>::sort_temp_bytes(keys_.data(), ids_.data(), skeys_.data(), sids_.data(), n_, key_bits());
  }
  static void* sort_temp(size_t need) { return Exec::scratch(need > 0 ? need : 1); }
  // CUDA, counting sort: cells + 1 counts, zero between sorts (each sort takes them back to zero).
  void ensure_cell_count() {
    if (count_sort_ && cell_count_.size() != grid_.cells() + 1) {
      cell_count_.resize(grid_.cells() + 1);
      launch(cell_count_.size(), ZeroFill<int>{cell_count_.data()});
    }
  }
  // rebuild_list: the neighbour list built whatever the check said (the first evaluation, an input change).
  void forces(double dt, bool rebuild_list = false) {
    if (n_ == 0) return;
    ContactForces k = kernel(arrays(), dt);
    bool sorted = false;
    if constexpr (Exec::backend == Backend::Cuda)
      if (recording_ && graph_if_ && list_skin_ > 0 && !rebuild_list) {
        // In a step graph, the list's sort and build are the body of an IF node on the build request
        // (StepGraph::capture_if): a step without a build runs one small kernel where it ran the sort's kernels, CUB's
        // scan and the build, each returning at once. The same kernels where it builds; the same results.
        graph_.capture_if(list_flags_.data() + hist_, [&] {
          sort_by_cell(true);
          build_list(k, false, true);
        });
        sorted = true;
      }
    if (!sorted) {
      sort_by_cell(rebuild_list);
      build_list(k, rebuild_list);
    }
    sorted_positions(k);
    if constexpr (Exec::backend == Backend::Cuda)
      if (recording_) put_key_bytes(recording_->contacts[recording_step_], k);
    launch_contacts(k);
    hist_ = 1 - hist_;
  }
  // The contact kernel, the bulk of a step. CPU: chunks of 64 particles (its cost varies with the neighbours).
  // CUDA: contact_lanes_ lanes per particle (contact_groups.cuh), or 0: one thread per particle (the functor).
  // With the neighbour list (k.list) the functor's way through the list, ContactPath<BATCH, false, true>.
  void launch_contacts(const ContactForces& k) const {
    if constexpr (Exec::backend == Backend::Cuda) {
      if (contact_lanes_ > 0 || contact_min_blocks_ > 0 || k.list) {
        ContactLaunch<Exec>::run(k, n_, contact_lanes_, contact_min_blocks_);
        return;
      }
    } else if (k.list) {
      if (k.batch) launch(n_, ContactPath<true, false, true>{k}, 64);
      else launch(n_, ContactPath<false, false, true>{k}, 64);
      return;
    }
    launch(n_, k, 64);
  }
  // CAISSON_DEM_WARP: 0: one thread per particle (the functor); 1 or 32: a warp per particle; 16 or 8: that many
  // lanes (contact_groups.cuh). Unset: 16 lanes below 2e5 particles, the functor from there on, as measured on an H100
  // (session 7, `caisson bench dem`, counting sort: 16 lanes 52.4 us a step at 1e4 against the functor's 153.5 us,
  // 343 against 359 us at 1e5; the functor 2905 us at 1e6 against 3262 us with 16 lanes). Both give the same contacts,
  // history slots and sums (test_grains_gpu with each).
  // With the neighbour list, unset: 16 lanes below 5e4 particles, the functor (its history and list slot-major,
  // slot_major_) from there on (session 27, `caisson bench dem` with CAISSON_DEM_LIST=0.1, H100: 1e4 / 1e5 / 1e6 grains
  // 21.2 / 118.2 / 1095 us a step with 16, 8 and 8 lanes, 33.0-35.2 / 106.8-107.2 / 947.4-948.3 us with the functor;
  // session 25 had chosen 8 lanes over the functor in rows from 5e4, 126.5 against 147.6 us at 1e5).
  static int contact_lanes_from_env(int n, bool list) {
    const char* e = std::getenv("CAISSON_DEM_WARP");
    if ((!e || !*e) && list) return n < 50000 ? 16 : 0;
    if (!e || !*e) return n < 200000 ? 16 : 0;
    const std::string v(e);
    if (v == "0") return 0;
    if (v == "1" || v == "32") return 32;
    if (v == "16") return 16;
    if (v == "8") return 8;
    throw InputError(fmt::format("CAISSON_DEM_WARP={}: expected 0 (one thread per particle), 1 or 32 (a warp per "
                                 "particle), 16 or 8 (lanes per particle)", v));
  }
  // CAISSON_DEM_MIN_BLOCKS: 8 (unset without the neighbour list): the functor in a kernel whose registers are capped
  // for 8 blocks of 64 threads a multiprocessor (166 registers uncapped: 12 warps a multiprocessor, too few to hide the
  // neighbour loads' latency); 10 or 12: capped for that many; 0 (unset with the list): the functor's kernel as
  // for_each launches it, uncapped. Read once. H200, `caisson bench dem --size 1000000` (session 9): uncapped 2763 us
  // a step, capped for 8 / 10 / 12 blocks 2493 / 2566 / 2924 us; with the list (skin 0.1, session 24) uncapped 1198
  // us (164 registers, no spill), capped for 8 blocks 1250 us (128 registers, 140 bytes spilled); capped at 144 by
  // __maxnreg__ (7 blocks, 24 bytes spilled; session 25, not kept) 1114 against 1081 us uncapped.
  // CAISSON_DEM_PREFETCH (CUDA, the neighbour list's contact kernels: ContactForces::prefetch): 0 none (unset), 1 into
  // the L1, 2 into the L2. Read once, at construction. H100, `caisson bench dem` with CAISSON_DEM_LIST=0.1 (session 27):
  // the slot-major functor at 10^6 grains 947.4 / 948.3 us a step without, 987.4 / 986.2 with 1, 986.6 / 986.6 with 2
  // (in rows 1174 / 1179 without, 1316 / 1317 with 1); 8 lanes 1094.8 / 1096.1 without, 1040.5 / 1041.2 with 1, but at
  // 10^4 grains with 16 lanes 21.2 / 21.3 without, 23.2 / 23.1 with 1.
  static int contact_prefetch_from_env() {
    const char* e = std::getenv("CAISSON_DEM_PREFETCH");
    if (!e || !*e) return 0;
    const std::string v(e);
    if (v == "0" || v == "1" || v == "2") return v[0] - '0';
    throw InputError(fmt::format("CAISSON_DEM_PREFETCH={}: expected 0 (none), 1 (into the L1) or 2 (into the L2)", v));
  }
  static int contact_min_blocks_from_env(bool list) {
    const char* e = std::getenv("CAISSON_DEM_MIN_BLOCKS");
    if (!e || !*e) return list ? 0 : 8;
    const std::string v(e);
    if (v == "0" || v == "8" || v == "10" || v == "12") return std::atoi(e);
    throw InputError(fmt::format("CAISSON_DEM_MIN_BLOCKS={}: expected 0, 8, 10 or 12", v));
  }
  // The float copy of the positions in cell order for the functor's first test of its candidates
  // (ContactForces::sorted_xr), where contact_filter_ asks for it and the kernel allows it.
  void sorted_positions(ContactForces& k) {
    if (!contact_filter_ || !k.filter_allowed() || k.list) return;
    if constexpr (Exec::backend == Backend::Cuda)
      if (contact_lanes_ > 0) return;  // the group kernel visits its candidates its own way
    if (xs_.size() != index_t(n_)) xs_.resize(n_);
    launch(n_, SortedPositions{sids_.data(), x_.data(), radius_.data(), grid_.lo, xs_.data()});
    k.sorted_xr = xs_.data();
    for (int a = 0; a < 3; ++a) k.period_f[a] = grid_.periodic[a] ? float(grid_.period[a]) : 0.0f;
  }
  // A switch NAME of 0 or 1 (not set: the value `unset`), read once at construction.
  static int off_on_from_env(const char* name, int unset = 0) {
    const char* e = std::getenv(name);
    if (!e || !*e) return unset;
    const std::string v(e);
    if (v == "0" || v == "1") return v == "1";
    throw InputError(fmt::format("{}={}: expected 0 or 1", name, v));
  }
  // CAISSON_DEM_FILTER=1: the candidates tested in float first (sorted_positions); unset, on on the CPU and off on the
  // GPU, as measured: the CPU's DEM of C3's 4.4-cell bed (9989 grains, `caisson bench coupled --backend cpu`, 2-core
  // machine, session 22) 3.49-3.93 against 4.27-4.34 ms a step in alternated runs (`bench dem`'s loose gas within its
  // spread either way); the H100's 1e6 grains 13% slower with it (session 14). CAISSON_DEM_BATCH=1: the functor
  // lists a particle's touching candidates before it evaluates them (ContactForces::batch). The same results bit for
  // bit either way.
  static int contact_filter_from_env() {
    return off_on_from_env("CAISSON_DEM_FILTER", Exec::backend == Backend::Cpu ? 1 : 0);
  }
  static int contact_batch_from_env() { return off_on_from_env("CAISSON_DEM_BATCH"); }
  // CAISSON_DEM_GRAPH: 1 (or unset): run_steps replays pairs of steps as a CUDA graph where it can (replay_pairs);
  // 0: every kernel launched one by one, as before graphs (the same results bit for bit: the same kernels, the same
  // arguments, the same order). Read once, at construction.
  static bool dem_graph_from_env() {
    const char* e = std::getenv("CAISSON_DEM_GRAPH");
    if (!e || !*e) return true;
    const std::string v(e);
    if (v == "1") return true;
    if (v == "0") return false;
    throw InputError(fmt::format("CAISSON_DEM_GRAPH={}: expected 1 (replay the DEM steps as a CUDA graph, the "
                                 "default) or 0 (launch every kernel)", v));
  }
  // Forces again at the current positions without stretching the springs (after an input change).
  void forces_at_rest() {
    if (n_ == 0) return;
    launch(n_, CellKeys{x_.data(), grid_, keys_.data(), ids_.data()});
    forces(0.0, true);
  }
  // The neighbour list's build after the sort, for the contact kernel k (kernels.hpp: BuildNeighbourList), where
  // this step's check asked for one, or always. The CPU reads the request itself; the GPU's is on the device, so the
  // build is launched every step as Strided's threads, which return at once without it.
  // requested: the build known to be asked for (the body of capture_if's node), launched for every particle.
  void build_list(const ContactForces& k, bool always, bool requested = false) {
    if (list_skin_ <= 0) return;
    BuildNeighbourList b{k, list_skin_, list_.data(), list_count_.data(), x_ref_.data(), list_flags_.data(),
                         overflow_.data() + 1, hist_, always ? 1 : 0};
    b.k.max_radius = rmax_ + list_skin_;
    const int* request = always || requested ? nullptr : list_flags_.data() + hist_;
    if constexpr (Exec::backend == Backend::Cpu) {
      if (!request || *request) launch(n_, b, 64);
    } else {
      for_each_requested<Exec>(n_, b, kCudaBlock, request);
    }
  }
  // CAISSON_DEM_LIST: the neighbour list's skin as a fraction of the largest diameter, a number in (0, 1] (0.1:
  // partners within 1.1 diameters listed); 0: no list (the contact kernel walks the 27 neighbour cells of each
  // particle every step); unset: 0.1 where the list's slots a particle (neighbour_list_slots: 40 for equal spheres,
  // 56 for C3's bed) are at most kListSlotsUnset (size ratios up to about 2.3) and every periodic axis holds 3 of the
  // list's cells (the largest diameter plus the skin wide), else no list. The slots allow for
  // overlaps up to kListOverlap of the smallest diameter: a grain with more partners within the skin stops the run
  // (InstabilityError), where the cell walk has no such limit. The list is part of the state (a restart continues bit
  // for bit). With 0.1 the 10^6-grain bed's step takes 930 instead of 2341-2366 us on an H100 (`caisson bench dem`,
  // session 27: the functor's history and list slot-major, slot_major_; session 24 on an H200, 1198 instead of 2539);
  // C3's DEM on the 2-core CPU 2.81 instead of 3.82 ms a step (session 25). Both CUDA contact kernels take it
  // (CAISSON_DEM_WARP: the group kernel's lanes share a particle's listed partners, session 25). The list became the
  // default in session 28. Read once, at construction.
  static constexpr double kListSkinUnset = 0.1;
  static constexpr int kListSlotsUnset = 128;
  void choose_list(double rmin, double rmax) {
    const char* e = std::getenv("CAISSON_DEM_LIST");
    double f = kListSkinUnset;
    const bool unset = !e || !*e;
    if (!unset) {
      const std::string v(e);
      char* end = nullptr;
      f = std::strtod(e, &end);  // a number, digits first (no sign, space, nan or inf), and nothing after
      const bool number = (std::isdigit(static_cast<unsigned char>(e[0])) || e[0] == '.') && *end == '\0';
      if (!number || !(f >= 0 && f <= 1))
        throw InputError(fmt::format("CAISSON_DEM_LIST={}: expected 0 (no neighbour list) or the list's skin as a "
                                     "fraction of the largest diameter, above 0 and at most 1 (e.g. 0.1)", v));
    }
    list_skin_ = 0, list_slots_ = 0;
    if (n_ == 0 || f == 0) return;
    const double skin = f * 2 * rmax;
    const int slots = neighbour_list_slots(rmin, rmax, skin);
    if (unset && slots > kListSlotsUnset) return;  // a wide size distribution: the cell walk
    // a periodic axis of fewer than 3 of the list's wider cells (which dem_cell_grid refuses): the cell walk
    if (unset && dem_short_periodic_axis(cfg_, std::max(cfg_.cell_size, 2 * rmax + skin)) >= 0) return;
    list_skin_ = skin, list_slots_ = slots;
  }
  void adjust_force(Buffer<Vec3, Exec>& input, const std::vector<Vec3>& value, Buffer<Vec3, Exec>& total) {
    std::vector<Vec3> old = input.download(), tot = total.download();
    for (int i = 0; i < n_; ++i) tot[i] = tot[i] + (value[i] - old[i]);
    input.upload(value);
    total.upload(tot);
  }
  int key_bits() const {
    int b = 1;
    while ((1LL << b) < grid_.cells()) ++b;
    return b;
  }
  void require_size(size_t n, const char* what) const {
    if (n != size_t(n_)) throw InputError(fmt::format("dem: {} for {} particles, expected {}", what, n, n_));
  }

  bool any_free_box() const {
    for (auto& b : boxes_)
      if (b.free_z) return true;
    return false;
  }
  void update_box_forces() {
    if constexpr (Exec::backend == Backend::Cpu) {
      for (size_t k = 0; k < boxes_.size(); ++k) box_fz_[k] = cpu_box_force(int(k)).z;
      return;
    }
    BoxForces b = reduce<BoxForces>(n_, SumBoxForces{box_force_.data()});
    for (size_t k = 0; k < boxes_.size(); ++k) box_fz_[k] = b.f[k].z;
  }
  // CPU: the force on box k summed serially in particle order (the sum SumBoxForces gives on one thread), so a
  // free box moves the same for any number of threads; during advance() the team's driver thread sums it alone.
  Vec3 cpu_box_force(int k) const {
    const Vec3* bf = box_force_.data();
    Vec3 f{};
    for (index_t i = 0; i < n_; ++i) f += bf[i * kMaxBoxes + k];
    return f;
  }
  void kick_boxes(double kick) {
    for (size_t k = 0; k < boxes_.size(); ++k)
      if (boxes_[k].free_z) boxes_[k].velocity_z += kick * (box_fz_[k] + boxes_[k].applied_force_z) / boxes_[k].mass;
  }
  void move_boxes(double kick, double dt) {
    kick_boxes(kick);
    for (auto& b : boxes_) b.lo.z += dt * b.velocity_z, b.hi.z += dt * b.velocity_z;
  }
  void check_overflow() {
    std::vector<int> o = overflow_.download();
    if (o[0])
      throw InstabilityError(fmt::format(
          "dem step {}: a particle has more than {} contacts (history slots); overlaps are far too large", steps_,
          kHistorySlots));
    if (o[1])
      throw InstabilityError(fmt::format(
          "dem step {}: a particle has more than {} partners within the neighbour list's skin ({:.4g} of the largest "
          "diameter, CAISSON_DEM_LIST): its slots allow for overlaps up to {} of the smallest diameter, so overlaps "
          "are far too large (CAISSON_DEM_LIST=0: the cell walk, with no such limit)", steps_, list_slots_,
          list_skin_ / (2 * rmax_), kListOverlap));
  }

  DemConfig cfg_;
  int n_;
  ContactLaw law_;
  GridGeom grid_;
  std::vector<BoxWall> boxes_;
  double box_fz_[kMaxBoxes] = {0, 0, 0, 0};
  Buffer<double, Exec> radius_, mass_, inv_mass_, inv_inertia_, contact_force_, max_overlap_;
  Buffer<Vec3, Exec> x_, v_, w_, f_, t_, disp_, f_ext_, f_hydro_, t_hydro_, box_force_;
  Buffer<int, Exec> coordination_, keys_, ids_, skeys_, sids_, cell_start_;
  Buffer<int, Exec> overflow_;  // [0]: more contacts than history slots; [1]: more partners than list slots
  Buffer<int, Exec> hp_[2];   // history: partner ids, [i * kHistorySlots + slot]; current is hist_
  Buffer<Vec3, Exec> hx_[2];  // history: tangential springs
  int hist_ = 0;
  long long steps_ = 0;
  double rmax_ = 0;   // largest radius
  int wrapped_ = 0;   // 1 once a step has wrapped the positions into the periodic range
  int contact_filter_ = 0;      // sorted_positions (contact_filter_from_env)
  Buffer<PosRadius, Exec> xs_;  // sorted_positions' copy
  int contact_batch_ = 0;       // the functor's ContactForces::batch (contact_batch_from_env)
  // ContactForces::inputs: 0 until an external or hydrodynamic input is set (they are zero until then), then 1.
  int inputs_ = 0;
  // The neighbour list (choose_list; kernels.hpp: list_check, BuildNeighbourList): list_slots_ a particle; the skin (0: no
  // list), the partners and their count, the positions at the build, the rebuild requests by parity and the builds.
  double list_skin_ = 0;
  int list_slots_ = 0;
  Buffer<int, Exec> list_, list_count_, list_flags_;
  Buffer<Vec3, Exec> x_ref_;
  int contact_min_blocks_ = 0;  // CUDA, the functor: its registers capped (contact_min_blocks_from_env; 0: not)
  int contact_prefetch_ = 0;    // CUDA: ContactForces::prefetch (contact_prefetch_from_env)
  // CUDA, the neighbour list's functor (contact_lanes_ 0): the history and the list slot-major (ContactForces::slot_n;
  // the state's are rows: to_rows, from_rows). CAISSON_DEM_SLOT_MAJOR=0: rows, as the group kernels, the cell walk's
  // functor and the CPU keep them. H100, `caisson bench dem` with CAISSON_DEM_LIST=0.1 CAISSON_DEM_WARP=0 (session 27):
  // 10^6 grains 947.4 / 948.3 us a step against 1173.9 / 1179.4 in rows, 10^5 107.2 / 106.8 against 143.7 / 144.5. The
  // cell walk's functor (no list) slot-major was slower, 2559 / 2567 against 2359 / 2357 us (more spilled registers).
  bool slot_major_ = false;
  int contact_lanes_ = 0;  // CUDA: lanes per particle of the contact kernel (0: one thread per particle)
  // CUDA: the sort by cell as a counting sort (kernels.hpp; the default: at 1e4 particles 153.5 us a step against
  // 177.3 with CUB's radix sort and CellStart, H100, session 7) or CUB's (CAISSON_DEM_SORT=radix); cell_count_: its
  // counts.
  bool count_sort_ = [] {
    const char* e = std::getenv("CAISSON_DEM_SORT");
    return !(e && std::string(e) == "radix");
  }();
  Buffer<int, Exec> cell_count_;
  // CUDA: the steps as a graph (CAISSON_DEM_GRAPH, replay_pairs); while a pair is captured, recording_ receives the
  // argument bytes of its step recording_step_.
  bool graph_on_ = false;
  // CAISSON_DEM_GRAPH_IF (1, or unset: on where the driver takes it, StepGraph::conditional_nodes): the list's sort
  // and build in a step graph as an IF node (forces); 0: as Strided's threads that return at once without a request.
  bool graph_if_ = false;
  GraphKey* recording_ = nullptr;
  int recording_step_ = 0;
  std::conditional_t<Exec::backend == Backend::Cuda, StepGraph<Exec>, NoStepGraph> graph_;
};

}  // namespace caisson
