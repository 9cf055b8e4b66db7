#include "dem/io/checkpoint_file.hpp"

#include <H5Cpp.h>
#include <fcntl.h>
#include <unistd.h>

#include <array>
#include <cerrno>
#include <cstring>
#include <system_error>
#include <vector>

#include "dem/io/result_writer.hpp"

namespace dem::io {
namespace {

namespace fs = std::filesystem;

constexpr const char* kFormat = "dem checkpoint";

struct DoubleArray {
  const char* group;
  const char* name;
  std::vector<double> SimulationState::*member;
  bool per_grain;  // N values; else wall springs (3 N) or pair springs (one per saved spring)
};

using S = SimulationState;
constexpr std::array kDoubleArrays{
    DoubleArray{"grains", "x", &S::x, true},
    DoubleArray{"grains", "y", &S::y, true},
    DoubleArray{"grains", "z", &S::z, true},
    DoubleArray{"grains", "vx", &S::vx, true},
    DoubleArray{"grains", "vy", &S::vy, true},
    DoubleArray{"grains", "vz", &S::vz, true},
    DoubleArray{"grains", "wx", &S::wx, true},
    DoubleArray{"grains", "wy", &S::wy, true},
    DoubleArray{"grains", "wz", &S::wz, true},
    DoubleArray{"grains", "diameter", &S::diameter, true},
    DoubleArray{"grains", "fx", &S::fx, true},
    DoubleArray{"grains", "fy", &S::fy, true},
    DoubleArray{"grains", "fz", &S::fz, true},
    DoubleArray{"grains", "tx", &S::tx, true},
    DoubleArray{"grains", "ty", &S::ty, true},
    DoubleArray{"grains", "tz", &S::tz, true},
    DoubleArray{"grains", "dissipative_normal_x", &S::dissipative_normal_x, true},
    DoubleArray{"grains", "dissipative_normal_y", &S::dissipative_normal_y, true},
    DoubleArray{"grains", "dissipative_normal_z", &S::dissipative_normal_z, true},
    DoubleArray{"grains", "tangential_x", &S::tangential_x, true},
    DoubleArray{"grains", "tangential_y", &S::tangential_y, true},
    DoubleArray{"grains", "tangential_z", &S::tangential_z, true},
    DoubleArray{"neighbors", "x_at_build", &S::x_at_build, true},
    DoubleArray{"neighbors", "y_at_build", &S::y_at_build, true},
    DoubleArray{"neighbors", "z_at_build", &S::z_at_build, true},
    DoubleArray{"springs", "pair_x", &S::spring_x, false},
    DoubleArray{"springs", "pair_y", &S::spring_y, false},
    DoubleArray{"springs", "pair_z", &S::spring_z, false},
    DoubleArray{"springs", "wall_x", &S::wall_spring_x, false},
    DoubleArray{"springs", "wall_y", &S::wall_spring_y, false},
    DoubleArray{"springs", "wall_z", &S::wall_spring_z, false},
};

struct DoubleScalar {
  const char* name;
  double SimulationState::*member;
};
constexpr std::array kDoubleScalars{
    DoubleScalar{"gravity_work", &S::gravity_work},
    DoubleScalar{"elastic", &S::elastic},
    DoubleScalar{"spring_energy", &S::spring_energy},
    DoubleScalar{"tangential_losses", &S::tangential_losses},
    DoubleScalar{"dissipated_normal_damping", &S::dissipated_normal_damping},
    DoubleScalar{"dissipated_tangential_damping", &S::dissipated_tangential_damping},
    DoubleScalar{"dissipated_sliding", &S::dissipated_sliding},
    DoubleScalar{"initial_mechanical", &S::initial_mechanical},
};

std::string describe(const H5::Exception& e) { return e.getFuncName() + ": " + e.getDetailMsg(); }

template <typename T>
void write_attribute(H5::H5Object& where, const char* name, const H5::PredType& type, T value) {
  H5::Attribute a = where.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  a.write(type, &value);
}

void write_string(H5::H5Object& where, const char* name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  H5::Attribute a = where.createAttribute(name, type, H5::DataSpace(H5S_SCALAR));
  a.write(type, value);
}

template <typename T>
void write_array(H5::Group& group, const char* name, const H5::PredType& type,
                 const std::vector<T>& values) {
  const hsize_t dims[1] = {values.size()};
  H5::DataSet d = group.createDataSet(name, type, H5::DataSpace(1, dims));
  if (!values.empty()) d.write(values.data(), type);
}

// Whether "group/name" exists (H5Lexists fails, rather than says no, when the group is missing).
bool exists(const H5::H5File& file, const std::string& path) {
  const auto slash = path.find('/');
  if (slash != std::string::npos && !file.nameExists(path.substr(0, slash))) return false;
  return file.nameExists(path);
}

// Errors of reading, with the file's name in front.
class Reader {
 public:
  explicit Reader(const fs::path& path) : path_(path) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw CheckpointFileError("checkpoint file " + path_.string() + ": " + what);
  }

