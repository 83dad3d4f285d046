// Channel `bucket`: the bucket wall (the scene's obstacle boxes) as a closed surface, vtkPolyData with
// six quads per box, coordinates in metres. Field data:
//   force_N [N] (3 components): the force of the fluid on all obstacle cells (momentum exchange on the
//     obstacle boundary slot), lattice force times the scene's force scale;
//   embedment_m [m]: how deep the wall tip reaches below the free surface (the top of the domain) until
//     the bed exists; then it becomes the depth below the bed surface.
// Cell data (part of the mesh, always there): box_id, which obstacle box a face belongs to.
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
#include <limits>
#include "catalyst/channels.hpp"
#include "sim/simulation.hpp"

namespace caisson::catalyst {

namespace {

class BucketChannel : public Channel {
 public:
  explicit BucketChannel(const Simulation& sim) {
    const Scene& s = sim.scene();
    vtkNew<vtkPoints> pts;
    pts->SetDataTypeToDouble();
    vtkNew<vtkCellArray> quads;
    vtkNew<vtkIntArray> id;
    id->SetName("box_id");
    // Corner k of a box: bit 0 -> x max, bit 1 -> y max, bit 2 -> z max. Faces wound outwards.
    static const int face[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};
    double tip = std::numeric_limits<double>::infinity();
    for (size_t b = 0; b < s.obstacles.size(); ++b) {
      const ObstacleBox& o = s.obstacles[b];
      const vtkIdType base = pts->GetNumberOfPoints();
      for (int k = 0; k < 8; ++k)
        pts->InsertNextPoint(k & 1 ? o.max_m.x : o.min_m.x, k & 2 ? o.max_m.y : o.min_m.y, k & 4 ? o.max_m.z : o.min_m.z);
      for (auto& f : face) {
        vtkIdType ids[4] = {base + f[0], base + f[1], base + f[2], base + f[3]};
        quads->InsertNextCell(4, ids);
        id->InsertNextValue(int(b));
      }
      tip = std::min(tip, o.min_m.z);
    }
    poly_->SetPoints(pts);
    poly_->SetPolys(quads);
    poly_->GetCellData()->AddArray(id);
    embedment_m_ = s.obstacles.empty() ? 0.0 : s.size_m.z - tip;
  }
  std::string name() const override { return "bucket"; }
  std::vector<FieldSpec> fields() const override {
    return {{"force_N", vtkDataObject::FIELD}, {"embedment_m", vtkDataObject::FIELD}};
  }

  vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& wanted) override {
    auto want = [&](const char* f) { return std::find(wanted.begin(), wanted.end(), f) != wanted.end(); };
    vtkFieldData* fd = poly_->GetFieldData();
    fd->Initialize();
    if (want("force_N")) {
      const Force3 F = sim.fluid().boundary_force(kObstacleSlot);
      const double fs = sim.scene().lattice.force_scale();
      vtkNew<vtkDoubleArray> a;
      a->SetName("force_N");
      a->SetNumberOfComponents(3);
      a->InsertNextTuple3(F.x * fs, F.y * fs, F.z * fs);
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
  vtkNew<vtkPolyData> poly_;
  double embedment_m_ = 0;
};

}  // namespace

std::unique_ptr<Channel> make_bucket_channel(const Simulation& sim) { return std::make_unique<BucketChannel>(sim); }

}  // namespace caisson::catalyst
