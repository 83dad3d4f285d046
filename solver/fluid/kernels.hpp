#pragma once
// Lattice Boltzmann kernels, written once for both backends (CpuExec and CudaExec launch them).
//
// Streaming is the AA pattern (Bailey et al. 2009): one population array, updated in place.
//   even step: read f_q(x) from slot q of x, collide, write f*_q to slot opposite(q) of x;
//   odd step:  read f_q(x) from slot opposite(q) of x - c_q, collide, write f*_q to slot q of x + c_q.
// Populations are stored shifted by their weight (f - w_q) so that float keeps its digits.
// "post(y, p)", the post-collision population p of cell y from the previous step, lives at
//   slot p of y + c_p after an odd step (so read during an even step) and at slot opposite(p) of y
//   after an even step. Boundaries are applied when reading: an incoming population whose source cell is a
//   boundary cell is rebuilt from post(x, opposite(q)) (bounce-back), with the moving-wall correction, the
//   anti-bounce-back of a density boundary, or the specular reflection of a free-slip wall.
#include <cmath>
#include <cstdint>
#include <type_traits>
#include "backend/hd.hpp"
#include "domain/block.hpp"
#include "fluid/half.hpp"
#include "fluid/lattice.hpp"

namespace caisson {

template <class T> struct Arith { using type = float; };  // float, and Half (binary16 storage)
template <> struct Arith<double> { using type = double; };

// s + c x and c . (x, y, z) for lattice components c in {-1, 0, 1}, known once the loops are unrolled: no product, and
// no term at all where c = 0. Compilers may not drop a product with a zero under IEEE rules (0 x is NaN for an
// infinite x), so `jx += R(L::cx(q)) * fq[q]` costs an FMA for each of the 9 zero terms of a D3Q27 moment (nvcc's
// PTX). Used by the coupled collision's solid terms (coupling/psm.hpp). The plain collision keeps the products: with
// these in its moments and pair terms the H100's D3Q27 float step was no faster (10847 against 10826 MLUPS, session 8),
// and the CPU-GPU float comparison after 1000 steps moved from 9.5e-6 to 1.03e-5 of its 1e-5 tolerance (the two
// compilers contract the sums into FMAs differently).
template <class R>
CAISSON_HD CAISSON_FORCEINLINE R add_c(R s, int c, R x) {
  return c == 0 ? s : (c > 0 ? s + x : s - x);
}
template <class R>
CAISSON_HD CAISSON_FORCEINLINE R cdot(int cx, int cy, int cz, R x, R y, R z) {
  if (cx != 0) return add_c(add_c(cx > 0 ? x : -x, cy, y), cz, z);
  if (cy != 0) return add_c(cy > 0 ? y : -y, cz, z);
  if (cz != 0) return cz > 0 ? z : -z;
  return R(0);
}

template <class R>
struct CollisionParams {
  R tau = 1;             // relaxation time of the symmetric part (viscosity)
  R lambda_plus = -1;    // -1/tau
  R lambda_minus = -1;   // from the magic number (TRT) or = lambda_plus (SRT)
  R magic = R(3) / 16;
  bool trt = true;
  R smag_c2 = 0;         // (C_S Delta)^2 for LES
  R fx = 0, fy = 0, fz = 0;  // body force density
  std::uint32_t step = 0;    // the step about to run (the random bits of half storage's rounding, fluid/half.hpp)
};

struct FluidState {  // what the kernels need to find the populations
  void* f = nullptr;   // populations, structure of arrays: f[q * n + cell]
  const std::uint8_t* flags = nullptr;
  BlockGeometry g;
  index_t n = 0;       // the pitch of the populations' arrays: the cells including the halo, or more (padding)
  int odd = 0;         // parity of the step about to run
};

// Cache hints of the populations' loads and stores on the GPU (an experiment, HINT > 0 float only): 1 loads and stores
// streaming (evict first, .cs), 2 loads last use (.lu) and stores streaming, 3 stores streaming only.
template <int HINT, class T>
CAISSON_HD CAISSON_FORCEINLINE T load_hint(const T* p) {
#if defined(__CUDA_ARCH__)
  if constexpr (std::is_same_v<T, float> && HINT == 1) return __ldcs(p);
  if constexpr (std::is_same_v<T, float> && HINT == 2) return __ldlu(p);
#endif
  return *p;
}
template <int HINT, class T>
CAISSON_HD CAISSON_FORCEINLINE void store_hint(T* p, T v) {
#if defined(__CUDA_ARCH__)
  if constexpr (std::is_same_v<T, float> && HINT >= 1) {
    __stcs(p, v);
    return;
  }
#endif
  *p = v;
}

// The AA pattern's slots of one parity as offsets from the cell's index, computed once on the host (aa_slots): a
// kernel given them (StreamCollidePsm's kPsmSlots variant) takes each population's address as one add of a value in
// its parameters, instead of computing opposite(q) n - offset(c_q) from the block's strides in every thread (the odd
// steps' kernel executed 29% more instructions than the even steps', Nsight Compute, session 19).
template <int Q>
struct AaSlots {
  index_t load[Q], store[Q];  // population q is loaded from f[i + load[q]] and stored to f[i + store[q]]
};
template <class L>
AaSlots<L::Q> aa_slots(const BlockGeometry& g, index_t n, int odd) {
  AaSlots<L::Q> a;
  for (int q = 0; q < L::Q; ++q) {
    const index_t o = g.offset(L::cx(q), L::cy(q), L::cz(q)), qb = L::opposite(q);
    a.load[q] = odd ? qb * n - o : q * n;  // load_populations' and store_populations' addresses, less i
    a.store[q] = odd ? q * n + o : qb * n;
  }
  return a;
}

// OWN_APART (GPU): the odd step's own-slot loads of the boundaries from an index the compiler cannot relate to the
// populations' loads (an empty asm): in the coupled kernel with the parity compiled in, ptxas otherwise spilled 312
// instead of 84 bytes (the same loads, the same values). slots: the step's AaSlots (the same addresses), or null.
// STAGED: the Q values already loaded, at staged[q * sstride] (the coupled kernel's staged tiles: the same values).
template <class L, class T, class R, int HINT = 0, bool OWN_APART = false, bool STAGED = false>
CAISSON_HD CAISSON_FORCEINLINE void load_populations(const T* __restrict__ f, const std::uint8_t* __restrict__ flags,
                                                     const BlockGeometry& g, index_t n, index_t i, std::uint8_t fl,
                                                     int odd, const BoundaryTable& bt, R* fq,
                                                     const AaSlots<L::Q>* slots = nullptr,
                                                     const T* staged = nullptr, int sstride = 0) {
  constexpr int Q = L::Q;
CAISSON_UNROLL
  for (int q = 0; q < Q; ++q) {
    if constexpr (STAGED) fq[q] = R(staged[q * sstride]);
    else if (slots) fq[q] = R(load_hint<HINT>(f + (i + slots->load[q])));
    else if (odd) fq[q] = R(load_hint<HINT>(f + (L::opposite(q) * n + i - g.offset(L::cx(q), L::cy(q), L::cz(q)))));
    else fq[q] = R(load_hint<HINT>(f + (q * n + i)));
  }
  if (!(fl & cell::kNearBoundary)) return;
  std::uint32_t pressure_links = 0;
  R rho_p = 1;
CAISSON_UNROLL
  for (int q = 1; q < Q; ++q) {
    const index_t s = i - g.offset(L::cx(q), L::cy(q), L::cz(q));
    const std::uint8_t sf = flags[s];
    if (cell::streams(sf)) continue;
    const int qb = L::opposite(q);
    // post(x, opposite(q)) of the previous step
    index_t io = i;
#if defined(__CUDA_ARCH__)
    if constexpr (OWN_APART) asm volatile("" : "+l"(io));
#endif
    const R own = odd ? R(f[q * n + io]) : R(f[qb * n + s]);
    const BoundarySlot& b = bt.slot[cell::slot(sf)];
    const R wq = R(L::w(q));
    switch (cell::type(sf)) {
      case cell::Velocity: {
        const R cu = R(L::cx(q)) * b.ux + R(L::cy(q)) * b.uy + R(L::cz(q)) * b.uz;
        fq[q] = own + R(6) * wq * R(b.rho) * cu;
        break;
      }
      case cell::Pressure:
        fq[q] = -own + R(2) * wq * (R(b.rho) - R(1));
        pressure_links |= (1u << q);
        rho_p = R(b.rho);
        break;
      case cell::FreeSlip: {
        const int a = b.normal_axis;
        const int ca = L::c(q, a);
        if (ca == 0 || (L::cx(q) * L::cx(q) + L::cy(q) * L::cy(q) + L::cz(q) * L::cz(q)) == 1) {
          fq[q] = own;  // normal to the wall: reflection is bounce-back
          break;
        }
        const int qm = a == 0 ? L::mirror(q, 0) : (a == 1 ? L::mirror(q, 1) : L::mirror(q, 2));
        // tangential part c_t = c_q - ca e_a; the mirrored population left y = x - c_t
        const index_t y = i - g.offset(L::cx(q) - (a == 0) * ca, L::cy(q) - (a == 1) * ca, L::cz(q) - (a == 2) * ca);
        if (!cell::streams(flags[y])) { fq[q] = own; break; }
        // c_qm is c_q with its normal component reversed; computed, not looked up, so that no table is
        // indexed at run time (that would put the lattice tables and fq in local memory on the GPU).
        const int mx = a == 0 ? -L::cx(q) : L::cx(q), my = a == 1 ? -L::cy(q) : L::cy(q),
                  mz = a == 2 ? -L::cz(q) : L::cz(q);
        if (odd) fq[q] = R(f[L::opposite(qm) * n + y]);
        else fq[q] = R(f[qm * n + y + g.offset(mx, my, mz)]);
        break;
      }
      default:  // no-slip wall (and obstacles)
        fq[q] = own;
        break;
    }
  }
  if (pressure_links) {
    // Anti-bounce-back second-order terms with the cell's own velocity estimate.
    R drho = 0, jx = 0, jy = 0, jz = 0;
CAISSON_UNROLL
    for (int q = 0; q < Q; ++q) {
      drho += fq[q];
      jx += R(L::cx(q)) * fq[q];
      jy += R(L::cy(q)) * fq[q];
      jz += R(L::cz(q)) * fq[q];
    }
    const R inv = R(1) / (R(1) + drho);
    const R ux = jx * inv, uy = jy * inv, uz = jz * inv;
    const R usq = ux * ux + uy * uy + uz * uz;
CAISSON_UNROLL
    for (int q = 1; q < Q; ++q) {
      if (pressure_links & (1u << q)) {
        const R cu = R(L::cx(q)) * ux + R(L::cy(q)) * uy + R(L::cz(q)) * uz;
        fq[q] += R(2) * R(L::w(q)) * rho_p * (R(4.5) * cu * cu - R(1.5) * usq);
      }
    }
  }
}

// Density and velocity (with the half-force shift) of one cell's populations. LEAN, as the coupled collision takes
// them (coupling/psm.hpp): from the pairs' sums P = f_q + f_qbar and differences M = f_q - f_qbar (q odd, qbar = q + 1
// its opposite), the density from the 13 sums and each momentum component from the 9 differences whose direction
// has it, without products (add_c: c_q's components are -1, 0, 1). The pair terms need the same P and M (trt_pair's
// fp and fm, the collision's outputs and G in psm.hpp's solid_collision_nt), so the compiler forms each once: 66
// additions a D3Q27 cell for the moments and the pairs' P and M instead of 103 (the 27 values one by one into each
// sum). The same sums regrouped: round-off.
template <class L, class R, bool LEAN = false>
CAISSON_HD CAISSON_FORCEINLINE void moments(const R* fq, R fx, R fy, R fz, R& rho, R& ux, R& uy, R& uz) {
  R drho, jx, jy, jz;
  if constexpr (LEAN) {
    // (from -0, so that the first term is no addition: -0 + x is x for every x, 0 + x not for x = -0)
    drho = fq[0], jx = R(-0.0), jy = R(-0.0), jz = R(-0.0);
CAISSON_UNROLL
    for (int q = 1; q < L::Q; q += 2) {
      const R P = fq[q] + fq[q + 1], M = fq[q] - fq[q + 1];
      drho += P;
      jx = add_c(jx, L::cx(q), M);
      jy = add_c(jy, L::cy(q), M);
      jz = add_c(jz, L::cz(q), M);
    }
  } else {
    drho = jx = jy = jz = R(0);
CAISSON_UNROLL
    for (int q = 0; q < L::Q; ++q) {
      drho += fq[q];
      jx += R(L::cx(q)) * fq[q];
      jy += R(L::cy(q)) * fq[q];
      jz += R(L::cz(q)) * fq[q];
    }
  }
  rho = R(1) + drho;
  const R inv = R(1) / rho;
  ux = (jx + R(0.5) * fx) * inv;
  uy = (jy + R(0.5) * fy) * inv;
  uz = (jz + R(0.5) * fz) * inv;
}

// Read-only access to the populations of the current step with the boundaries applied: what every
// diagnostic kernel (fields, sums, watchdog, wall forces) starts from.
template <class L, class T>
struct FluidView {
  using R = typename Arith<T>::type;
  const T* f;
  const std::uint8_t* flags;
  BlockGeometry g;
  index_t n;
  int odd;
  BoundaryTable bt;
  R fx, fy, fz;
  CAISSON_HD bool is_fluid(index_t i) const { return cell::type(flags[i]) == cell::Fluid; }
  CAISSON_HD void load(index_t i, R* fq) const { load_populations<L, T, R>(f, flags, g, n, i, flags[i], odd, bt, fq); }
  // Density and velocity of cell i (with the half-force shift); rho = 1, u = 0 where the cell is not fluid.
  CAISSON_HD void macro(index_t i, R& rho, R& ux, R& uy, R& uz) const {
    if (!is_fluid(i)) {
      rho = R(1), ux = uy = uz = R(0);
      return;
    }
    R fq[L::Q];
    load(i, fq);
    moments<L, R>(fq, fx, fy, fz, rho, ux, uy, uz);
  }
  // post(x, q) of the previous step: the population q that left cell i
  CAISSON_HD double post(index_t i, int q) const {
    return odd ? double(f[L::opposite(q) * n + i]) : double(f[q * n + i + g.offset(L::cx(q), L::cy(q), L::cz(q))]);
  }
};

// TRT (or SRT) collision with Guo forcing and optional Smagorinsky LES, in three parts (the coupling's collision uses
// them pair by pair). What the TRT collision of one cell needs besides its populations: the moments (with the share `shift` of the force in
// the half-force velocity shift), the relaxation rates (LES: from the local strain) and Guo's factors.
template <class R>
struct TrtState {
  R rho, ux, uy, uz, drho, usq;
  R lp, lm, gp, gm;  // lambda+, lambda-; Guo's (1 - 1/(2 tau)) per part
  R fx, fy, fz, uF;  // the force (unshifted) and u . F
};

template <class L, class R, bool LES, bool FORCE, bool LEAN = false>
CAISSON_HD CAISSON_FORCEINLINE TrtState<R> trt_state(const R* fq, const CollisionParams<R>& p, R shift) {
  constexpr int Q = L::Q;
  TrtState<R> s;
  s.fx = FORCE ? p.fx : R(0), s.fy = FORCE ? p.fy : R(0), s.fz = FORCE ? p.fz : R(0);
  moments<L, R, LEAN>(fq, shift * s.fx, shift * s.fy, shift * s.fz, s.rho, s.ux, s.uy, s.uz);
  const R rho = s.rho, ux = s.ux, uy = s.uy, uz = s.uz;
  s.drho = rho - R(1);
  s.usq = ux * ux + uy * uy + uz * uz;
  R lp = p.lambda_plus, lm = p.lambda_minus;
  if (LES) {
    // Non-equilibrium momentum flux Q_ab = sum c_a c_b f - (rho/3 delta_ab + rho u_a u_b) (shifted storage).
    R sxx = 0, syy = 0, szz = 0, sxy = 0, sxz = 0, syz = 0;
CAISSON_UNROLL
    for (int q = 1; q < Q; ++q) {
      const R cx = R(L::cx(q)), cy = R(L::cy(q)), cz = R(L::cz(q));
      sxx += cx * cx * fq[q]; syy += cy * cy * fq[q]; szz += cz * cz * fq[q];
      sxy += cx * cy * fq[q]; sxz += cx * cz * fq[q]; syz += cy * cz * fq[q];
    }
    const R third = s.drho / R(3);
    sxx -= third + rho * ux * ux; syy -= third + rho * uy * uy; szz -= third + rho * uz * uz;
    sxy -= rho * ux * uy; sxz -= rho * ux * uz; syz -= rho * uy * uz;
    const R qq = sqrt(sxx * sxx + syy * syy + szz * szz + R(2) * (sxy * sxy + sxz * sxz + syz * syz));
    // tau_eff = tau + 3 (C_S Delta)^2 |S|, |S| = sqrt(2 Q:Q) / (2 rho c_s^2 tau_eff): the quadratic's root.
    const R tau_eff = R(0.5) * (p.tau + sqrt(p.tau * p.tau + R(18) * R(1.4142135623730951) * p.smag_c2 * qq / rho));
    lp = R(-1) / tau_eff;
    lm = p.trt ? R(-1) / (R(0.5) + p.magic / (tau_eff - R(0.5))) : lp;
  }
  s.lp = lp, s.lm = lm;
  s.gp = R(1) + R(0.5) * lp, s.gm = R(1) + R(0.5) * lm;
  s.uF = ux * s.fx + uy * s.fy + uz * s.fz;
  return s;
}

// The collision's increment of the rest population.
template <class L, class R, bool FORCE>
CAISSON_HD CAISSON_FORCEINLINE R trt_rest(R f, const TrtState<R>& s) {
  const R w0 = R(L::w(0));
  const R feq0 = w0 * (s.drho - R(1.5) * s.rho * s.usq);
  return s.lp * (f - feq0) + (FORCE ? s.gp * w0 * (R(-3) * s.uF) : R(0));
}

// The symmetric and antisymmetric increments of the pair q (odd), q + 1 from its populations fq, fqb. LEAN: c . u by
// cdot (no products; the coupled collision's own c . u is then the same value, and its equilibrium with it).
template <class L, class R, bool FORCE, bool LEAN = false>
CAISSON_HD CAISSON_FORCEINLINE void trt_pair(int q, R fq, R fqb, const TrtState<R>& s, R& sym, R& anti) {
  const R w = R(L::w(q));
  const R cx = R(L::cx(q)), cy = R(L::cy(q)), cz = R(L::cz(q));
  const R cu = LEAN ? cdot(L::cx(q), L::cy(q), L::cz(q), s.ux, s.uy, s.uz) : cx * s.ux + cy * s.uy + cz * s.uz;
  const R feq_s = w * (s.drho + s.rho * (R(4.5) * cu * cu - R(1.5) * s.usq));
  const R feq_a = w * s.rho * R(3) * cu;
  const R fp = R(0.5) * (fq + fqb);
  const R fm = R(0.5) * (fq - fqb);
  sym = s.lp * (fp - feq_s);
  anti = s.lm * (fm - feq_a);
  if (FORCE) {
    const R cF = cx * s.fx + cy * s.fy + cz * s.fz;
    sym += s.gp * w * (R(9) * cu * cF - R(3) * s.uF);
    anti += s.gm * w * R(3) * cF;
  }
}

// The collision in place (fq: the cell's populations, shifted storage), with the Guo forcing term; `shift`: the share
// of the force in the half-force velocity shift (1 for the fluid; 1 - B in a partially saturated cell, where only that
// share of the force acts: the coupling scales the forcing term by the same 1 - B).
template <class L, class R, bool LES, bool FORCE>
CAISSON_HD CAISSON_FORCEINLINE void collide_trt(R* fq, const CollisionParams<R>& p, R shift = R(1)) {
  const TrtState<R> s = trt_state<L, R, LES, FORCE>(fq, p, shift);
  fq[0] += trt_rest<L, R, FORCE>(fq[0], s);
CAISSON_UNROLL
  for (int q = 1; q < L::Q; q += 2) {
    R sym, anti;
    trt_pair<L, R, FORCE>(q, fq[q], fq[q + 1], s, sym, anti);
    fq[q] += sym + anti;
    fq[q + 1] += sym - anti;
  }
}

template <class L, class T, class R, int HINT = 0>
CAISSON_HD CAISSON_FORCEINLINE void store_populations(T* __restrict__ f, const BlockGeometry& g, index_t n, index_t i,
                                                      int odd, const R* fq, std::uint32_t step,
                                                      const AaSlots<L::Q>* slots = nullptr) {
  const std::uint32_t key = StoreAs<T>::key(i, step);
CAISSON_UNROLL
  for (int q = 0; q < L::Q; ++q) {
    const T v = StoreAs<T>::make(fq[q], key, q);
    if (slots) store_hint<HINT>(f + (i + slots->store[q]), v);
    else if (odd) store_hint<HINT>(f + (q * n + i + g.offset(L::cx(q), L::cy(q), L::cz(q))), v);
    else store_hint<HINT>(f + (L::opposite(q) * n + i), v);
  }
}

// One fused step for one cell: stream (read with boundaries), collide, write back in place. HINT: the cache hints of
// the populations' loads and stores (load_hint; 0, none, everywhere but an experiment: fluid_solver_impl.hpp, launch).
template <class L, class T, bool LES, bool FORCE, int HINT = 0>
struct StreamCollide {
  using R = typename Arith<T>::type;
  T* f;
  const std::uint8_t* flags;
  BlockGeometry g;
  index_t n;
  int odd;
  CollisionParams<R> p;
  BoundaryTable bt;
  CAISSON_HD void operator()(index_t i) const {
    const std::uint8_t fl = flags[i];
    if (cell::type(fl) != cell::Fluid) return;
    R fq[L::Q];
    load_populations<L, T, R, HINT>(f, flags, g, n, i, fl, odd, bt, fq);
    collide_trt<L, R, LES, FORCE>(fq, p);
    store_populations<L, T, R, HINT>(f, g, n, i, odd, fq, p.step);
  }
};

// Set every cell (boundary and halo cells too) to the equilibrium of (rho, u): the state at step 0.
template <class L, class T>
struct InitEquilibrium {
  T* f;
  index_t n;
  double rho, ux, uy, uz;
  CAISSON_HD void operator()(index_t i) const {
    const double usq = ux * ux + uy * uy + uz * uz;
    for (int q = 0; q < L::Q; ++q) {
      const double cu = L::cx(q) * ux + L::cy(q) * uy + L::cz(q) * uz;
      f[q * n + i] = T(L::w(q) * (rho - 1.0 + rho * (3 * cu + 4.5 * cu * cu - 1.5 * usq)));
    }
  }
};

// Density and velocity of every fluid cell (with the half-force shift); boundary cells get rho = 1, u = 0.
template <class L, class T>
struct Macroscopic {
  using R = typename Arith<T>::type;
  FluidView<L, T> v;
  double* rho;
  double* ux;
  double* uy;
  double* uz;
  CAISSON_HD void operator()(index_t i) const {
    R r, a, b, c;
    v.macro(i, r, a, b, c);
    rho[i] = r; ux[i] = a; uy[i] = b; uz[i] = c;
  }
};

// The fields an in-situ pipeline asked for, over the interior cells in VTK's image order (x fastest), scaled to SI:
// velocity interleaved (3 per cell), density, pressure (rho - 1) ps; cells that are not fluid as FluidView::macro gives
// them (rho = 1, u = 0). A null pointer skips its field.
template <class L, class T>
struct ExportFields {
  using R = typename Arith<T>::type;
  FluidView<L, T> v;
  double* vel;
  double* rho;
  double* p;
  double us, rs, ps;
  CAISSON_HD void operator()(index_t k) const {
    const BlockGeometry& g = v.g;
    const int x = int(k % g.nx), y = int((k / g.nx) % g.ny), z = int(k / (index_t(g.nx) * g.ny));
    const index_t i = g.index(x, y, z);
    R rr, aa, bb, cc;
    v.macro(i, rr, aa, bb, cc);
    const double r = rr, a = aa, b = bb, c = cc;
    if (vel) vel[3 * k] = a * us, vel[3 * k + 1] = b * us, vel[3 * k + 2] = c * us;
    if (rho) rho[k] = r * rs;
    if (p) p[k] = (r - 1.0) * ps;
  }
};

// Sums over fluid cells for monitors: mass, momentum, kinetic energy, and the largest speed.
struct FluidSums {
  double mass = 0, mx = 0, my = 0, mz = 0, kinetic = 0, max_speed = 0, cells = 0;
  CAISSON_HD FluidSums& operator+=(const FluidSums& o) {
    mass += o.mass; mx += o.mx; my += o.my; mz += o.mz; kinetic += o.kinetic; cells += o.cells;
    max_speed = max_speed > o.max_speed ? max_speed : o.max_speed;
    return *this;
  }
};

// A sub-box of the interior, [x0, x1) x [y0, y1) x [z0, z1) in block coordinates.
struct CellBox {
  int x0 = 0, y0 = 0, z0 = 0, x1 = 0, y1 = 0, z1 = 0;
  CAISSON_HD index_t count() const { return index_t(x1 - x0) * (y1 - y0) * (z1 - z0); }
  CAISSON_HD void coords(index_t k, int& x, int& y, int& z) const {
    const int w = x1 - x0, h = y1 - y0;
    x = x0 + int(k % w);
    y = y0 + int((k / w) % h);
    z = z0 + int(k / (index_t(w) * h));
  }
};

template <class L, class T>
struct SumRegion {
  using R = typename Arith<T>::type;
  FluidView<L, T> v;
  CellBox box;
  CAISSON_HD FluidSums operator()(index_t k) const {
    FluidSums s;
    int x, y, z;
    box.coords(k, x, y, z);
    const index_t i = v.g.index(x, y, z);
    if (!v.is_fluid(i)) return s;
    R fq[L::Q];
    v.load(i, fq);
    // Mass from the exact sum of the stored (shifted) populations, so that conservation is seen to round-off.
    double drho = 0;
    for (int q = 0; q < L::Q; ++q) drho += double(fq[q]);
    R r, ux, uy, uz;
    moments<L, R>(fq, v.fx, v.fy, v.fz, r, ux, uy, uz);
    s.mass = 1.0 + drho;
    s.mx = double(r) * ux; s.my = double(r) * uy; s.mz = double(r) * uz;
    const double u2 = double(ux) * ux + double(uy) * uy + double(uz) * uz;
    s.kinetic = 0.5 * double(r) * u2;
    s.max_speed = sqrt(u2);
    s.cells = 1;
    return s;
  }
};

// Watchdog: the worst cells of the fluid, found by one cheap reduction (every k steps).
struct WatchStats {
  double nonfinite = 0;                // number of cells with a NaN or Inf moment
  index_t first_nonfinite = -1;        // the lowest such cell index
  double max_speed = 0;
  index_t max_speed_cell = -1;
  double rho_min = 1e300, rho_max = -1e300;
  index_t rho_min_cell = -1, rho_max_cell = -1;
  CAISSON_HD WatchStats& operator+=(const WatchStats& o) {
    nonfinite += o.nonfinite;
    if (o.first_nonfinite >= 0 && (first_nonfinite < 0 || o.first_nonfinite < first_nonfinite))
      first_nonfinite = o.first_nonfinite;
    if (o.max_speed > max_speed || (o.max_speed == max_speed && o.max_speed_cell >= 0 && o.max_speed_cell < max_speed_cell)) {
      max_speed = o.max_speed; max_speed_cell = o.max_speed_cell;
    }
    if (o.rho_min < rho_min) { rho_min = o.rho_min; rho_min_cell = o.rho_min_cell; }
    if (o.rho_max > rho_max) { rho_max = o.rho_max; rho_max_cell = o.rho_max_cell; }
    return *this;
  }
};

template <class L, class T>
struct WatchCheck {
  using R = typename Arith<T>::type;
  FluidView<L, T> v;
  CAISSON_HD WatchStats operator()(index_t i) const {
    WatchStats s;
    if (!v.is_fluid(i)) return s;
    R fq[L::Q];
    v.load(i, fq);
    R r, ux, uy, uz;
    moments<L, R>(fq, v.fx, v.fy, v.fz, r, ux, uy, uz);
    const double u = sqrt(double(ux) * ux + double(uy) * uy + double(uz) * uz);
    if (!(u == u) || !(r == r) || u > 1e300 || double(r) > 1e300 || double(r) < -1e300) {  // NaN or Inf
      s.nonfinite = 1;
      s.first_nonfinite = i;
      return s;
    }
    s.max_speed = u; s.max_speed_cell = i;
    s.rho_min = s.rho_max = r;
    s.rho_min_cell = s.rho_max_cell = i;
    return s;
  }
};

struct Force3 {
  double x = 0, y = 0, z = 0;
  CAISSON_HD Force3& operator+=(const Force3& o) { x += o.x; y += o.y; z += o.z; return *this; }
};

// Momentum exchange: the force the fluid exerts on the wall and moving-wall cells of one boundary slot,
// summed over every link that crosses from a fluid cell into such a cell.
template <class L, class T>
struct BoundaryForce {
  using R = typename Arith<T>::type;
  FluidView<L, T> v;
  int slot;
  bool less_rest = false;  // leave out the fluid at rest (rho0 = 1: 2 w_q per link): no cancellation in the sum
  CAISSON_HD Force3 operator()(index_t i) const {
    Force3 F;
    if (!v.is_fluid(i) || !(v.flags[i] & cell::kNearBoundary)) return F;
    R fq[L::Q];
    v.load(i, fq);
    for (int q = 1; q < L::Q; ++q) {
      const std::uint8_t sf = v.flags[i - v.g.offset(L::cx(q), L::cy(q), L::cz(q))];
      const int t = cell::type(sf);
      if ((t != cell::Wall && t != cell::Velocity) || cell::slot(sf) != slot) continue;
      // Momentum given to the fluid by the link: c_q f_q(x) - c_qb f*_qb(x) = c_q (f_q + f*_qb), unshifted;
      // f*_qb(x) is the population that left x into the wall.
      const double m = double(fq[q]) + v.post(i, L::opposite(q)) + (less_rest ? 0.0 : 2.0 * L::w(q));
      F.x -= L::cx(q) * m; F.y -= L::cy(q) * m; F.z -= L::cz(q) * m;
    }
    return F;
  }
};

// Halo exchange. fill: ghost cell <- all populations of its source cell (before an odd step).
// give_back: the populations an odd step wrote into a halo cell go to the cell it images (after an odd step).
struct HaloCopy {
  index_t dst, src;
  std::uint32_t mask;  // populations to copy
};
template <class L, class T>
struct HaloExchange {
  T* f;
  index_t n;
  const HaloCopy* list;
  CAISSON_HD void operator()(index_t k) const {
    const HaloCopy c = list[k];
CAISSON_UNROLL
    for (int q = 0; q < L::Q; ++q)
      if (c.mask & (1u << q)) f[q * n + c.dst] = f[q * n + c.src];
  }
};

// Halo exchange with other ranks: the populations of a list of cells (and of each the populations its mask names)
// packed into one message and unpacked from one. On the backend a message is the list of its values' places in the
// population array, population by population (q-major), so that consecutive values lie one row of cells apart in
// one array and not Q arrays apart.
struct HaloLink {
  index_t cell;
  std::uint32_t mask;  // populations of the cell in the message
};
template <class T>
struct PackHalo {
  const T* f;
  const index_t* at;
  T* out;
  CAISSON_HD void operator()(index_t k) const { out[k] = f[at[k]]; }
};
template <class T>
struct UnpackHalo {
  T* f;
  const index_t* at;
  const T* in;
  CAISSON_HD void operator()(index_t k) const { f[at[k]] = in[k]; }
};

}  // namespace caisson
