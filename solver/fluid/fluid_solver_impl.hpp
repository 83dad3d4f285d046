#pragma once
// Implementation of FluidSolver for one (lattice, storage type, executor). Included by the backend
// translation units only (fluid_cpu.cpp with CpuExec, fluid_cuda.cu with CudaExec).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <type_traits>
#include "backend/bandwidth.hpp"
#include "backend/buffer.hpp"
#include "core/error.hpp"
#include "fluid/fluid_solver.hpp"
#if !defined(__CUDACC__)
#include "fluid/cpu_rows.hpp"  // the CPU's row-vectorised fluid step (not seen by nvcc)
#include "coupling/map_cpu.hpp"  // the CPU's sphere mapping by layers, without atomics
#endif

namespace caisson {

template <class L, class T, class Exec>
class FluidSolverT final : public FluidSolver {
  using R = typename Arith<T>::type;

 public:
  explicit FluidSolverT(const FluidSetup& s)
      : setup_(s), g_(s.geometry), n_(s.geometry.cells()), pitch_(population_pitch(n_)) {
    f_.resize(pitch_ * L::Q);
    flags_.upload(s.flags);
    fill_.upload(s.fill_ghosts);
    give_back_.upload(s.return_ghosts);
    // Computed in the kernel's arithmetic, exactly as the LES branch does, so that LES with C_S = 0
    // reproduces plain TRT bit for bit.
    params_.tau = R(s.tau);
    params_.lambda_plus = R(-1) / params_.tau;
    params_.trt = s.collision == CollisionKind::TRT;
    params_.magic = R(s.magic);
    params_.lambda_minus =
        params_.trt ? R(-1) / (R(0.5) + params_.magic / (params_.tau - R(0.5))) : params_.lambda_plus;
    params_.smag_c2 = R(s.smagorinsky_constant * s.smagorinsky_constant);
    set_body_force(s.body_force);
    bt_ = s.boundaries;
#if !defined(__CUDACC__)
    if constexpr (Exec::backend == Backend::Cpu) {
      cpu_rows_ = cpu_rows_enabled();
      if (cpu_rows_) {
        row_fill_ = row_copies<L>(s.fill_ghosts, g_, false);
        row_give_back_ = row_copies<L>(s.return_ghosts, g_, true);
      }
    }
#endif
    for (const PeerHalo& p : s.send_fill) send_fill_.push_back(make_peer(p));
    for (const PeerHalo& p : s.recv_fill) recv_fill_.push_back(make_peer(p));
    for (const PeerHalo& p : s.send_return) send_return_.push_back(make_peer(p));
    for (const PeerHalo& p : s.recv_return) recv_return_.push_back(make_peer(p));
    Exec::for_each(n_, InitEquilibrium<L, T>{f_.data(), pitch_, s.initial_density, s.initial_velocity.x,
                                             s.initial_velocity.y, s.initial_velocity.z});
    Exec::synchronize();
  }

  void step() override {
    const int odd = int(t_ & 1);
    params_.step = std::uint32_t(t_);
    if (coupled()) {
      size_force_slices();
      Exec::zero(solid_force_.data(), solid_force_.size());
      if (setup_.les) launch_psm<true>(odd);
      else launch_psm<false>(odd);
      if constexpr (Exec::backend == Backend::Cpu) {  // the threads' slices, added in thread order
        double* f = solid_force_.data();
        const index_t m = solids_.force_slice, slices = solid_force_.size() / m;
        for (index_t t = 1; t < slices; ++t)
          for (index_t k = 0; k < m; ++k) f[k] += f[t * m + k];
      }
#if !defined(__CUDACC__)
    } else if (cpu_rows_) {  // the CPU's row path: the step and its halo copies
      if (setup_.les) launch_rows<true>(odd);
      else launch_rows<false>(odd);
      exchange_with_ranks(odd);
      ++t_;
      return;
#endif
    } else if (setup_.les) launch<true>(odd);
    else launch<false>(odd);
    // Ghosts feed the next odd step; what an odd step wrote into ghosts goes back to their images.
    if (!odd && !setup_.fill_ghosts.empty())
      Exec::for_each(fill_.size(), HaloExchange<L, T>{f_.data(), pitch_, fill_.data()});
    if (odd && !setup_.return_ghosts.empty())
      Exec::for_each(give_back_.size(), HaloExchange<L, T>{f_.data(), pitch_, give_back_.data()});
    exchange_with_ranks(odd);
    ++t_;
  }
  long long time_step() const override { return t_; }
  void synchronize() override { Exec::synchronize(); }

  void set_body_force(const Vec3& f) override {
    params_.fx = R(f.x); params_.fy = R(f.y); params_.fz = R(f.z);
    has_force_ = f.x != 0 || f.y != 0 || f.z != 0;
  }
  void set_boundary(int slot, const BoundarySlot& b) override { bt_.slot[slot] = b; }
  const BoundarySlot& boundary(int slot) const override { return bt_.slot[slot]; }

  void set_solids(const SolidSet& set) override {
    const index_t ns = index_t(set.spheres());
    if (set.x.size() != size_t(ns) || set.v.size() != size_t(ns) || set.w.size() != size_t(ns))
      throw std::invalid_argument("set_solids: position, velocity, angular velocity and radius differ in length");
    if (ns + index_t(set.boxes.size()) == 0) {
      nsolids_ = 0;
      return;
    }
    if (ns > 0) {
      prepare_spheres(set.r);
      sx_.upload(set.x); sv_.upload(set.v); sw_.upload(set.w);
      // A block of a split grid maps only the spheres whose cube reaches its slab (the cube's first cell as the
      // mapping finds it, wrapped along a periodic split axis); the others have no cell here.
      const Decomposition& dd = setup_.decomposition;
      if (dd.split()) {
        const int side = mapping_side();
        std::vector<int> only;
        const int a = dd.axis, N = dd.global[size_t(a)], lo = dd.start[size_t(dd.rank)], hi = dd.start[size_t(dd.rank) + 1];
        for (index_t k = 0; k < ns; ++k) {
          const int first = int(std::ceil(set.x[k][a] - set.r[k] - 1.5)), last = first + side - 1;
          bool reaches = false;
          for (int shift : {-N, 0, N})
            if ((shift == 0 || setup_.periodic[size_t(a)]) && first + shift < hi && last + shift >= lo) reaches = true;
          if (reaches) only.push_back(int(k));
        }
        map_only_.upload(only);
        map_only_count_ = index_t(only.size());
      }
    }
    source_r_ = nullptr;  // the radii now come from the host set
    map_solids(ns, set.boxes);
  }
  void set_solids(const SolidSource& src) override {
    if (setup_.decomposition.split())  // which spheres reach this block is decided on the host (SolidSet)
      throw std::logic_error("set_solids: a block of a split grid takes its solids from the host (SolidSet)");
    const index_t ns = index_t(src.n);
    if (ns + index_t(src.boxes.size()) == 0) {
      nsolids_ = 0;
      return;
    }
    if (ns > 0) {
      if (src.r != source_r_ || ns != source_n_ || src.length != source_length_) {  // radii: once per array
        std::vector<double> r(static_cast<size_t>(ns));
        Exec::to_host(r.data(), src.r, ns);
        for (double& v : r) v = src.length * v;
        prepare_spheres(r);
        sx_.resize(ns); sv_.resize(ns); sw_.resize(ns);
        source_r_ = src.r, source_n_ = ns, source_length_ = src.length;
      }
      Exec::for_each(ns, ScaleSolids{src.x, src.v, src.w, sx_.data(), sv_.data(), sw_.data(), src.length,
                                     src.velocity, src.rate});
    }
    map_solids(ns, src.boxes);
  }
  SolidForces solid_forces() const override { return solid_forces(0, size_t(nsolids_)); }
  SolidForces solid_forces(size_t first, size_t count) const override {
    SolidForces out;
    if (first + count > size_t(nsolids_))
      throw std::invalid_argument("solid_forces: solids " + std::to_string(first) + ".." +
                                  std::to_string(first + count) + " of " + std::to_string(nsolids_));
    // The first slice only (on the CPU the sum of its threads' slices).
    std::vector<double> h(6 * count);
    if (count > 0) Exec::to_host(h.data(), solid_force_.data() + 6 * first, index_t(6 * count));
    out.force.resize(count);
    out.torque.resize(count);
    for (size_t k = 0; k < count; ++k) {
      out.force[k] = {h[6 * k], h[6 * k + 1], h[6 * k + 2]};
      out.torque[k] = {h[6 * k + 3], h[6 * k + 4], h[6 * k + 5]};
    }
    return out;
  }
  const double* solid_force_sums() const override { return solid_force_.data(); }
  MappingWork mapping_work() const override {
    MappingWork w{mappings_, full_mappings_, spheres_mapped_full_};
    if (spheres_mapped_.size() == 1) {
      unsigned long long m = 0;
      Exec::to_host(&m, spheres_mapped_.data(), 1);
      w.spheres += (long long)m;
    }
    return w;
  }
  MappingState mapping_state() const override {
    MappingState m;
    if (setup_.remap_distance > 0 && !remap_full_ && at_.size() > 0) {
      at_.download(m.centres);
      for (const SolidBox& b : mapped_boxes_)
        m.boxes.insert(m.boxes.end(), {b.lo[0], b.lo[1], b.lo[2], b.hi[0], b.hi[1], b.hi[2]});
      m.since_full = since_full_;
    }
    return m;
  }
  void set_mapping_state(const MappingState& m) override { restore_ = m; }
  MappedCells mapped_cells() const override {
    MappedCells m;
    m.n = n_;
    cell_count_.download(m.count);
    m.count.resize(size_t(n_));
    cell_id_.download(m.id);
    cell_eps_.download(m.eps);
    return m;
  }
  MappingStats mapping_stats() const override {
    if (!coupled()) return MappingStats{};
    return Exec::template reduce<MappingStats>(n_, MappingStatsOf{cells()});
  }
  bool coupled() const override { return nsolids_ > 0; }

