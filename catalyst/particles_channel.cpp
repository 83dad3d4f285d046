// Channel `particles`: the grains as vtkPolyData, one point (and one vertex cell) per grain at its centre, in
// metres; grain k of the DEM is point k. Point fields, SI units, each built only when a pipeline asks for it:
//   radius [m]; velocity [m/s] (3); displacement [m] (3: the DEM's accumulated displacement since the start,
//   unwrapped across the periodic axis); contact_force_sum [N] (sum over the grain's contacts of |F_n + F_t|);
//   hydro_force [N] (3: the fluid's force on the grain in the last coupled step, CoupledSystem::hydro_force();
//   the DEM runs in SI, one lattice unit being dx, dt and rho_f dx^3, so no conversion); coordination [-]
//   (grain-grain contacts); id [-]; mobilised [-] (1 when |displacement| >= the piping criterion's
//   mobilised_fraction x the diameter, the grains the piping detector counts; else 0).
// Without grains (a fluid-only scene, or a free wall alone) the channel is empty: no points.
// Under mpirun each rank's piece holds the grains of grain_piece() (those it owns), in ascending global id, and
// `id` is the global id; the host copies are the DEM's (gathered from every rank: collective, so every rank makes
// the same ones).
// The arrays wrap buffers owned here (SetArray, no VTK copy); vectors are interleaved (see fluid_channel.cpp).
// Each field costs one host copy from the DEM (state, displacements, coordination, contact sums): only the
// copies the asked-for fields need are made.
#include <vtkCellArray.h>
#include <vtkDataObject.h>
#include <vtkDoubleArray.h>
#include <vtkIdTypeArray.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <fmt/format.h>
#include "catalyst/channels.hpp"
#include "sim/simulation.hpp"

namespace caisson::catalyst {

namespace {

const char* const kFields[] = {"radius",         "velocity", "displacement", "contact_force_sum",
                               "hydro_force",    "coordination", "id",       "mobilised"};

class ParticlesChannel : public Channel {
 public:
  explicit ParticlesChannel(const Simulation&) {
    xyz_ = vtkSmartPointer<vtkDoubleArray>::New();
    xyz_->SetNumberOfComponents(3);
    vtkNew<vtkPoints> pts;
    pts->SetData(xyz_);
    poly_->SetPoints(pts);
  }
  std::string name() const override { return "particles"; }
  std::vector<FieldSpec> fields() const override {
    std::vector<FieldSpec> f;
    for (const char* n : kFields) f.push_back({n, vtkDataObject::POINT});
    return f;
  }

  vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& wanted) override {
    auto want = [&](const char* f) { return std::find(wanted.begin(), wanted.end(), f) != wanted.end(); };
    vtkPointData* pd = poly_->GetPointData();
    for (const char* f : kFields)
      if (!want(f) && pd->HasArray(f)) pd->RemoveArray(f);

    const DemSystem* dem = sim.grains();
    const size_t total = dem ? dem->size() : 0;  // every rank's grains
    // This rank's piece: point i is grain ids[i] (global id). Every copy below is indexed by global id.
    const std::vector<int> ids = grain_piece(sim, total);
    const size_t n = ids.size();
    auto g = [&](size_t i) { return size_t(ids[i]); };
    // The state (positions) is needed for the mesh on every call; the other copies only for their fields.
    const Spheres s = total ? dem->state() : Spheres{};
    x_.resize(3 * n);
    for (size_t i = 0; i < n; ++i)
      x_[3 * i] = s.position[g(i)].x, x_[3 * i + 1] = s.position[g(i)].y, x_[3 * i + 2] = s.position[g(i)].z;
    xyz_->SetArray(x_.data(), vtkIdType(x_.size()), 1);
    xyz_->Modified();
    poly_->GetPoints()->Modified();
    if (vtkIdType(n) != verts_n_) set_vertices(vtkIdType(n));

    if (want("radius")) attach(pd, radius_, "radius", fill(r_, n, 1, [&](size_t i, double* o) { o[0] = s.radius[g(i)]; }), 1);
    if (want("velocity"))
      attach(pd, velocity_, "velocity", fill(v_, n, 3, [&](size_t i, double* o) { put(o, s.velocity[g(i)]); }), 3);
    if (want("displacement") || want("mobilised")) {
      const std::vector<Vec3> d = total ? dem->displacements() : std::vector<Vec3>{};
      if (want("displacement"))
        attach(pd, displacement_, "displacement", fill(d_, n, 3, [&](size_t i, double* o) { put(o, d[g(i)]); }), 3);
      if (want("mobilised")) {
        const double f = sim.piping().criterion().mobilised_fraction;
        attach(pd, mobilised_, "mobilised",
               fill(mob_, n, 1, [&](size_t i, double* o) { o[0] = norm(d[g(i)]) >= f * 2.0 * s.radius[g(i)] ? 1.0 : 0.0; }), 1);
      }
    }
    if (want("contact_force_sum")) {
      const std::vector<double> c = total ? dem->contact_force_sums() : std::vector<double>{};
      attach(pd, contact_force_sum_, "contact_force_sum", fill(c_, n, 1, [&](size_t i, double* o) { o[0] = c[g(i)]; }), 1);
    }
    if (want("hydro_force")) {
      const CoupledSystem* cp = sim.coupling();
      if (total && (!cp || cp->hydro_force().size() < total))
        throw std::logic_error(fmt::format("catalyst particles: {} grains but {} hydrodynamic forces", total,
                                           cp ? cp->hydro_force().size() : 0));
      attach(pd, hydro_force_, "hydro_force",
             fill(h_, n, 3, [&](size_t i, double* o) { put(o, cp->hydro_force()[g(i)]); }), 3);
    }
    if (want("coordination")) {
      const std::vector<int> z = total ? dem->coordination() : std::vector<int>{};
      coordination_buf_.resize(n);
      for (size_t i = 0; i < n; ++i) coordination_buf_[i] = z[g(i)];
      attach_int(pd, coordination_, "coordination", coordination_buf_);
    }
    if (want("id")) {
      id_buf_.resize(n);
      for (size_t i = 0; i < n; ++i) id_buf_[i] = ids[i];
      attach_int(pd, id_, "id", id_buf_);
    }
    poly_->Modified();
    return poly_;
  }

