// Run control of issue 6: a small flowing case with stop = until_steady ends with
// kSteadyWindowComplete once V(t) and the kinetic energy are stationary and the averaging
// window is complete, and its summary holds V_L, profiles and a regime.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "dem/observables/flow_observer.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

using test::report;

// A narrow channel (W = 6 D, L = 10 D, H~ = 3: 344 grains) at 32 degrees: the side walls'
// friction holds the flow to a steady state (V about 3) within about 60 time units. Softer grains
// (k_n = 2e4, t_c = 0.016) allow dt = 1e-3 so that the test takes seconds.
Scene small_flow() {
  Scene s;
  s.length = 10;
  s.width = 6;
  s.inclination = 32 * std::numbers::pi / 180;
  s.grain_count = grains_for_holdup(3, s.length, s.width);
  s.grain_grain = restitution_form(0.972, 0.25, 0.33, 2e4);
  s.grain_wall = restitution_form(0.8, 0.35, 0.596, 2e4);
  s.dt = 1e-3;
  s.duration = 200;  // the maximum time
  s.sample_interval = 0.1;
  s.seed = 3;
  s.observables.stop = observables::StopMode::kUntilSteady;
  s.observables.average_window = 10;
  s.observables.steady.window = 10;
  s.observables.steady.tolerance = 0.03;
  s.observables.steady.windows = 2;
  s.observables.block_time = 1;
  return s;
}

TEST(UntilSteady, SmallFlowStopsWithTheSteadyWindowComplete) {
  const Scene scene = small_flow();
  Simulation sim(scene);
  observables::FlowObserver flow(scene);
  Observer* const observers[] = {&flow};
  const RunOutcome outcome = sim.run(observers);
  const observables::FlowSummary s = flow.summary();
  report("t_steady", s.t_steady);
  report("t_end", sim.time());
  report("V_L", s.velocity.mean);
  report("V_L_std", s.velocity.std);
  report("V_L_stderr", s.velocity.stderr_mean);
  report("fit_V_L", s.fit.v_limit);
  report("fit_tau", s.fit.tau);
  report("phi_max", s.quantities.phi_max);
  report("secondary_strength", s.quantities.secondary_strength);
  report("base_ratio", s.quantities.base_ratio);
  std::cout << "regime " << observables::regime_name(s.regime) << ", end " << int(outcome.end)
            << " " << outcome.message << std::endl;
  ASSERT_EQ(outcome.end, RunEnd::kSteadyWindowComplete) << outcome.message;
  ASSERT_TRUE(s.steady);
  // It stopped at the first sample a full window after t_steady, before the maximum time.
  EXPECT_NEAR(sim.time(), s.t_steady + scene.observables.average_window, 1e-9);
  EXPECT_LT(sim.time(), scene.duration);
  EXPECT_EQ(s.window_samples, 101u);  // 10 time units sampled every 0.1, both ends
  EXPECT_GT(s.velocity.mean, 2);  // it flows
  EXPECT_GT(s.quantities.phi_max, 0.3);        // a bed
  EXPECT_LT(s.quantities.phi_max, 0.75);
  EXPECT_EQ(s.profiles.samples, 101u);  // profiles over the same window (a block starts there)
  EXPECT_NE(s.regime, observables::Regime::kUnknown);
}

TEST(UntilSteady, MaximumTimeBeforeSteadyIsSaid) {
  Scene scene = small_flow();
  scene.duration = 3;  // far too short to be steady
  Simulation sim(scene);
  observables::FlowObserver flow(scene);
  Observer* const observers[] = {&flow};
  const RunOutcome outcome = sim.run(observers);
  EXPECT_EQ(outcome.end, RunEnd::kMaxTimeBeforeSteady);
  EXPECT_NEAR(sim.time(), 3, 1e-9);
  const observables::FlowSummary s = flow.summary();
  EXPECT_FALSE(s.steady);
  EXPECT_NEAR(s.window_length, 1.5, 1e-9);  // half the run when shorter than average_window
}

}  // namespace
}  // namespace dem