  MacroFields macroscopic() const override {
    Buffer<double, Exec> rho(n_), ux(n_), uy(n_), uz(n_);
    Exec::for_each(n_, Macroscopic<L, T>{view(), rho.data(), ux.data(), uy.data(), uz.data()});
    MacroFields m;
    m.g = g_;
    rho.download(m.rho); ux.download(m.ux); uy.download(m.uy); uz.download(m.uz);
    return m;
  }
  ExportedFields export_fields(const FieldExport& e) const override {
    const index_t m = g_.interior_cells();
    ExportedFields out;
    out.cells = size_t(m);
    if (!e.velocity && !e.density && !e.pressure) return out;
    if (e.velocity) ex_vel_.resize(3 * m);
    if (e.density) ex_rho_.resize(m);
    if (e.pressure) ex_p_.resize(m);
    double* vel = e.velocity ? ex_vel_.data() : nullptr;
    double* rho = e.density ? ex_rho_.data() : nullptr;
    double* p = e.pressure ? ex_p_.data() : nullptr;
    Exec::for_each(m, ExportFields<L, T>{view(), vel, rho, p, e.velocity_scale, e.density_scale, e.pressure_scale});
    if constexpr (Exec::backend == Backend::Cpu) {  // the backend's memory is the host's: no copy
      out.velocity = vel, out.density = rho, out.pressure = p;
    } else {
      auto copy = [&](const Buffer<double, Exec>& d, PinnedBuffer<double, Exec>& h, bool on) -> const double* {
        if (!on) return nullptr;
        h.resize(d.size());
        Exec::to_host(h.data(), d.data(), d.size());
        return h.data();
      };
      out.velocity = copy(ex_vel_, pin_vel_, e.velocity);
      out.density = copy(ex_rho_, pin_rho_, e.density);
      out.pressure = copy(ex_p_, pin_p_, e.pressure);
    }
    return out;
  }
  FluidSums sums() const override { return sums(CellBox{0, 0, 0, g_.nx, g_.ny, g_.nz}); }
  FluidSums sums(const CellBox& box) const override {
    return Exec::template reduce<FluidSums>(box.count(), SumRegion<L, T>{view(), box});
  }
  Force3 boundary_force(int slot) const override {
    return Exec::template reduce<Force3>(n_, BoundaryForce<L, T>{view(), slot, false});
  }
  Force3 boundary_force_less_rest(int slot) const override {
    return Exec::template reduce<Force3>(n_, BoundaryForce<L, T>{view(), slot, true});
  }

  WatchStats watch() const override {
    return Exec::template reduce<WatchStats>(n_, WatchCheck<L, T>{view()});
  }

  // Q x n values, population q of cell i at [q * n + i] (the padding between the populations' arrays left out).
  std::vector<double> populations() const override {
    std::vector<T> h;
    f_.download(h);
    std::vector<double> out(size_t(n_) * L::Q);
    for (int q = 0; q < L::Q; ++q)
      std::copy(h.begin() + q * pitch_, h.begin() + q * pitch_ + n_, out.begin() + q * n_);
    return out;
  }
  void set_populations(const std::vector<double>& f, long long t) override {
    if (f.size() != size_t(n_) * L::Q)
      throw std::invalid_argument("set_populations: " + std::to_string(f.size()) + " values for " +
                                  std::to_string(size_t(n_) * L::Q));
    std::vector<T> h(size_t(pitch_) * L::Q, T(0.0));
    for (int q = 0; q < L::Q; ++q)
      for (index_t i = 0; i < n_; ++i) h[q * pitch_ + i] = T(f[q * n_ + i]);
    f_.upload(h);
    t_ = t;
  }

  void set_equilibrium(const MacroFields& m) override {
    std::vector<T> h(size_t(pitch_) * L::Q, T(0.0));
    for (index_t i = 0; i < n_; ++i) {
      const double r = m.rho[i], ux = m.ux[i], uy = m.uy[i], uz = m.uz[i];
      const double usq = ux * ux + uy * uy + uz * uz;
      for (int q = 0; q < L::Q; ++q) {
        const double cu = L::cx(q) * ux + L::cy(q) * uy + L::cz(q) * uz;
        h[q * pitch_ + i] = T(L::w(q) * (r - 1.0 + r * (3 * cu + 4.5 * cu * cu - 1.5 * usq)));
      }
    }
    f_.upload(h);
    t_ = 0;
  }

  const BlockGeometry& geometry() const override { return g_; }
  const FluidSetup& setup() const override { return setup_; }
  Backend backend() const override { return Exec::backend; }
  Precision precision() const override {
    return sizeof(T) == 8 ? Precision::Double : sizeof(T) == 4 ? Precision::Float : Precision::Half;
  }
  int q() const override { return L::Q; }
  double bytes_per_cell_step() const override { return 2.0 * L::Q * sizeof(T) + 1.0; }
  size_t device_bytes() const override {
    return sizeof(T) * f_.size() + flags_.size() + sizeof(HaloCopy) * (fill_.size() + give_back_.size()) +
           cell_count_.size() + sizeof(int) * cell_id_.size() + sizeof(float) * cell_eps_.size() + tile_.size() +
           sizeof(double) * (ex_vel_.size() + ex_rho_.size() + ex_p_.size());
  }

