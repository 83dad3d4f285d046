#include "domain/setup.hpp"
#include <algorithm>
#include <cstdlib>
#include <cmath>
#include <fmt/format.h>
#include "core/error.hpp"

namespace caisson {

namespace {

int lattice_q(LatticeKind k) { return k == LatticeKind::D3Q27 ? 27 : 19; }

int cell_type_of(BcType t) {
  switch (t) {
    case BcType::NoSlip: return cell::Wall;
    case BcType::FreeSlip: return cell::FreeSlip;
    case BcType::Velocity: return cell::Velocity;
    case BcType::Pressure: return cell::Pressure;
  }
  return cell::Wall;
}

}  // namespace

size_t PeerHalo::values(int q) const {
  size_t v = 0;
  for (const HaloLink& l : links) v += size_t(__builtin_popcount(l.mask & ((q == 32) ? 0xffffffffu : ((1u << q) - 1u))));
  return v;
}

namespace {

// One halo cell of a block that images a cell of the grid: ghosts of periodic axes and of the faces between
// blocks (the same rule as the single block's, read in global coordinates: a halo cell outside the grid only along
// periodic axes, or inside it, is a ghost of its wrapped image; one also outside a closed face is not filled but
// returns what odd steps write into it).
struct HaloEntry {
  index_t halo;      // in the block
  int owner;         // rank of the image
  index_t image;     // in the owner's block
  bool fill;
  std::uint32_t fill_mask;  // populations the next odd step can read (the ghosts of other ranks get only these)
  std::uint32_t give_back;  // populations returned after odd steps
};

template <class F>
void for_each_halo(const Decomposition& d, int r, const std::array<bool, 3>& periodic, int Q, F&& f) {
  const BlockGeometry g = d.block(r);
  const int n[3] = {g.nx, g.ny, g.nz}, o[3] = {g.ox, g.oy, g.oz};
  for (int z = -1; z <= g.nz; ++z)
    for (int y = -1; y <= g.ny; ++y)
      for (int x = -1; x <= g.nx; ++x) {
        const int c[3] = {x, y, z};
        bool out_ghost = false, out_wall = false;
        int w[3];
        for (int a = 0; a < 3; ++a) {
          const int G = c[a] + o[a], N = d.global[size_t(a)];
          w[a] = G;
          if (c[a] >= 0 && c[a] < n[a]) continue;
          if (G >= 0 && G < N) out_ghost = true;  // a face between blocks
          else if (periodic[a]) out_ghost = true, w[a] = (G + N) % N;
          else out_wall = true;
        }
        if (!out_ghost) continue;
        HaloEntry e;
        e.halo = g.index(x, y, z);
        e.owner = d.owner(w[d.axis]);
        const BlockGeometry go = d.block(e.owner);
        e.image = go.index(w[0] - go.ox, w[1] - go.oy, w[2] - go.oz);
        e.fill = !out_wall;
        // An odd step reads population q of a ghost h from the cell it streams into, h - c_q (interior), and a
        // free-slip reflection reads it where h - c_q is the free-slip cell (only domain faces are free-slip: outside
        // the grid along a closed axis). An odd step writes population q into h from h - c_q (interior).
        e.give_back = e.fill_mask = 0;
        for (int q = 1; q < Q; ++q) {
          const int t[3] = {x - D3Q27::cx(q), y - D3Q27::cy(q), z - D3Q27::cz(q)};
          if (g.interior(t[0], t[1], t[2])) {
            e.give_back |= 1u << q;
            e.fill_mask |= 1u << q;
            continue;
          }
          bool in_block = true, closed_face = false;
          for (int a = 0; a < 3; ++a) {
            if (t[a] < -1 || t[a] > n[a]) in_block = false;
            const int G = t[a] + o[a];
            if (!periodic[a] && (G < 0 || G >= d.global[size_t(a)])) closed_face = true;
          }
          if (in_block && closed_face) e.fill_mask |= 1u << q;
        }
        f(e);
      }
}

// The ranks whose halo may image this block's cells (the neighbours along the split axis, across the periodic
// wrap too), this rank excluded.
std::vector<int> halo_neighbours(const Decomposition& d, bool periodic_split) {
  std::vector<int> out;
  const int R = d.ranks(), r = d.rank;
  for (int k : {r - 1, r + 1}) {
    int p = k;
    if (p < 0 || p >= R) {
      if (!periodic_split) continue;
      p = (p + R) % R;
    }
    if (p != r && std::find(out.begin(), out.end(), p) == out.end()) out.push_back(p);
  }
  return out;
}

PeerHalo& peer_entry(std::vector<PeerHalo>& v, int peer) {
  for (PeerHalo& p : v)
    if (p.peer == peer) return p;
  v.push_back(PeerHalo{peer, {}});
  return v.back();
}

}  // namespace

void finalize_setup(FluidSetup& s) {
  const BlockGeometry& g = s.geometry;
  const int Q = lattice_q(s.lattice);
  if (s.decomposition.global[0] == 0) s.decomposition = single_block({{g.nx, g.ny, g.nz}});
  const Decomposition& d = s.decomposition;
  // Halo cells that image a fluid cell of another block stream as ghosts.
  for (int z = -1; z <= g.nz; ++z)
    for (int y = -1; y <= g.ny; ++y)
      for (int x = -1; x <= g.nx; ++x) {
        std::uint8_t& fl = s.flags[g.index(x, y, z)];
        if (!g.interior(x, y, z) && cell::type(fl) == cell::Fluid) fl = cell::make(cell::Ghost, 0);
      }
  // Near-boundary bit: a fluid cell with a neighbour whose populations do not stream.
  for (int z = 0; z < g.nz; ++z)
    for (int y = 0; y < g.ny; ++y)
      for (int x = 0; x < g.nx; ++x) {
        index_t i = g.index(x, y, z);
        std::uint8_t& fl = s.flags[i];
        if (cell::type(fl) != cell::Fluid) continue;
        fl &= ~cell::kNearBoundary;
        for (int q = 1; q < Q; ++q) {
          index_t j = i - g.offset(D3Q27::cx(q), D3Q27::cy(q), D3Q27::cz(q));
          if (!cell::streams(s.flags[j])) { fl |= cell::kNearBoundary; break; }
        }
      }
  // Halo lists: every halo cell outside the interior only along periodic axes (or towards another block) is a
  // ghost of its wrapped image; halo cells outside along such an axis and a wall axis also return what odd
  // steps write into them (needed by free-slip reflections next to periodic edges). Each ghost is filled with the
  // populations the next odd step can read (fill_mask: 9 of 27 on a face, D3Q27), by local copies where its image is
  // on this rank (before: every population, three times the copies; at 256^3 the copies along x, one cell per row,
  // cost more than their share of the step), else by messages, built from both sides in the ghost-holder's halo
  // order.
  // CAISSON_HALO_FILL_ALL=1: every population of every local ghost, as before the masks (for comparisons).
  const char* fa = std::getenv("CAISSON_HALO_FILL_ALL");
  const bool fill_all = fa && fa[0] == '1';
  s.fill_ghosts.clear();
  s.return_ghosts.clear();
  s.send_fill.clear(), s.recv_fill.clear(), s.send_return.clear(), s.recv_return.clear();
  const std::uint32_t all = (Q == 32) ? 0xffffffffu : ((1u << Q) - 1u);
  for_each_halo(d, d.rank, s.periodic, Q, [&](const HaloEntry& e) {
    if (e.owner == d.rank) {
      if (e.fill && fill_all) s.fill_ghosts.push_back({e.halo, e.image, all});
      else if (e.fill && e.fill_mask) s.fill_ghosts.push_back({e.halo, e.image, e.fill_mask});
      if (e.give_back) s.return_ghosts.push_back({e.image, e.halo, e.give_back});
      return;
    }
    if (e.fill && e.fill_mask) peer_entry(s.recv_fill, e.owner).links.push_back({e.halo, e.fill_mask});
    if (e.give_back) peer_entry(s.send_return, e.owner).links.push_back({e.halo, e.give_back});
  });
  for (int p : halo_neighbours(d, s.periodic[size_t(d.axis)]))
    for_each_halo(d, p, s.periodic, Q, [&](const HaloEntry& e) {
      if (e.owner != d.rank) return;
      if (e.fill && e.fill_mask) peer_entry(s.send_fill, p).links.push_back({e.image, e.fill_mask});
      if (e.give_back) peer_entry(s.recv_return, p).links.push_back({e.image, e.give_back});
    });
}

FluidSetup make_box_setup(int nx, int ny, int nz, std::array<bool, 3> periodic, LatticeKind lattice) {
  return make_box_setup(single_block({{nx, ny, nz}}), periodic, lattice);
}

FluidSetup make_box_setup(const Decomposition& d, std::array<bool, 3> periodic, LatticeKind lattice) {
  FluidSetup s;
  s.lattice = lattice;
  s.periodic = periodic;
  s.decomposition = d;
  s.geometry = d.block();
  const BlockGeometry& g = s.geometry;
  s.flags.assign(g.cells(), cell::make(cell::Wall, 0));
  s.slot_names.assign(BoundaryTable::kSlots, "");
  s.slot_names[0] = "no-slip walls";
  const int o[3] = {g.ox, g.oy, g.oz};
  for (int z = -1; z <= g.nz; ++z)
    for (int y = -1; y <= g.ny; ++y)
      for (int x = -1; x <= g.nx; ++x) {
        int c[3] = {x, y, z};
        bool out_wall = false, out_any = false;
        for (int a = 0; a < 3; ++a) {  // in global coordinates
          const int G = c[a] + o[a], N = d.global[size_t(a)];
          bool out = G < 0 || G >= N;
          out_any |= out;
          out_wall |= out && !periodic[a];
        }
        index_t i = g.index(x, y, z);
        if (!out_any) s.flags[i] = cell::make(cell::Fluid, 0);  // (a halo cell of it becomes a ghost)
        else if (!out_wall) s.flags[i] = cell::make(cell::Ghost, 0);
      }
  finalize_setup(s);
  return s;
}

FluidSetup make_fluid_setup(const Scene& scene) {
  const LatticeScene& L = scene.lattice;
  return make_fluid_setup(scene, single_block({{L.nx, L.ny, L.nz}}));
}

FluidSetup make_fluid_setup(const Scene& scene, const Decomposition& d) {
  const LatticeScene& L = scene.lattice;
  if (d.global[0] != L.nx || d.global[1] != L.ny || d.global[2] != L.nz)
    throw InputError(fmt::format("{}: decomposition of {} x {} x {} cells for a grid of {} x {} x {}", scene.file,
                                 d.global[0], d.global[1], d.global[2], L.nx, L.ny, L.nz));
  if (scene.boundaries.size() + 2 > BoundaryTable::kSlots)
    throw InputError(fmt::format("{}: boundary: at most {} [[boundary]] entries are supported", scene.file,
                                 BoundaryTable::kSlots - 2));
  FluidSetup s = make_box_setup(d, scene.periodic, scene.fluid.lattice);
  s.collision = scene.fluid.collision;
  s.tau = L.tau;
  s.magic = scene.fluid.magic;
  s.solid_operator = scene.coupling.solid_operator;
  s.psm_weighting = scene.coupling.weighting;
  s.overlap_samples = scene.coupling.overlap_samples;
  s.remap_distance = scene.coupling.remap_distance_cells;
  s.les = scene.fluid.les;
  s.smagorinsky_constant = scene.fluid.smagorinsky_constant;
  s.body_force = L.body_force;
  s.initial_density = L.initial_density;
  s.initial_velocity = L.initial_velocity;
  const BlockGeometry& g = s.geometry;
  const int n[3] = {L.nx, L.ny, L.nz};
  const int o[3] = {g.ox, g.oy, g.oz};  // the block in the grid: every rule below reads global coordinates

  // Boundary slots.
  for (size_t k = 0; k < scene.boundaries.size(); ++k) {
    const BoundarySpec& b = scene.boundaries[k];
    BoundarySlot& bs = s.boundaries.slot[k + 1];
    Vec3 u = (1.0 / L.velocity_scale()) * b.velocity_m_s;
    bs.ux = float(u.x); bs.uy = float(u.y); bs.uz = float(u.z);
    bs.rho = b.type == BcType::Pressure ? float(L.density_from_pressure(b.pressure_Pa)) : 1.0f;
    bs.normal_axis = static_cast<int>(b.face) / 2;
    s.slot_names[k + 1] = fmt::format("boundary {} {} ({})", k, to_string(b.face), to_string(b.type));
  }
  s.slot_names[kObstacleSlot] = "obstacles";

  // Halo cells outside exactly one wall face take that face's condition (the last matching entry wins, so a
  // patch listed after a whole-face entry overrides it); edges and corners between two wall faces stay no-slip.
  for (int z = -1; z <= g.nz; ++z)
    for (int y = -1; y <= g.ny; ++y)
      for (int x = -1; x <= g.nx; ++x) {
        int c[3] = {x + o[0], y + o[1], z + o[2]};
        int faces = 0, face = -1;
        for (int a = 0; a < 3; ++a) {
          if (scene.periodic[a]) continue;
          if (c[a] < 0) { ++faces; face = 2 * a; }
          if (c[a] >= n[a]) { ++faces; face = 2 * a + 1; }
        }
        if (faces != 1) continue;
        // Centre of the cell projected onto the face, clamped into the domain, in metres.
        Vec3 p;
        for (int a = 0; a < 3; ++a) {
          int cc = c[a] < 0 ? 0 : (c[a] >= n[a] ? n[a] - 1 : c[a]);
          if (scene.periodic[a]) cc = (c[a] + n[a]) % n[a];
          p[a] = (cc + 0.5) * L.dx_m;
        }
        for (size_t k = 0; k < scene.boundaries.size(); ++k) {
          const BoundarySpec& b = scene.boundaries[k];
          if (static_cast<int>(b.face) != face) continue;
          if (b.limited) {
            bool inside = true;
            for (int a = 0; a < 3; ++a) {
              if (a == face / 2) continue;
              double lo = std::min(b.from_m[a], b.to_m[a]), hi = std::max(b.from_m[a], b.to_m[a]);
              if (p[a] < lo || p[a] > hi) inside = false;
            }
            if (!inside) continue;
          }
          s.flags[g.index(x, y, z)] = cell::make(cell_type_of(b.type), int(k + 1));
        }
      }
  // Obstacles: fluid cells whose centres lie inside a box become no-slip.
  // Obstacles and a fixed bucket wall are no-slip cells; a free wall is a moving box of the coupling instead.
  std::vector<ObstacleBox> boxes = scene.obstacles;
  if (scene.wall.present && !scene.wall.free) boxes.push_back(ObstacleBox{scene.wall.min_m, scene.wall.max_m});
  // Cells of the grid's interior only, the halo cells that image another block's cells included.
  for (const ObstacleBox& b : boxes)
    for (int z = -1; z <= g.nz; ++z)
      for (int y = -1; y <= g.ny; ++y)
        for (int x = -1; x <= g.nx; ++x) {
          const int X = x + o[0], Y = y + o[1], Z = z + o[2];
          if (X < 0 || X >= L.nx || Y < 0 || Y >= L.ny || Z < 0 || Z >= L.nz) continue;
          double cx = (X + 0.5) * L.dx_m, cy = (Y + 0.5) * L.dx_m, cz = (Z + 0.5) * L.dx_m;
          if (cx >= b.min_m.x && cx <= b.max_m.x && cy >= b.min_m.y && cy <= b.max_m.y && cz >= b.min_m.z &&
              cz <= b.max_m.z)
            s.flags[g.index(x, y, z)] = cell::make(cell::Wall, kObstacleSlot);
        }
  finalize_setup(s);
  return s;
}

}  // namespace caisson
