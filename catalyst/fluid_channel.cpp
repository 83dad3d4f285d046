// Channel `fluid`: the lattice as vtkImageData, one point per cell centre (spacing dx, origin at the
// centre of cell (0,0,0), in metres), point fields in SI units:
//   velocity [m/s] (3 components), density [kg/m^3], pressure [Pa, gauge: (rho - 1)/3 * pressure scale],
//   solid_fraction [-] (1 in obstacle cells, 0 in fluid; the grains add to it when the DEM lands).
// The arrays wrap buffers owned here (SetArray, no VTK copy); each active call converts the solver's host
// copy (lattice units, with halo) into them once. Velocity is interleaved (array of structs): ParaView
// 5.11's filters call GetVoidPointer, which on a structure-of-arrays array builds a full copy every time. The solver's host copy is only made when a field that
// needs it (velocity, density, pressure) is asked for.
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
    image_->SetDimensions(g.nx, g.ny, g.nz);
    image_->SetSpacing(dx, dx, dx);
    image_->SetOrigin((g.ox + 0.5) * dx, (g.oy + 0.5) * dx, (g.oz + 0.5) * dx);
    extent_[0] = g.ox, extent_[1] = g.ox + g.nx - 1;
    extent_[2] = g.oy, extent_[3] = g.oy + g.ny - 1;
    extent_[4] = g.oz, extent_[5] = g.oz + g.nz - 1;
  }
  std::string name() const override { return "fluid"; }
  std::vector<FieldSpec> fields() const override {
    return {{"velocity", vtkDataObject::POINT},
            {"density", vtkDataObject::POINT},
            {"pressure", vtkDataObject::POINT},
            {"solid_fraction", vtkDataObject::POINT}};
  }
  const int* whole_extent() const override { return extent_; }

  vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& wanted) override {
    auto want = [&](const char* f) { return std::find(wanted.begin(), wanted.end(), f) != wanted.end(); };
    const bool vel = want("velocity"), den = want("density"), pre = want("pressure"), sol = want("solid_fraction");
    vtkPointData* pd = image_->GetPointData();
    for (const char* f : {"velocity", "density", "pressure", "solid_fraction"})
      if (!want(f) && pd->HasArray(f)) pd->RemoveArray(f);

    const FluidSolver& fluid = sim.fluid();
    const BlockGeometry& g = fluid.geometry();
    const LatticeScene& L = sim.scene().lattice;
    if (vel || den || pre) {
      const MacroFields m = fluid.macroscopic();
      const double us = L.velocity_scale(), rs = L.rho_kg_m3, ps = L.pressure_scale() / 3.0;
      if (vel) u_.resize(3 * n_);
      if (den) rho_.resize(n_);
      if (pre) p_.resize(n_);
      size_t k = 0;
      for (int z = 0; z < g.nz; ++z)
        for (int y = 0; y < g.ny; ++y) {
          const index_t row = g.index(0, y, z);
          for (int x = 0; x < g.nx; ++x, ++k) {
            const index_t i = row + x;
            if (vel) u_[3 * k] = m.ux[i] * us, u_[3 * k + 1] = m.uy[i] * us, u_[3 * k + 2] = m.uz[i] * us;
            if (den) rho_[k] = m.rho[i] * rs;
            if (pre) p_[k] = (m.rho[i] - 1.0) * ps;
          }
        }
    }
    if (sol && solid_.size() != n_) {  // static until the grains move: built once
      solid_.resize(n_);
      const auto& flags = fluid.setup().flags;
      size_t k = 0;
      for (int z = 0; z < g.nz; ++z)
        for (int y = 0; y < g.ny; ++y)
          for (int x = 0; x < g.nx; ++x, ++k)
            solid_[k] = cell::type(flags[g.index(x, y, z)]) == cell::Fluid ? 0.0 : 1.0;
    }
    attach(pd, vel, velocity_, "velocity", u_, 3);
    attach(pd, den, density_, "density", rho_, 1);
    attach(pd, pre, pressure_, "pressure", p_, 1);
    attach(pd, sol, solid_fraction_, "solid_fraction", solid_, 1);
    image_->Modified();
    return image_;
  }

 private:
  void attach(vtkPointData* pd, bool on, vtkSmartPointer<vtkDoubleArray>& a, const char* name,
              std::vector<double>& buf, int components) {
    if (!on) return;
    if (!a) {
      a = vtkSmartPointer<vtkDoubleArray>::New();
      a->SetName(name);
      a->SetNumberOfComponents(components);
    }
    a->SetArray(buf.data(), vtkIdType(buf.size()), 1);  // save = 1: the buffer stays ours
    a->Modified();
    pd->AddArray(a);
  }

  size_t n_ = 0;
  int extent_[6];
  vtkNew<vtkImageData> image_;
  std::vector<double> u_, rho_, p_, solid_;  // u_ interleaved (x, y, z per point)
  vtkSmartPointer<vtkDoubleArray> velocity_, density_, pressure_, solid_fraction_;
};

}  // namespace

std::unique_ptr<Channel> make_fluid_channel(const Simulation& sim) { return std::make_unique<FluidChannel>(sim); }

}  // namespace caisson::catalyst