 private:
  static index_t population_pitch(index_t n) {
    if (Exec::backend == Backend::Cpu) return n;
    const char* e = std::getenv("CAISSON_FLUID_PITCH");
    if (e && std::string(e) == "0") return n;
    // an odd multiple of 64 values: the arrays on 128-byte lines, but not all at the same offset of a large power of
    // two (a 254^3 cube, 2^24 cells with the halo, ran at 0.79 of copy bandwidth with the arrays 64 MB apart)
    index_t p = (n + 63) / 64 * 64;
    if ((p / 64) % 2 == 0) p += 64;
    return p;
  }
  // The halo messages with one other rank: where each value of the message lives in the population array (the
  // links' populations, q-major: both ranks list the same links with the same masks, so they agree on the order),
  // the message itself on the backend and on the host (the CPU's host copy is the backend's: no copy).
  struct Peer {
    int peer = 0;
    Buffer<index_t, Exec> at;
    Buffer<T, Exec> values;
    std::vector<T> host;
  };
  Peer make_peer(const PeerHalo& p) const {
    Peer r;
    r.peer = p.peer;
    std::vector<index_t> at;
    for (int q = 0; q < L::Q; ++q)
      for (const HaloLink& l : p.links)
        if ((l.mask >> q) & 1u) at.push_back(index_t(q) * pitch_ + l.cell);
    r.at.upload(at);
    r.values.resize(index_t(at.size()));
    if (Exec::backend != Backend::Cpu) r.host.resize(at.size());
    return r;
  }
  static T* host_of(Peer& p) { return Exec::backend == Backend::Cpu ? p.values.data() : p.host.data(); }
  // After an even step the ghosts imaging other ranks' cells are filled; after an odd step what the step wrote
  // into them goes back (the periodic HaloCopy lists' two roles, across ranks).
  void exchange_with_ranks(int odd) {
    std::vector<Peer>& out = odd ? send_return_ : send_fill_;
    std::vector<Peer>& in = odd ? recv_return_ : recv_fill_;
    if (out.empty() && in.empty()) return;
    const auto t0 = std::chrono::steady_clock::now();
    std::vector<Communicator::Send> sends;
    std::vector<Communicator::Recv> recvs;
    for (Peer& p : out) {
      Exec::for_each(p.at.size(), PackHalo<T>{f_.data(), p.at.data(), p.values.data()});
      if constexpr (Exec::backend != Backend::Cpu) p.values.download(p.host);
      sends.push_back({p.peer, host_of(p), sizeof(T) * size_t(p.values.size())});
    }
    for (Peer& p : in) recvs.push_back({p.peer, host_of(p), sizeof(T) * size_t(p.values.size())});
    Exec::synchronize();
    const auto t1 = std::chrono::steady_clock::now();
    comm_->exchange(sends, recvs);
    const auto t2 = std::chrono::steady_clock::now();
    for (Peer& p : in) {
      if constexpr (Exec::backend != Backend::Cpu) p.values.upload(p.host);
      Exec::for_each(p.at.size(), UnpackHalo<T>{f_.data(), p.at.data(), p.values.data()});
    }
    Exec::synchronize();
    const auto t3 = std::chrono::steady_clock::now();
    halo_seconds_ += std::chrono::duration<double>(t3 - t0).count();
    halo_copy_seconds_ += std::chrono::duration<double>((t1 - t0) + (t3 - t2)).count();
  }

