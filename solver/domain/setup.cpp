#include "domain/setup.hpp"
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

void finalize_setup(FluidSetup& s) {
  const BlockGeometry& g = s.geometry;
  const int Q = lattice_q(s.lattice);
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
  // Halo lists: every halo cell outside the interior only along periodic axes is a ghost of its
  // wrapped image; halo cells outside along a periodic axis and a wall axis also return what odd
  // steps write into them (needed by free-slip reflections next to periodic edges).
  s.fill_ghosts.clear();
  s.return_ghosts.clear();
  const int n[3] = {g.nx, g.ny, g.nz};
  const std::uint32_t all = (Q == 32) ? 0xffffffffu : ((1u << Q) - 1u);
  for (int z = -1; z <= g.nz; ++z)
    for (int y = -1; y <= g.ny; ++y)
      for (int x = -1; x <= g.nx; ++x) {
        int c[3] = {x, y, z};
        bool out_periodic = false, out_wall = false;
        int w[3];
        for (int a = 0; a < 3; ++a) {
          bool out = c[a] < 0 || c[a] >= n[a];
          if (out && s.periodic[a]) out_periodic = true;
          if (out && !s.periodic[a]) out_wall = true;
          w[a] = s.periodic[a] ? (c[a] + n[a]) % n[a] : c[a];
        }
        if (!out_periodic) continue;
        index_t h = g.index(x, y, z), img = g.index(w[0], w[1], w[2]);
        if (!out_wall) s.fill_ghosts.push_back({h, img, all});
        std::uint32_t mask = 0;
        for (int q = 1; q < Q; ++q)
          if (g.interior(x - D3Q27::cx(q), y - D3Q27::cy(q), z - D3Q27::cz(q))) mask |= 1u << q;
        if (mask) s.return_ghosts.push_back({img, h, mask});
      }
}

FluidSetup make_box_setup(int nx, int ny, int nz, std::array<bool, 3> periodic, LatticeKind lattice) {
  FluidSetup s;
  s.lattice = lattice;
  s.periodic = periodic;
  s.geometry.nx = nx;
  s.geometry.ny = ny;
  s.geometry.nz = nz;
  const BlockGeometry& g = s.geometry;
  s.flags.assign(g.cells(), cell::make(cell::Wall, 0));
  s.slot_names.assign(BoundaryTable::kSlots, "");
  s.slot_names[0] = "no-slip walls";
  for (int z = -1; z <= nz; ++z)
    for (int y = -1; y <= ny; ++y)
      for (int x = -1; x <= nx; ++x) {
        int c[3] = {x, y, z}, n[3] = {nx, ny, nz};
        bool out_wall = false, out_any = false;
        for (int a = 0; a < 3; ++a) {
          bool out = c[a] < 0 || c[a] >= n[a];
          out_any |= out;
          out_wall |= out && !periodic[a];
        }
        index_t i = g.index(x, y, z);
        if (!out_any) s.flags[i] = cell::make(cell::Fluid, 0);
        else if (!out_wall) s.flags[i] = cell::make(cell::Ghost, 0);
      }
  finalize_setup(s);
  return s;
}

FluidSetup make_fluid_setup(const Scene& scene) {
  const LatticeScene& L = scene.lattice;
  if (scene.boundaries.size() + 2 > BoundaryTable::kSlots)
    throw InputError(fmt::format("{}: boundary: at most {} [[boundary]] entries are supported", scene.file,
                                 BoundaryTable::kSlots - 2));
  FluidSetup s = make_box_setup(L.nx, L.ny, L.nz, scene.periodic, scene.fluid.lattice);
  s.collision = scene.fluid.collision;
  s.tau = L.tau;
  s.magic = scene.fluid.magic;
  s.solid_operator = scene.coupling.solid_operator;
  s.psm_weighting = scene.coupling.weighting;
  s.overlap_samples = scene.coupling.overlap_samples;
  s.les = scene.fluid.les;
  s.smagorinsky_constant = scene.fluid.smagorinsky_constant;
  s.body_force = L.body_force;
  s.initial_density = L.initial_density;
  s.initial_velocity = L.initial_velocity;
  const BlockGeometry& g = s.geometry;
  const int n[3] = {L.nx, L.ny, L.nz};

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
  for (int z = -1; z <= L.nz; ++z)
    for (int y = -1; y <= L.ny; ++y)
      for (int x = -1; x <= L.nx; ++x) {
        int c[3] = {x, y, z};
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
  for (const ObstacleBox& o : boxes)
    for (int z = 0; z < L.nz; ++z)
      for (int y = 0; y < L.ny; ++y)
        for (int x = 0; x < L.nx; ++x) {
          double cx = (x + 0.5) * L.dx_m, cy = (y + 0.5) * L.dx_m, cz = (z + 0.5) * L.dx_m;
          if (cx >= o.min_m.x && cx <= o.max_m.x && cy >= o.min_m.y && cy <= o.max_m.y && cz >= o.min_m.z &&
              cz <= o.max_m.z)
            s.flags[g.index(x, y, z)] = cell::make(cell::Wall, kObstacleSlot);
        }
  finalize_setup(s);
  return s;
}

}  // namespace caisson
