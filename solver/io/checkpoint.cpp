#include "io/checkpoint.hpp"
#include <cstdio>
#include <cstdlib>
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

Checkpoint make_checkpoint(const Simulation& sim) {
  Checkpoint c;
  const Scene& s = sim.scene();
  c.scene_name = s.name;
  c.lattice = lattice_name(s.fluid.lattice);
  c.precision = to_string(sim.fluid().precision());
  c.backend = to_string(sim.fluid().backend());
  c.nx = s.lattice.nx, c.ny = s.lattice.ny, c.nz = s.lattice.nz;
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
};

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
      Hid g(H5Gcreate2(f, "fluid", H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT), H5Gclose);
      if (c.precision == "float") write_populations<float>(f, s.populations, H5T_NATIVE_FLOAT);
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
    if (c.version != kCheckpointVersion)
      throw H5Error(fmt::format("format version {}, this caisson reads version {}", c.version, kCheckpointVersion));
    c.scene_name = r.str("scene_name");
    c.lattice = r.str("lattice");
    c.precision = r.str("precision");
    c.backend = r.str("backend");
    auto cells = r.read<long long>("cells", H5T_NATIVE_LLONG);
    if (cells.size() != 3) throw H5Error("cells: expected 3 values");
    c.nx = int(cells[0]), c.ny = int(cells[1]), c.nz = int(cells[2]);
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
    if (c.precision == "float") {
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