 private:
  static void put(double* o, const Vec3& v) { o[0] = v.x, o[1] = v.y, o[2] = v.z; }
  template <class F>
  static std::vector<double>& fill(std::vector<double>& buf, size_t n, int comps, F f) {
    buf.resize(n * size_t(comps));
    for (size_t i = 0; i < n; ++i) f(i, buf.data() + i * size_t(comps));
    return buf;
  }
  static void attach(vtkPointData* pd, vtkSmartPointer<vtkDoubleArray>& a, const char* name, std::vector<double>& buf,
                     int comps) {
    if (!a) {
      a = vtkSmartPointer<vtkDoubleArray>::New();
      a->SetName(name);
      a->SetNumberOfComponents(comps);
    }
    a->SetArray(buf.data(), vtkIdType(buf.size()), 1);  // save = 1: the buffer stays ours
    a->Modified();
    pd->AddArray(a);
  }
  static void attach_int(vtkPointData* pd, vtkSmartPointer<vtkIntArray>& a, const char* name, std::vector<int>& buf) {
    if (!a) {
      a = vtkSmartPointer<vtkIntArray>::New();
      a->SetName(name);
    }
    a->SetArray(buf.data(), vtkIdType(buf.size()), 1);
    a->Modified();
    pd->AddArray(a);
  }
  // One vertex cell per point, so that the grains render as points and filters see cells.
  void set_vertices(vtkIdType n) {
    vtkNew<vtkIdTypeArray> offsets, conn;
    offsets->SetNumberOfValues(n + 1);
    conn->SetNumberOfValues(n);
    for (vtkIdType i = 0; i <= n; ++i) offsets->SetValue(i, i);
    for (vtkIdType i = 0; i < n; ++i) conn->SetValue(i, i);
    vtkNew<vtkCellArray> verts;
    verts->SetData(offsets, conn);
    poly_->SetVerts(verts);
    verts_n_ = n;
  }

  vtkNew<vtkPolyData> poly_;
  vtkSmartPointer<vtkDoubleArray> xyz_;
  vtkIdType verts_n_ = -1;
  std::vector<double> x_, r_, v_, d_, mob_, c_, h_;
  std::vector<int> coordination_buf_, id_buf_;
  vtkSmartPointer<vtkDoubleArray> radius_, velocity_, displacement_, contact_force_sum_, hydro_force_, mobilised_;
  vtkSmartPointer<vtkIntArray> coordination_, id_;
};

}  // namespace

std::vector<int> grain_piece(const Simulation& sim, size_t n) {
  std::vector<int> ids;
  const DemSystem* dem = sim.grains();
  if (!dem || n == 0) return ids;
  if (const std::vector<int>* owned = dem->owned_grain_ids()) return *owned;  // distributed by slab
  if (!sim.communicator().root()) return ids;  // replicated on every rank: rank 0 gives them
  ids.resize(n);
  for (size_t i = 0; i < n; ++i) ids[i] = int(i);
  return ids;
}

std::unique_ptr<Channel> make_particles_channel(const Simulation& sim) {
  return std::make_unique<ParticlesChannel>(sim);
}

}  // namespace caisson::catalyst