  FluidView<L, T> view() const {
    return FluidView<L, T>{f_.data(), flags_.data(), g_, pitch_, int(t_ & 1), bt_, params_.fx, params_.fy, params_.fz};
  }
  CellSolids cells() const {
    return CellSolids{const_cast<std::uint8_t*>(cell_count_.data()), const_cast<int*>(cell_id_.data()),
                      const_cast<float*>(cell_eps_.data()), n_,
                      psm_split_ ? const_cast<std::uint8_t*>(tile_.data()) : nullptr};  // marked only for the split
  }
  // Radii (lattice units) of the spheres of the next mappings: checked, their linear-approximation offsets and the
  // largest (the mapping cube) kept.
  void prepare_spheres(const std::vector<double>& r) {
    if (r != mapped_r_) mapped_r_ = r, remap_full_ = true;  // other radii: every sphere mapped anew
    std::vector<double> offset(r.size());
    double rmax = 0;
    for (size_t k = 0; k < r.size(); ++k) {
      if (!(r[k] > 0.75)) throw std::invalid_argument("set_solids: sphere radius below 0.75 cells");
      offset[k] = linear_fraction_offset(r[k]);
      rmax = std::max(rmax, r[k]);
    }
    sr_.upload(r);
    soff_.upload(offset);
    rmax_ = rmax;
  }
  // Edge of every sphere's mapping cube: every cell within R + 1 of a centre (the largest R).
  int mapping_side() const { return int(std::floor(2 * rmax_ + 2)) + 1; }
  // Maps ns spheres (sx_, sv_, sw_, sr_, soff_ hold them) and the boxes onto the cells for the next steps; after
  // set_mapping_state, every sphere at the state's centres first (and its boxes), then the spheres as the run it
  // continues would (incrementally, or all of them again).
  void map_solids(index_t ns, const std::vector<SolidBox>& boxes) {
    if (!restore_.centres.empty() || !restore_.boxes.empty()) {
      const MappingState m = std::move(restore_);
      restore_ = MappingState{};
      if (setup_.remap_distance > 0 && !setup_.decomposition.split() && m.centres.size() == size_t(ns) &&
          m.boxes.size() == 6 * boxes.size()) {
        std::vector<SolidBox> then = boxes;
        for (size_t b = 0; b < then.size(); ++b)
          for (int a = 0; a < 3; ++a)
            then[b].lo[a] = m.boxes[6 * b + size_t(a)], then[b].hi[a] = m.boxes[6 * b + 3 + size_t(a)];
        Buffer<Vec3, Exec> now;
        now.upload(m.centres);
        std::swap(now, sx_);  // the mapping's centres: the state's
        remap_full_ = true;
        map_solids_now(ns, then);
        std::swap(now, sx_);
        since_full_ = int(m.since_full);
        --mappings_, --full_mappings_, spheres_mapped_full_ -= ns;  // the run continued maps no more than it would
      }
    }
    map_solids_now(ns, boxes);
  }
  void map_solids_now(index_t ns, const std::vector<SolidBox>& boxes) {
    const index_t nb = index_t(boxes.size());
    if (nb > kMaxSolidBoxes) throw std::invalid_argument("set_solids: more boxes than kMaxSolidBoxes");
    nsolids_ = ns + nb;
    if (cell_id_.size() != n_ * kCellSolidSlots) {
      cell_count_.resize((n_ + 3) / 4 * 4);  // whole 32-bit words (atomic_increment of a byte)
      cell_id_.resize(n_ * kCellSolidSlots);
      cell_eps_.resize(n_ * kCellSolidSlots);
      tile_.resize(tile_count(n_));
    }
    solids_ = SolidArrays{};
    solids_.nspheres = int(ns);
    solids_.nboxes = int(nb);
    const Decomposition& d = setup_.decomposition;  // solids are in global lattice coordinates
    const bool alone = d.global[0] == 0;            // a setup made by hand: the block is the grid
    solids_.nx = alone ? g_.nx : d.global[0];
    solids_.ny = alone ? g_.ny : d.global[1];
    solids_.nz = alone ? g_.nz : d.global[2];
    for (int a = 0; a < 3; ++a) solids_.periodic[a] = setup_.periodic[a];
    solids_.x = sx_.data(); solids_.v = sv_.data(); solids_.w = sw_.data(); solids_.r = sr_.data();
    if constexpr (std::is_same_v<R, float>) {  // the spheres' kinematics in float for the collision (SolidKin)
      if (ns > 0 && psm_kin_) {
        kin_.resize(ns);  // (a no-op at the same size)
        Exec::for_each(ns, PackSolidKin{sx_.data(), sv_.data(), sw_.data(), kin_.data()});
        solids_.kin = kin_.data();
      }
    }
    solids_.offset = soff_.data();
    for (index_t b = 0; b < nb; ++b) solids_.box[b] = boxes[b];
    size_force_slices();
    Exec::zero(solid_force_.data(), solid_force_.size());
    const CellSolids cs = cells();
    const bool some = d.split();  // a block of a split grid: only the spheres that reach it (map_only_)
    index_t mapped = some ? map_only_count_ : ns;
    const int* only = some ? map_only_.data() : nullptr;
    // The incremental mapping (psm.hpp, MovedFilter): with a remap distance, the same spheres and boxes as the last
    // mapping, one block; every kFullRemapEvery mappings all of them again (the tiles' marks and any overflow renewed).
    const bool incremental = setup_.remap_distance > 0 && !some && !remap_full_ && ns == at_.size() &&
                             same_boxes(boxes) && since_full_ + 1 < kFullRemapEvery;
    MovedFilter moved{};
    // The incremental mapping's spheres listed on the backend (ListMoved; the GPU's way with CAISSON_MAP_LIST), and
    // the threads of its launches (MapSpheresT::listed)
    const bool listed = incremental && map_list_;
    constexpr unsigned kListThreads = 1u << 18;
    const int side = mapping_side();
    if (listed && double(ns) * side * side * side >= 4294967296.0)
      throw CapabilityError("coupling: " + std::to_string(ns) + " spheres of radius " + std::to_string(rmax_) +
                            " cells are more than the listed mapping addresses");
    auto list_in = [&](auto& m) {
      m.listed = listed_.data();
      m.listed_count = listed_count_.data();
      m.stride = kListThreads;
    };
    if (incremental) {
      moved = MovedFilter{at_.data(), setup_.remap_distance * setup_.remap_distance};
      // On the CPU the moved spheres listed first on the host (the launches then go over them only: a thread there
      // costs more than its test); on the GPU every sphere's threads test it (no copy to the host in the step), or
      // with CAISSON_MAP_LIST the list is built on the device.
      if (listed) {
        if (listed_.size() != ns) listed_.resize(ns);
        if (listed_count_.size() != 1) listed_count_.resize(1);
        Exec::zero(listed_count_.data(), 1);
        Exec::for_each(ns, ListMoved{sx_.data(), moved, listed_.data(), listed_count_.data()});
      } else if constexpr (Exec::backend == Backend::Cpu) {
        moved_list_.clear();
        for (index_t k = 0; k < ns; ++k)
          if (!moved.skip(sx_.data()[k], int(k))) moved_list_.push_back(int(k));
        only = moved_list_.data();
        mapped = index_t(moved_list_.size());
      }
      if (mapped > 0) {
        ForgetSpheres forget{solids_, cs, flags_.data(), g_, side, setup_.overlap_samples, only, moved,
                             dirty_.data()};
        forget.chunk = mapping_chunk(side);
        forget.lanes = incremental_lanes();
        if (listed) list_in(forget);
        Exec::for_each(listed ? index_t(kListThreads) : forget.threads(mapped), forget);
        const index_t words = dirty_.size();
        Exec::for_each((words + CompactCells::kWords - 1) / CompactCells::kWords,
                       CompactCells{cs, dirty_.data(), words});
      }
      ++since_full_;
    } else {
      Exec::zero(cs.count, cell_count_.size());
      if (cs.tile) Exec::zero(cs.tile, tile_.size());
      since_full_ = 0;
      ++full_mappings_;
      spheres_mapped_full_ += mapped;
    }
    ++mappings_;
    if (mapped > 0) {
      MapSpheres per_cell{solids_, cs, flags_.data(), g_, side, setup_.overlap_samples, only, moved};
      // By default the column in the fewest chunks of at most 16 cells, evenly (C3's 25 cells: 13 + 12)
      per_cell.chunk = mapping_chunk(side);
      if (incremental) per_cell.lanes = incremental_lanes();
      if (listed) list_in(per_cell);
      if (double(mapped) * side * side * (map_per_cell_ ? per_cell.chunks() : 1) >= 4294967296.0)
        throw CapabilityError("coupling: " + std::to_string(mapped) + " spheres of radius " + std::to_string(rmax_) +
                              " cells are more than one mapping launch addresses");
      if (listed) Exec::for_each(index_t(kListThreads), per_cell);
      else if (map_per_cell_)  // one thread per cell of the cube, or per chunk of a column (the GPU's default)
        Exec::for_each(per_cell.threads(mapped), per_cell);
      else {
        const MapSphereRows rows{solids_, cs, flags_.data(), g_, side, setup_.overlap_samples, only, moved};
#if !defined(__CUDACC__)
        if constexpr (Exec::backend == Backend::Cpu) map_sphere_rows_by_layer(rows, mapped, layer_rows_);
        else
#endif
          Exec::for_each(mapped * side * side, rows);
      }
    }
    if (incremental) {  // the moved spheres' centres as mapped now; the boxes' slots are kept (the same boxes)
      if (mapped > 0)
        Exec::for_each(mapped, SettleMoved{sx_.data(), at_.data(), moved.d2, spheres_mapped_.data(), only});
      return;
    }
    if (setup_.remap_distance > 0 && !some) {  // the next mappings may be incremental: every sphere mapped here
      at_.resize(ns);
      if (ns > 0)
        Exec::for_each(3 * ns, CopyKernel{reinterpret_cast<const double*>(sx_.data()),
                                          reinterpret_cast<double*>(at_.data())});
      dirty_.resize((n_ + 31) / 32);
      Exec::zero(dirty_.data(), dirty_.size());
      if (spheres_mapped_.size() != 1) spheres_mapped_.resize(1), Exec::zero(spheres_mapped_.data(), 1);
      mapped_boxes_ = boxes;
      remap_full_ = false;
    }
    for (index_t b = 0; b < nb; ++b) {
      const SolidBox& B = boxes[b];
      int lo[3], hi[3], len[3] = {g_.nx, g_.ny, g_.nz}, o[3] = {g_.ox, g_.oy, g_.oz};
      for (int a = 0; a < 3; ++a) {  // global cells of the box, clipped to this block, in block coordinates
        lo[a] = std::max(0, int(std::floor(B.lo[a])) - o[a]);
        hi[a] = std::min(len[a], int(std::ceil(B.hi[a])) - o[a]);
      }
      if (hi[0] <= lo[0] || hi[1] <= lo[1] || hi[2] <= lo[2]) continue;
      const index_t cover = index_t(hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]);
      Exec::for_each(cover, MapBoxes{solids_, cs, flags_.data(), g_, int(b), lo[0], lo[1], lo[2], hi[0] - lo[0],
                                     hi[1] - lo[1]});
    }
  }
  // Threads a sphere in the incremental mapping's launches without the list on the backend (psm.hpp,
  // MapSpheresT::lanes): on the CPU one (its launches go over the moved spheres only); on the GPU 0, the mapping's own
  // threads (a chunk of a column each: 12.5 million for C3, nearly all leaving at once). CAISSON_MAP_LANES=N chooses
  // on any backend. H200, C3, with CAISSON_MAP_LIST=0 (session 21): the mapping 0.235-0.238 ms with 0, 0.248-0.250
  // with 256 (a block a sphere: its few moved spheres' blocks take 61 turns each).
  int incremental_lanes() const { return map_lanes_ > 0 ? map_lanes_ : Exec::backend == Backend::Cuda ? 0 : 1; }
  // Cells of a column along z one thread of the per-cell mapping maps: CAISSON_MAP_CHUNK, or by default the column in
  // the fewest chunks of at most 16 cells, evenly (C3's 25 cells: 13 + 12)
  int mapping_chunk(int side) const {
    return map_chunk_ > 0 ? std::min(map_chunk_, side) : (side + (side + 15) / 16 - 1) / ((side + 15) / 16);
  }
  // The boxes of the last full mapping, the same to the bit (their velocities may differ: the kernel reads those)
  bool same_boxes(const std::vector<SolidBox>& boxes) const {
    if (boxes.size() != mapped_boxes_.size()) return false;
    for (size_t b = 0; b < boxes.size(); ++b)
      for (int a = 0; a < 3; ++a)
        if (boxes[b].lo[a] != mapped_boxes_[b].lo[a] || boxes[b].hi[a] != mapped_boxes_[b].hi[a]) return false;
    return true;
  }
  // The force and torque sums of the solids (coupling/psm.hpp): on the CPU one slice of 6 per solid for every
  // OpenMP thread (each thread adds into its own: the same sums in every run), on the GPU one (atomics).
  void size_force_slices() {
    index_t slices = 1;
    if constexpr (Exec::backend == Backend::Cpu) slices = std::max(1, host_threads());
    solids_.force_slice = Exec::backend == Backend::Cpu ? 6 * nsolids_ : 0;
    solid_force_.resize(6 * nsolids_ * slices);
    solids_.force = solid_force_.data();
  }
  template <bool LES>
  void launch_psm(int odd) {
    if (has_force_) launch_psm_with<LES, true>(odd);
    else launch_psm_with<LES, false>(odd);
  }
  // The coupled step: with psm_split_ the plain kernel on the tiles no solid touches, then the coupled kernel on the
  // marked tiles (on the GPU with the solid operator compiled in), or with the one launch (XV) the coupled kernel on
  // both; else the coupled kernel on every cell, the operator chosen at run time. Every cell gets the same arithmetic
  // either way (the same numbers).
  template <bool LES, bool FORCE>
  void launch_psm_with(int odd) {
    const StreamCollide<L, T, LES, FORCE> base{f_.data(), flags_.data(), g_, pitch_, odd, params_, bt_};
    const std::uint8_t* only = nullptr;
    constexpr bool c3 = std::is_same_v<L, D3Q27> && std::is_same_v<T, float> && !LES && !FORCE;
    // C3's configuration in half storage: on the GPU only the defaults' variant with each step's parity compiled in
    // (CAISSON_PSM_PARITY=2, the cap of 3 blocks; any other setting of those switches: the plain variant, uncapped)
    constexpr bool c3_half = std::is_same_v<L, D3Q27> && std::is_same_v<T, Half> && !LES && !FORCE;
    // The experiments compiled in (psm.hpp, XV): on the GPU for C3's configuration; on the CPU, with the split, the
    // one launch alone or with the first slot early, D3Q27 in double (off by default there: for their test, the same
    // functor's code).
    const int xv =
        Exec::backend == Backend::Cuda ? (c3 || c3_half ? psm_variant() : 0) : (psm_split_ ? psm_variant() : 0);
    if (psm_split_) only = tile_.data();
    const int w = int(setup_.psm_weighting), op = int(setup_.solid_operator);
    // op_c: the operator as a compile-time constant, or -1 (at run time); xv_c: the variant compiled in (XV), which
    // decides whether the free tiles need their own kernel (launched first)
    auto run = [&](auto op_c, auto xv_c) {
      constexpr int XV = decltype(xv_c)::value;
      if (only && !(XV & kPsmOneLaunch)) Exec::for_each(n_, StreamCollideFreeTiles<L, T, LES, FORCE>{base, only});
      using Psm = StreamCollidePsm<L, T, LES, FORCE, decltype(op_c)::value, XV>;
      Psm k{base, cells(), solids_, w, op, only, psm_warp_sums_, psm_warp_uniform_};
      k.set_coord_reciprocals();
      if constexpr (Psm::slots_given) k.slots = aa_slots<L>(g_, pitch_, k.parity());
      if constexpr (Psm::staged_tiles) {  // the cells whose links lie in the arrays (every fluid cell)
        const index_t reach = g_.offset(1, 1, 1);
        k.stage_lo = reach;
        k.stage_hi = n_ > 2 * reach ? n_ - 1 - reach : reach;
      }
      if constexpr (Psm::prefetch_ahead) {  // the cells ahead within the block, with their farthest link
        const index_t reach = psm_prefetch_ + g_.offset(1, 1, 1);
        k.prefetch = psm_prefetch_;
        k.prefetch_end = n_ > reach ? n_ - reach : 0;
      }
#if !defined(__CUDACC__)
      if (cpu_rows_ && !only) {  // the CPU's row path: the cells no solid covers in vector chunks (cpu_rows.hpp)
        stream_collide_rows_coupled(k);
        return;
      }
#else
      // The registers capped for psm_min_blocks_ blocks of 256 a multiprocessor, for the configuration of the bucket
      // scenes only (D3Q27, float, no LES, no body force, Noble-Torczynski: C3's), so
      // that the extra kernels do not multiply the build. H100, paper-size C3, session 8: with two loads in the kernel
      // 124 registers and 2 blocks uncapped, 24.04 ms a step; capped for 3 blocks 21.26 ms, for 4 23.04 ms. With one
      // load and store per cell (the kernel now) 15.92 ms uncapped, 14.29 ms capped for 3 (the default). Session 14
      // (the tile-uniform path): capped for 2 blocks 14.41 ms, 3 12.77 ms, 4 14.61 ms; blocks of 128 capped for 5 (96
      // registers, no spill) 11.88 against 11.73 ms on an H200, taken out again.
      if constexpr ((c3 || c3_half) && decltype(op_c)::value == int(SolidOperator::NobleTorczynski)) {
        if constexpr (Psm::staged_tiles) {
          return Exec::template for_each_staged<T, L::Q, 3>(n_, k);
        } else if constexpr (Psm::fixed_parity) {
          if constexpr (Psm::slots_given && !Psm::prefetch_ahead) {  // the defaults' kernels: CAISSON_PSM_BLOCK
            if (psm_block_ == kPsmBlock128) return Exec::template for_each_bounded<6, 128>(n_, k);
            if (psm_block_ == kPsmBlock64) return Exec::template for_each_bounded<12, 64>(n_, k);
            if constexpr (c3) {
              if (psm_block_ == kPsmBlock128x7) return Exec::template for_each_bounded<7, 128>(n_, k);
            }
          }
          return Exec::template for_each_bounded<3>(n_, k);  // (the parity's kernels at the default cap only)
        } else if constexpr (c3) {
          if (psm_min_blocks_ == 2) return Exec::template for_each_bounded<2>(n_, k);
          if (psm_min_blocks_ == 3) return Exec::template for_each_bounded<3>(n_, k);
          if (psm_min_blocks_ == 4) return Exec::template for_each_bounded<4>(n_, k);
        }
      }
#endif
      if constexpr (Psm::staged_tiles && Exec::backend == Backend::Cpu) return Exec::template for_each_staged<T, L::Q, 3>(n_, k);
      if constexpr (!Psm::fixed_parity || Exec::backend == Backend::Cpu) Exec::for_each(n_, k);
    };
    using X0 = std::integral_constant<int, 0>;
    // The defaults' variant (one launch, first slot early) with this step's parity compiled in, and the extra bits X
    // (0 or kPsmSlots): each step one of the two kernels.
    constexpr int D = kPsmOneLaunch + kPsmEarlySlot;
    auto by_parity = [&](auto op_c, auto x_c) {
      constexpr int X = D + decltype(x_c)::value;
      return odd ? run(op_c, std::integral_constant<int, X + kPsmOdd>{})
                 : run(op_c, std::integral_constant<int, X + kPsmEven>{});
    };
    // The slots' variant (CAISSON_PSM_SLOTS) by parity, with its tiles staged (CAISSON_PSM_STAGED) or the cells ahead
    // prefetched (CAISSON_PSM_PREFETCH) when asked
    auto by_slots = [&](auto op_c) {
      if (psm_staged_) return by_parity(op_c, std::integral_constant<int, kPsmSlots + kPsmStaged>{});
      if (psm_prefetch_) return by_parity(op_c, std::integral_constant<int, kPsmSlots + kPsmPrefetch>{});
      return by_parity(op_c, std::integral_constant<int, kPsmSlots>{});
    };
    if constexpr (Exec::backend == Backend::Cuda) {
      using S = SolidOperator;
      using NT = std::integral_constant<int, int(S::NobleTorczynski)>;
      if (op == int(S::Superposition)) run(std::integral_constant<int, int(S::Superposition)>{}, X0{});
      else if (op == int(S::NobleTorczynski)) {
        if constexpr (c3_half) {  // half storage: the defaults' variant with both parities compiled, or none
          if (xv == D && psm_min_blocks_ == 3 && psm_parity_ == 2)
            return psm_slots_ ? by_parity(NT{}, std::integral_constant<int, kPsmSlots>{}) : by_parity(NT{}, X0{});
        }
        if constexpr (c3) {  // the experiments (XV) for C3's configuration only: the build's heavy kernels
          if (xv == kPsmOneLaunch) return run(NT{}, std::integral_constant<int, kPsmOneLaunch>{});
          if (xv == kPsmEarlySlot) return run(NT{}, std::integral_constant<int, kPsmEarlySlot>{});
          if (xv == D) {
            // the step's parity compiled in (CAISSON_PSM_PARITY; the defaults' variant and register cap only)
            // (CAISSON_PSM_SLOTS=1: with both parities compiled, the populations' addresses from the step's AaSlots)
            if (psm_min_blocks_ == 3 && psm_parity_ == 2 && psm_slots_) {
              return by_slots(NT{});
            }
            if (psm_min_blocks_ == 3 && psm_parity_ >= 1 && !odd)
              return run(NT{}, std::integral_constant<int, D + kPsmEven>{});
            if (psm_min_blocks_ == 3 && psm_parity_ == 2 && odd)
              return run(NT{}, std::integral_constant<int, D + kPsmOdd>{});
            return run(NT{}, std::integral_constant<int, D>{});
          }
        }
        run(NT{}, X0{});
      } else run(std::integral_constant<int, int(S::BounceBack)>{}, X0{});
    } else {
      // (the variants for D3Q27 in double only, the configuration of their test: every other would add two more
      // instantiations of the coupled functor to the CPU build)
      using Any = std::integral_constant<int, -1>;
      if constexpr (std::is_same_v<L, D3Q27> && std::is_same_v<T, double>) {
        if (xv == kPsmOneLaunch) return run(Any{}, std::integral_constant<int, kPsmOneLaunch>{});
        if constexpr (!LES && FORCE) {  // the slots' variant for its test (with a body force, as the test's box)
          if (xv == D && psm_slots_) {
            return by_slots(Any{});
          }
        }
        if (xv == D) return run(Any{}, std::integral_constant<int, D>{});
      }
      run(Any{}, X0{});
    }
  }
  int psm_variant() const { return (psm_one_launch_ ? kPsmOneLaunch : 0) | (psm_early_slot_ ? kPsmEarlySlot : 0); }
  template <bool LES>
  void launch(int odd) {
#if defined(__CUDACC__)
    // Experiments on the plain float step without LES or force (CAISSON_FLUID_MIN_BLOCKS=4: registers capped for 4
    // blocks of 256 a multiprocessor; CAISSON_FLUID_HINT=1..3: cache hints, kernels.hpp load_hint).
    if constexpr (std::is_same_v<T, float> && !LES) {
      const StreamCollide<L, T, LES, false> b{f_.data(), flags_.data(), g_, pitch_, odd, params_, bt_};
      if (!has_force_ && fluid_min_blocks_ == 4) return Exec::template for_each_bounded<4>(n_, b);
      auto hinted = [&](auto h) {
        return StreamCollide<L, T, LES, false, decltype(h)::value>{f_.data(), flags_.data(), g_, pitch_, odd, params_, bt_};
      };
      if (!has_force_ && fluid_hint_ == 1) return Exec::for_each(n_, hinted(std::integral_constant<int, 1>{}));
      if (!has_force_ && fluid_hint_ == 2) return Exec::for_each(n_, hinted(std::integral_constant<int, 2>{}));
      if (!has_force_ && fluid_hint_ == 3) return Exec::for_each(n_, hinted(std::integral_constant<int, 3>{}));
    }
#endif
    if (has_force_)
      Exec::for_each(n_, StreamCollide<L, T, LES, true>{f_.data(), flags_.data(), g_, pitch_, odd, params_, bt_});
    else
      Exec::for_each(n_, StreamCollide<L, T, LES, false>{f_.data(), flags_.data(), g_, pitch_, odd, params_, bt_});
  }
#if !defined(__CUDACC__)
  template <bool LES>
  void launch_rows(int odd) {
    const RowCopies* halo = odd ? &row_give_back_ : &row_fill_;
    T* f = f_.data();
    const std::uint8_t* fl = flags_.data();
    if (has_force_) stream_collide_rows(StreamCollide<L, T, LES, true>{f, fl, g_, n_, odd, params_, bt_}, halo);
    else stream_collide_rows(StreamCollide<L, T, LES, false>{f, fl, g_, n_, odd, params_, bt_}, halo);
  }
#endif

