#pragma once
// Implementation of FluidSolver for one (lattice, storage type, executor). Included by the backend
// translation units only (fluid_cpu.cpp with CpuExec, fluid_cuda.cu with CudaExec).
#include <cmath>
#include "backend/buffer.hpp"
#include "fluid/fluid_solver.hpp"

namespace caisson {

template <class L, class T, class Exec>
class FluidSolverT final : public FluidSolver {
  using R = typename Arith<T>::type;

 public:
  explicit FluidSolverT(const FluidSetup& s) : setup_(s), g_(s.geometry), n_(s.geometry.cells()) {
    f_.resize(n_ * L::Q);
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
    Exec::for_each(n_, InitEquilibrium<L, T>{f_.data(), n_, s.initial_density, s.initial_velocity.x,
                                             s.initial_velocity.y, s.initial_velocity.z});
    Exec::synchronize();
  }

  void step() override {
    const int odd = int(t_ & 1);
    if (setup_.les) launch<true>(odd);
    else launch<false>(odd);
    // Ghosts feed the next odd step; what an odd step wrote into ghosts goes back to their images.
    if (!odd && !setup_.fill_ghosts.empty())
      Exec::for_each(fill_.size(), HaloExchange<L, T>{f_.data(), n_, fill_.data()});
    if (odd && !setup_.return_ghosts.empty())
      Exec::for_each(give_back_.size(), HaloExchange<L, T>{f_.data(), n_, give_back_.data()});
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

  MacroFields macroscopic() const override {
    Buffer<double, Exec> rho(n_), ux(n_), uy(n_), uz(n_);
    Exec::for_each(n_, Macroscopic<L, T>{view(), rho.data(), ux.data(), uy.data(), uz.data()});
    MacroFields m;
    m.g = g_;
    rho.download(m.rho); ux.download(m.ux); uy.download(m.uy); uz.download(m.uz);
    return m;
  }
  FluidSums sums() const override { return sums(CellBox{0, 0, 0, g_.nx, g_.ny, g_.nz}); }
  FluidSums sums(const CellBox& box) const override {
    return Exec::template reduce<FluidSums>(box.count(), SumRegion<L, T>{view(), box});
  }
  Force3 boundary_force(int slot) const override {
    return Exec::template reduce<Force3>(n_, BoundaryForce<L, T>{view(), slot});
  }

  WatchStats watch() const override {
    return Exec::template reduce<WatchStats>(n_, WatchCheck<L, T>{view()});
  }

  std::vector<double> populations() const override {
    std::vector<T> h;
    f_.download(h);
    return std::vector<double>(h.begin(), h.end());
  }
  void set_populations(const std::vector<double>& f, long long t) override {
    std::vector<T> h(f.begin(), f.end());
    f_.upload(h);
    t_ = t;
  }

  void set_equilibrium(const MacroFields& m) override {
    std::vector<T> h(size_t(n_) * L::Q);
    for (index_t i = 0; i < n_; ++i) {
      const double r = m.rho[i], ux = m.ux[i], uy = m.uy[i], uz = m.uz[i];
      const double usq = ux * ux + uy * uy + uz * uz;
      for (int q = 0; q < L::Q; ++q) {
        const double cu = L::cx(q) * ux + L::cy(q) * uy + L::cz(q) * uz;
        h[q * n_ + i] = T(L::w(q) * (r - 1.0 + r * (3 * cu + 4.5 * cu * cu - 1.5 * usq)));
      }
    }
    f_.upload(h);
    t_ = 0;
  }

  const BlockGeometry& geometry() const override { return g_; }
  const FluidSetup& setup() const override { return setup_; }
  Backend backend() const override { return Exec::backend; }
  Precision precision() const override { return sizeof(T) == 8 ? Precision::Double : Precision::Float; }
  int q() const override { return L::Q; }
  double bytes_per_cell_step() const override { return 2.0 * L::Q * sizeof(T) + 1.0; }
  size_t device_bytes() const override {
    return sizeof(T) * f_.size() + flags_.size() + sizeof(HaloCopy) * (fill_.size() + give_back_.size());
  }

 private:
  FluidView<L, T> view() const {
    return FluidView<L, T>{f_.data(), flags_.data(), g_, n_, int(t_ & 1), bt_, params_.fx, params_.fy, params_.fz};
  }
  template <bool LES>
  void launch(int odd) {
    if (has_force_)
      Exec::for_each(n_, StreamCollide<L, T, LES, true>{f_.data(), flags_.data(), g_, n_, odd, params_, bt_});
    else
      Exec::for_each(n_, StreamCollide<L, T, LES, false>{f_.data(), flags_.data(), g_, n_, odd, params_, bt_});
  }

  FluidSetup setup_;
  BlockGeometry g_;
  index_t n_;
  Buffer<T, Exec> f_;
  Buffer<std::uint8_t, Exec> flags_;
  Buffer<HaloCopy, Exec> fill_, give_back_;
  CollisionParams<R> params_;
  BoundaryTable bt_;
  bool has_force_ = false;
  long long t_ = 0;
};

template <class Exec>
std::unique_ptr<FluidSolver> make_fluid_solver_for(const FluidSetup& s, Precision p) {
  const bool q27 = s.lattice == LatticeKind::D3Q27;
  if (p == Precision::Double) {
    if (q27) return std::make_unique<FluidSolverT<D3Q27, double, Exec>>(s);
    return std::make_unique<FluidSolverT<D3Q19, double, Exec>>(s);
  }
  if (q27) return std::make_unique<FluidSolverT<D3Q27, float, Exec>>(s);
  return std::make_unique<FluidSolverT<D3Q19, float, Exec>>(s);
}

}  // namespace caisson
