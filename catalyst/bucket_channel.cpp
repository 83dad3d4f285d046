// Channel `bucket`: the bucket wall as a closed surface, vtkPolyData with six quads per box, coordinates in
// metres. The boxes are the scene's obstacle boxes, then the [wall] at its current position (a free or driven
// wall moves: the mesh follows it on every call). Field data:
//   force_N [N] (3 components): the force of the fluid on all obstacle cells (momentum exchange on the
//     obstacle boundary slot), lattice force times the scene's force scale; plus, for a free [wall] (a coupled
//     box), the fluid's force on that box (CoupledSystem::box_hydro_force);
//   embedment_m [m]: how deep the wall tip reaches below the bed surface (Simulation::bed_surface_m(), as the
//     monitors' embedment), or below the top of the domain in a scene without grains.
// Cell data (part of the mesh, always there): box_id, which box a face belongs to (the wall is the last).
// Under mpirun the mesh is rank 0's piece (the other ranks' pieces have no points); the field data, the same
// global figures (force_N summed over the ranks' slabs), is on every rank.
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataObject.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <algorithm>
#include <cmath>
#include <limits>
#include "catalyst/channels.hpp"
#include "sim/simulation.hpp"

namespace caisson::catalyst {

namespace {

class BucketChannel : public Channel {
 public:
  explicit BucketChannel(const Simulation& sim) { build(sim); }
  std::string name() const override { return "bucket"; }
  std::vector<FieldSpec> fields() const override {
    return {{"force_N", vtkDataObject::FIELD}, {"embedment_m", vtkDataObject::FIELD}};
  }

  vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& wanted) override {
    auto want = [&](const char* f) { return std::find(wanted.begin(), wanted.end(), f) != wanted.end(); };
    if (sim.scene().wall.present) build(sim);  // the wall may have moved
    vtkFieldData* fd = poly_->GetFieldData();
    fd->Initialize();
    if (want("force_N")) {
      const Force3 F = sim.fluid().boundary_force(kObstacleSlot);  // this rank's slab
      double v[3] = {F.x, F.y, F.z};
      sim.communicator().sum(v, 3);  // collective
      const double fs = sim.scene().lattice.force_scale();
      Vec3 f{v[0] * fs, v[1] * fs, v[2] * fs};
      if (sim.scene().wall.free && sim.coupling()) f += sim.coupling()->box_hydro_force(0);
      vtkNew<vtkDoubleArray> a;
      a->SetName("force_N");
      a->SetNumberOfComponents(3);
      a->InsertNextTuple3(f.x, f.y, f.z);
      fd->AddArray(a);
    }
    if (want("embedment_m")) {
      vtkNew<vtkDoubleArray> a;
      a->SetName("embedment_m");
      a->InsertNextValue(embedment_m_);
      fd->AddArray(a);
    }
    poly_->Modified();
    return poly_;
  }

 private:
  void build(const Simulation& sim) {
    const Scene& s = sim.scene();
    std::vector<ObstacleBox> boxes = s.obstacles;
    if (s.wall.present) {  // the DEM's box after the obstacles' (Simulation::setup_grains), else where it starts
      ObstacleBox w{s.wall.min_m, s.wall.max_m};
      const DemSystem* dem = sim.grains();
      if (dem && dem->config().boxes.size() == s.obstacles.size() + 1) {
        const BoxWall& b = dem->box(int(s.obstacles.size()));
        w = ObstacleBox{b.lo, b.hi};
      }
      boxes.push_back(w);
    }
    vtkNew<vtkPoints> pts;
    pts->SetDataTypeToDouble();
    vtkNew<vtkCellArray> quads;
    vtkNew<vtkIntArray> id;
    id->SetName("box_id");
    // Corner k of a box: bit 0 -> x max, bit 1 -> y max, bit 2 -> z max. Faces wound outwards.
    static const int face[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    double tip = std::numeric_limits<double>::infinity();
    const bool mesh = sim.communicator().root();  // one piece holds the wall
    for (size_t b = 0; b < boxes.size(); ++b) {
      const ObstacleBox& o = boxes[b];
      tip = std::min(tip, o.min_m.z);
      if (!mesh) continue;
      const vtkIdType base = pts->GetNumberOfPoints();
      for (int k = 0; k < 8; ++k)
        pts->InsertNextPoint(k & 1 ? o.max_m.x : o.min_m.x, k & 2 ? o.max_m.y : o.min_m.y, k & 4 ? o.max_m.z : o.min_m.z);
      for (auto& f : face) {
        vtkIdType ids[4] = {base + f[0], base + f[1], base + f[2], base + f[3]};
        quads->InsertNextCell(4, ids);
        id->InsertNextValue(int(b));
      }
    }
    poly_->SetPoints(pts);
    poly_->SetPolys(quads);
    poly_->GetCellData()->AddArray(id);
    const double top = std::isfinite(sim.bed_surface_m()) ? sim.bed_surface_m() : s.size_m.z;
    embedment_m_ = boxes.empty() ? 0.0 : top - tip;
  }

  vtkNew<vtkPolyData> poly_;
  double embedment_m_ = 0;
};

}  // namespace

std::unique_ptr<Channel> make_bucket_channel(const Simulation& sim) { return std::make_unique<BucketChannel>(sim); }

}  // namespace caisson::catalyst
