#include <H5Cpp.h>

#include <vector>

#include "dem/io/observables_file.hpp"
#include "dem/io/result_writer.hpp"

namespace dem::io {
namespace {

struct Reader {
  const std::string& path;
  H5::H5File file;

  [[noreturn]] void fail(const std::string& what) const {
    throw ResultFileError(path + ": " + what);
  }

  H5::Group group(const std::string& name) {
    if (!file.nameExists(name))
      fail("no /" + name + " (the run ended before it wrote its observables, or it had none)");
    return file.openGroup(name);
  }

  double attribute(const H5::Group& g, const std::string& group_name, const char* name) {
    if (!g.attrExists(name)) fail("/" + group_name + " has no attribute " + name);
    double v = 0;
    g.openAttribute(name).read(H5::PredType::NATIVE_DOUBLE, &v);
    return v;
  }

  std::size_t count(const H5::Group& g, const std::string& group_name, const char* name) {
    if (!g.attrExists(name)) fail("/" + group_name + " has no attribute " + name);
    unsigned long long v = 0;
    g.openAttribute(name).read(H5::PredType::NATIVE_ULLONG, &v);
    return static_cast<std::size_t>(v);
  }

  // `expected`: the number of values it must hold (0: any).
  std::vector<double> values(const std::string& name, std::size_t expected) {
    if (!file.nameExists(name)) fail("no dataset /" + name);
    const H5::DataSet d = file.openDataSet(name);
    const auto n = static_cast<std::size_t>(d.getSpace().getSimpleExtentNpoints());
    if (expected && n != expected)
      fail("/" + name + " holds " + std::to_string(n) + " values, expected " +
           std::to_string(expected));
    std::vector<double> v(n);
    if (n) d.read(v.data(), H5::PredType::NATIVE_DOUBLE);
    return v;
  }
};

}  // namespace

WindowFields read_window_fields(const std::string& path) {
  H5::Exception::dontPrint();
  WindowFields w;
  try {
    Reader r{path, H5::H5File(path, H5F_ACC_RDONLY)};
    observables::HeightProfiles& p = w.profiles;
    const H5::Group profiles = r.group("profiles");
    p.bin_height = r.attribute(profiles, "profiles", "bin_height");
    p.window_begin = r.attribute(profiles, "profiles", "window_begin");
    p.window_end = r.attribute(profiles, "profiles", "window_end");
    p.samples = r.count(profiles, "profiles", "window_samples");
    p.z = r.values("profiles/z", 0);
    const std::size_t nz = p.z.size();
    for (auto [region, prefix] : {std::pair{&p.centre, std::string("profiles/")},
                                  std::pair{&p.full_width, std::string("profiles/full_width/")}}) {
      region->phi = r.values(prefix + "phi", nz);
      region->vx = r.values(prefix + "vx", nz);
      region->vy = r.values(prefix + "vy", nz);
      region->vz = r.values(prefix + "vz", nz);
    }
    observables::CrossSectionMaps& m = w.maps;
    const H5::Group maps = r.group("maps");
    m.bin = r.attribute(maps, "maps", "bin");
    m.samples = r.count(maps, "maps", "window_samples");
    m.y = r.values("maps/y", 0);
    m.z = r.values("maps/z", 0);
    const std::size_t cells = m.y.size() * m.z.size();
    m.phi = r.values("maps/phi", cells);
    m.vx = r.values("maps/vx", cells);
    m.vy = r.values("maps/vy", cells);
    m.vz = r.values("maps/vz", cells);
  } catch (const H5::Exception& e) {
    throw ResultFileError(path + ": cannot read the window fields: " + e.getDetailMsg());
  }
  return w;
}

}  // namespace dem::io
