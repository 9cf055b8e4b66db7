// Checkpoints: a run stopped, saved to an HDF5 checkpoint file, destroyed, resumed from the
// file and run to the end computes exactly the doubles of the uninterrupted run (every value of
// the final state compared bit for bit, and every sample), whether it resumes from the
// checkpoint written when it stopped or from an earlier periodic one (a kill -9 between two
// checkpoints). Also: checkpoints do not perturb the run that writes them, and a checkpoint
// of another case is refused.
#include "dem/checkpoint.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <functional>
#include <memory>
#include <stop_token>
#include <vector>

#include "dem/io/checkpoint_file.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

namespace fs = std::filesystem;

// A small flowing case: 300 grains dropped in a narrow channel at 30 degrees with the study's
// frictional materials. In 8 time units the layer lands, piles and flows: hundreds of contacts
// open and close and the neighbour list is rebuilt many times. 80000 steps.
Scene flowing_scene() {
  Scene s;
  s.length = 8;
  s.width = 6;
  s.inclination = 30 * test::kPi / 180;
  s.grain_count = 300;
  s.seed = 7;
  s.dt = 1e-4;
  s.duration = 8.0;
  s.sample_interval = 0.2;  // 2000 steps
  return s;
}

std::uint64_t scene_steps(const Scene& s) {
  return static_cast<std::uint64_t>(std::llround(s.duration / s.dt));
}

// The state at the end of the scene's duration, uninterrupted.
SimulationState final_state_of(const Scene& scene) {
  Simulation sim(scene);
  sim.step(scene_steps(scene));
  return sim.checkpoint();
}

// Runs `scene` to step `at` (`inspect` sees it there), writes its checkpoint to `file`,
// resumes a simulation from the file and runs it to the scene's end.
std::unique_ptr<Simulation> resumed_to_the_end(
    const Scene& scene, std::uint64_t at, const fs::path& file,
    const std::function<void(const Simulation&, const SimulationState&)>& inspect = {}) {
  {
    Simulation sim(scene);
    sim.step(at);
    const SimulationState saved = sim.checkpoint();
    if (inspect) inspect(sim, saved);
    io::write_checkpoint_file(file, saved);
  }
  auto resumed = std::make_unique<Simulation>(scene, io::read_checkpoint_file(file));
  resumed->step(scene_steps(scene) - at);
  return resumed;
}

// How many grains a saved state holds away from their start-state place.
std::size_t places_moved(const std::vector<std::uint32_t>& ids) {
  std::size_t moved = 0;
  for (std::size_t k = 0; k < ids.size(); ++k) moved += ids[k] != k;
  return moved;
}

// Every number of the state, compared by bytes (== would call +0 and -0 equal).
void expect_bitwise_equal(const SimulationState& a, const SimulationState& b) {
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.scene.hash, b.scene.hash);
  EXPECT_EQ(a.neighbor_builds, b.neighbor_builds);
  EXPECT_EQ(a.neighbor_pairs, b.neighbor_pairs);
  EXPECT_EQ(a.contacts, b.contacts);
  EXPECT_EQ(a.spring_i, b.spring_i);
  EXPECT_EQ(a.spring_j, b.spring_j);
  EXPECT_EQ(a.grain_id, b.grain_id);
  const auto same = [](const char* name, const std::vector<double>& u,
                       const std::vector<double>& v) {
    ASSERT_EQ(u.size(), v.size()) << name;
    for (std::size_t i = 0; i < u.size(); ++i)
      if (std::memcmp(&u[i], &v[i], sizeof(double)) != 0) {
        ADD_FAILURE() << name << "[" << i << "]: " << u[i] << " != " << v[i];
        return;
      }
  };
#define SAME(field) same(#field, a.field, b.field)
  SAME(x), SAME(y), SAME(z), SAME(vx), SAME(vy), SAME(vz), SAME(wx), SAME(wy), SAME(wz);
  SAME(diameter), SAME(fx), SAME(fy), SAME(fz), SAME(tx), SAME(ty), SAME(tz);
  SAME(dissipative_normal_x), SAME(dissipative_normal_y), SAME(dissipative_normal_z);
  SAME(tangential_x), SAME(tangential_y), SAME(tangential_z);
  SAME(x_at_build), SAME(y_at_build), SAME(z_at_build);
  SAME(spring_x), SAME(spring_y), SAME(spring_z);
  SAME(wall_spring_x), SAME(wall_spring_y), SAME(wall_spring_z);
