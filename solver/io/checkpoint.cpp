#include "io/checkpoint.hpp"
#include <cstdio>
#include <cstdlib>
#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fmt/format.h>
#include "core/error.hpp"
#include "fluid/lattice.hpp"
#ifdef CAISSON_HAVE_HDF5
#include <fcntl.h>
#include <unistd.h>
#include <hdf5.h>
#endif

namespace caisson {

namespace {
CheckpointFault g_fault = CheckpointFault::None;
[[maybe_unused]] CheckpointFault fault_now() {
  if (g_fault != CheckpointFault::None) return g_fault;
  const char* e = std::getenv("CAISSON_CHECKPOINT_FAULT");
  if (!e) return CheckpointFault::None;
  if (std::strcmp(e, "throw") == 0) return CheckpointFault::Throw;
  if (std::strcmp(e, "abort") == 0) return CheckpointFault::Abort;
  return CheckpointFault::None;
}
std::string lattice_name(LatticeKind k) { return k == LatticeKind::D3Q19 ? "D3Q19" : "D3Q27"; }
}  // namespace

void set_checkpoint_fault(CheckpointFault f) { g_fault = f; }

std::string checkpoint_rank_path(const std::string& path, int rank) {
  if (rank == 0) return path;
  const std::string ext = ".h5";
  const bool h5 = path.size() >= ext.size() && path.compare(path.size() - ext.size(), ext.size(), ext) == 0;
  return (h5 ? path.substr(0, path.size() - ext.size()) : path) + fmt::format(".rank{}.h5", rank);
}

Checkpoint make_checkpoint(const Simulation& sim) {
  Checkpoint c;
  const Scene& s = sim.scene();
  c.scene_name = s.name;
  c.lattice = lattice_name(s.fluid.lattice);
  c.precision = to_string(sim.fluid().precision());
  c.backend = to_string(sim.fluid().backend());
  c.nx = s.lattice.nx, c.ny = s.lattice.ny, c.nz = s.lattice.nz;
  c.ranks = sim.communicator().size(), c.rank = sim.communicator().rank();
  c.state = sim.export_state();
  return c;
}

#ifndef CAISSON_HAVE_HDF5

bool checkpoint_available() { return false; }
[[noreturn]] static void no_hdf5() {
  throw CapabilityError("checkpoints: this caisson was built without HDF5 (install libhdf5-dev and reconfigure)");
}
void write_checkpoint(const std::string&, const Checkpoint&) { no_hdf5(); }
Checkpoint read_checkpoint(const std::string&) { no_hdf5(); }

#else

bool checkpoint_available() { return true; }

namespace {

struct H5Error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// RAII for an hid_t.
struct Hid {
  hid_t id = -1;
  herr_t (*close)(hid_t) = nullptr;
  Hid(hid_t i, herr_t (*c)(hid_t)) : id(i), close(c) {}
  ~Hid() { if (id >= 0 && close) close(id); }
  Hid(const Hid&) = delete;
  Hid& operator=(const Hid&) = delete;
  operator hid_t() const { return id; }
};

void check(herr_t r, const std::string& what) {
  if (r < 0) throw H5Error(what);
}

void write_ds(hid_t f, const char* name, hid_t type, size_t n, const void* data) {
  hsize_t dims[1] = {hsize_t(n)};
  Hid space(H5Screate_simple(1, dims, nullptr), H5Sclose);
  Hid ds(H5Dcreate2(f, name, type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (ds < 0) throw H5Error(fmt::format("cannot create dataset {}", name));
  if (n > 0) check(H5Dwrite(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, data), fmt::format("cannot write {}", name));
}
void write_str(hid_t f, const char* name, const std::string& s) { write_ds(f, name, H5T_NATIVE_CHAR, s.size(), s.data()); }
void write_i64(hid_t f, const char* name, long long v) { write_ds(f, name, H5T_NATIVE_LLONG, 1, &v); }
void write_f64(hid_t f, const char* name, double v) { write_ds(f, name, H5T_NATIVE_DOUBLE, 1, &v); }

std::vector<double> flat(const std::vector<Vec3>& v) {
  std::vector<double> o;
  o.reserve(3 * v.size());
  for (const Vec3& a : v) o.insert(o.end(), {a.x, a.y, a.z});
  return o;
}
void write_vec3(hid_t f, const char* name, const std::vector<Vec3>& v) {
  const std::vector<double> d = flat(v);
  write_ds(f, name, H5T_NATIVE_DOUBLE, d.size(), d.data());
}
void write_f64s(hid_t f, const char* name, const std::vector<double>& v) {
  write_ds(f, name, H5T_NATIVE_DOUBLE, v.size(), v.data());
}
void write_ints(hid_t f, const char* name, const std::vector<int>& v) {
  write_ds(f, name, H5T_NATIVE_INT, v.size(), v.data());
}

// The piping detector (always), the wall's load, and with a DEM: grains/ (DemState) and coupling/.
void write_bucket_state(hid_t f, const SimState& s) {
  {
    Hid g(H5Gcreate2(f, "piping", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    const PipingDetector::State& p = s.piping;
    write_f64s(f, "piping/times", {p.last_time_s, p.peak_Pa, p.run_start_s, p.onset_s, p.detected_at_s});
    write_ints(f, "piping/flags", {int(p.pressure_ok), int(p.detected)});
    write_ints(f, "piping/path", p.path);
    const PathDiagnostics& d = p.diagnostics;
    write_ints(f, "piping/diagnostic_counts", {d.mobilised, d.tip_zone, d.surface_zone});
    write_f64s(f, "piping/diagnostic_values", {d.mean_diameter_m, d.surface_z_m});
  }
  write_f64(f, "wall_force_N", s.wall_force_N);
  write_i64(f, "has_grains", s.has_grains ? 1 : 0);
  if (!s.has_grains) return;
  const DemState& d = s.dem;
  {
    Hid g(H5Gcreate2(f, "grains", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
    write_i64(f, "grains/dem_steps", d.steps);
    write_i64(f, "grains/wrapped", d.wrapped);
    write_f64s(f, "grains/radius", d.radius);
    write_vec3(f, "grains/position", d.position);
    write_vec3(f, "grains/velocity", d.velocity);
    write_vec3(f, "grains/angular_velocity", d.angular_velocity);
    write_vec3(f, "grains/force", d.force);
    write_vec3(f, "grains/torque", d.torque);
    write_vec3(f, "grains/displacement", d.displacement);
    write_vec3(f, "grains/external_force", d.external_force);
    write_vec3(f, "grains/hydro_force", d.hydro_force);
    write_vec3(f, "grains/hydro_torque", d.hydro_torque);
    write_ints(f, "grains/coordination", d.coordination);
    write_f64s(f, "grains/contact_force_sum", d.contact_force_sum);
    write_f64s(f, "grains/max_overlap", d.max_overlap);
    write_vec3(f, "grains/box_force", d.box_force);
    write_ints(f, "grains/history_partner", d.history_partner);
    write_vec3(f, "grains/history_spring", d.history_spring);
    if (!d.id.empty()) write_ints(f, "grains/id", d.id);  // a rank's part of a distributed DEM
    if (!d.neighbour_count.empty()) {  // the DEM's neighbour list (CAISSON_DEM_LIST), as its last build left it
      write_ints(f, "grains/neighbour_list", d.neighbour_list);
      write_ints(f, "grains/neighbour_count", d.neighbour_count);
      write_vec3(f, "grains/neighbour_reference", d.neighbour_reference);
    }
    std::vector<double> boxes;
    for (const BoxWall& b : d.boxes)
      boxes.insert(boxes.end(), {b.lo.x, b.lo.y, b.lo.z, b.hi.x, b.hi.y, b.hi.z, b.free_z ? 1.0 : 0.0, b.mass,
                                 b.applied_force_z, b.velocity_z});
    write_f64s(f, "grains/boxes", boxes);
    write_f64s(f, "grains/box_force_z", std::vector<double>(d.box_force_z.begin(), d.box_force_z.end()));
    write_vec3(f, "grains/gravity", {d.gravity});
    std::vector<Vec3> planes;
    for (const PlaneWall& p : d.planes) planes.push_back(p.point), planes.push_back(p.normal);
    write_vec3(f, "grains/planes", planes);
  }
  Hid g(H5Gcreate2(f, "coupling", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
  write_vec3(f, "coupling/force", s.coupling.force);
  write_vec3(f, "coupling/torque", s.coupling.torque);
  write_f64s(f, "coupling/box_applied_z", s.coupling.box_applied_z);
  if (!s.mapping.centres.empty() || !s.mapping.boxes.empty()) {  // the incremental mapping's (a remap distance)
    write_vec3(f, "coupling/mapped_centres", s.mapping.centres);
    write_f64s(f, "coupling/mapped_boxes", s.mapping.boxes);
    write_i64(f, "coupling/mappings_since_full", s.mapping.since_full);
  }
}

// The populations in the precision they are stored in, written in two halves (the fault hook sits between).
template <class T>
void write_populations(hid_t f, const std::vector<double>& p, hid_t type) {
  std::vector<T> h(p.begin(), p.end());
  hsize_t dims[1] = {hsize_t(h.size())};
  Hid space(H5Screate_simple(1, dims, nullptr), H5Sclose);
  Hid ds(H5Dcreate2(f, "fluid/populations", type, space, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Dclose);
  if (ds < 0) throw H5Error("cannot create fluid/populations");
  const hsize_t half = dims[0] / 2;
  hsize_t start[2] = {0, half}, count[2] = {half, dims[0] - half};
  for (int part = 0; part < 2; ++part) {
    if (part == 1) {
      H5Fflush(f, H5F_SCOPE_LOCAL);
      CheckpointFault fault = fault_now();
      if (fault == CheckpointFault::Abort) std::abort();
      if (fault == CheckpointFault::Throw) throw H5Error("fault injected after half the populations");
    }
    if (count[part] == 0) continue;
    Hid mem(H5Screate_simple(1, &count[part], nullptr), H5Sclose);
    check(H5Sselect_hyperslab(space, H5S_SELECT_SET, &start[part], nullptr, &count[part], nullptr), "hyperslab");
    check(H5Dwrite(ds, type, mem, space, H5P_DEFAULT, h.data() + start[part]), "cannot write fluid/populations");
  }
}

struct Reader {
  hid_t f;
  size_t size(const char* name) {
    if (H5Lexists(f, name, H5P_DEFAULT) <= 0) throw H5Error(fmt::format("dataset {} is missing", name));
    Hid ds(H5Dopen2(f, name, H5P_DEFAULT), H5Dclose);
    if (ds < 0) throw H5Error(fmt::format("cannot open {}", name));
    Hid space(H5Dget_space(ds), H5Sclose);
    hssize_t n = H5Sget_simple_extent_npoints(space);
    if (n < 0) throw H5Error(fmt::format("cannot read the size of {}", name));
    return size_t(n);
  }
  template <class T>
  std::vector<T> read(const char* name, hid_t type) {
    std::vector<T> v(size(name));
    Hid ds(H5Dopen2(f, name, H5P_DEFAULT), H5Dclose);
    if (!v.empty()) check(H5Dread(ds, type, H5S_ALL, H5S_ALL, H5P_DEFAULT, v.data()), fmt::format("cannot read {}", name));
    return v;
  }
  std::string str(const char* name) {
    auto v = read<char>(name, H5T_NATIVE_CHAR);
    return std::string(v.begin(), v.end());
  }
  template <class T>
  T one(const char* name, hid_t type) {
    auto v = read<T>(name, type);
    if (v.size() != 1) throw H5Error(fmt::format("{}: expected one value, found {}", name, v.size()));
    return v[0];
  }
  long long i64(const char* name) { return one<long long>(name, H5T_NATIVE_LLONG); }
  double f64(const char* name) { return one<double>(name, H5T_NATIVE_DOUBLE); }
  std::vector<double> f64s(const char* name, size_t expect = size_t(-1)) {
    auto v = read<double>(name, H5T_NATIVE_DOUBLE);
    if (expect != size_t(-1) && v.size() != expect)
      throw H5Error(fmt::format("{}: expected {} values, found {}", name, expect, v.size()));
    return v;
  }
  std::vector<int> ints(const char* name, size_t expect = size_t(-1)) {
    auto v = read<int>(name, H5T_NATIVE_INT);
    if (expect != size_t(-1) && v.size() != expect)
      throw H5Error(fmt::format("{}: expected {} values, found {}", name, expect, v.size()));
    return v;
  }
  std::vector<Vec3> vec3(const char* name) {
    auto v = read<double>(name, H5T_NATIVE_DOUBLE);
    if (v.size() % 3) throw H5Error(fmt::format("{}: {} values, not a multiple of 3", name, v.size()));
    std::vector<Vec3> o(v.size() / 3);
    for (size_t k = 0; k < o.size(); ++k) o[k] = Vec3{v[3 * k], v[3 * k + 1], v[3 * k + 2]};
    return o;
  }
};

void read_bucket_state(Reader& r, SimState& s) {
  PipingDetector::State& p = s.piping;
  auto t = r.f64s("piping/times", 5);
  p.last_time_s = t[0], p.peak_Pa = t[1], p.run_start_s = t[2], p.onset_s = t[3], p.detected_at_s = t[4];
  auto fl = r.ints("piping/flags", 2);
  p.pressure_ok = fl[0] != 0, p.detected = fl[1] != 0;
  p.path = r.ints("piping/path");
  auto dc = r.ints("piping/diagnostic_counts", 3);
  auto dv = r.f64s("piping/diagnostic_values", 2);
  p.diagnostics = PathDiagnostics{dc[0], dc[1], dc[2], dv[0], dv[1]};
  s.wall_force_N = r.f64("wall_force_N");
  s.has_grains = r.i64("has_grains") != 0;
  if (!s.has_grains) return;
  DemState& d = s.dem;
  d.steps = r.i64("grains/dem_steps");
  d.wrapped = int(r.i64("grains/wrapped"));
  d.radius = r.f64s("grains/radius");
  d.position = r.vec3("grains/position");
  d.velocity = r.vec3("grains/velocity");
  d.angular_velocity = r.vec3("grains/angular_velocity");
  d.force = r.vec3("grains/force");
  d.torque = r.vec3("grains/torque");
  d.displacement = r.vec3("grains/displacement");
  d.external_force = r.vec3("grains/external_force");
  d.hydro_force = r.vec3("grains/hydro_force");
  d.hydro_torque = r.vec3("grains/hydro_torque");
  d.coordination = r.ints("grains/coordination");
  d.contact_force_sum = r.f64s("grains/contact_force_sum");
  d.max_overlap = r.f64s("grains/max_overlap");
  d.box_force = r.vec3("grains/box_force");
  d.history_partner = r.ints("grains/history_partner");
  d.history_spring = r.vec3("grains/history_spring");
  if (H5Lexists(r.f, "grains/id", H5P_DEFAULT) > 0) d.id = r.ints("grains/id");
  if (H5Lexists(r.f, "grains/neighbour_count", H5P_DEFAULT) > 0) {
    d.neighbour_list = r.ints("grains/neighbour_list");
    d.neighbour_count = r.ints("grains/neighbour_count");
    d.neighbour_reference = r.vec3("grains/neighbour_reference");
  }
  auto boxes = r.f64s("grains/boxes");
  if (boxes.size() % 10) throw H5Error("grains/boxes: not 10 values per box");
  for (size_t k = 0; k < boxes.size(); k += 10) {
    const double* b = &boxes[k];
    BoxWall w;
    w.lo = Vec3{b[0], b[1], b[2]}, w.hi = Vec3{b[3], b[4], b[5]};
    w.free_z = b[6] != 0, w.mass = b[7], w.applied_force_z = b[8], w.velocity_z = b[9];
    d.boxes.push_back(w);
  }
  auto bz = r.f64s("grains/box_force_z", kMaxBoxes);
  std::copy(bz.begin(), bz.end(), d.box_force_z.begin());
  auto g = r.vec3("grains/gravity");
  if (g.size() != 1) throw H5Error("grains/gravity: expected 3 values");
  d.gravity = g[0];
  auto planes = r.vec3("grains/planes");
  if (planes.size() % 2) throw H5Error("grains/planes: not a point and a normal per plane");
  for (size_t k = 0; k < planes.size(); k += 2) d.planes.push_back(PlaneWall{planes[k], planes[k + 1]});
  s.coupling.force = r.vec3("coupling/force");
  s.coupling.torque = r.vec3("coupling/torque");
  s.coupling.box_applied_z = r.f64s("coupling/box_applied_z");
  if (H5Lexists(r.f, "coupling/mapped_centres", H5P_DEFAULT) > 0) {  // absent: no remap distance, or an older file
    s.mapping.centres = r.vec3("coupling/mapped_centres");
    s.mapping.boxes = r.f64s("coupling/mapped_boxes");
    s.mapping.since_full = r.i64("coupling/mappings_since_full");
    if (s.mapping.since_full < 0) throw H5Error("coupling/mappings_since_full: a negative count");
  }
}

void fsync_path(const std::string& p, int flags) {
  int fd = ::open(p.c_str(), flags);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

}  // namespace

void write_checkpoint(const std::string& path, const Checkpoint& c) {
  namespace fs = std::filesystem;
  const fs::path target(path);
  const std::string tmp = (target.parent_path() / ("." + target.filename().string() + ".tmp")).string();
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  try {
    {
      Hid f(H5Fcreate(tmp.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
      if (f < 0) throw H5Error("cannot create the file");
      write_i64(f, "format_version", c.version);
      write_str(f, "scene_name", c.scene_name);
      write_str(f, "lattice", c.lattice);
      write_str(f, "precision", c.precision);
      write_str(f, "backend", c.backend);
      const long long size[3] = {c.nx, c.ny, c.nz};
      write_ds(f, "cells", H5T_NATIVE_LLONG, 3, size);
      write_i64(f, "ranks", c.ranks);
      write_i64(f, "rank", c.rank);
      const SimState& s = c.state;
      write_i64(f, "time_step", s.time_step);
      write_i64(f, "output_every", s.output_every);
      write_f64(f, "suction_target_m_s", s.suction_target_m_s);
      write_f64(f, "suction_now_m_s", s.suction_now_m_s);
      const double acc[3] = {s.body_acceleration_m_s2.x, s.body_acceleration_m_s2.y, s.body_acceleration_m_s2.z};
      write_ds(f, "body_acceleration_m_s2", H5T_NATIVE_DOUBLE, 3, acc);
      std::vector<float> sv;
      std::vector<int> sa;
      for (const BoundarySlot& b : s.slots) sv.insert(sv.end(), {b.ux, b.uy, b.uz, b.rho}), sa.push_back(b.normal_axis);
      write_ds(f, "boundary_slots_u_rho", H5T_NATIVE_FLOAT, sv.size(), sv.data());
      write_ds(f, "boundary_slots_axis", H5T_NATIVE_INT, sa.size(), sa.data());
      std::vector<long long> st;
      std::vector<double> val;
      std::string keys;
      for (const AppliedChange& a : s.applied) st.push_back(a.step), val.push_back(a.value), keys += a.key + "\n";
      write_ds(f, "steering_steps", H5T_NATIVE_LLONG, st.size(), st.data());
      write_ds(f, "steering_values", H5T_NATIVE_DOUBLE, val.size(), val.data());
      write_str(f, "steering_keys", keys);
      write_str(f, "monitors_csv", c.monitors_csv);
      write_str(f, "steering_csv", c.steering_csv);
      write_bucket_state(f, s);
      Hid g(H5Gcreate2(f, "fluid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      // half: its values are floats exactly (binary16 times 2^-12), so float keeps them bit for bit
      if (c.precision == "float" || c.precision == "half") write_populations<float>(f, s.populations, H5T_NATIVE_FLOAT);
      else write_populations<double>(f, s.populations, H5T_NATIVE_DOUBLE);
      check(H5Fflush(f, H5F_SCOPE_GLOBAL), "flush");
    }
    fsync_path(tmp, O_RDONLY);
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) throw H5Error("cannot rename into place: " + ec.message());
    fsync_path(target.parent_path().empty() ? "." : target.parent_path().string(), O_RDONLY | O_DIRECTORY);
  } catch (const H5Error& e) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw InputError(fmt::format("{}: writing the checkpoint failed: {}", path, e.what()));
  }
}

Checkpoint read_checkpoint(const std::string& path) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  if (!std::filesystem::exists(path)) throw InputError(fmt::format("{}: no such checkpoint", path));
  Hid f(H5Fopen(path.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (f < 0) throw InputError(fmt::format("{}: not a readable HDF5 checkpoint (truncated or damaged)", path));
  Checkpoint c;
  try {
    Reader r{f};
    c.version = int(r.i64("format_version"));
    if (c.version < kCheckpointVersion)
      throw H5Error(fmt::format("format version {}, written by an older caisson (version 1 held the fluid only, "
                                "without the grains, the wall and the piping detector); this caisson reads version "
                                "{}: start the run again", c.version, kCheckpointVersion));
    if (c.version != kCheckpointVersion)
      throw H5Error(fmt::format("format version {}, this caisson reads version {} (written by a newer caisson?)",
                                c.version, kCheckpointVersion));
    c.scene_name = r.str("scene_name");
    c.lattice = r.str("lattice");
    c.precision = r.str("precision");
    c.backend = r.str("backend");
    auto cells = r.read<long long>("cells", H5T_NATIVE_LLONG);
    if (cells.size() != 3) throw H5Error("cells: expected 3 values");
    c.nx = int(cells[0]), c.ny = int(cells[1]), c.nz = int(cells[2]);
    if (H5Lexists(f, "ranks", H5P_DEFAULT) > 0) {  // absent: written by one process
      c.ranks = int(r.i64("ranks"));
      c.rank = int(r.i64("rank"));
    }
    SimState& s = c.state;
    s.time_step = r.i64("time_step");
    s.output_every = r.i64("output_every");
    s.suction_target_m_s = r.f64("suction_target_m_s");
    s.suction_now_m_s = r.f64("suction_now_m_s");
    auto acc = r.read<double>("body_acceleration_m_s2", H5T_NATIVE_DOUBLE);
    if (acc.size() != 3) throw H5Error("body_acceleration_m_s2: expected 3 values");
    s.body_acceleration_m_s2 = Vec3{acc[0], acc[1], acc[2]};
    auto sv = r.read<float>("boundary_slots_u_rho", H5T_NATIVE_FLOAT);
    auto sa = r.read<int>("boundary_slots_axis", H5T_NATIVE_INT);
    if (sv.size() != 4 * sa.size()) throw H5Error("boundary slots: inconsistent sizes");
    for (size_t k = 0; k < sa.size(); ++k)
      s.slots.push_back(BoundarySlot{sv[4 * k], sv[4 * k + 1], sv[4 * k + 2], sv[4 * k + 3], sa[k]});
    auto st = r.read<long long>("steering_steps", H5T_NATIVE_LLONG);
    auto val = r.read<double>("steering_values", H5T_NATIVE_DOUBLE);
    std::string keys = r.str("steering_keys");
    size_t pos = 0;
    for (size_t k = 0; k < st.size(); ++k) {
      size_t e = keys.find('\n', pos);
      if (e == std::string::npos || k >= val.size()) throw H5Error("steering log: inconsistent sizes");
      s.applied.push_back({st[k], keys.substr(pos, e - pos), val[k]});
      pos = e + 1;
    }
    c.monitors_csv = r.str("monitors_csv");
    c.steering_csv = r.str("steering_csv");
    read_bucket_state(r, s);
    if (c.precision == "float" || c.precision == "half") {
      auto p = r.read<float>("fluid/populations", H5T_NATIVE_FLOAT);
      s.populations.assign(p.begin(), p.end());
    } else {
      s.populations = r.read<double>("fluid/populations", H5T_NATIVE_DOUBLE);
    }
  } catch (const H5Error& e) {
    throw InputError(fmt::format("{}: damaged checkpoint: {}", path, e.what()));
  }
  return c;
}

#endif  // CAISSON_HAVE_HDF5

Checkpoint read_checkpoint(const std::string& path, const Scene& scene, Precision precision) {
  Checkpoint c = read_checkpoint(path);
  const LatticeScene& L = scene.lattice;
  if (c.nx != L.nx || c.ny != L.ny || c.nz != L.nz)
    throw InputError(fmt::format("{}: checkpoint of {} x {} x {} cells (scene '{}'), but scene '{}' has {} x {} x {}",
                                 path, c.nx, c.ny, c.nz, c.scene_name, scene.name, L.nx, L.ny, L.nz));
  if (c.lattice != lattice_name(scene.fluid.lattice))
    throw InputError(fmt::format("{}: checkpoint lattice {}, scene '{}' uses {}", path, c.lattice, scene.name,
                                 lattice_name(scene.fluid.lattice)));
  if (c.precision != to_string(precision))
    throw InputError(fmt::format("{}: checkpoint precision {}, this run uses {} (pass --precision {})", path,
                                 c.precision, to_string(precision), c.precision));
  return c;
}

}  // namespace caisson
