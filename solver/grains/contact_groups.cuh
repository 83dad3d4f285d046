#pragma once
// CUDA only: ContactForces (kernels.hpp) with a group of G lanes per particle (G = 8, 16 or 32; 32 is one warp).
// The per-thread kernel spends its time waiting: each thread walks its 27 neighbour cells one after the other,
// every candidate a chain of dependent loads (cell_start -> sorted id -> position), and a 1e4-sphere bed is only
// 2.4 warps per multiprocessor of an H100. Here the lanes of a group take the neighbour cells and the candidates
// side by side, so a 1e4 bed is 1e4 warps (G = 32) and each particle waits for about one chain, not ~30.
//
// The same contacts, the same slots, the same sums in the same order as ContactForces::operator():
//  * cells: lane l of the group takes neighbour cell (chunk * G + l), numbered (oz + 1) * 9 + (oy + 1) * 3 + (ox + 1)
//    as the nested loops visit them, and ContactForces::neighbour_cell decides it (the same skipping); an
//    inclusive scan of the cells' counts over the group lays the chunk's candidates out in visiting order
//    (cell by cell, each cell in sorted order);
//  * candidates: in rounds of G, candidate t of the chunk goes to lane t % G; a ballot of the lanes that touch and
//    a popcount of the lower lanes give each contact its rank, and slot = contacts before the round + rank: the
//    slot the serial loop gives it;
//  * walls: planes then boxes, wall w to lane w % G, the same way;
//  * sums: each contact stages its force, torque, |F| and overlap ratio in shared memory at its rank; lanes 0..7
//    of the group then add one component each over the round's contacts in rank order (lane 7 takes the maximum
//    of the ratios), which is the serial loop's order for every component; the running sums stay in those lanes.
// The physics (sphere_touch, plane_touch, box_touch, contact, store, finish) is ContactForces' own.
// With the neighbour list (LIST: ContactForces::list set) the candidates are the particle's listed partners instead
// of its cells' particles: listed partner t to lane t % G in rounds of G, the list's order, as the functor's
// particle<BATCH, false, true> takes them (the same slots and sums), and the walls right after them.
//
// Every loop that holds a shuffle, ballot or __syncwarp runs the same number of times in every lane of the warp
// (group-uniform counts are made warp-uniform with a maximum over the warp), so the full-warp masks are exact;
// groups past the last particle take part with nothing to do, and a warp with no particle at all returns whole.
#include "backend/cuda_check.hpp"
#include "backend/exec_cuda.cuh"
#include "grains/kernels.hpp"