  template <typename T>
  T attribute(const H5::H5Object& where, const char* name, const H5::PredType& type) const {
    if (!where.attrExists(name)) fail(std::string("attribute '") + name + "' missing");
    T value{};
    H5::Attribute a = where.openAttribute(name);
    if (a.getSpace().getSimpleExtentNpoints() != 1)
      fail(std::string("attribute '") + name + "' is not a scalar");
    a.read(type, &value);
    return value;
  }

  std::string string_attribute(const H5::H5Object& where, const char* name) const {
    if (!where.attrExists(name)) fail(std::string("attribute '") + name + "' missing");
    H5::Attribute a = where.openAttribute(name);
    if (a.getTypeClass() != H5T_STRING) fail(std::string("attribute '") + name + "' is not text");
    std::string value;
    a.read(a.getStrType(), value);
    return value;
  }

  template <typename T>
  std::vector<T> array(const H5::H5File& file, const std::string& name, const H5::PredType& type,
                       std::size_t expected) const {
    if (!exists(file, name)) fail("dataset /" + name + " missing");
    H5::DataSet d = file.openDataSet(name);
    H5::DataSpace space = d.getSpace();
    if (space.getSimpleExtentNdims() != 1) fail("dataset /" + name + " is not one-dimensional");
    const auto size = static_cast<std::size_t>(space.getSimpleExtentNpoints());
    if (size != expected)
      fail("dataset /" + name + " has " + std::to_string(size) + " values, expected " +
           std::to_string(expected));
    std::vector<T> values(size);
    if (size) d.read(values.data(), type);
    return values;
  }

