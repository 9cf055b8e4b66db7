#include "observables_writer.hpp"

#include <cstdio>
#include <limits>
#include <string>
#include <vector>

#include "dem/simulation.hpp"

namespace dem::io {
namespace {

void string_attribute(H5::H5Object& where, const char* name, const std::string& value) {
  const H5::StrType type(H5::PredType::C_S1, H5T_VARIABLE);
  if (where.attrExists(name)) where.removeAttr(name);
  where.createAttribute(name, type, H5::DataSpace(H5S_SCALAR)).write(type, value);
}

void double_attribute(H5::H5Object& where, const char* name, double value) {
  if (where.attrExists(name)) where.removeAttr(name);
  where.createAttribute(name, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(H5S_SCALAR))
      .write(H5::PredType::NATIVE_DOUBLE, &value);
}

void uint_attribute(H5::H5Object& where, const char* name, std::uint64_t value) {
  if (where.attrExists(name)) where.removeAttr(name);
  where.createAttribute(name, H5::PredType::NATIVE_UINT64, H5::DataSpace(H5S_SCALAR))
      .write(H5::PredType::NATIVE_UINT64, &value);
}

H5::Group fresh_group(H5::Group parent, const char* name) {
  if (parent.nameExists(name)) parent.unlink(name);
  return parent.createGroup(name);
}

void dataset(H5::Group& group, const char* name, const std::vector<double>& values,
             const char* units, hsize_t rows = 0, hsize_t columns = 0) {
  const int rank = columns ? 2 : 1;
  const hsize_t dims[2] = {columns ? rows : values.size(), columns};
  H5::DataSet d = group.createDataSet(name, H5::PredType::NATIVE_DOUBLE, H5::DataSpace(rank, dims));
  if (!values.empty()) d.write(values.data(), H5::PredType::NATIVE_DOUBLE);
  string_attribute(d, "units", units);
}

void window_attributes(H5::H5Object& where, double begin, double end, std::size_t samples) {
  double_attribute(where, "window_begin", begin);
  double_attribute(where, "window_end", end);
  uint_attribute(where, "window_samples", samples);
}

}  // namespace

void write_observables(H5::H5File& file, const observables::FlowSummary& s) {
  H5::Group root = file.openGroup("/");
  const observables::HeightProfiles& p = s.profiles;
  {
    H5::Group g = fresh_group(root, "profiles");
    double_attribute(g, "bin_height", p.bin_height);
    window_attributes(g, p.window_begin, p.window_end, p.samples);
    string_attribute(g, "region", "centre: grains with |y - W/2| <= centre_half_width");
    dataset(g, "z", p.z, "D");
    dataset(g, "phi", p.centre.phi, "1");
    dataset(g, "vx", p.centre.vx, "sqrt(gD)");
    dataset(g, "vy", p.centre.vy, "sqrt(gD)");
    dataset(g, "vz", p.centre.vz, "sqrt(gD)");
    H5::Group f = g.createGroup("full_width");
    dataset(f, "phi", p.full_width.phi, "1");
    dataset(f, "vx", p.full_width.vx, "sqrt(gD)");
    dataset(f, "vy", p.full_width.vy, "sqrt(gD)");
    dataset(f, "vz", p.full_width.vz, "sqrt(gD)");
  }
  {
    const observables::CrossSectionMaps& m = s.maps;
    H5::Group g = fresh_group(root, "maps");
    double_attribute(g, "bin", m.bin);
    window_attributes(g, p.window_begin, p.window_end, m.samples);
    string_attribute(g, "layout", "rows z, columns y: value[iz][iy]");
    dataset(g, "y", m.y, "D");
    dataset(g, "z", m.z, "D");
    const hsize_t rows = m.z.size(), columns = m.y.size();
    dataset(g, "phi", m.phi, "1", rows, columns);
    dataset(g, "vx", m.vx, "sqrt(gD)", rows, columns);
    dataset(g, "vy", m.vy, "sqrt(gD)", rows, columns);
    dataset(g, "vz", m.vz, "sqrt(gD)", rows, columns);
  }
  {
    H5::Group g = fresh_group(root, "summary");
    string_attribute(g, "units", "reduced: velocity sqrt(gD), time sqrt(D/g), length D");
    string_attribute(g, "stop", s.stop);
    uint_attribute(g, "steady", s.steady ? 1 : 0);
    double_attribute(g, "t_steady", s.steady ? s.t_steady : std::numeric_limits<double>::quiet_NaN());
    window_attributes(g, s.window_begin, s.window_end, s.window_samples);
    double_attribute(g, "window_length", s.window_length);
    double_attribute(g, "V_L", s.velocity.mean);
    double_attribute(g, "V_L_std", s.velocity.std);
    double_attribute(g, "V_L_stderr", s.velocity.stderr_mean);
    uint_attribute(g, "V_L_stderr_block", s.velocity.block);
    double_attribute(g, "kinetic_energy_mean", s.kinetic_energy.mean);
    double_attribute(g, "kinetic_energy_std", s.kinetic_energy.std);
    uint_attribute(g, "fit_ok", s.fit.ok ? 1 : 0);
    double_attribute(g, "fit_V_L", s.fit.v_limit);
    double_attribute(g, "fit_V_L_error", s.fit.v_limit_error);
    double_attribute(g, "tau", s.fit.tau);
    double_attribute(g, "tau_error", s.fit.tau_error);
    double_attribute(g, "fit_rms_residual", s.fit.rms_residual);
    uint_attribute(g, "fit_points", s.fit.points);
    double_attribute(g, "phi_max_average", s.phi_max_average);
    string_attribute(g, "regime", observables::regime_name(s.regime));
    for (const observables::NamedQuantity& q : observables::named_quantities(s.quantities))
      double_attribute(g, q.name, q.value);
    uint_attribute(g, "grains_above_max_height", s.grains_above_max_height);
  }
}

void write_snapshot(H5::H5File& file, const Simulation& sim) {
  H5::Group root = file.openGroup("/");
  H5::Group group = root.nameExists("snapshots") ? root.openGroup("snapshots")
                                                 : root.createGroup("snapshots");
  char name[32];
  std::snprintf(name, sizeof name, "step_%012llu",
                static_cast<unsigned long long>(sim.step_count()));
  if (group.nameExists(name)) group.unlink(name);  // a resumed run writes it again
  const std::vector<GrainInit> grains = sim.grain_states();
  std::vector<double> rows;
  rows.reserve(grains.size() * 10);
  for (const GrainInit& g : grains)
    rows.insert(rows.end(), {g.position.x(), g.position.y(), g.position.z(), g.velocity.x(),
                             g.velocity.y(), g.velocity.z(), g.spin.x(), g.spin.y(), g.spin.z(),
                             g.diameter});
  dataset(group, name, rows, "D, sqrt(gD), sqrt(g/D), D", grains.size(), 10);
  H5::DataSet d = group.openDataSet(name);
  string_attribute(d, "columns", "x y z vx vy vz wx wy wz diameter");
  double_attribute(d, "time", sim.time());
  uint_attribute(d, "step", sim.step_count());
}

}  // namespace dem::io