#undef SAME
  const std::vector<double> sa = {a.gravity_work,
                                  a.elastic,
                                  a.spring_energy,
                                  a.tangential_losses,
                                  a.dissipated_normal_damping,
                                  a.dissipated_tangential_damping,
                                  a.dissipated_sliding,
                                  a.initial_mechanical};
  const std::vector<double> sb = {b.gravity_work,
                                  b.elastic,
                                  b.spring_energy,
                                  b.tangential_losses,
                                  b.dissipated_normal_damping,
                                  b.dissipated_tangential_damping,
                                  b.dissipated_sliding,
                                  b.initial_mechanical};
  same("audit accumulators", sa, sb);
  EXPECT_EQ(state_checksum(a), state_checksum(b));
}

// Samples equal in every simulated number (steps_per_second is wall-clock).
void expect_same_samples(const std::vector<Sample>& a, const std::vector<Sample>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    SCOPED_TRACE("sample " + std::to_string(k));
    EXPECT_EQ(a[k].step, b[k].step);
    const double u[] = {a[k].time,
                        a[k].mean_velocity.x(),
                        a[k].mean_velocity.y(),
                        a[k].mean_velocity.z(),
                        a[k].kinetic_energy,
                        a[k].energy.gravity_work,
                        a[k].energy.elastic,
                        a[k].energy.dissipated_normal_damping,
                        a[k].energy.dissipated_tangential_damping,
                        a[k].energy.dissipated_sliding,
                        a[k].energy.residual};
    const double v[] = {b[k].time,
                        b[k].mean_velocity.x(),
                        b[k].mean_velocity.y(),
                        b[k].mean_velocity.z(),
                        b[k].kinetic_energy,
                        b[k].energy.gravity_work,
                        b[k].energy.elastic,
                        b[k].energy.dissipated_normal_damping,
                        b[k].energy.dissipated_tangential_damping,
                        b[k].energy.dissipated_sliding,
                        b[k].energy.residual};
    EXPECT_EQ(std::memcmp(u, v, sizeof u), 0);
  }
}

struct Recorder : Observer {
  std::vector<Sample> samples;
  int starts = 0, resumes = 0, checkpoints = 0;
  std::uint64_t resumed_at = 0;
  void on_start(const Simulation& sim, const Sample& first) override {
    ++starts;
    on_sample(sim, first);
  }
  void on_resume(const Simulation& sim, const Sample&) override {
    ++resumes;
    resumed_at = sim.step_count();
  }
  void on_checkpoint(const Simulation&) override { ++checkpoints; }
  void on_sample(const Simulation&, const Sample& s) override { samples.push_back(s); }
};

// An observer with running state: the sum of V(t) over the samples, as a time average would
// keep it. It travels in the checkpoint (save_state / resumed_observer_data).
struct Averager : Observer {
  double sum = 0;
  double count = 0;
  void on_sample(const Simulation&, const Sample& s) override {
    sum += s.mean_velocity.x();
    count += 1;
  }
  void save_state(ObserverData& out) const override { out["averager"] = {sum, count}; }
  void on_resume(const Simulation& sim, const Sample&) override {
    // Absent from checkpoints written without an Averager (those tests check the grains only).
    const auto it = sim.resumed_observer_data().find("averager");
    if (it == sim.resumed_observer_data().end()) return;
    sum = it->second.at(0);
    count = it->second.at(1);
  }
};

// Requests a stop at the sample of a given step (the run then stops before the next step).
struct StopAt : Observer {
  std::stop_source source;
  std::uint64_t step;
  explicit StopAt(std::uint64_t s) : step(s) {}
  void on_sample(const Simulation&, const Sample& s) override {
    if (s.step == step) source.request_stop();
  }
};