 private:
  fs::path path_;
};

// fsync of a file or folder by path: what makes a rename durable (POSIX: the data first,
// then the directory entry).
void fsync_path(const fs::path& path, bool directory) {
  const int fd = ::open(path.c_str(), directory ? (O_RDONLY | O_DIRECTORY) : O_RDONLY);
  if (fd < 0)
    throw CheckpointFileError("cannot open " + path.string() +
                              " to fsync it: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int saved = errno;
  ::close(fd);
  if (rc != 0)
    throw CheckpointFileError("fsync of " + path.string() + " failed: " + std::strerror(saved));
}

void write_hdf5(const fs::path& path, const SimulationState& s) {
  // Strong close: the file is really closed (and its last bytes handed to the kernel) when
  // `file` goes out of scope, before the fsync.
  H5::FileAccPropList access;
  access.setFcloseDegree(H5F_CLOSE_STRONG);
  H5::H5File file(path.string(), H5F_ACC_TRUNC, H5::FileCreatPropList::DEFAULT, access);
  write_string(file, "format", kFormat);
  write_attribute(file, "format_version", H5::PredType::NATIVE_UINT32, s.format_version);
  write_attribute(file, "checksum", H5::PredType::NATIVE_UINT64, state_checksum(s));
  write_attribute(file, "step", H5::PredType::NATIVE_UINT64, s.step);
  write_attribute(file, "threads", H5::PredType::NATIVE_UINT32, s.threads);
  write_attribute(file, "scene_hash", H5::PredType::NATIVE_UINT64, s.scene.hash);
  write_attribute(file, "grain_count", H5::PredType::NATIVE_UINT64, s.scene.grain_count);
  write_attribute(file, "dt", H5::PredType::NATIVE_DOUBLE, s.scene.dt);
  write_attribute(file, "length", H5::PredType::NATIVE_DOUBLE, s.scene.length);
  write_attribute(file, "width", H5::PredType::NATIVE_DOUBLE, s.scene.width);
  write_attribute(file, "inclination", H5::PredType::NATIVE_DOUBLE, s.scene.inclination);
  write_attribute(file, "neighbor_builds", H5::PredType::NATIVE_UINT64, s.neighbor_builds);
  write_attribute(file, "neighbor_pairs", H5::PredType::NATIVE_UINT64, s.neighbor_pairs);
  write_attribute(file, "neighbor_skin", H5::PredType::NATIVE_DOUBLE, s.neighbor_skin);
  write_attribute(file, "neighbor_built_at", H5::PredType::NATIVE_UINT64, s.neighbor_built_at);
  write_attribute(file, "contacts", H5::PredType::NATIVE_UINT64, s.contacts);
  for (const DoubleScalar& f : kDoubleScalars)
    write_attribute(file, f.name, H5::PredType::NATIVE_DOUBLE, s.*f.member);
  write_string(file, "units", kReducedUnits);
  H5::Group groups[3] = {file.createGroup("grains"), file.createGroup("neighbors"),
                         file.createGroup("springs")};
  auto group = [&](const char* name) -> H5::Group& {
    return std::strcmp(name, "grains") == 0      ? groups[0]
           : std::strcmp(name, "neighbors") == 0 ? groups[1]
                                                 : groups[2];
  };
  for (const DoubleArray& a : kDoubleArrays)
    write_array(group(a.group), a.name, H5::PredType::NATIVE_DOUBLE, s.*a.member);
  // The start state's index of each grain (the arrays are in the engine's memory order).
  if (!s.grain_id.empty()) write_array(groups[0], "id", H5::PredType::NATIVE_UINT32, s.grain_id);
  write_array(groups[2], "pair_i", H5::PredType::NATIVE_UINT32, s.spring_i);
  write_array(groups[2], "pair_j", H5::PredType::NATIVE_UINT32, s.spring_j);
  H5::Group observers = file.createGroup("observers");
  for (const auto& [name, values] : s.observers) {
    if (name.empty() || name == "." || name.find('/') != std::string::npos)
      throw CheckpointFileError("observer state name '" + name +
                                "' cannot be a dataset name (empty, '.' or with a '/')");
    write_array(observers, name.c_str(), H5::PredType::NATIVE_DOUBLE, values);
  }
}

}  // namespace

void write_checkpoint_file(const fs::path& path, const SimulationState& state) {
  H5::Exception::dontPrint();
  const fs::path tmp = path.string() + ".tmp";
  try {
    write_hdf5(tmp, state);
    fsync_path(tmp, false);
    std::error_code ec;
    fs::rename(tmp, path, ec);
    if (ec)
      throw CheckpointFileError("cannot rename " + tmp.string() + " to " + path.string() + ": " +
                                ec.message());
    const fs::path folder = path.parent_path().empty() ? fs::path(".") : path.parent_path();
    fsync_path(folder, true);
  } catch (const H5::Exception& e) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw CheckpointFileError("cannot write checkpoint file " + tmp.string() + ": " + describe(e));
  } catch (const CheckpointFileError&) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
}

