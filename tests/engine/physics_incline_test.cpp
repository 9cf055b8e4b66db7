// A lone sphere on the incline: rolling without slipping, a = (5/7) g sin(theta), when
// tan(theta) <= (7/2) mu; sliding, a = g (sin(theta) - mu cos(theta)), beyond (physics.md).
// Grain/wall mu = 0.596 on the base: the limit is tan(theta) = 2.086, theta = 64.4 degrees.
#include <gtest/gtest.h>

#include <cmath>

#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

using test::kPi;

struct Motion {
  double acceleration = 0;  // from v_x over the measuring window
  double slip = 0;          // v_x - R w_y at the end of the window
};

// The sphere starts resting on the base (overlap m g cos(theta) / k_n), with an optional
// rolling velocity, settles for `settle`, then its acceleration is measured over `window`.
Motion roll(double theta_degrees, double x0, double v0, double settle, double window) {
  Scene s = test::empty_scene();
  s.base = true;
  s.gravity = 1;
  s.inclination = theta_degrees * kPi / 180;
  s.dt = 1e-4;
  const double z0 = 0.5 - std::cos(s.inclination) / 2e5;
  s.initial_grains = {test::grain(Vec3(x0, 10, z0), Vec3(v0, 0, 0), Vec3(0, v0 / 0.5, 0))};
  Simulation sim(s);
  const auto steps = [&](double t) { return static_cast<std::uint64_t>(std::llround(t / s.dt)); };
  sim.step(steps(settle));
  const double v_start = sim.grains().vx[0];
  sim.step(steps(window));
  Motion m;
  m.acceleration = (sim.grains().vx[0] - v_start) / window;
  m.slip = sim.grains().vx[0] - 0.5 * sim.grains().wy[0];
  EXPECT_NEAR(sim.grains().z[0], 0.5, 1e-3) << "the sphere must stay on the base";
  return m;
}

void expect_rolling(double theta_degrees, double x0 = 5, double v0 = 0) {
  const Motion m = roll(theta_degrees, x0, v0, 0.5, 2.0);
  const double expected = (5.0 / 7.0) * std::sin(theta_degrees * kPi / 180);
  test::report("acceleration", m.acceleration);
  test::report("acceleration_theory", expected);
  test::report("slip_velocity", m.slip);
  EXPECT_NEAR(m.acceleration / expected, 1, 0.01);
  EXPECT_NEAR(m.slip, 0, 1e-3);
}

void expect_sliding(double theta_degrees) {
  const double theta = theta_degrees * kPi / 180, mu = 0.596;
  ASSERT_GT(std::tan(theta), 3.5 * mu);
  const Motion m = roll(theta_degrees, 5, 0, 0.5, 2.0);
  const double expected = std::sin(theta) - mu * std::cos(theta);
  test::report("acceleration", m.acceleration);
  test::report("acceleration_theory", expected);
  test::report("slip_velocity", m.slip);
  EXPECT_NEAR(m.acceleration / expected, 1, 0.01);
  EXPECT_GT(m.slip, 0.1);
}

TEST(Incline, RollsAt20Degrees) { expect_rolling(20); }
TEST(Incline, RollsAt30Degrees) { expect_rolling(30); }
TEST(Incline, RollsAt60Degrees) { expect_rolling(60); }
TEST(Incline, SlidesAt70Degrees) { expect_sliding(70); }
TEST(Incline, SlidesAt80Degrees) { expect_sliding(80); }

// The tangential spring of the wall contact survives the periodic wrap: a sphere rolling at
// v = 1 from x = 19 crosses the seam (L = 20) about 1 time unit into the window and keeps
// rolling with a = (5/7) g sin(theta).
TEST(Incline, RollingAcrossThePeriodicSeam) { expect_rolling(30, 19.0, 1.0); }

}  // namespace
}  // namespace dem
