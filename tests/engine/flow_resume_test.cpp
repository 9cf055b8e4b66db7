// The flow observer across a checkpoint: a small flowing case with stop = until_steady, profile
// blocks, maps, grain snapshots and live profiles, run uninterrupted, and run again stopped at a
// step, checkpointed through the HDF5 checkpoint file, resumed with a fresh FlowObserver and a
// result file reopened by ResultWriter::resume, run to its end. The FlowSummary (V_L, its std
// and stderr, t_steady, the fit, phi_max, the regime, every profile and map value), the live
// profiles given after the resume, and the result files' /summary attributes, /profiles,
// /maps, /snapshots, /timeseries and /energy equal the uninterrupted run's, bit for bit.
// Two interruptions: a stop before the steady state (the stop's checkpoint), and a kill after
// it (the last periodic checkpoint, the result file holding samples, snapshots and even the
// /summary of the stopped run past it), both after the profile blocks were merged.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <stop_token>
#include <string>
#include <tuple>
#include <type_traits>
#include <vector>

#include "dem/io/checkpoint_file.hpp"
#include "dem/io/result_writer.hpp"
#include "dem/observables/flow_observer.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

namespace fs = std::filesystem;
using observables::FlowObserver;
using observables::FlowSummary;
using observables::LiveProfiles;

// The narrow channel of physics_until_steady_test (344 grains, soft grains, dt = 1e-3) with a
// looser criterion (windows of 2, 10 %, 2 passes): steady at t = 22, then it averages 4 more
// (2 s of one core). Blocks of one sample each (0.05): past 256 blocks (t = 12.8, then 25.6)
// they are merged and the block time doubles: before both interruptions, and after one.
Scene flow_scene() {
  Scene s;
  s.length = 10;
  s.width = 6;
  s.inclination = 32 * test::kPi / 180;
  s.grain_count = grains_for_holdup(3, s.length, s.width);
  s.grain_grain = restitution_form(0.972, 0.25, 0.33, 2e4);
  s.grain_wall = restitution_form(0.8, 0.35, 0.596, 2e4);
  s.dt = 1e-3;
  s.duration = 40;  // the maximum time
  s.sample_interval = 0.05;
  s.seed = 3;
  s.observables.stop = observables::StopMode::kUntilSteady;
  s.observables.average_window = 4;
  s.observables.steady.window = 2;
  s.observables.steady.tolerance = 0.1;
  s.observables.steady.windows = 2;
  s.observables.block_time = 0.05;
  s.observables.profile_interval = 0.7;
  s.observables.snapshot_interval = 1.3;
  return s;
}