SimulationState read_checkpoint_file(const fs::path& path) {
  H5::Exception::dontPrint();
  const Reader r(path);
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) r.fail("no such file");
  SimulationState s;
  try {
    if (!H5::H5File::isHdf5(path.string())) r.fail("not an HDF5 file (truncated or corrupt?)");
    std::unique_ptr<H5::H5File> opened;
    try {
      opened = std::make_unique<H5::H5File>(path.string(), H5F_ACC_RDONLY);
    } catch (const H5::Exception& e) {
      r.fail("cannot be opened as HDF5 (truncated or corrupt?): " + describe(e));
    }
    const H5::H5File& file = *opened;
    if (!file.attrExists("format") || r.string_attribute(file, "format") != kFormat)
      r.fail("not a checkpoint (no attribute format = \"dem checkpoint\")");
    s.format_version =
        r.attribute<std::uint32_t>(file, "format_version", H5::PredType::NATIVE_UINT32);
    if (s.format_version != SimulationState::kFormatVersion)
      r.fail("format version " + std::to_string(s.format_version) + ", this program reads " +
             std::to_string(SimulationState::kFormatVersion));
    const auto checksum = r.attribute<std::uint64_t>(file, "checksum", H5::PredType::NATIVE_UINT64);
    s.step = r.attribute<std::uint64_t>(file, "step", H5::PredType::NATIVE_UINT64);
    s.threads = r.attribute<std::uint32_t>(file, "threads", H5::PredType::NATIVE_UINT32);
    s.scene.hash = r.attribute<std::uint64_t>(file, "scene_hash", H5::PredType::NATIVE_UINT64);
    s.scene.grain_count =
        r.attribute<std::uint64_t>(file, "grain_count", H5::PredType::NATIVE_UINT64);
    s.scene.dt = r.attribute<double>(file, "dt", H5::PredType::NATIVE_DOUBLE);
    s.scene.length = r.attribute<double>(file, "length", H5::PredType::NATIVE_DOUBLE);
    s.scene.width = r.attribute<double>(file, "width", H5::PredType::NATIVE_DOUBLE);
    s.scene.inclination = r.attribute<double>(file, "inclination", H5::PredType::NATIVE_DOUBLE);
    s.neighbor_builds =
        r.attribute<std::uint64_t>(file, "neighbor_builds", H5::PredType::NATIVE_UINT64);
    s.neighbor_pairs =
        r.attribute<std::uint64_t>(file, "neighbor_pairs", H5::PredType::NATIVE_UINT64);
    // Absent in files of engines whose skin did not adapt: the scene's, built at the step.
    s.neighbor_skin = file.attrExists("neighbor_skin")
                          ? r.attribute<double>(file, "neighbor_skin", H5::PredType::NATIVE_DOUBLE)
                          : 0.0;
    s.neighbor_built_at =
        file.attrExists("neighbor_built_at")
            ? r.attribute<std::uint64_t>(file, "neighbor_built_at", H5::PredType::NATIVE_UINT64)
            : s.step;
    s.contacts = r.attribute<std::uint64_t>(file, "contacts", H5::PredType::NATIVE_UINT64);
    for (const DoubleScalar& f : kDoubleScalars)
      s.*f.member = r.attribute<double>(file, f.name, H5::PredType::NATIVE_DOUBLE);

    const std::size_t n = s.scene.grain_count;
    std::size_t springs = 0;
    if (exists(file, "springs/pair_i"))
      springs = static_cast<std::size_t>(
          file.openDataSet("springs/pair_i").getSpace().getSimpleExtentNpoints());
    s.spring_i =
        r.array<std::uint32_t>(file, "springs/pair_i", H5::PredType::NATIVE_UINT32, springs);
    s.spring_j =
        r.array<std::uint32_t>(file, "springs/pair_j", H5::PredType::NATIVE_UINT32, springs);
    // Absent in files of engines that never reordered grains: the identity then.
    if (exists(file, "grains/id"))
      s.grain_id = r.array<std::uint32_t>(file, "grains/id", H5::PredType::NATIVE_UINT32, n);
    for (const DoubleArray& a : kDoubleArrays) {
      const std::size_t expected =
          a.per_grain ? n : (std::strncmp(a.name, "wall", 4) == 0 ? 3 * n : springs);
      s.*a.member = r.array<double>(file, std::string(a.group) + "/" + a.name,
                                    H5::PredType::NATIVE_DOUBLE, expected);
    }
    // Observers' state: whatever arrays the group holds (absent in files of no observer).
    if (file.nameExists("observers")) {
      H5::Group observers = file.openGroup("observers");
      for (hsize_t k = 0; k < observers.getNumObjs(); ++k) {
        const std::string name = observers.getObjnameByIdx(k);
        H5::DataSet d = observers.openDataSet(name);
        std::vector<double> values(
            static_cast<std::size_t>(d.getSpace().getSimpleExtentNpoints()));
        if (!values.empty()) d.read(values.data(), H5::PredType::NATIVE_DOUBLE);
        s.observers.emplace(name, std::move(values));
      }
    }
    if (state_checksum(s) != checksum) r.fail("checksum does not match its contents (corrupt)");
  } catch (const H5::Exception& e) {
    r.fail("unreadable (truncated or corrupt?): " + describe(e));
  }
  return s;
}

void CheckpointFileSink::write(const SimulationState& state) {
  std::string error;
  try {
    write_checkpoint_file(path_, state);
  } catch (const std::exception& e) {
    error = e.what();
  }
  std::lock_guard lock(mutex_);
  error_ = error;
  if (error.empty()) {
    ++written_;
    last_step_ = state.step;
  }
}

std::uint64_t CheckpointFileSink::written() const {
  std::lock_guard lock(mutex_);
  return written_;
}

std::uint64_t CheckpointFileSink::last_step() const {
  std::lock_guard lock(mutex_);
  return last_step_;
}

std::string CheckpointFileSink::error() const {
  std::lock_guard lock(mutex_);
  return error_;
}

}  // namespace dem::io
