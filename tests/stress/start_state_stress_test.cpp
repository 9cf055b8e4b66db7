// Start states with deep overlaps. The case library refuses grains that overlap each other,
// the base or a side wall by more than kInitialOverlapTolerance (0.05) of their (mean)
// diameter, naming the grain: such a state stores absurd elastic energy (0.5 k_n delta^2 =
// 9000 mgD at 0.3 D) and the engine would stop at its first step. There is no option to relax
// overlaps (push grains apart before the run): a deep overlap is refused only.
#include <gtest/gtest.h>

#include "stress_util.hpp"

namespace dem::stress {
namespace {

using dem::service::kInitialOverlapTolerance;

TEST(StartState, DeepGrainOverlapIsRefusedNamingTheGrains) {
  const auto c = channel_case(10, 10, 30, {test::grain(Vec3(2, 5, 3)), test::grain(Vec3(5, 5, 3)),
                                           test::grain(Vec3(5.7, 5, 3))});
  expect_refused(c, "initial.grains[1]", {"overlaps initial.grains[2] by 0.3", "at most 0.05"});
}

TEST(StartState, DeepOverlapAcrossThePeriodicSeamIsRefused) {
  const auto c =
      channel_case(10, 10, 30, {test::grain(Vec3(0.2, 5, 3)), test::grain(Vec3(9.4, 5, 3))});
  expect_refused(c, "initial.grains[0]", {"overlaps initial.grains[1] by 0.2"});
}

TEST(StartState, DeepWallOverlapIsRefusedNamingTheCoordinate) {
  expect_refused(channel_case(10, 10, 30, {test::grain(Vec3(5, 5, 0.2))}), "initial.grains[0].z",
                 {"0.45 <= z"});
  expect_refused(channel_case(10, 10, 30, {test::grain(Vec3(5, 9.8, 3))}), "initial.grains[0].y",
                 {"y <= 9.55"});
}

// A whole bed of overlapping grains (an FCC lattice squeezed to 0.8 D) names its first grain.
TEST(StartState, SqueezedBedIsRefused) {
  test::Bed bed = test::fcc_bed(4, 4, 2, 0, 1);
  for (GrainInit& g : bed.grains) g.position = 0.8 * g.position + Vec3(0, 0.2, 1);  // off the walls
  expect_refused(channel_case(bed.length, bed.width, 30, bed.grains), "initial.grains[0]",
                 {"overlaps initial.grains["});
}

// Just within the tolerance the state is accepted, and runs: two grains 0.049 D into each
// other fly apart (elastic energy 0.5 k_n delta^2 = 240 mgD, e_n = 0.972 of the study).
TEST(StartState, OverlapWithinTheToleranceRunsStably) {
  const double overlap = 0.98 * kInitialOverlapTolerance;
  const auto c = channel_case(10, 10, 0, {test::grain(Vec3(4, 5, 5)),
                                          test::grain(Vec3(5 - overlap, 5, 5))});
  Scene s = dem::service::scene_from_case(c);
  s.duration = 0.1;
  Simulation sim(s);
  const double elastic0 = sim.energy().elastic;
  const RunResult r = run_scene(sim);
  ASSERT_EQ(r.outcome.end, RunEnd::kDuration);
  const GrainArrays& g = sim.grains();
  const double separation_speed = g.vx[1] - g.vx[0];
  report("tolerance_overlap_elastic_energy", elastic0);
  report("tolerance_overlap_separation_speed", separation_speed);
  EXPECT_NEAR(elastic0, 0.5 * 2e5 * overlap * overlap, 1e-9 * elastic0);
  // Released from rest at the overlap, the pair leaves at less than sqrt(2 E / m_eff) (the
  // damping takes its share during the half contact): between e_n and 1 of that.
  const double undamped = std::sqrt(2 * elastic0 / 0.5);
  EXPECT_LT(separation_speed, undamped);
  EXPECT_GT(separation_speed, 0.972 * undamped);
}

// Without validation (a Scene made in code), the engine stops such a state at its first step.
TEST(StartState, EngineStopsADeepOverlapThatSkippedValidation) {
  Scene s = test::empty_scene();
  s.initial_grains = {test::grain(Vec3(5, 10, 10)), test::grain(Vec3(5.6, 10, 10))};
  s.duration = 0.01;
  Simulation sim(s);
  const RunResult r = run_scene(sim);
  ASSERT_EQ(r.outcome.end, RunEnd::kFailed);
  expect_message_has(r.outcome.message, "step 1,");
  expect_message_has(r.outcome.message, "overlap of grain 0 and grain 1 is 0.399");
}

}  // namespace
}  // namespace dem::stress