  FluidSetup setup_;
  BlockGeometry g_;
  index_t n_;
  // The distance between two populations' arrays in f_: n_ on the CPU (its row path takes the cells from it); on the
  // GPU n_ rounded up to an odd multiple of 64 values, so that every population's array starts on a 128-byte line, as
  // the first one does (a warp's 32 cells then load and store whole lines on the even step; population_pitch).
  // CAISSON_FLUID_PITCH=0: n_ as before.
  index_t pitch_;
  Buffer<T, Exec> f_;
  Buffer<std::uint8_t, Exec> flags_;
  Buffer<HaloCopy, Exec> fill_, give_back_;
  CollisionParams<R> params_;
  BoundaryTable bt_;
  bool has_force_ = false;
#if !defined(__CUDACC__)
  bool cpu_rows_ = false;  // CPU: the row-vectorised step (cpu_rows.hpp); off with CAISSON_CPU_SCALAR=1
  RowCopies row_fill_, row_give_back_;  // its halo copies, by row
  LayerRows layer_rows_;  // the sphere mapping's rows by layer (map_cpu.hpp), kept to reuse its memory
#endif
  // Coupling: per-cell solid slots and the solids (coupling/psm.hpp).
  index_t nsolids_ = 0;
  Buffer<std::uint8_t, Exec> cell_count_;
  Buffer<int, Exec> cell_id_;
  Buffer<float, Exec> cell_eps_;
  Buffer<std::uint8_t, Exec> tile_;  // the tiles with a covered cell (coupling/psm.hpp)
  // The coupled step split by tiles (launch_psm_with): the GPU's default; CAISSON_PSM_SPLIT=1 or 0 chooses on any
  // backend, for comparisons (the CPU keeps the one pass it was tuned with; the split has not been timed there).
  bool psm_split_ = [] {
    const char* e = std::getenv("CAISSON_PSM_SPLIT");
    return e && e[0] ? e[0] == '1' : Exec::backend == Backend::Cuda;
  }();
  // GPU: the coupled kernel sums the forces over a warp's cells of one solid before its atomics (coupling/psm.hpp,
  // add_forces); CAISSON_PSM_WARP_SUMS=0 gives one atomic per cell and value, for comparisons; 1 sums in double, 2 in
  // the collision's precision (the default since session 14: H100, paper-size C3, with the warp-uniform path 13.77 ms
  // a step against 15.91 ms with double sums and no uniform path).
  int psm_warp_sums_ = [] {
    const char* e = std::getenv("CAISSON_PSM_WARP_SUMS");
    return e && e[0] ? std::atoi(e) : 2;
  }();
  int fluid_min_blocks_ = [] {
    const char* e = std::getenv("CAISSON_FLUID_MIN_BLOCKS");
    return e && e[0] ? std::atoi(e) : 0;
  }();
  int fluid_hint_ = [] {
    const char* e = std::getenv("CAISSON_FLUID_HINT");
    return e && e[0] ? std::atoi(e) : 0;
  }();
  // GPU: CAISSON_PSM_WARP_UNIFORM=1: a warp with a covered cell runs the covered collision on all its cells; 2 (the
  // default): every cell of a covered tile does (coupling/psm.hpp, StreamCollidePsm); 0: each cell its own collision,
  // a mixed warp running both. H100, paper-size C3 (session 14), the coupled fluid part: 13.22 ms with 0, 11.09 with
  // 1, 10.94 with 2.
  int psm_warp_uniform_ = [] {
    const char* e = std::getenv("CAISSON_PSM_WARP_UNIFORM");
    const int v = e && e[0] ? std::atoi(e) : 2;
    if (v < 0 || v > 2) throw InputError(std::string("CAISSON_PSM_WARP_UNIFORM=") + e + ": expected 0, 1 or 2");
    return v;
  }();
  // GPU, with the split (C3's configuration): CAISSON_PSM_ONE_LAUNCH=1 (the default) runs the plain collision of the
  // tiles no solid touches in the coupled kernel's launch too (each block one tile, one path), instead of a second
  // launch over every tile of which the covered ones return at once. The same arithmetic, the same numbers. And
  // CAISSON_PSM_EARLY_SLOT=1 (the default) loads a covered tile's cells' first slot before their populations
  // (psm.hpp). H200, paper-size C3 (session 15), the coupled fluid part: 9.97 ms with neither, 9.92 with the one
  // launch, 9.89-9.90 with both.
  bool psm_one_launch_ = [] {
    const char* e = std::getenv("CAISSON_PSM_ONE_LAUNCH");
    return e && e[0] ? e[0] == '1' : Exec::backend == Backend::Cuda;
  }();
  bool psm_early_slot_ = [] {
    const char* e = std::getenv("CAISSON_PSM_EARLY_SLOT");
    return e && e[0] ? e[0] == '1' : Exec::backend == Backend::Cuda;
  }();
  // In float: CAISSON_PSM_KIN=1 gives the collision the spheres' kinematics packed in float (SolidKin: a covered
  // cell's lever and solid velocity by float arithmetic from three 16-byte words a sphere) instead of their double
  // positions and velocities (the lever and velocity found in double and rounded; the default). Off until measured on
  // a GPU (session 29 could start no device machine); on the 2-core CPU no difference (C3 at 4.4 cells, fluid part
  // 13.1-13.4 ms with it, 13.1-13.8 without, alternated).
  bool psm_kin_ = [] {
    const char* e = std::getenv("CAISSON_PSM_KIN");
    return e && e[0] == '1';
  }();
  // GPU, C3's kernel with the defaults' variant and cap: CAISSON_PSM_PARITY=2 (the default) compiles each step's
  // parity into its kernel (the AA pattern's loads and stores of that parity only, no choice between the two), 1 the
  // even steps' only, 0 neither. The same arithmetic (the coupling gpu test's differences from the CPU the same).
  // ptxas (sm_90, capped at 80 registers): 7376 instructions and 92 bytes spilled with the parity at run time; 6256
  // and 88 for the even steps' kernel, 6360 and 84 for the odd steps' (with load_populations' OWN_APART: 6560 and 312
  // without). H200, paper-size C3 (session 18), alternated: 10.77-10.80 ms a step with 0, 10.19-10.21 with 1,
  // 9.90-9.91 with 2; Nsight Compute: 3.48e9 warp instructions in the even steps' kernel (4.79e9 in session 15's
  // kernel), 7.96 ms, the odd steps' 9.13 ms. Half storage has these two kernels only (launch_psm_with), with 2;
  // otherwise its plain variant, uncapped: session 19, alternated, 17.46 -> 11.28 ms a step on an H100, 17.44 -> 11.18
  // on an H200 (with the rounding of half.hpp by the hardware's conversion).
  int psm_parity_ = [] {
    const char* e = std::getenv("CAISSON_PSM_PARITY");
    const int v = e && e[0] ? std::atoi(e) : 2;
    if (v < 0 || v > 2) throw InputError(std::string("CAISSON_PSM_PARITY=") + e + ": expected 0, 1 or 2");
    return v;
  }();
  // CAISSON_PSM_SLOTS=1 (the default; 0: off): C3's kernels with both parities compiled (float and half storage) take
  // the populations' addresses from the step's AaSlots, computed once on the host (kernels.hpp), instead of from the
  // block's strides in every thread (Nsight Compute, session 19, H100: the odd steps' kernel 4.50e9 warp
  // instructions, the even steps' 3.48e9; the PTX's difference in 64-bit address arithmetic). Session 20, H200, C3
  // in float: 9.97-10.03 -> 9.68-9.73 ms a step. On the CPU the variant for D3Q27 in double with a body force, for
  // its test (Coupling.SlotsGivenAreTheSlotsComputed; the CPU's default path has no variants).
  bool psm_slots_ = [] {
    const char* e = std::getenv("CAISSON_PSM_SLOTS");
    return !(e && e[0] == '0');
  }();
  // CAISSON_PSM_PREFETCH=N (cells; 0, the default: none): with the slots, C3's float kernels (and on the CPU the slots'
  // variant of their test) first prefetch the populations of the cell N further on into the L2 (psm.hpp,
  // kPsmPrefetch). Built in session 21 for the device to measure: blocks of 256 cells, about 3 a multiprocessor at once,
  // so N = 396 x 256 = 101376 is one wave of an H100's or H200's 132 multiprocessors ahead.
  index_t psm_prefetch_ = [] {
    const char* e = std::getenv("CAISSON_PSM_PREFETCH");
    if (!e || !e[0]) return index_t(0);
    const long long v = std::atoll(e);
    if (v < 0 || v > (1LL << 30))
      throw InputError(std::string("CAISSON_PSM_PREFETCH=") + e + ": expected 0 to 2^30 cells");
    return index_t(v);
  }();
  // CAISSON_PSM_STAGED=1 (0, the default: off): with the slots, C3's float kernels take their populations staged
  // through shared memory a tile ahead (psm.hpp, kPsmStaged; exec_cuda.cuh, for_each_staged: blocks that stay and
  // take tile after tile, each tile's cp.async copies in flight while the one before it is computed). Built in session
  // 21 for the device to measure. On the CPU the slots' variant of their test, in the same steps.
  bool psm_staged_ = [] {
    const char* e = std::getenv("CAISSON_PSM_STAGED");
    return e && e[0] == '1';
  }();
  // CAISSON_PSM_BLOCK: the threads a block of C3's default coupled kernels (the slots' variant, each parity compiled
  // in; float and half storage) with the same 80 registers a thread: 128 (the default, 6 blocks a multiprocessor), 256
  // (3) or 64 (12); or 128x7 (float only: 7 blocks of 128, 72 registers). The same cells a thread and the same numbers;
  // a block retires when its last warp does, so smaller blocks leave fewer warps' places idle behind a slow warp (the
  // kernel's achieved occupancy, 25-27%, is below its theoretical 37.5%: Nsight Compute, session 19). A block stays
  // within one tile of 256 cells. H100, paper-size C3, 30 steps (session 24): 9.101 ms a step with 256, 8.699 with
  // 128, 8.775 with 64, 9.067 with 128x7.
  static constexpr int kPsmBlock256 = 0, kPsmBlock128 = 1, kPsmBlock64 = 2, kPsmBlock128x7 = 3;
  int psm_block_ = [] {
    const char* e = std::getenv("CAISSON_PSM_BLOCK");
    const std::string v = e ? e : "";
    if (v == "256") return kPsmBlock256;
    if (v.empty() || v == "128") return kPsmBlock128;
    if (v == "64") return kPsmBlock64;
    if (v == "128x7") return kPsmBlock128x7;
    throw InputError("CAISSON_PSM_BLOCK=" + v + ": expected 256, 128, 64 or 128x7");
  }();
  // CAISSON_PSM_MIN_BLOCKS=0 (uncapped), 2, 3 (the default) or 4: launch_psm_with.
  int psm_min_blocks_ = [] {
    const char* e = std::getenv("CAISSON_PSM_MIN_BLOCKS");
    return e && e[0] ? std::atoi(e) : 3;
  }();
  Buffer<Vec3, Exec> sx_, sv_, sw_;
  Buffer<SolidKin, Exec> kin_;  // in float: the spheres' kinematics packed for the collision (PackSolidKin)
  Buffer<double, Exec> sr_, soff_, solid_force_;
  Buffer<int, Exec> map_only_;  // a split grid: the spheres this block maps
  SolidArrays solids_;
  double rmax_ = 0;       // largest sphere radius of the mapping (lattice units)
  // export_fields: the fields on the backend and their host copies (allocated on the first export that asks)
  mutable Buffer<double, Exec> ex_vel_, ex_rho_, ex_p_;
  mutable PinnedBuffer<double, Exec> pin_vel_, pin_rho_, pin_p_;
  // The sphere mapping: one thread per cell of the cube on the GPU (1.64 ms a paper-size C3 step on an H100, against
  // 3.8-4.0 ms by rows: many short threads), by rows on the CPU (30% less time on the demo: the cells outside the
  // sphere are never visited). CAISSON_MAP_PER_CELL=1 or 0 chooses either on any backend, for comparisons.
  bool map_per_cell_ = [] {
    const char* e = std::getenv("CAISSON_MAP_PER_CELL");
    return e && e[0] ? e[0] == '1' : Exec::backend == Backend::Cuda;
  }();
  // CAISSON_MAP_CHUNK=N: with the per-cell mapping, N cells of a column along z a thread (1: one a thread); by default
  // (0) the column's cells split evenly into the fewest chunks of at most 16 (map_solids). H100, paper-size C3 (session
  // 14, int counts), the mapping 2.59 ms a step with 1, 1.85 with 4, 1.74 with 8, 1.72 with 16; H200 (session 15, byte
  // counts) 1.23 ms with 8 (chunks of 8, 8, 8 and 1 cells for C3's 25), 1.20 with 13 (13 and 12).
  int map_chunk_ = [] {
    const char* e = std::getenv("CAISSON_MAP_CHUNK");
    if (!e || !e[0]) return 0;
    const int v = std::atoi(e);
    if (v < 1 || v > 64) throw InputError(std::string("CAISSON_MAP_CHUNK=") + e + ": expected 1 to 64 cells");
    return v;
  }();
  // The incremental mapping's moved spheres listed on the backend and its launches over a fixed number of threads
  // taking their cubes' cells in turn (psm.hpp, ListMoved, MapSpheresT::listed): the GPU's default; CAISSON_MAP_LIST=0
  // has every sphere's threads test whether it moved instead, and on the CPU (a list built on the host by default)
  // CAISSON_MAP_LIST=1 takes the GPU's way. H200, paper-size C3 (session 21, alternated): the mapping 0.235-0.238 ms
  // a step with 0, 0.132-0.142 with 1; 8.598-8.619 -> 8.495-8.504 ms a step.
  bool map_list_ = [] {
    const char* e = std::getenv("CAISSON_MAP_LIST");
    return e && e[0] ? e[0] == '1' : Exec::backend == Backend::Cuda;
  }();
  int map_lanes_ = [] {
    const char* e = std::getenv("CAISSON_MAP_LANES");
    if (!e || !e[0]) return 0;
    const int v = std::atoi(e);
    if (v < 1 || v > 1024) throw InputError(std::string("CAISSON_MAP_LANES=") + e + ": expected 1 to 1024 threads");
    return v;
  }();
  const double* source_r_ = nullptr;  // SolidSource: the radius array prepare_spheres last read
  index_t source_n_ = 0;
  double source_length_ = 0;
  index_t map_only_count_ = 0;  // a split grid: how many of map_only_
  // The incremental mapping (a remap distance): where each sphere was last mapped, the cells ForgetSpheres marked (a
  // bit each), the spheres the incremental mappings mapped (on the backend), the last full mapping's boxes and radii
  static constexpr int kFullRemapEvery = 1000;
  std::vector<int> moved_list_;  // the CPU: the spheres an incremental mapping maps
  Buffer<int, Exec> listed_;               // CAISSON_MAP_LIST: the same, listed on the backend (ListMoved)
  Buffer<unsigned, Exec> listed_count_;    // and their number
  Buffer<Vec3, Exec> at_;
  Buffer<unsigned, Exec> dirty_;
  Buffer<unsigned long long, Exec> spheres_mapped_;
  std::vector<SolidBox> mapped_boxes_;
  std::vector<double> mapped_r_;
  bool remap_full_ = true;  // the next mapping maps every sphere
  MappingState restore_;    // set_mapping_state's, for the next mapping
  int since_full_ = 0;
  long long mappings_ = 0, full_mappings_ = 0, spheres_mapped_full_ = 0;
  std::vector<Peer> send_fill_, recv_fill_, send_return_, recv_return_;
  long long t_ = 0;
};

template <class Exec>
std::unique_ptr<FluidSolver> make_fluid_solver_for(const FluidSetup& s, Precision p) {
  const bool q27 = s.lattice == LatticeKind::D3Q27;
  if (p == Precision::Double) {
    if (q27) return std::make_unique<FluidSolverT<D3Q27, double, Exec>>(s);
    return std::make_unique<FluidSolverT<D3Q19, double, Exec>>(s);
  }
  if (p == Precision::Half) {
    if (q27) return std::make_unique<FluidSolverT<D3Q27, Half, Exec>>(s);
    return std::make_unique<FluidSolverT<D3Q19, Half, Exec>>(s);
  }
  if (q27) return std::make_unique<FluidSolverT<D3Q27, float, Exec>>(s);
  return std::make_unique<FluidSolverT<D3Q19, float, Exec>>(s);
}

}  // namespace caisson