fs::path temp_path(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("dem_flow_resume_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

io::ResultMetadata metadata(const FlowObserver* flow) {
  io::ResultMetadata m;
  m.case_json = "{\"name\": \"flow resume test\"}";
  m.code_version = "test";
  m.flush_every = 7;  // buffered: the checkpoints flush
  m.observables = flow;
  return m;
}

struct StopAt : Observer {
  std::stop_source source;
  std::uint64_t step;
  explicit StopAt(std::uint64_t s) : step(s) {}
  void on_sample(const Simulation&, const Sample& s) override {
    if (s.step == step) source.request_stop();
  }
};

// Writes to the file only the checkpoint of one step (as if the process died after it).
struct OnlyAt : CheckpointSink {
  io::CheckpointFileSink file;
  std::uint64_t step;
  OnlyAt(fs::path path, std::uint64_t s) : file(std::move(path)), step(s) {}
  void write(const SimulationState& s) override {
    if (s.step == step) file.write(s);
  }
};

// --- Comparisons, bit for bit (NaN bins of the profiles included) --------------------------

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void expect_same(const char* name, double a, double b) {
  EXPECT_TRUE(same_bits(a, b)) << name << ": " << a << " != " << b;
}

void expect_same(const char* name, const std::vector<double>& a, const std::vector<double>& b) {
  ASSERT_EQ(a.size(), b.size()) << name;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (!same_bits(a[i], b[i])) {
      ADD_FAILURE() << name << "[" << i << "]: " << a[i] << " != " << b[i];
      return;
    }
}

void expect_same_summary(const FlowSummary& a, const FlowSummary& b) {
  EXPECT_EQ(a.stop, b.stop);
  EXPECT_EQ(a.steady, b.steady);
  expect_same("t_steady", a.t_steady, b.t_steady);
  expect_same("window_begin", a.window_begin, b.window_begin);
  expect_same("window_end", a.window_end, b.window_end);
  expect_same("window_length", a.window_length, b.window_length);
  EXPECT_EQ(a.window_samples, b.window_samples);
  for (auto [name, u, v] : {std::tuple{"velocity", &a.velocity, &b.velocity},
                            std::tuple{"kinetic_energy", &a.kinetic_energy, &b.kinetic_energy}}) {
    SCOPED_TRACE(name);
    EXPECT_EQ(u->n, v->n);
    expect_same("mean", u->mean, v->mean);
    expect_same("std", u->std, v->std);
    expect_same("stderr", u->stderr_mean, v->stderr_mean);
    EXPECT_EQ(u->block, v->block);
  }
  EXPECT_EQ(a.fit.ok, b.fit.ok);
  expect_same("fit.v_limit", a.fit.v_limit, b.fit.v_limit);
  expect_same("fit.v_limit_error", a.fit.v_limit_error, b.fit.v_limit_error);
  expect_same("fit.tau", a.fit.tau, b.fit.tau);
  expect_same("fit.tau_error", a.fit.tau_error, b.fit.tau_error);
  expect_same("fit.rms_residual", a.fit.rms_residual, b.fit.rms_residual);
  EXPECT_EQ(a.fit.points, b.fit.points);
  EXPECT_EQ(a.fit.iterations, b.fit.iterations);
  const observables::HeightProfiles &p = a.profiles, &q = b.profiles;
  expect_same("profiles.bin_height", p.bin_height, q.bin_height);
  expect_same("profiles.z", p.z, q.z);
  expect_same("profiles.centre.phi", p.centre.phi, q.centre.phi);
  expect_same("profiles.centre.vx", p.centre.vx, q.centre.vx);
  expect_same("profiles.centre.vy", p.centre.vy, q.centre.vy);
  expect_same("profiles.centre.vz", p.centre.vz, q.centre.vz);
  expect_same("profiles.full_width.phi", p.full_width.phi, q.full_width.phi);
  expect_same("profiles.full_width.vx", p.full_width.vx, q.full_width.vx);
  expect_same("profiles.full_width.vy", p.full_width.vy, q.full_width.vy);
  expect_same("profiles.full_width.vz", p.full_width.vz, q.full_width.vz);
  expect_same("profiles.window_begin", p.window_begin, q.window_begin);
  expect_same("profiles.window_end", p.window_end, q.window_end);
  EXPECT_EQ(p.samples, q.samples);
  const observables::CrossSectionMaps &m = a.maps, &n = b.maps;
  expect_same("maps.bin", m.bin, n.bin);
  expect_same("maps.y", m.y, n.y);
  expect_same("maps.z", m.z, n.z);
  expect_same("maps.phi", m.phi, n.phi);
  expect_same("maps.vx", m.vx, n.vx);
  expect_same("maps.vy", m.vy, n.vy);
  expect_same("maps.vz", m.vz, n.vz);
  EXPECT_EQ(m.samples, n.samples);
  EXPECT_EQ(a.regime, b.regime);
  const auto r = observables::named_quantities(a.quantities);
  const auto o = observables::named_quantities(b.quantities);
  for (std::size_t k = 0; k < r.size(); ++k) expect_same(r[k].name, r[k].value, o[k].value);
  EXPECT_EQ(a.grains_above_max_height, b.grains_above_max_height);
}

void expect_same_live(const std::vector<LiveProfiles>& a, const std::vector<LiveProfiles>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    SCOPED_TRACE("live profiles " + std::to_string(k) + " at t = " + std::to_string(b[k].time));
    expect_same("time", a[k].time, b[k].time);
    expect_same("window_begin", a[k].window_begin, b[k].window_begin);
    expect_same("window_end", a[k].window_end, b[k].window_end);
    EXPECT_EQ(a[k].samples, b[k].samples);
    EXPECT_EQ(a[k].steady, b[k].steady);
    expect_same("t_steady", a[k].t_steady, b[k].t_steady);
    expect_same("z", a[k].z, b[k].z);
    expect_same("vx", a[k].vx, b[k].vx);
    expect_same("phi", a[k].phi, b[k].phi);
    expect_same("vx_full_width", a[k].vx_full_width, b[k].vx_full_width);
    expect_same("phi_full_width", a[k].phi_full_width, b[k].phi_full_width);
  }
}

// The bytes of an attribute or dataset (numbers), or its text (a string attribute).
template <typename H>
std::string contents(const H& object) {
  if (object.getTypeClass() == H5T_STRING) {
    std::string s;
    if constexpr (std::is_same_v<H, H5::Attribute>) object.read(object.getStrType(), s);
    return "string:" + s;
  }
  const H5::DataType type = object.getDataType();
  std::string bytes(
      static_cast<std::size_t>(object.getSpace().getSimpleExtentNpoints()) * type.getSize(), '\0');
  if (!bytes.empty()) {
    if constexpr (std::is_same_v<H, H5::Attribute>)
      object.read(type, bytes.data());
    else
      object.read(bytes.data(), type);
  }
  return bytes;
}

void expect_same_attributes(const H5::H5Object& a, const H5::H5Object& b, const std::string& at) {
  ASSERT_EQ(a.getNumAttrs(), b.getNumAttrs()) << at;
  for (int k = 0; k < a.getNumAttrs(); ++k) {
    const H5::Attribute x = a.openAttribute(static_cast<unsigned>(k));
    const std::string name = x.getName();
    ASSERT_TRUE(b.attrExists(name)) << at << " @" << name;
    EXPECT_TRUE(contents(x) == contents(b.openAttribute(name))) << at << " @" << name;
  }
}

// Every attribute, subgroup and dataset of group `path`, recursively, but those in `skip`.
std::size_t expect_same_group(const H5::H5File& fa, const H5::H5File& fb, const std::string& path,
                              const std::vector<std::string>& skip = {}) {
  SCOPED_TRACE(path);
  EXPECT_TRUE(fa.nameExists(path) && fb.nameExists(path));
  if (!fa.nameExists(path) || !fb.nameExists(path)) return 0;
  const H5::Group a = fa.openGroup(path), b = fb.openGroup(path);
  expect_same_attributes(a, b, path);
  EXPECT_EQ(a.getNumObjs(), b.getNumObjs());
  std::size_t datasets = 0;
  for (hsize_t k = 0; k < a.getNumObjs(); ++k) {
    const std::string name = a.getObjnameByIdx(k), full = path + "/" + name;
    if (std::find(skip.begin(), skip.end(), full) != skip.end()) continue;
    EXPECT_TRUE(b.nameExists(name)) << full;
    if (!b.nameExists(name)) continue;
    if (a.getObjTypeByIdx(k) == H5G_GROUP) {
      datasets += expect_same_group(fa, fb, full, skip);
    } else {
      const H5::DataSet x = a.openDataSet(name), y = b.openDataSet(name);
      EXPECT_TRUE(contents(x) == contents(y)) << full;
      expect_same_attributes(x, y, full);
      ++datasets;
    }
  }
  return datasets;
}

void expect_same_files(const fs::path& a, const fs::path& b) {
  const H5::H5File fa(a.string(), H5F_ACC_RDONLY), fb(b.string(), H5F_ACC_RDONLY);
  const H5::Group ra = fa.openGroup("/"), rb = fb.openGroup("/");
  for (const char* name : {"end", "error", "case", "grain_count"})
    EXPECT_TRUE(contents(ra.openAttribute(name)) == contents(rb.openAttribute(name))) << name;
  EXPECT_EQ(expect_same_group(fa, fb, "/summary"), 0u);  // attributes only
  EXPECT_EQ(expect_same_group(fa, fb, "/profiles"), 9u);
  EXPECT_EQ(expect_same_group(fa, fb, "/maps"), 6u);
  EXPECT_GT(expect_same_group(fa, fb, "/snapshots"), 5u);
  expect_same_group(fa, fb, "/timeseries", {"/timeseries/steps_per_second"});
  expect_same_group(fa, fb, "/energy");
  expect_same_group(fa, fb, "/grains");
}

// --- Runs -----------------------------------------------------------------------------------

struct FlowRun {
  RunOutcome outcome;
  std::uint64_t end_step = 0;
  FlowSummary summary;
  std::vector<LiveProfiles> live;  // given to the live callback
};

// The uninterrupted run, with its result file.
const FlowRun& reference() {
  static const FlowRun r = [] {
    FlowRun out;
    const Scene scene = flow_scene();
    Simulation sim(scene);
    FlowObserver flow(scene);
    flow.set_live_callback([&](const LiveProfiles& p) { out.live.push_back(p); });
    io::ResultWriter writer(temp_path("reference.h5").string(), metadata(&flow));
    Observer* obs[] = {&flow, &writer};
    out.outcome = sim.run(obs);
    EXPECT_EQ(writer.error(), "");
    out.end_step = sim.step_count();
    out.summary = flow.summary();
    return out;
  }();
  return r;
}

// Resumes from a checkpoint file (fresh observers, the result file reopened) to the end.
FlowRun resume(const fs::path& checkpoint, const fs::path& result) {
  FlowRun out;
  const Scene scene = flow_scene();
  const SimulationState state = io::read_checkpoint_file(checkpoint);
  EXPECT_TRUE(state.observers.count("flow.state"));
  Simulation sim(scene, state);
  FlowObserver flow(scene);
  flow.set_live_callback([&](const LiveProfiles& p) { out.live.push_back(p); });
  auto writer = io::ResultWriter::resume(result.string(), metadata(&flow), state.step);
  Observer* obs[] = {&flow, writer.get()};
  out.outcome = sim.run(obs);
  EXPECT_EQ(writer->error(), "");
  out.end_step = sim.step_count();
  out.summary = flow.summary();
  return out;
}

std::vector<LiveProfiles> live_after(const std::vector<LiveProfiles>& all, double t) {
  std::vector<LiveProfiles> out;
  for (const LiveProfiles& p : all)
    if (p.time > t) out.push_back(p);
  return out;
}

// Where the kill test interrupts the reference, chosen from its trajectory (a chaotic flow:
// any change of rounding in the engine moves t_steady and the end): the first periodic
// checkpoint (every 2000 steps) after the steady state, a stop 1.45 time units later (between
// two snapshots), and the snapshots on either side of the checkpoint (every 1.3, 1300 steps).
// The steady window is 4000 steps, so the stop always falls before the end, wherever t_steady
// lands on the grid of checkpoints.
struct KillPoints {
  std::uint64_t checkpoint = 0, stop = 0, snapshot_before = 0, snapshot_after = 0;
};
KillPoints kill_points(const FlowRun& ref) {
  KillPoints k;
  const auto steady_step = static_cast<std::uint64_t>(std::llround(ref.summary.t_steady * 1e3));
  k.checkpoint = (steady_step / 2000 + 1) * 2000;
  k.stop = k.checkpoint + 1450;
  k.snapshot_before = k.checkpoint / 1300 * 1300;
  k.snapshot_after = k.snapshot_before + 1300;
  return k;
}
std::string snapshot_name(std::uint64_t step) {
  char name[64];
  std::snprintf(name, sizeof name, "snapshots/step_%012llu", static_cast<unsigned long long>(step));
  return name;
}

TEST(FlowResume, TheReferenceBecomesSteadyAfterTheBlocksMerge) {
  const FlowRun& ref = reference();
  const FlowSummary& s = ref.summary;
  test::report("t_steady", s.t_steady);
  test::report("t_end", static_cast<double>(ref.end_step) * 1e-3);
  test::report("V_L", s.velocity.mean);
  test::report("fit_tau", s.fit.tau);
  test::report("phi_max", s.quantities.phi_max);
  test::report("live_profiles", static_cast<double>(ref.live.size()));
  ASSERT_EQ(ref.outcome.end, RunEnd::kSteadyWindowComplete) << ref.outcome.message;
  ASSERT_TRUE(s.steady);
  // Both interruptions below (t = 13.5, and kill_points) are after the first merge of the
  // blocks (t = 12.8); the first before t_steady, the second after it and before the end.
  EXPECT_GT(s.t_steady, 13.5);
  EXPECT_GT(ref.end_step, kill_points(ref).stop);
  EXPECT_TRUE(s.fit.ok);
  EXPECT_GT(s.velocity.mean, 1);
  EXPECT_NE(s.regime, observables::Regime::kUnknown);
  EXPECT_GT(ref.live.size(), 20u);
}

// Stopped before the steady state: resumed from the checkpoint of its stop.
TEST(FlowResume, StopBeforeSteadyResumesBitwise) {
  const FlowRun& ref = reference();
  ASSERT_TRUE(ref.summary.steady);
  const Scene scene = flow_scene();
  const fs::path result = temp_path("stop.h5"), checkpoint = temp_path("stop.ckpt.h5");
  constexpr std::uint64_t kStop = 13500;
  std::vector<LiveProfiles> live_before;
  {
    Simulation sim(scene);
    FlowObserver flow(scene);
    flow.set_live_callback([&](const LiveProfiles& p) { live_before.push_back(p); });
    io::ResultWriter writer(result.string(), metadata(&flow));
    StopAt stop(kStop);
    io::CheckpointFileSink sink(checkpoint);
    Observer* obs[] = {&flow, &writer, &stop};
    ASSERT_EQ(sim.run(obs, stop.source.get_token(), &sink, 0).end, RunEnd::kCancelled);
    ASSERT_EQ(sink.last_step(), kStop);
    EXPECT_FALSE(flow.steady());
  }
  const FlowRun r = resume(checkpoint, result);
  EXPECT_EQ(r.outcome.end, ref.outcome.end);
  EXPECT_EQ(r.outcome.message, ref.outcome.message);
  EXPECT_EQ(r.end_step, ref.end_step);
  expect_same_summary(r.summary, ref.summary);
  // The live profiles: those of the stopped run then those of the resumed one are the
  // reference's, at the same times.
  std::vector<LiveProfiles> live = live_before;
  live.insert(live.end(), r.live.begin(), r.live.end());
  expect_same_live(live, ref.live);
  expect_same_files(result, temp_path("reference.h5"));
}

// Killed after the steady state: resumed from the last periodic checkpoint, with a result file
// that holds samples, snapshots, /grains/final and the /summary of a stop past that checkpoint.
TEST(FlowResume, KillAfterSteadyResumesFromThePeriodicCheckpointBitwise) {
  const FlowRun& ref = reference();
  ASSERT_TRUE(ref.summary.steady);
  const Scene scene = flow_scene();
  const fs::path result = temp_path("kill.h5"), checkpoint = temp_path("kill.ckpt.h5");
  const KillPoints points = kill_points(ref);
  const std::uint64_t kCheckpoint = points.checkpoint, kStop = points.stop;
  ASSERT_GT(static_cast<double>(kCheckpoint) * 1e-3, ref.summary.t_steady);
  ASSERT_GT(ref.end_step, kStop);
  {
    Simulation sim(scene);
    FlowObserver flow(scene);
    io::ResultWriter writer(result.string(), metadata(&flow));
    StopAt stop(kStop);
    OnlyAt sink(checkpoint, kCheckpoint);
    Observer* obs[] = {&flow, &writer, &stop};
    ASSERT_EQ(sim.run(obs, stop.source.get_token(), &sink, 2000).end, RunEnd::kCancelled);
    ASSERT_EQ(sink.file.last_step(), kCheckpoint);
    EXPECT_TRUE(flow.steady());
  }
  {
    const H5::H5File f(result.string(), H5F_ACC_RDONLY);
    EXPECT_TRUE(f.nameExists("summary"));
    EXPECT_TRUE(f.nameExists("grains/final"));
    EXPECT_TRUE(f.nameExists(snapshot_name(points.snapshot_after)));  // past the checkpoint
  }
  {
    // Reopened for the resume: what came after the checkpoint is gone.
    auto writer = io::ResultWriter::resume(result.string(), metadata(nullptr), kCheckpoint);
    writer.reset();
    const H5::H5File f(result.string(), H5F_ACC_RDONLY);
    EXPECT_FALSE(f.nameExists("summary"));
    EXPECT_FALSE(f.nameExists("profiles"));
    EXPECT_FALSE(f.nameExists("maps"));
    EXPECT_FALSE(f.nameExists("grains/final"));
    EXPECT_TRUE(f.nameExists(snapshot_name(points.snapshot_before)));
    EXPECT_FALSE(f.nameExists(snapshot_name(points.snapshot_after)));
  }
  const FlowRun r = resume(checkpoint, result);
  EXPECT_EQ(r.outcome.end, ref.outcome.end);
  EXPECT_EQ(r.end_step, ref.end_step);
  expect_same_summary(r.summary, ref.summary);
  expect_same_live(r.live, live_after(ref.live, static_cast<double>(kCheckpoint) * 1e-3 + 1e-9));
  expect_same_files(result, temp_path("reference.h5"));
}

}  // namespace
}  // namespace dem
