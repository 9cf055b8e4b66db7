// The result file's observables (issue 6): /profiles, /maps, /summary, /snapshots and the
// `end` of a run stopped by the steady criterion (docs/result-file.md).
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <numbers>
#include <string>
#include <vector>

#include "dem/io/observables_file.hpp"
#include "dem/io/result_writer.hpp"
#include "dem/observables/regime.hpp"
#include "dem/observables/flow_observer.hpp"
#include "dem/simulation.hpp"

namespace dem::io {
namespace {

std::filesystem::path temp_file(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("dem_io_observables_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir / name;
}

std::string string_attribute(const H5::H5Object& where, const char* name) {
  const H5::Attribute a = where.openAttribute(name);
  std::string value;
  a.read(a.getStrType(), value);
  return value;
}

double double_attribute(const H5::H5Object& where, const char* name) {
  double v = 0;
  where.openAttribute(name).read(H5::PredType::NATIVE_DOUBLE, &v);
  return v;
}

std::vector<hsize_t> shape(const H5::H5File& f, const std::string& path) {
  const H5::DataSpace space = f.openDataSet(path).getSpace();
  std::vector<hsize_t> dims(static_cast<std::size_t>(space.getSimpleExtentNdims()));
  space.getSimpleExtentDims(dims.data());
  return dims;
}

// 150 grains dropped in a narrow channel at 30 degrees (they land within about 2 time units).
Scene small_scene() {
  Scene s;
  s.length = 6;
  s.width = 5;
  s.inclination = 30 * std::numbers::pi / 180;
  s.grain_count = 150;
  s.seed = 3;
  s.dt = 1e-4;
  s.duration = 2.0;
  s.sample_interval = 0.1;
  s.observables.snapshot_interval = 0.5;
  s.observables.block_time = 0.5;
  return s;
}

// Runs `scene` with its observables into a result file at `path`: how the run ended, its end
// time, the observables' summary and the writer's error ("" if none).
struct Ran {
  RunEnd end{};
  double time = 0;
  observables::FlowSummary summary;
  std::string writer_error;
};
Ran run_to_file(const Scene& scene, const std::filesystem::path& path) {
  Simulation sim(scene);
  observables::FlowObserver flow(scene);
  ResultWriter writer(path.string(), {.case_json = "{}", .code_version = "test",
                                      .observables = &flow});
  Observer* const observers[] = {&flow, &writer};
  Ran r;
  r.end = sim.run(observers).end;
  r.time = sim.time();
  r.summary = flow.summary();
  r.writer_error = writer.error();
  return r;
}

TEST(ObservablesResult, FileHasTheProfilesMapsSummaryAndSnapshots) {
  const Scene scene = small_scene();
  const auto path = temp_file("observables.h5");
  {
    const Ran r = run_to_file(scene, path);
    ASSERT_EQ(r.end, RunEnd::kDuration);
    ASSERT_EQ(r.writer_error, "");
  }
  H5::H5File f(path.string(), H5F_ACC_RDONLY);
  EXPECT_EQ(string_attribute(f, "end"), "duration");
  const hsize_t nz = shape(f, "profiles/z").at(0);
  EXPECT_GT(nz, 4u);
  for (const char* name : {"profiles/vx", "profiles/vy", "profiles/vz", "profiles/phi",
                           "profiles/full_width/vx", "profiles/full_width/vy",
                           "profiles/full_width/vz", "profiles/full_width/phi"})
    EXPECT_EQ(shape(f, name), std::vector<hsize_t>{nz}) << name;
  const hsize_t my = shape(f, "maps/y").at(0), mz = shape(f, "maps/z").at(0);
  EXPECT_EQ(my, 5u);  // W = 5, bins of 1 D
  for (const char* name : {"maps/phi", "maps/vx", "maps/vy", "maps/vz"})
    EXPECT_EQ(shape(f, name), (std::vector<hsize_t>{mz, my})) << name;
  // The full-width phi integrates to the grains' volume: sum phi dz L W = N pi / 6.
  std::vector<double> phi(nz);
  f.openDataSet("profiles/full_width/phi").read(phi.data(), H5::PredType::NATIVE_DOUBLE);
  double volume = 0;
  for (double p : phi) volume += p * 0.5 * scene.length * scene.width;
  EXPECT_NEAR(volume, 150 * std::numbers::pi / 6, 1e-9 * volume);

  const H5::Group summary = f.openGroup("summary");
  for (const char* a : {"V_L", "V_L_std", "V_L_stderr", "tau", "tau_error", "t_steady",
                        "phi_max", "z_phi_max", "window_begin", "window_end", "window_length",
                        "bed_height", "peak_height", "base_ratio", "wall_ratio",
                        "secondary_strength", "phi_max_bin", "z_phi_max_bin", "phi_max_average"})
    EXPECT_TRUE(summary.attrExists(a)) << a;
  const std::string regime = string_attribute(summary, "regime");
  EXPECT_TRUE(regime == "unidirectional" || regime == "rolls" || regime == "supported") << regime;
  EXPECT_EQ(string_attribute(summary, "stop"), "duration");
  EXPECT_NEAR(double_attribute(summary, "window_length"), 1.0, 1e-9);  // not steady: half the run
  EXPECT_GT(double_attribute(summary, "phi_max"), 0.1);
  // A mean over bins is at most their largest.
  EXPECT_LE(double_attribute(summary, "phi_max"), double_attribute(summary, "phi_max_bin"));
  EXPECT_EQ(double_attribute(summary, "phi_max_average"), 1.0);

  const H5::Group snapshots = f.openGroup("snapshots");
  EXPECT_EQ(snapshots.getNumObjs(), 5u);  // t = 0, 0.5, 1, 1.5, 2
  EXPECT_EQ(shape(f, "snapshots/step_000000010000"), (std::vector<hsize_t>{150, 10}));
  EXPECT_NEAR(double_attribute(f.openDataSet("snapshots/step_000000010000"), "time"), 1.0, 1e-12);
  std::filesystem::remove(path);
}

TEST(ObservablesResult, UntilSteadyEndIsWritten) {
  // No gravity, grains at rest: V and KE are stationary at once; the run ends a window later.
  Scene scene = small_scene();
  scene.gravity = 0;
  scene.duration = 10;
  scene.observables.snapshot_interval = 0;
  scene.observables.stop = observables::StopMode::kUntilSteady;
  scene.observables.steady.window = 0.5;
  scene.observables.steady.windows = 1;
  scene.observables.average_window = 1;
  const auto path = temp_file("until_steady.h5");
  const Ran r = run_to_file(scene, path);
  EXPECT_EQ(r.end, RunEnd::kSteadyWindowComplete);
  EXPECT_NEAR(r.time, 2.0, 1e-9);  // windows [0, 0.5) and [0.5, 1) pass at t = 1, + 1
  H5::H5File f(path.string(), H5F_ACC_RDONLY);
  EXPECT_EQ(string_attribute(f, "end"), "steady_window_complete");
  const H5::Group summary = f.openGroup("summary");
  EXPECT_NEAR(double_attribute(summary, "t_steady"), 1.0, 1e-9);
  EXPECT_NEAR(double_attribute(summary, "window_length"), 1.0, 1e-9);
  EXPECT_EQ(string_attribute(summary, "stop"), "until_steady");
  std::filesystem::remove(path);

  // Steady at the last sample (the criterion passes at t = 1, the maximum time): no window is
  // left after t_steady, so the run averages over the fallback window, the last
  // min(average_window, half the run) = 0.5, and still says when it became steady.
  scene.duration = 1.0;
  const auto late = temp_file("steady_at_the_end.h5");
  ASSERT_EQ(run_to_file(scene, late).writer_error, "");
  const H5::Group late_summary = H5::H5File(late.string(), H5F_ACC_RDONLY).openGroup("summary");
  EXPECT_NEAR(double_attribute(late_summary, "t_steady"), 1.0, 1e-9);
  EXPECT_NEAR(double_attribute(late_summary, "window_begin"), 0.5, 1e-9);
  EXPECT_NEAR(double_attribute(late_summary, "window_length"), 0.5, 1e-9);
  std::filesystem::remove(late);
}

// The window fields read back from the file are the ones the run averaged, bit for bit, and
// the regime quantities computed from them again are the ones /summary holds: what
// `demctl summarize --reanalyze` relies on. A file without them says which group is missing.
TEST(ObservablesResult, WindowFieldsReadBackAreTheRunsAndGiveItsSummaryAgain) {
  const Scene scene = small_scene();
  const auto path = temp_file("fields.h5");
  const Ran r = run_to_file(scene, path);
  ASSERT_EQ(r.writer_error, "");
  const observables::FlowSummary& ran = r.summary;
  const WindowFields w = read_window_fields(path.string());
  const auto same = [](const std::vector<double>& a, const std::vector<double>& b,
                       const char* what) {
    ASSERT_EQ(a.size(), b.size()) << what;
    for (std::size_t k = 0; k < a.size(); ++k)  // NaN (a bin no grain reached) equals NaN
      EXPECT_TRUE(a[k] == b[k] || (std::isnan(a[k]) && std::isnan(b[k]))) << what << " " << k;
  };
  EXPECT_EQ(w.profiles.bin_height, ran.profiles.bin_height);
  EXPECT_EQ(w.profiles.samples, ran.profiles.samples);
  same(w.profiles.z, ran.profiles.z, "z");
  same(w.profiles.centre.phi, ran.profiles.centre.phi, "centre phi");
  same(w.profiles.centre.vx, ran.profiles.centre.vx, "centre vx");
  same(w.profiles.full_width.phi, ran.profiles.full_width.phi, "full width phi");
  same(w.profiles.full_width.vz, ran.profiles.full_width.vz, "full width vz");
  same(w.maps.y, ran.maps.y, "map y");
  same(w.maps.phi, ran.maps.phi, "map phi");
  same(w.maps.vy, ran.maps.vy, "map vy");
  same(w.maps.vz, ran.maps.vz, "map vz");
  const observables::ObservablesConfig& o = scene.observables;
  const observables::RegimeQuantities q = observables::regime_quantities(
      w.profiles, w.maps, scene.width, o.centre_half_width, o.phi_max_average, o.regime);
  const auto again = observables::named_quantities(q);
  const auto written = observables::named_quantities(ran.quantities);
  for (std::size_t k = 0; k < again.size(); ++k)
    EXPECT_EQ(again[k].value, written[k].value) << again[k].name;
  EXPECT_EQ(observables::classify(q, o.regime), ran.regime);

  H5::H5File(path.string(), H5F_ACC_RDWR).unlink("maps");
  try {
    read_window_fields(path.string());
    ADD_FAILURE() << "a file without /maps was read";
  } catch (const ResultFileError& e) {
    EXPECT_NE(std::string(e.what()).find(path.string() + ": no /maps"), std::string::npos)
        << e.what();
  }
  std::filesystem::remove(path);
}

}  // namespace
}  // namespace dem::io