// Keeps every checkpoint it is given.
struct KeepAll : CheckpointSink {
  std::vector<SimulationState> states;
  void write(const SimulationState& s) override { states.push_back(s); }
};

struct Reference {
  std::vector<Sample> samples;
  Averager averager;
  SimulationState final_state;
  std::uint64_t rebuilds = 0;
  std::size_t contacts = 0;
};

// The uninterrupted run, without any checkpoint.
const Reference& reference() {
  static const Reference r = [] {
    Reference out;
    Simulation sim(flowing_scene());
    Recorder rec;
    Observer* obs[] = {&rec, &out.averager};
    EXPECT_EQ(sim.run(obs).end, RunEnd::kDuration);
    out.samples = rec.samples;
    out.final_state = sim.checkpoint();
    out.rebuilds = sim.neighbor_rebuilds();
    out.contacts = sim.contact_count();
    return out;
  }();
  return r;
}

fs::path temp_path(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("dem_checkpoint_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

// Resumes from a checkpoint file and runs to the end.
struct Resumed {
  std::vector<Sample> samples;
  SimulationState final_state;
  Recorder recorder;
  Averager averager;
};
Resumed resume_and_finish(const fs::path& file) {
  Resumed r;
  const SimulationState state = io::read_checkpoint_file(file);
  Simulation sim(flowing_scene(), state);
  EXPECT_TRUE(sim.resumed());
  EXPECT_EQ(sim.step_count(), state.step);
  Observer* obs[] = {&r.recorder, &r.averager};
  EXPECT_EQ(sim.run(obs).end, RunEnd::kDuration);
  r.samples = r.recorder.samples;
  r.final_state = sim.checkpoint();
  return r;
}

TEST(Checkpoint, TheCaseFlowsWithContactsAndRebuilds) {
  const Reference& ref = reference();
  test::report("neighbour_list_rebuilds", static_cast<double>(ref.rebuilds));
  test::report("contacts_at_end", static_cast<double>(ref.contacts));
  test::report("saved_pair_springs_at_end", static_cast<double>(ref.final_state.spring_i.size()));
  test::report("mean_vx_at_end", ref.samples.back().mean_velocity.x());
  EXPECT_GT(ref.rebuilds, 20u);
  // A dilute, agitated flow at this holdup (H~ = 3.3): about a hundred contacts at a time, and
  // many more opened and closed over the run.
  // The exact counts follow the chaotic trajectory, which depends on the build's floating-point
  // code (native and portable SIMD differ in the last bits): the bounds only make sure the
  // history is exercised.
  EXPECT_GT(ref.contacts, 20u);
  EXPECT_GT(ref.final_state.spring_i.size(), 20u);
  EXPECT_GT(ref.samples.back().mean_velocity.x(), 0.1);
  EXPECT_EQ(ref.samples.size(), 41u);
  // The grains were reordered (every 1000 steps by default) and mixed by the flow: the resume
  // tests below restore a memory order that is not the start state's.
  const std::vector<std::uint32_t>& ids = ref.final_state.grain_id;
  ASSERT_EQ(ids.size(), 300u);
  const std::size_t moved = places_moved(ids);
  test::report("grains_not_at_their_start_place", static_cast<double>(moved));
  EXPECT_GT(moved, 100u);
}

TEST(Checkpoint, StopCheckpointResumeIsBitwiseIdentical) {
  const Reference& ref = reference();
  const fs::path file = temp_path("stop.h5");
  constexpr std::uint64_t kStopStep = 46000;
  std::vector<Sample> before;
  {
    Simulation sim(flowing_scene());
    Recorder rec;
    StopAt stop(kStopStep);
    Averager averager;
    io::CheckpointFileSink sink(file);
    Observer* obs[] = {&rec, &stop, &averager};
    const RunOutcome out = sim.run(obs, stop.source.get_token(), &sink, /*every=*/0);
    EXPECT_EQ(out.end, RunEnd::kCancelled);
    EXPECT_EQ(sim.step_count(), kStopStep);
    EXPECT_EQ(sink.written(), 1u);  // the stop checkpoint only
    EXPECT_EQ(sink.last_step(), kStopStep);
    EXPECT_EQ(sink.error(), "");
    EXPECT_EQ(rec.checkpoints, 1);
    before = rec.samples;
  }  // destroyed: nothing but the file goes on
  Resumed r = resume_and_finish(file);
  EXPECT_EQ(r.recorder.starts, 0);
  EXPECT_EQ(r.recorder.resumes, 1);
  EXPECT_EQ(r.recorder.resumed_at, kStopStep);
  before.insert(before.end(), r.samples.begin(), r.samples.end());
  expect_same_samples(before, ref.samples);
  expect_bitwise_equal(r.final_state, ref.final_state);
  // The observer's running average continued where it stopped.
  EXPECT_EQ(r.averager.count, ref.averager.count);
  EXPECT_EQ(std::memcmp(&r.averager.sum, &ref.averager.sum, sizeof(double)), 0)
      << r.averager.sum << " vs " << ref.averager.sum;
}

TEST(Checkpoint, KillBetweenCheckpointsResumesFromThePeriodicOneBitwise) {
  const Reference& ref = reference();
  constexpr std::uint64_t kStopStep = 56000;
  KeepAll kept;
  std::vector<Sample> seen;
  {
    Simulation sim(flowing_scene());
    Recorder rec;
    StopAt stop(kStopStep);
    Observer* obs[] = {&rec, &stop};
    // 15000 steps rounds up to 16000, a multiple of the 2000 steps between samples.
    EXPECT_EQ(sim.run(obs, stop.source.get_token(), &kept, 15000).end, RunEnd::kCancelled);
    seen = rec.samples;
  }
  ASSERT_EQ(kept.states.size(), 4u);
  EXPECT_EQ(kept.states[0].step, 16000u);
  EXPECT_EQ(kept.states[1].step, 32000u);
  EXPECT_EQ(kept.states[2].step, 48000u);
  // A checkpoint full of contacts and springs.
  test::report("contacts_at_checkpoint", static_cast<double>(kept.states[2].contacts));
  test::report("pair_springs_at_checkpoint", static_cast<double>(kept.states[2].spring_i.size()));
  EXPECT_GT(kept.states[2].contacts, 20u);  // see above: a bound, not a prediction
  EXPECT_GT(kept.states[2].spring_i.size(), 20u);
  EXPECT_EQ(kept.states[3].step, kStopStep);  // on the stop
  // Writing checkpoints did not perturb the run: its samples are the reference's.
  expect_same_samples(seen,
                      std::vector<Sample>(ref.samples.begin(), ref.samples.begin() + seen.size()));

  // As after a kill -9 at step 56000: the last periodic checkpoint is on disk, the rest lost.
  const fs::path file = temp_path("periodic.h5");
  io::write_checkpoint_file(file, kept.states[2]);
  Resumed r = resume_and_finish(file);
  std::vector<Sample> all(ref.samples.begin(), ref.samples.begin() + 48000 / 2000 + 1);
  all.insert(all.end(), r.samples.begin(), r.samples.end());
  expect_same_samples(all, ref.samples);
  expect_bitwise_equal(r.final_state, ref.final_state);
}

// A checkpoint between two samples (not where run() puts them, but the state is whole).
TEST(Checkpoint, ResumeFromAnyStepIsBitwiseIdentical) {
  const Reference& ref = reference();
  const fs::path file = temp_path("any.h5");
  {
    Simulation sim(flowing_scene());
    sim.step(34321);
    io::write_checkpoint_file(file, sim.checkpoint());
  }
  Resumed r = resume_and_finish(file);
  ASSERT_FALSE(r.samples.empty());
  EXPECT_EQ(r.samples.front().step, 36000u);  // the next sampling step
  expect_same_samples(r.samples,
                      std::vector<Sample>(ref.samples.end() - r.samples.size(), ref.samples.end()));
  expect_bitwise_equal(r.final_state, ref.final_state);
}

// With two threads (the force loop's partition of the list is rebuilt with the list), resumed
// before the first rebuild of the list and after: identical to the uninterrupted run with two
// threads, 6000 steps on. Short: OpenMP barriers are slow on
// an oversubscribed machine.
TEST(Checkpoint, TwoThreadsResumeIsBitwiseIdentical) {
  Scene scene = flowing_scene();
  scene.threads = 2;
  scene.duration = 0.6;
  const SimulationState expected = final_state_of(scene);
  test::report("neighbour_list_builds_two_threads", static_cast<double>(expected.neighbor_builds));
  EXPECT_GT(expected.neighbor_builds, 1u);  // rebuilt after both resume points
  for (const std::uint64_t at : {std::uint64_t{300}, std::uint64_t{3210}}) {
    SCOPED_TRACE("resumed at step " + std::to_string(at));
    const auto resumed = resumed_to_the_end(
        scene, at, temp_path("threads.h5"), [&](const Simulation& sim, const SimulationState&) {
          if (at == 300) {
            EXPECT_EQ(sim.neighbor_rebuilds(), 1u);
          }
        });
    const SimulationState end = resumed->checkpoint();
    EXPECT_EQ(end.threads, 2u);
    expect_bitwise_equal(end, expected);
  }
}

// Unequal grains: the resume constructor puts the checkpoint's grains in cell order, and the
// saved state must then bring each grain's radius, mass and inertia back with it, not only its
// position (equal grains cannot tell). Resumed after reorderings have mixed the grains.
TEST(Checkpoint, UnequalGrainsResumeBitwiseIdentical) {
  Scene scene = flowing_scene();
  scene.polydispersity = 0.2;
  scene.sort_interval = 2000;
  scene.duration = 0.6;
  const SimulationState expected = final_state_of(scene);
  const std::uint64_t at = 3999;  // the grains have left their cells since the reordering at 2000
  const auto resumed = resumed_to_the_end(
      scene, at, temp_path("unequal.h5"), [](const Simulation&, const SimulationState& saved) {
        EXPECT_GT(places_moved(saved.grain_id), 100u);  // the saved order is not the start state's
      });
  expect_bitwise_equal(resumed->checkpoint(), expected);
}

// Without the energy audit the loads a checkpoint holds are the force and torque only (the
// dissipative and tangential sums are zeros): such a checkpoint resumes bit for bit, with two
// threads (the spills' narrower rows) and unequal grains, and not into an audited scene.
TEST(Checkpoint, WithoutTheEnergyAuditResumesBitwiseIdentical) {
  Scene scene = flowing_scene();
  scene.energy_audit = false;
  scene.threads = 2;
  scene.polydispersity = 0.1;
  scene.duration = 3;  // landed and piling up
  const SimulationState expected = final_state_of(scene);
  EXPECT_GT(expected.contacts, 30u);
  const fs::path file = temp_path("no_audit.h5");
  const auto resumed = resumed_to_the_end(
      scene, 23456, file, [](const Simulation&, const SimulationState& saved) {
        double torque = 0;
        for (std::size_t i = 0; i < saved.tx.size(); ++i) {
          torque += std::abs(saved.tx[i]) + std::abs(saved.ty[i]) + std::abs(saved.tz[i]);
          EXPECT_EQ(saved.tangential_x[i], 0.0);
          EXPECT_EQ(saved.dissipative_normal_z[i], 0.0);
        }
        EXPECT_GT(torque, 0.0);  // the torques are kept
      });
  expect_bitwise_equal(resumed->checkpoint(), expected);
  Scene audited = scene;
  audited.energy_audit = true;
  try {
    Simulation wrong(audited, io::read_checkpoint_file(file));
    ADD_FAILURE() << "resumed a checkpoint without the audit into an audited scene";
  } catch (const SimulationError& e) {
    EXPECT_NE(std::string(e.what()).find("written with the energy audit off, and this scene has it on"),
              std::string::npos)
        << e.what();
  }
}

// With an adaptive skin the list in use has a skin of its own and an age the next skin follows
// from: the checkpoint keeps both (with two threads the force rows' split follows the list's
// pairs, so a list rebuilt with another skin would change the sums). A file without them
// (engines before the skin adapted) resumes with the scene's skin.
TEST(Checkpoint, AdaptiveSkinResumesBitwiseIdentical) {
  // The dropped layer once it has landed and slowed (a random packing: pairs at every
  // distance, so the skin decides how many are listed).
  Scene scene = flowing_scene();
  scene.neighbor_skin_min = 0.02;
  scene.sort_interval = 700;
  scene.threads = 2;
  // Resumed where the list in use has a skin below the largest, built some steps before.
  std::uint64_t at = 0;
  {
    Simulation probe(scene);
    const std::uint64_t end = scene_steps(scene);
    while (at + 5000 < end && !(probe.neighbor_skin() < 0.5 * scene.neighbor_skin))
      probe.step(250), at += 250;
    std::cout << "resumed at step " << at << ", skin " << probe.neighbor_skin() << "\n";
  }
  ASSERT_LT(at + 5000, scene_steps(scene)) << "the skin never adapted";
  scene.duration = static_cast<double>(at + 5000) * scene.dt;
  const SimulationState expected = final_state_of(scene);
  const auto resumed = resumed_to_the_end(
      scene, at, temp_path("adaptive_skin.h5"),
      [&](const Simulation& sim, const SimulationState& saved) {
        EXPECT_EQ(saved.neighbor_skin, sim.neighbor_skin());
        EXPECT_LT(saved.neighbor_skin, scene.neighbor_skin);
        EXPECT_LE(saved.neighbor_built_at, at);
      });
  expect_bitwise_equal(resumed->checkpoint(), expected);
  EXPECT_EQ(resumed->checkpoint().neighbor_skin, expected.neighbor_skin);

  Scene fixed = flowing_scene();
  fixed.neighbor_skin_min = 0;
  Simulation sim(fixed);
  sim.step(100);
  SimulationState old = sim.checkpoint();
  old.neighbor_skin = 0;  // as read from a file without the attribute
  Simulation from_old(fixed, old);
  EXPECT_EQ(from_old.neighbor_skin(), fixed.neighbor_skin);
}

// A file of an engine that never reordered grains has no grains/id: its order is the start
// state's, and it resumes as such.
TEST(Checkpoint, AFileWithoutGrainIdsResumesInStartOrder) {
  Scene scene = flowing_scene();
  scene.sort_interval = 0;
  scene.duration = 0.2;
  const SimulationState expected = final_state_of(scene);
  const fs::path file = temp_path("no_ids.h5");
  {
    Simulation sim(scene);
    sim.step(700);
    SimulationState state = sim.checkpoint();
    state.grain_id.clear();
    io::write_checkpoint_file(file, state);
  }
  const SimulationState read = io::read_checkpoint_file(file);
  EXPECT_TRUE(read.grain_id.empty());
  Simulation resumed(scene, read);
  resumed.step(scene_steps(scene) - 700);
  expect_bitwise_equal(resumed.checkpoint(), expected);
  for (std::size_t k = 0; k < resumed.grain_ids().size(); ++k) ASSERT_EQ(resumed.grain_ids()[k], k);
}

TEST(Checkpoint, ACheckpointOfAnotherCaseIsRefused) {
  Simulation sim(flowing_scene());
  sim.step(10);
  const SimulationState state = sim.checkpoint();
  const auto refused_from = [](const SimulationState& from, Scene other, const std::string& part) {
    try {
      Simulation resumed(std::move(other), from);
      ADD_FAILURE() << "accepted a checkpoint of another case (" << part << ")";
    } catch (const SimulationError& e) {
      std::cout << e.what() << "\n";
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
    }
  };
  const auto refused = [&](Scene other, const std::string& part) { refused_from(state, std::move(other), part); };
  Scene s = flowing_scene();
  s.dt = 2e-4;
  refused(s, "dt 0.0001 in the checkpoint, 0.0002 in this scene");
  s = flowing_scene();
  s.grain_count = 301;
  refused(s, "grain count 300 in the checkpoint, 301 in this scene");
  s = flowing_scene();
  s.seed = 8;
  refused(s, "another case");
  s = flowing_scene();
  s.grain_grain.mu = 0.5;
  refused(s, "materials");
  s = flowing_scene();
  s.sort_interval = 500;
  refused(s, "sort interval");
  s = flowing_scene();
  s.energy_audit = false;
  refused(s, "run.energy_audit: the checkpoint is of this case but was written with the energy "
             "audit on, and this scene has it off");
  // A checkpoint with a fixed skin (the default of engines before the adaptive one) is told
  // apart from another case, and resumes with the fixed skin.
  {
    Scene fixed = flowing_scene();
    fixed.neighbor_skin_min = 0;
    Simulation old(fixed);
    old.step(10);
    const SimulationState with_fixed_skin = old.checkpoint();
    ASSERT_TRUE(flowing_scene().skin_adapts());
    refused_from(with_fixed_skin, flowing_scene(),
                 "run.neighbor_skin_min: the checkpoint is of this case but was written with a fixed "
                 "neighbour skin");
    refused_from(with_fixed_skin, flowing_scene(), "resume with run.neighbor_skin_min = 0");
    EXPECT_NO_THROW(Simulation(fixed, with_fixed_skin));
  }
  // Duration and sampling may change: a run can be resumed to go further.
  s = flowing_scene();
  s.duration = 5;
  EXPECT_NO_THROW(Simulation(s, state));
  // A state whose arrays do not fit is refused too.
  SimulationState torn = state;
  torn.vx.pop_back();
  try {
    Simulation resumed(flowing_scene(), torn);
    ADD_FAILURE() << "accepted a torn state";
  } catch (const SimulationError& e) {
    EXPECT_NE(std::string(e.what()).find("vx has 299 values, expected 300"), std::string::npos)
        << e.what();
  }
  // So is one whose grain ids are not a permutation (two places claim the same grain).
  SimulationState twice = state;
  ASSERT_EQ(twice.grain_id.size(), 300u);
  twice.grain_id[1] = twice.grain_id[0];
  try {
    Simulation resumed(flowing_scene(), twice);
    ADD_FAILURE() << "accepted grain ids that are not a permutation";
  } catch (const SimulationError& e) {
    EXPECT_NE(std::string(e.what()).find("grains/id is not a permutation"), std::string::npos)
        << e.what();
  }
}

// Engines before run.sort_interval existed (33d8c20) left it out of the scene fingerprint, so
// a checkpoint they wrote of this very case fits no scene now: the refusal says so, naming
// run.sort_interval, instead of calling it another case. 0x0556756d5836fe29 is the hash such an
// engine computes for flowing_scene() (the fingerprint code of 33d8c20^ built against today's
// Scene): it holds the engine's recognition of old files to what old engines wrote.
TEST(Checkpoint, ACheckpointFromBeforeTheSortIntervalIsRefusedNamingIt) {
  constexpr std::uint64_t kHashBeforeSortInterval = 0x0556756d5836fe29;
  Simulation sim(flowing_scene());
  SimulationState old = sim.checkpoint();
  old.scene.hash = kHashBeforeSortInterval;
  old.grain_id.clear();  // those engines never reordered
  const auto refusal = [&](const Scene& scene) -> std::string {
    try {
      Simulation resumed(scene, old);
    } catch (const SimulationError& e) {
      return e.what();
    }
    ADD_FAILURE() << "accepted a checkpoint from before run.sort_interval";
    return {};
  };
  for (std::uint64_t interval : {std::uint64_t{1000}, std::uint64_t{0}}) {
    Scene scene = flowing_scene();
    scene.sort_interval = interval;
    const std::string why = refusal(scene);
    std::cout << why << "\n";
    EXPECT_NE(why.find("run.sort_interval"), std::string::npos) << why;
    EXPECT_NE(why.find("written before run.sort_interval existed"), std::string::npos) << why;
    EXPECT_EQ(why.find("another case"), std::string::npos) << why;
  }
  // An old checkpoint of another case is still that.
  Scene other = flowing_scene();
  other.seed = 8;
  const std::string why = refusal(other);
  EXPECT_NE(why.find("another case"), std::string::npos) << why;
  EXPECT_EQ(why.find("written before run.sort_interval existed"), std::string::npos) << why;
}

}  // namespace
}  // namespace dem
