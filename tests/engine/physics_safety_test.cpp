// Numerical safety: a run that blows up ends as kFailed, with a message naming the step, the
// time, the grain and the cause; the observers saw every sample before the fault and on_finish.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "dem/simulation.hpp"
#include "test_util.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace dem {
namespace {

struct Failure {
  test::Recorder recorder;
  RunOutcome outcome;
};

Failure run_to_failure(const Scene& s) {
  Failure f;
  Simulation sim(s);
  Observer* obs[] = {&f.recorder};
  f.outcome = sim.run(obs);
  return f;
}

void expect_message_has(const std::string& message, const std::string& part) {
  EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
}

TEST(Safety, DeepOverlapAtStartFailsAtTheFirstStep) {
  Scene s = test::empty_scene();
  s.initial_grains = {test::grain(Vec3(5, 10, 10)), test::grain(Vec3(3, 10, 10)),
                      test::grain(Vec3(5.5, 10, 10))};  // grains 0 and 2 overlap by half a diameter
  s.duration = 0.01;
  s.sample_interval = 1e-3;
  const Failure f = run_to_failure(s);
  EXPECT_EQ(f.outcome.end, RunEnd::kFailed);
  std::cout << f.outcome.message << "\n";
  expect_message_has(f.outcome.message, "step 1,");
  expect_message_has(f.outcome.message, "t = 0.0001");
  expect_message_has(f.outcome.message, "grain 0 and grain 2");
  expect_message_has(f.outcome.message, "overlap");
  EXPECT_EQ(f.recorder.starts, 1);
  EXPECT_EQ(f.recorder.finishes, 1);
  EXPECT_EQ(f.recorder.outcome.end, RunEnd::kFailed);
  EXPECT_EQ(f.recorder.samples.size(), 1u);  // the start state's sample only
}

// Two grains meet head on at 100 D per time unit each, so their overlap passes the limit (0.3
// of the reach) mid-run, steps after they touch. On two threads (a grain each: the first's
// row gives the second its force through the spill) the run must stop at the same step as on
// one, with the same message, and in the same state, bit for bit: the one the deep overlap was
// found in, not kicked (the steps before it bound the overlaps' growth and kick at once; that
// one must not).
TEST(Safety, DeepOverlapMidRunStopsBeforeTheKicksOnTwoThreads) {
  Failure f[2];
  std::vector<GrainInit> at_failure[2];
  for (unsigned threads : {1u, 2u}) {
    Scene s = test::empty_scene();
    s.initial_grains = {test::grain(Vec3(9, 10, 10), Vec3(100, 0, 0)),
                        test::grain(Vec3(11, 10, 10), Vec3(-100, 0, 0))};
    s.duration = 0.02;
    s.sample_interval = 1e-3;
    s.threads = threads;
    Simulation sim(s);
    test::Recorder& recorder = f[threads - 1].recorder;
    Observer* obs[] = {&recorder};
    f[threads - 1].outcome = sim.run(obs);
    at_failure[threads - 1] = sim.grain_states();
  }
  std::cout << f[1].outcome.message << "\n";
  EXPECT_EQ(f[0].outcome.end, RunEnd::kFailed);
  EXPECT_EQ(f[1].outcome.end, RunEnd::kFailed);
  expect_message_has(f[1].outcome.message, "overlap");
  EXPECT_EQ(f[0].outcome.message, f[1].outcome.message);
  EXPECT_EQ(f[0].recorder.samples.size(), f[1].recorder.samples.size());
  EXPECT_GT(f[1].recorder.samples.size(), 2u);  // mid-run, not at the start
  ASSERT_EQ(at_failure[0].size(), 2u);
  ASSERT_EQ(at_failure[1].size(), 2u);
  for (int i = 0; i < 2; ++i)
    for (int c = 0; c < 3; ++c) {
      EXPECT_EQ(at_failure[0][i].position[c], at_failure[1][i].position[c]) << "grain " << i;
      EXPECT_EQ(at_failure[0][i].velocity[c], at_failure[1][i].velocity[c]) << "grain " << i;
    }
  // (Not kicked on two threads is the equality above with one thread, which stops before its
  // kick.) The grains met head on and stopped overlapping, not past each other.
  EXPECT_LT(at_failure[1][0].position.x(), at_failure[1][1].position.x());
}

TEST(Safety, NonFiniteStartStateIsRefusedNamingTheGrain) {
  Scene s = test::empty_scene();
  for (int i = 0; i < 5; ++i) s.initial_grains.push_back(test::grain(Vec3(2 + 2 * i, 10, 10)));
  s.initial_grains[3].velocity.y() = std::numeric_limits<double>::quiet_NaN();
  try {
    Simulation sim(s);
    ADD_FAILURE() << "a NaN velocity was accepted";
  } catch (const std::invalid_argument& e) {
    std::cout << e.what() << "\n";
    expect_message_has(e.what(), "grain 3 ");
    expect_message_has(e.what(), "non-finite");
  }
  s.initial_grains[3].velocity.y() = 0;
  s.initial_grains[1].position.y() = std::numeric_limits<double>::infinity();
  EXPECT_THROW(Simulation{s}, std::invalid_argument);
}

// Two grains that do not repel (k_n = gamma_n = 0) and no overlap limit fly through each
// other and meet exactly centre on centre at step 8 (dt = 1/1024, speeds 64 D per time unit,
// all exact in binary): the normal r/|r| is 0/0, the force NaN.
Scene grains_meeting_centre_on_centre() {
  Scene s = test::empty_scene();
  s.dt = 1.0 / 1024;
  s.duration = 1;
  s.max_overlap_fraction = 10;
  s.grain_grain.k_n = 0;
  s.grain_grain.gamma_n_coefficient = 0;
  s.initial_grains = {test::grain(Vec3(9.5, 10, 10), Vec3(64, 0, 0)),
                      test::grain(Vec3(10.5, 10, 10), Vec3(-64, 0, 0))};
  return s;
}

TEST(Safety, NonFiniteForceMidRunFails) {
  // The run must fail at step 8, after the samples of the start and of steps 1 to 7 (one per
  // step).
  Scene s = grains_meeting_centre_on_centre();
  s.sample_interval = s.dt;
  const Failure f = run_to_failure(s);
  EXPECT_EQ(f.outcome.end, RunEnd::kFailed);
  std::cout << f.outcome.message << "\n";
  expect_message_has(f.outcome.message, "step 8,");
  expect_message_has(f.outcome.message, "non-finite");
  expect_message_has(f.outcome.message, "grain 0 ");
  EXPECT_EQ(f.recorder.samples.size(), 8u);
  EXPECT_EQ(f.recorder.finishes, 1);
  EXPECT_EQ(f.recorder.outcome.end, RunEnd::kFailed);
}

// The same failure at step 8 of a run sampled every 16 steps, on one thread and on two: the
// two threads run the steps between samples in one parallel region, thread 0 ending each step
// there (Simulation::step), so the fault is found inside the region. The run must still fail
// at step 8 with the same message, the start's sample only, and the state of one thread.
TEST(Safety, NonFiniteForceMidCallFailsOnTwoThreadsAsOnOne) {
  Failure f[2];
  std::vector<GrainInit> at_failure[2];
  for (unsigned threads : {1u, 2u}) {
    Scene s = grains_meeting_centre_on_centre();
    s.sample_interval = 16 * s.dt;
    s.threads = threads;
    Simulation sim(s);
    Observer* obs[] = {&f[threads - 1].recorder};
    f[threads - 1].outcome = sim.run(obs);
    at_failure[threads - 1] = sim.grain_states();
  }
  std::cout << f[1].outcome.message << "\n";
  for (const Failure& one : f) {
    EXPECT_EQ(one.outcome.end, RunEnd::kFailed);
    expect_message_has(one.outcome.message, "step 8,");
    expect_message_has(one.outcome.message, "non-finite");
    EXPECT_EQ(one.recorder.samples.size(), 1u);
    EXPECT_EQ(one.recorder.finishes, 1);
  }
  EXPECT_EQ(f[0].outcome.message, f[1].outcome.message);
  ASSERT_EQ(at_failure[0].size(), 2u);
  ASSERT_EQ(at_failure[1].size(), 2u);
  // By bytes: the state holds the NaNs the fault made.
  auto bytes_equal = [](double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; };
  for (int i = 0; i < 2; ++i)
    for (int c = 0; c < 3; ++c) {
      EXPECT_TRUE(bytes_equal(at_failure[0][i].position[c], at_failure[1][i].position[c])) << "grain " << i;
      EXPECT_TRUE(bytes_equal(at_failure[0][i].velocity[c], at_failure[1][i].velocity[c])) << "grain " << i;
    }
}

TEST(Safety, GrainThroughTheBaseFailsAfterTheSamplesBeforeIt) {
  // dt = 0.01 is 1.4 t_c: far beyond what validation allows. A grain at z = 2.95 falling at
  // 100 D per time unit moves 1 D per step: z = 1.95, 0.95, -0.05. It is through the base at
  // step 3, before any force could stop it.
  Scene s = test::empty_scene();
  s.base = true;
  s.dt = 0.01;
  s.sample_interval = 0.01;
  s.duration = 1;
  s.initial_grains = {test::grain(Vec3(10, 10, 5)), test::grain(Vec3(5, 10, 2.95), Vec3(0, 0, -100))};
  const Failure f = run_to_failure(s);
  EXPECT_EQ(f.outcome.end, RunEnd::kFailed);
  std::cout << f.outcome.message << "\n";
  expect_message_has(f.outcome.message, "step 3,");
  expect_message_has(f.outcome.message, "t = 0.03");
  expect_message_has(f.outcome.message, "grain 1 ");
  expect_message_has(f.outcome.message, "base");
  // Samples of the start and of steps 1 and 2 were delivered, then on_finish.
  ASSERT_EQ(f.recorder.samples.size(), 3u);
  EXPECT_EQ(f.recorder.samples[2].step, 2u);
  EXPECT_EQ(f.recorder.finishes, 1);
  EXPECT_EQ(f.recorder.outcome.end, RunEnd::kFailed);
}

TEST(Safety, DeepWallOverlapNamesTheWall) {
  Scene s = test::empty_scene();
  s.base = true;
  s.dt = 0.01;
  s.sample_interval = 0.01;
  // z = 2.55 at 50 D per time unit: 2.05, 1.55, 1.05, 0.55, 0.05 -> overlap 0.45 D at step 5.
  s.initial_grains = {test::grain(Vec3(5, 10, 2.55), Vec3(0, 0, -50))};
  const Failure f = run_to_failure(s);
  EXPECT_EQ(f.outcome.end, RunEnd::kFailed);
  std::cout << f.outcome.message << "\n";
  expect_message_has(f.outcome.message, "step 5,");
  expect_message_has(f.outcome.message, "grain 0 with the base");
  EXPECT_EQ(f.recorder.samples.size(), 5u);
}

TEST(Safety, StepThrowsSimulationError) {
  Scene s = test::empty_scene();
  s.initial_grains = {test::grain(Vec3(5, 10, 10)), test::grain(Vec3(5.2, 10, 10))};
  Simulation sim(s);
  EXPECT_THROW(sim.step(1), SimulationError);
}

TEST(Safety, CancellationEndsTheRun) {
  Scene s = test::empty_scene();
  s.initial_grains = {test::grain(Vec3(5, 10, 10))};
  s.duration = 10;
  Simulation sim(s);
  std::stop_source stop;
  stop.request_stop();
  test::Recorder r;
  Observer* obs[] = {&r};
  const RunOutcome o = sim.run(obs, stop.get_token());
  EXPECT_EQ(o.end, RunEnd::kCancelled);
  EXPECT_EQ(r.finishes, 1);
}

#ifdef _OPENMP
Scene two_thread_bed() {
  Scene s = test::bed_scene(test::fcc_bed(6, 6, 4, 0.1, 7));  // 576 grains
  s.threads = 2;
  return s;
}

// Inside a parallel region that cannot nest another, a region of two threads gets one: the
// engine, whose threads take their parts by number and wait for each other's, would leave the
// list's second half unscanned or wait forever. Refused, naming the setting, before anything
// moves: building a simulation there, and stepping one built outside (its state kept).
TEST(Safety, TwoThreadsInsideARegionThatCannotNestAreRefused) {
  const Scene s = two_thread_bed();
  Simulation outside(s);
  const std::vector<GrainInit> before = outside.grain_states();
  std::string construct_error, step_error;
  const int levels = omp_get_max_active_levels();
  omp_set_max_active_levels(1);
#pragma omp parallel num_threads(2)
#pragma omp single
  {
    try {
      Simulation inside(s);
    } catch (const std::invalid_argument& e) {
      construct_error = e.what();
    }
    try {
      outside.step(10);
    } catch (const SimulationError& e) {
      step_error = e.what();
    }
  }
  omp_set_max_active_levels(levels);
  std::cout << construct_error << "\n" << step_error << "\n";
  for (const std::string& m : {construct_error, step_error}) {
    expect_message_has(m, "run.threads = 2");
    expect_message_has(m, "OMP_MAX_ACTIVE_LEVELS");
  }
  expect_message_has(step_error, "step 0,");
  EXPECT_EQ(outside.step_count(), 0u);
  EXPECT_TRUE(test::bitwise_equal(outside.grain_states(), before));
  outside.step(10);  // outside the region: two threads again
  EXPECT_EQ(outside.step_count(), 10u);
}

// OpenMP's dynamic teams (OMP_DYNAMIC=true; libgomp shrinks a team by the load average) are
// turned off for the engine's calls and back on after them: the same state, bit for bit, as
// with them off. Whether libgomp would have shrunk the team depends on the machine's load,
// which a test cannot set: on a loaded one, without the engine's setting, this run hangs or
// loses the list's second part; on an idle one it checks only that the caller's setting comes
// back and that the bits are those of fixed teams.
TEST(Safety, DynamicTeamsLeaveTwoThreadsAsTheyAre) {
  const Scene s = two_thread_bed();
  Simulation fixed(s);
  fixed.step(300);
  omp_set_dynamic(1);
  Simulation dynamic(s);
  dynamic.step(300);
  const bool still_dynamic = omp_get_dynamic() != 0;
  omp_set_dynamic(0);
  EXPECT_TRUE(still_dynamic) << "the engine did not give the caller's setting back";
  EXPECT_TRUE(test::bitwise_equal(fixed.grain_states(), dynamic.grain_states()));
}

// Run by ctest under OMP_THREAD_LIMIT=1 (tests/engine/CMakeLists.txt, which fails it if it
// skips); skipped in the suite's own run, where the limit is the default.
TEST(Safety, MoreThreadsThanOpenMPsLimitAreRefused) {
  if (omp_get_thread_limit() >= 2) GTEST_SKIP() << "needs OMP_THREAD_LIMIT=1";
  try {
    Simulation sim(two_thread_bed());
    ADD_FAILURE() << "two threads under a limit of one were not refused";
  } catch (const std::invalid_argument& e) {
    std::cout << e.what() << "\n";
    expect_message_has(e.what(), "run.threads = 2");
    expect_message_has(e.what(), "OMP_THREAD_LIMIT");
    expect_message_has(e.what(), "at most 1 thread");
  }
}
#endif

}  // namespace
}  // namespace dem
