// Channel `fluid`: the lattice as vtkImageData, one point per cell centre (spacing dx, origin at the
// centre of cell (0,0,0), in metres), point fields in SI units. Under mpirun each rank's piece is its x-slab: the
// image's extent is the slab in global cell indices and the whole extent the global grid (the pieces do not overlap,
// so there is one cell spacing between the last points of one slab and the first of the next). Fields:
//   velocity [m/s] (3 components), density [kg/m^3], pressure [Pa, gauge: (rho - 1)/3 * pressure scale],
//   solid_fraction [-] (1 in obstacle cells, 0 in fluid; the grains add to it when the DEM lands).
// The arrays wrap the solver's own export (FluidSolver::export_fields: only the fields asked for, computed on its
// backend in image order and SI units, copied once into pinned host memory on CUDA), with no VTK copy. Velocity is
// interleaved (array of structs): ParaView 5.11's filters call GetVoidPointer, which on a structure-of-arrays array
// builds a full copy every time. Nothing is computed or copied when no pipeline asks for velocity, density or
// pressure at this step.
#include <vtkDataObject.h>
#include <vtkDoubleArray.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <algorithm>
#include "catalyst/channels.hpp"
#include "sim/simulation.hpp"

namespace caisson::catalyst {

namespace {

class FluidChannel : public Channel {
 public:
  explicit FluidChannel(const Simulation& sim) {
    const BlockGeometry& g = sim.fluid().geometry();
    const double dx = sim.scene().lattice.dx_m;
    n_ = size_t(g.interior_cells());
    const LatticeScene& L = sim.scene().lattice;
    int piece[6] = {g.ox, g.ox + g.nx - 1, g.oy, g.oy + g.ny - 1, g.oz, g.oz + g.nz - 1};
    image_->SetExtent(piece);  // point (i, j, k) of the global grid is at origin + (i, j, k) dx
    image_->SetSpacing(dx, dx, dx);
    image_->SetOrigin(0.5 * dx, 0.5 * dx, 0.5 * dx);
    whole_[0] = 0, whole_[1] = L.nx - 1;
    whole_[2] = 0, whole_[3] = L.ny - 1;
    whole_[4] = 0, whole_[5] = L.nz - 1;
  }
  std::string name() const override { return "fluid"; }
  std::vector<FieldSpec> fields() const override {
    return {{"velocity", vtkDataObject::POINT},
            {"density", vtkDataObject::POINT},
            {"pressure", vtkDataObject::POINT},
            {"solid_fraction", vtkDataObject::POINT}};
  }
  const int* whole_extent() const override { return whole_; }

  vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& wanted) override {
    auto want = [&](const char* f) { return std::find(wanted.begin(), wanted.end(), f) != wanted.end(); };
    const bool vel = want("velocity"), den = want("density"), pre = want("pressure"), sol = want("solid_fraction");
    vtkPointData* pd = image_->GetPointData();
    for (const char* f : {"velocity", "density", "pressure", "solid_fraction"})
      if (!want(f) && pd->HasArray(f)) pd->RemoveArray(f);

    const FluidSolver& fluid = sim.fluid();
    const BlockGeometry& g = fluid.geometry();
    const LatticeScene& L = sim.scene().lattice;
    // Only the fields asked for, computed on the solver's backend in this order and scaled to SI there, in host
    // memory the solver keeps (pinned on CUDA): wrapped below without a copy.
    FieldExport req;
    req.velocity = vel, req.density = den, req.pressure = pre;
    req.velocity_scale = L.velocity_scale(), req.density_scale = L.rho_kg_m3, req.pressure_scale = L.pressure_scale() / 3.0;
    const ExportedFields ex = fluid.export_fields(req);
    if (sol && solid_.size() != n_) {  // static until the grains move: built once
      solid_.resize(n_);
      const auto& flags = fluid.setup().flags;
      size_t k = 0;
      for (int z = 0; z < g.nz; ++z)
        for (int y = 0; y < g.ny; ++y)
          for (int x = 0; x < g.nx; ++x, ++k)
            solid_[k] = cell::type(flags[g.index(x, y, z)]) == cell::Fluid ? 0.0 : 1.0;
    }
    attach(pd, vel, velocity_, "velocity", ex.velocity, 3 * n_, 3);
    attach(pd, den, density_, "density", ex.density, n_, 1);
    attach(pd, pre, pressure_, "pressure", ex.pressure, n_, 1);
    attach(pd, sol, solid_fraction_, "solid_fraction", solid_.data(), solid_.size(), 1);
    image_->Modified();
    return image_;
  }

 private:
  // Wraps host memory (the solver's export, or ours) without copying; VTK never frees or writes it.
  void attach(vtkPointData* pd, bool on, vtkSmartPointer<vtkDoubleArray>& a, const char* name, const double* data,
              size_t size, int components) {
    if (!on) return;
    if (!a) {
      a = vtkSmartPointer<vtkDoubleArray>::New();
      a->SetName(name);
      a->SetNumberOfComponents(components);
    }
    a->SetArray(const_cast<double*>(data), vtkIdType(size), 1);  // save = 1: the memory stays its owner's
    a->Modified();
    pd->AddArray(a);
  }

  size_t n_ = 0;
  int whole_[6];  // the global grid
  vtkNew<vtkImageData> image_;
  std::vector<double> solid_;
  vtkSmartPointer<vtkDoubleArray> velocity_, density_, pressure_, solid_fraction_;
};

}  // namespace

std::unique_ptr<Channel> make_fluid_channel(const Simulation& sim) { return std::make_unique<FluidChannel>(sim); }

}  // namespace caisson::catalyst
