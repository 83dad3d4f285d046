// Channel `contacts`: the contact network as vtkPolyData, one line cell per contact of
// DemSystem::contacts() (each pair once, walls included), in its order; coordinates in metres.
//   A grain-grain contact (i, j) is the line from the centre of i to the centre of j. Across a periodic axis it
//   goes to the nearest image of j (c_i + the minimum-image separation), so that it is one contact long and not
//   drawn across the domain: such a line ends outside the domain by up to a radius.
//   A contact with a wall (a domain plane or a box: the bucket wall) is the line from the centre of the grain to
//   the contact point on the wall surface. They are drawn, not skipped: the grains that bear on the bucket wall
//   and the floor are where the force network ends; the `wall` field tells them apart (Threshold on it to drop
//   them).
// Each line has its own two points (no point is shared). Cell fields, SI units, each built only when asked for:
//   normal_force [N] (|F_n| on grain i), tangential_force [N] (|F_t|), sliding [-] (1 when the tangential force
//   is at the Coulomb limit), wall [-] (1 for a grain-wall contact, 0 for grain-grain).
// Under mpirun each rank's piece holds the contacts of the grains in its grain_piece() (a contact (i, j) goes with
// grain i, the one with the smaller id, so each is in one piece only); the contact list and the state are the
// DEM's gathered copies (collective). Without grains the channel is empty. The mesh and the fields come from one host copy of the contact list
// (the DEM re-evaluates its contacts for it), made once per active call that needs this channel.
#include <vtkCellArray.h>
#include <vtkCellData.h>
#include <vtkDataObject.h>
#include <vtkDoubleArray.h>
#include <vtkIdTypeArray.h>
#include <vtkIntArray.h>
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <algorithm>
#include <cmath>
#include "catalyst/channels.hpp"
#include "sim/simulation.hpp"

namespace caisson::catalyst {

namespace {

const char* const kFields[] = {"normal_force", "tangential_force", "sliding", "wall"};

class ContactsChannel : public Channel {
 public:
  explicit ContactsChannel(const Simulation&) {
    xyz_ = vtkSmartPointer<vtkDoubleArray>::New();
    xyz_->SetNumberOfComponents(3);
    vtkNew<vtkPoints> pts;
    pts->SetData(xyz_);
    poly_->SetPoints(pts);
  }
  std::string name() const override { return "contacts"; }
  std::vector<FieldSpec> fields() const override {
    std::vector<FieldSpec> f;
    for (const char* n : kFields) f.push_back({n, vtkDataObject::CELL});
    return f;
  }

  vtkDataObject* prepare(const Simulation& sim, const std::vector<std::string>& wanted) override {
    auto want = [&](const char* f) { return std::find(wanted.begin(), wanted.end(), f) != wanted.end(); };
    vtkCellData* cd = poly_->GetCellData();
    for (const char* f : kFields)
      if (!want(f) && cd->HasArray(f)) cd->RemoveArray(f);

    const DemSystem* dem = sim.grains();
    const size_t total = dem ? dem->size() : 0;
    std::vector<ContactRecord> c = total ? dem->contacts() : std::vector<ContactRecord>{};
    const Spheres s = total ? dem->state() : Spheres{};  // collective: every rank asks, whatever its piece
    {  // this rank's piece: the contacts of its grains
      std::vector<char> mine(total, 0);
      for (int i : grain_piece(sim, total)) mine[size_t(i)] = 1;
      std::vector<ContactRecord> kept;
      for (const ContactRecord& r : c)
        if (r.i >= 0 && size_t(r.i) < total && mine[size_t(r.i)]) kept.push_back(r);
      c.swap(kept);
    }
    const size_t n = c.size();
    double period[3] = {0, 0, 0};
    if (dem)
      for (int a = 0; a < 3; ++a)
        if (dem->config().periodic[a]) period[a] = dem->config().hi[a] - dem->config().lo[a];

    x_.resize(6 * n);
    for (size_t k = 0; k < n; ++k) {
      const Vec3& xi = s.position.at(size_t(c[k].i));
      Vec3 e = c[k].point;
      if (c[k].j >= 0) {  // the nearest image of j
        const Vec3& xj = s.position.at(size_t(c[k].j));
        for (int a = 0; a < 3; ++a) {
          double d = xj[a] - xi[a];
          if (period[a] > 0) d -= period[a] * std::rint(d / period[a]);
          e[a] = xi[a] + d;
        }
      }
      double* o = x_.data() + 6 * k;
      o[0] = xi.x, o[1] = xi.y, o[2] = xi.z, o[3] = e.x, o[4] = e.y, o[5] = e.z;
    }
    xyz_->SetArray(x_.data(), vtkIdType(x_.size()), 1);
    xyz_->Modified();
    poly_->GetPoints()->Modified();
    if (vtkIdType(n) != lines_n_) set_lines(vtkIdType(n));

    if (want("normal_force")) {
      fn_.resize(n);
      for (size_t k = 0; k < n; ++k) fn_[k] = norm(c[k].normal_force);
      attach(cd, normal_force_, "normal_force", fn_);
    }
    if (want("tangential_force")) {
      ft_.resize(n);
      for (size_t k = 0; k < n; ++k) ft_[k] = norm(c[k].tangential_force);
      attach(cd, tangential_force_, "tangential_force", ft_);
    }
    if (want("sliding")) {
      sliding_buf_.resize(n);
      for (size_t k = 0; k < n; ++k) sliding_buf_[k] = c[k].sliding ? 1 : 0;
      attach(cd, sliding_, "sliding", sliding_buf_);
    }
    if (want("wall")) {
      wall_buf_.resize(n);
      for (size_t k = 0; k < n; ++k) wall_buf_[k] = c[k].j < 0 ? 1 : 0;
      attach(cd, wall_, "wall", wall_buf_);
    }
    poly_->Modified();
    return poly_;
  }

 private:
  template <class A, class T>
  static void attach(vtkCellData* cd, vtkSmartPointer<A>& a, const char* name, std::vector<T>& buf) {
    if (!a) {
      a = vtkSmartPointer<A>::New();
      a->SetName(name);
    }
    a->SetArray(buf.data(), vtkIdType(buf.size()), 1);  // save = 1: the buffer stays ours
    a->Modified();
    cd->AddArray(a);
  }
  // Line k joins points 2k and 2k + 1. Rebuilt only when the number of contacts changes.
  void set_lines(vtkIdType n) {
    vtkNew<vtkIdTypeArray> offsets, conn;
    offsets->SetNumberOfValues(n + 1);
    conn->SetNumberOfValues(2 * n);
    for (vtkIdType k = 0; k <= n; ++k) offsets->SetValue(k, 2 * k);
    for (vtkIdType k = 0; k < 2 * n; ++k) conn->SetValue(k, k);
    vtkNew<vtkCellArray> lines;
    lines->SetData(offsets, conn);
    poly_->SetLines(lines);
    lines_n_ = n;
  }

  vtkNew<vtkPolyData> poly_;
  vtkSmartPointer<vtkDoubleArray> xyz_;
  vtkIdType lines_n_ = -1;
  std::vector<double> x_, fn_, ft_;
  std::vector<int> sliding_buf_, wall_buf_;
  vtkSmartPointer<vtkDoubleArray> normal_force_, tangential_force_;
  vtkSmartPointer<vtkIntArray> sliding_, wall_;
};

}  // namespace

std::unique_ptr<Channel> make_contacts_channel(const Simulation& sim) {
  return std::make_unique<ContactsChannel>(sim);
}

}  // namespace caisson::catalyst