namespace caisson {

constexpr int kContactBlock = 128;  // threads a block (4 warps); no block-wide barrier: the warps are independent

template <int G>
struct ContactStage {  // one group's shared memory
  static constexpr int kComponents = 8;  // F.x F.y F.z T.x T.y T.z |F| ratio
  double v[kComponents][G + 1];          // [component][rank]; + 1: lanes 0..7 read 8 rows without bank conflicts
  int pre[G];                            // exclusive prefix of the chunk's cell counts
  int start[G];                          // first sorted index of each cell of the chunk
  int hp[kHistorySlots];                 // the particle's old partners (old_spring searches them for each contact)
};

__device__ __forceinline__ int warp_max(int v) {  // every lane of the warp
  for (int o = 16; o > 0; o >>= 1) {
    const int u = __shfl_xor_sync(0xffffffffu, v, o);
    v = v > u ? v : u;
  }
  return v;
}

// The contacts of one round (a lane's candidate: `hit` with its Touch), staged and summed; returns the group's
// contact count after the round. acc: this lane's running component (lanes 0..7).
template <int G>
__device__ __forceinline__ int contact_round(const ContactForces& k, ContactStage<G>& S, index_t i,
                                             const ContactForces::Self& self, bool hit, const ContactForces::Touch& t,
                                             int box, int slot, int l, int shift, double& acc) {
  const unsigned ballot = __ballot_sync(0xffffffffu, hit);
  const unsigned mine = G == 32 ? ballot : (ballot >> shift) & ((1u << G) - 1u);
  const int rank = __popc(mine & ((1u << l) - 1u));
  const int hits = __popc(mine);
  if (hit) {
    Vec3 xi;
    const ContactResult c = k.contact(S.hp, i, t, slot + rank, xi);
    const Vec3 fc = c.fn + c.ft;
    S.v[0][rank] = fc.x;
    S.v[1][rank] = fc.y;
    S.v[2][rank] = fc.z;
    S.v[3][rank] = c.torque.x;
    S.v[4][rank] = c.torque.y;
    S.v[5][rank] = c.torque.z;
    S.v[6][rank] = length(fc);
    S.v[7][rank] = t.overlap / t.dmin;
    k.store(i, slot + rank, self, t, c, xi);
    if (box >= 0) k.box_force[i * kMaxBoxes + box] = -fc;
  } else if (box >= 0) {
    k.box_force[i * kMaxBoxes + box] = Vec3{};
  }
  __syncwarp();
  if (l < ContactStage<G>::kComponents)
    for (int h = 0; h < hits; ++h) {
      const double x = S.v[l][h];
      if (l == 7) acc = acc > x ? acc : x;  // worst = worst > ratio ? worst : ratio
      else acc += x;
    }
  __syncwarp();  // the stage is read before the next round writes it
  return slot + hits;
}

template <int G, bool LIST>
__global__ void __launch_bounds__(kContactBlock) contact_forces_groups(const ContactForces k, index_t n) {
  static_assert(G == 8 || G == 16 || G == 32, "a power of two from 8 (the 8 summed components) to 32 lanes");
  constexpr int kGroups = kContactBlock / G;
  constexpr int kCells = 27, kChunks = (kCells + G - 1) / G;
  __shared__ ContactStage<G> stage[kGroups];
  const int gb = threadIdx.x / G;                // group in the block
  const int l = threadIdx.x % G;                 // lane in the group
  const int shift = (threadIdx.x & 31) / G * G;  // the group's first lane in the warp
  const index_t first = static_cast<index_t>(blockIdx.x) * kGroups;
  if (first + (threadIdx.x / 32) * (32 / G) >= n) return;  // the whole warp has no particle (warp-uniform)
  const index_t gi = first + gb;
  const bool active = gi < n;
  const index_t i = active ? gi : 0;  // an idle group reads particle 0 and writes nothing
  ContactStage<G>& S = stage[gb];

  const ContactForces::Self self = k.self(i);
  for (int s = l; s < kHistorySlots; s += G) S.hp[s] = k.hist_partner_old[i * kHistorySlots + s];
  double acc = 0;  // lanes 0..7: F.x F.y F.z T.x T.y T.z, |F| sum, worst ratio (all start at 0, as in the loop)
  int slot = 0;
  const ContactForces::Touch none{};

  const int walls = k.walls.nplanes + k.walls.nboxes;  // the same in every lane
  auto wall_touch = [&](int w, ContactForces::Touch& t, int& box) {  // wall w: planes, then boxes
    if (w < k.walls.nplanes) return k.plane_touch(self, w, t);
    box = w - k.walls.nplanes;
    return k.box_touch(self, box, t);
  };
  int spheres = 0;
  if constexpr (LIST) {
    // The walls take the lanes after the last listed partner (the serial order: spheres, planes, boxes, so the same
    // slots), not rounds of their own: 12 partners and a plane are two rounds of 8 lanes, not three.
    const int m = active ? k.list_count[i] : 0;
    const int total = active ? m + walls : 0;
    const int* row = k.list + k.lslot<false>(i, 0);
    if (active && l < ContactForces::kSpringLines) k.prefetch_springs(i, l);
    const int mine = (total + G - 1) / G;
    const int rounds = G == 32 ? mine : warp_max(mine);
    __syncwarp();  // publishes S.hp before the first contact reads it
    for (int r = 0; r < rounds; ++r) {
      const int c = r * G + l;
      bool hit = false;
      int box = -1;
      ContactForces::Touch t = none;
      if (c < m) {
        const int j = row[c];
        k.prefetch_partner(j);
        hit = k.sphere_touch(self, j, t);
      }
      else if (c < total) hit = wall_touch(c - m, t, box);
      const unsigned sb = __ballot_sync(0xffffffffu, hit && c < m);
      spheres += __popc(G == 32 ? sb : (sb >> shift) & ((1u << G) - 1u));
      slot = contact_round<G>(k, S, i, self, hit, t, box, slot, l, shift, acc);
    }
  }
  const ContactForces::Neighbourhood h = LIST ? ContactForces::Neighbourhood{} : k.neighbourhood(self);
  for (int chunk = 0; chunk < (LIST ? 0 : kChunks); ++chunk) {
    const int cid = chunk * G + l;
    int start = 0, count = 0;
    if (active && cid < kCells) {
      const int cell = k.neighbour_cell(h, cid / 9 - 1, cid / 3 % 3 - 1, cid % 3 - 1);
      if (cell >= 0) {
        start = k.cell_start[cell];
        count = k.cell_start[cell + 1] - start;
      }
    }
    int inclusive = count;
    for (int d = 1; d < G; d <<= 1) {
      const int u = __shfl_up_sync(0xffffffffu, inclusive, d, G);
      if (l >= d) inclusive += u;
    }
    const int total = __shfl_sync(0xffffffffu, inclusive, G - 1, G);
    S.pre[l] = inclusive - count;  // the previous chunk's readers finished at its last round's __syncwarp
    S.start[l] = start;
    __syncwarp();  // also publishes S.hp before the first contact reads it
    const int mine = (total + G - 1) / G;
    const int rounds = G == 32 ? mine : warp_max(mine);
    for (int r = 0; r < rounds; ++r) {
      const int c = r * G + l;
      bool hit = false;
      ContactForces::Touch t = none;
      if (c < total) {
        int at = 0;  // the last cell of the chunk whose prefix is <= c: it holds candidate c
        for (int step = G / 2; step > 0; step >>= 1)
          if (S.pre[at + step] <= c) at += step;
        const int j = k.sorted_ids[S.start[at] + (c - S.pre[at])];
        if (j != i) hit = k.sphere_touch(self, j, t);
      }
      slot = contact_round<G>(k, S, i, self, hit, t, -1, slot, l, shift, acc);
    }
  }
  if constexpr (!LIST) {
    spheres = slot;
    for (int r = 0; r * G < walls; ++r) {
      const int w = r * G + l;
      bool hit = false;
      int box = -1;
      ContactForces::Touch t = none;
      if (active && w < walls) hit = wall_touch(w, t, box);
      slot = contact_round<G>(k, S, i, self, hit, t, box, slot, l, shift, acc);
    }
  }

  // Gather the sums into lane 0 of the group (every lane of the warp shuffles).
  double sum[ContactStage<G>::kComponents];
  for (int c = 0; c < ContactStage<G>::kComponents; ++c) sum[c] = __shfl_sync(0xffffffffu, acc, c, G);
  if (!active) return;
  for (int s = l; s < kHistorySlots; s += G)
    if (s >= slot) k.clear_slot(i, s);
  if (l == 0)
    k.finish(i, self, Vec3{sum[0], sum[1], sum[2]}, Vec3{sum[3], sum[4], sum[5]}, sum[6], sum[7], spheres);
}

// Launch for n particles with G lanes each (G = 8, 16 or 32), into `stream` (grains_cuda.cu: CudaExec's current one).
inline void launch_contact_groups(const ContactForces& k, index_t n, int G, cudaStream_t stream) {
  if (n <= 0) return;
  const int groups = kContactBlock / G;
  const unsigned blocks = static_cast<unsigned>((n + groups - 1) / groups);
  if (k.list) {
    if (G == 8) contact_forces_groups<8, true><<<blocks, kContactBlock, 0, stream>>>(k, n);
    else if (G == 16) contact_forces_groups<16, true><<<blocks, kContactBlock, 0, stream>>>(k, n);
    else contact_forces_groups<32, true><<<blocks, kContactBlock, 0, stream>>>(k, n);
  } else {
    if (G == 8) contact_forces_groups<8, false><<<blocks, kContactBlock, 0, stream>>>(k, n);
    else if (G == 16) contact_forces_groups<16, false><<<blocks, kContactBlock, 0, stream>>>(k, n);
    else contact_forces_groups<32, false><<<blocks, kContactBlock, 0, stream>>>(k, n);
  }
  CAISSON_CUDA_CHECK(cudaGetLastError());
}

// The functor (one thread per particle) in blocks of 64 with its registers capped for MIN_BLOCKS (8, 10 or 12) such
// blocks a multiprocessor: the same code as for_each's launch of it, more warps to hide the loads' latency
// (CAISSON_DEM_MIN_BLOCKS). On the current stream (CudaExec::stream). One kernel for each way through the candidates
// (ContactPath), so that the default way carries no other's code.
template <class F>
inline void launch_bounded_functor(const F& f, index_t n, int min_blocks) {
  if (min_blocks == 8) CudaExec::for_each_bounded<8, 64>(n, f);
  else if (min_blocks == 10) CudaExec::for_each_bounded<10, 64>(n, f);
  else CudaExec::for_each_bounded<12, 64>(n, f);
}
// The neighbour list's ways (ContactForces::list): also with min_blocks 0, uncapped as for_each launches the functor,
// whose own operator() does not take them.
template <class F>
inline void launch_list_functor(const F& f, index_t n, int min_blocks) {
  if (min_blocks == 0) CudaExec::for_each(n, f, 64);
  else launch_bounded_functor(f, n, min_blocks);
}
// The list's ways, SM: its history and list slot-major (ContactForces::slot_n, set only with the list).
template <bool SM>
inline void launch_list_ways(const ContactForces& k, index_t n, int min_blocks) {
  if (k.batch) launch_list_functor(ContactPath<true, false, true, SM>{k}, n, min_blocks);
  else launch_list_functor(ContactPath<false, false, true, SM>{k}, n, min_blocks);
}
inline void launch_contact_functor_bounded(const ContactForces& k, index_t n, int min_blocks) {
  const bool filter = k.sorted_xr != nullptr;
  if (k.list) {
    if (k.slot_n) launch_list_ways<true>(k, n, min_blocks);
    else launch_list_ways<false>(k, n, min_blocks);
  } else if (k.batch) {
    if (filter) launch_bounded_functor(ContactPath<true, true>{k}, n, min_blocks);
    else launch_bounded_functor(ContactPath<true, false>{k}, n, min_blocks);
  } else {
    if (filter) launch_bounded_functor(ContactPath<false, true>{k}, n, min_blocks);
    else launch_bounded_functor(ContactPath<false, false>{k}, n, min_blocks);
  }
}

}  // namespace caisson
