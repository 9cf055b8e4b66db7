// The time step near and beyond the stability limit of explicit integration. For a linear
// contact of stiffness k_n and effective mass m_eff, velocity-Verlet is stable for
// dt < 2/omega, omega = sqrt(k_n/m_eff) (physics.md: about 0.64 t_c). Study materials:
// grain/grain 2/omega = 2 sqrt(0.5/2e5) = 3.1623e-3 = 0.637 t_c (t_c = 4.967e-3); grain/wall
// 2 sqrt(1/2e5) = 4.4721e-3 = 0.635 t_c (t_c = 7.043e-3). Validation refuses dt above
// 0.15 t_c (of the shortest contact time of the scene) unless run.allow_large_dt.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "stress_util.hpp"

namespace dem::stress {
namespace {

const double kLimitGrainGrain = 2 * std::sqrt(0.5 / 2e5);  // 2/omega, sqrt(D/g)
const double kLimitGrainWall = 2 * std::sqrt(1.0 / 2e5);

std::string fraction_name(double f) {
  return std::to_string(static_cast<int>(std::lround(100 * f)));
}

// The study's case on a small channel with a bed, with dt = fraction * the grain/grain limit.
dem::v1::Case bed_case(double dt, bool allow) {
  const test::Bed bed = test::fcc_bed(4, 4, 3, 1e-3, 3);
  dem::v1::Case c = channel_case(bed.length, bed.width, 0, bed.grains);
  c.mutable_run()->set_dt(dt);
  c.mutable_run()->set_duration(2);
  c.mutable_run()->set_sample_interval(std::max(0.01, dt));
  if (allow) c.mutable_run()->set_allow_large_dt(true);
  return c;
}

TEST(TimeStep, LargeDtIsRefusedWithoutAllowLargeDt) {
  for (double f : {0.5, 0.9, 1.2, 2.0}) {
    SCOPED_TRACE("dt = " + fraction_name(f) + " % of 2/omega");
    expect_refused(bed_case(f * kLimitGrainGrain, false), "run.dt",
                   {"too large", "set run.allow_large_dt = true"});
    EXPECT_NO_THROW(dem::service::scene_from_case(bed_case(f * kLimitGrainGrain, true)));
  }
}

// Head-on impact at dt = fraction * limit, no gravity, relative speed 1, with the contact
// starting at `phase` (0..1) of a step. Returns the restitution, or NaN if the engine stopped
// the run (message printed).
double head_on(const Scene& base, bool wall, double dt, double phase, std::string* failure) {
  Scene s = base;
  s.gravity = 0;
  s.dt = dt;
  const double speed = 1;
  const double gap = (20 + phase) * speed * dt;
  if (wall) s.initial_grains = {test::grain(Vec3(5, 5, 0.5 + gap), Vec3(0, 0, -speed))};
  else
    s.initial_grains = {test::grain(Vec3(4, 5, 20), Vec3(speed / 2, 0, 0)),
                        test::grain(Vec3(5 + gap, 5, 20), Vec3(-speed / 2, 0, 0))};
  s.grain_count = s.initial_grains.size();
  Simulation sim(s);
  const GrainArrays& g = sim.grains();
  auto overlap = [&] { return wall ? 0.5 - g.z[0] : 1.0 - (g.x[1] - g.x[0]); };
  auto normal_velocity = [&] { return wall ? g.vz[0] : g.vx[1] - g.vx[0]; };
  bool touched = false;
  try {
    for (int k = 0; k < 10000; ++k) {
      sim.step(1);
      if (overlap() > 0) touched = true;
      else if (touched) break;
    }
    sim.step(1);
  } catch (const SimulationError& e) {
    if (failure) *failure = e.what();
    return std::nan("");
  }
  return normal_velocity() / speed;  // before: -speed
}

struct Spread {
  double min = 1e300, max = -1e300, mean = 0;
  int failed = 0;
  std::string failure;
};

Spread restitution_over_phases(bool wall, double fraction) {
  const double limit = wall ? kLimitGrainWall : kLimitGrainGrain;
  const Scene base = dem::service::scene_from_case(bed_case(fraction * limit, true));
  Spread s;
  constexpr int kPhases = 16;
  int ok = 0;
  for (int k = 0; k < kPhases; ++k) {
    std::string why;
    const double e = head_on(base, wall, fraction * limit, (k + 0.5) / kPhases, &why);
    if (std::isnan(e)) {
      ++s.failed;
      s.failure = why;
      continue;
    }
    s.min = std::min(s.min, e);
    s.max = std::max(s.max, e);
    s.mean += e;
    ++ok;
  }
  if (ok) s.mean /= ok;
  const std::string key = std::string(wall ? "wall" : "grain") + "_dt" + fraction_name(fraction);
  report(key + "_e_min", s.min);
  report(key + "_e_max", s.max);
  report(key + "_e_mean", s.mean);
  report(key + "_failed", s.failed);
  if (s.failed) std::cout << "  " << s.failure << "\n";
  return s;
}

// Head-on impacts (relative speed 1, no gravity, study materials) over 16 phases of the
// contact's start within a step. Well below the limit the spread of e is validation's O(dt)
// phase error; at 0.5 of the limit (3 steps per contact) it is wider, measured and bounded here
// (docs/stability.md); at 0.9 the contact takes 1.6 steps and e comes out anywhere in
// [0.5, 2.2]: a meaningless but finite result, which is what allow_large_dt asks for (the
// validation message says accuracy degrades); beyond the limit the engine must stop the run at
// the first contact, naming it.
TEST(TimeStep, HeadOnRestitutionAtHalfTheLimit) {
  const Spread gg = restitution_over_phases(false, 0.5);
  EXPECT_EQ(gg.failed, 0);
  EXPECT_NEAR(gg.min, 0.972, 0.015);  // measured 0.9644 .. 0.9810 (-0.8 % .. +0.9 %)
  EXPECT_NEAR(gg.max, 0.972, 0.015);
  EXPECT_NEAR(gg.mean, 0.972, 0.003);
  const Spread gw = restitution_over_phases(true, 0.5);
  EXPECT_EQ(gw.failed, 0);
  EXPECT_GT(gw.min, 0.70);  // measured 0.738 .. 0.953 (-8 % .. +19 %)
  EXPECT_LT(gw.max, 1.0);
  EXPECT_NEAR(gw.mean, 0.8, 0.01);
  // For comparison, at 0.3 of the limit (0.19 t_c, just beyond what validation accepts
  // without allow_large_dt, 0.15 of the shortest t_c) and 0.1.
  for (double f : {0.1, 0.3}) {
    EXPECT_EQ(restitution_over_phases(false, f).failed, 0);
    EXPECT_EQ(restitution_over_phases(true, f).failed, 0);
  }
}

TEST(TimeStep, HeadOnAtNineTenthsOfTheLimitRunsButIsMeaningless) {
  for (bool wall : {false, true}) {
    const Spread s = restitution_over_phases(wall, 0.9);
    EXPECT_EQ(s.failed, 0);
    EXPECT_LT(s.min, 0.7);  // measured: about 0.5 .. 2.2, both materials
    EXPECT_GT(s.max, 1.5);
  }
}

TEST(TimeStep, HeadOnBeyondTheLimitIsStoppedNamingTheContact) {
  for (bool wall : {false, true})
    for (double f : {1.05, 1.5, 3.0}) {
      const Spread s = restitution_over_phases(wall, f);
      EXPECT_EQ(s.failed, 16);
      expect_message_has(s.failure, "step ");
      expect_message_has(s.failure, wall ? "grain 0 and the base are in contact"
                                         : "grain 0 and grain 1 are in contact");
      expect_message_has(s.failure, "beyond the stability limit 2/omega = ");
      // The stiffest mode of a study contact is the tangential spring of a sticking contact:
      // 2 sqrt((2/7) m_eff / k_t) = 2.8932e-3 (grain/grain, k_t = 68264), 4.2523e-3 (wall,
      // k_t = 63205), below the normal 3.1623e-3 and 4.4721e-3.
      expect_message_has(s.failure, wall ? "0.00425226 of a grain/wall" : "0.00289324 of a grain/grain");
    }
}

// The bed of 192 grains (FCC, resting on the base, study materials, gravity) for 2 time units.
struct BedRun {
  RunOutcome outcome;
  double residual = 0, gravity_work = 0, max_speed = 0;
};
BedRun bed_run(double fraction) {
  Simulation sim(dem::service::scene_from_case(bed_case(fraction * kLimitGrainGrain, true)));
  BedRun b;
  b.outcome = run_scene(sim).outcome;
  const EnergyAudit e = sim.energy();
  b.residual = e.residual;
  b.gravity_work = e.gravity_work;
  const GrainArrays& g = sim.grains();
  for (std::size_t i = 0; i < g.size(); ++i)
    b.max_speed = std::max(b.max_speed, std::hypot(g.vx[i], g.vy[i], g.vz[i]));
  const std::string key = "bed_dt" + fraction_name(fraction);
  report(key + "_failed", b.outcome.end == RunEnd::kFailed);
  report(key + "_residual_over_gravity_work", b.residual / b.gravity_work);
  report(key + "_max_speed", b.max_speed);
  return b;
}

// A bed is stiffer than a pair: a grain held by several contacts has modes above
// sqrt(k_n/m_eff), so the bed's own limit is below the pair's. At 0.5 it settles stably
// (residual a few % of the gravity work of settling, 0.55 mgD: the O(dt^2) error of
// velocity-Verlet at 0.32 t_c); at 0.9 it blows up and the engine stops it at an overlap
// beyond 0.3 D; beyond the pair limit the first contact stops it.
TEST(TimeStep, BedAtHalfTheLimitSettlesStably) {
  const BedRun b = bed_run(0.5);
  ASSERT_EQ(b.outcome.end, RunEnd::kDuration) << b.outcome.message;
  // The FCC bed has a 0.25 D gap at the side wall y = 0 and slides into it (at dt = 1e-4 as
  // well): speeds of ~0.1-0.3 sqrt(gD) are that rearrangement, not a blow-up (which is 1e2 and
  // more within tens of steps, as at 0.9 below).
  EXPECT_LT(b.max_speed, 0.5);
  EXPECT_LT(std::abs(b.residual) / b.gravity_work, 0.15);  // measured 0.066
  // For the record (docs/stability.md): the study's dt = 1e-4, 0.3 and 0.7 of the limit.
  bed_run(1e-4 / kLimitGrainGrain);
  bed_run(0.3);
}

// At 0.7 of the pair's limit the bed is beyond its own: nothing overflows and no overlap is
// deep, but the energy balance is off by most of what moved (0.97 of the gravity work). The
// engine's energy-balance check stops it instead of handing back a finite, wrong result.
TEST(TimeStep, BedAtSevenTenthsOfTheLimitIsStoppedByTheEnergyBalance) {
  const BedRun b = bed_run(0.7);
  ASSERT_EQ(b.outcome.end, RunEnd::kFailed) << "residual/gravity work "
                                            << b.residual / b.gravity_work;
  expect_message_has(b.outcome.message, "the energy balance is off by");
  expect_message_has(b.outcome.message, "lower run.dt");
}

TEST(TimeStep, BedAtNineTenthsOfTheLimitBlowsUpAndIsStopped) {
  const BedRun b = bed_run(0.9);
  ASSERT_EQ(b.outcome.end, RunEnd::kFailed);
  // Whichever check sees it first: the energy balance at a sample, or an overlap beyond 0.3 D.
  const std::string& m = b.outcome.message;
  EXPECT_TRUE(m.find("the energy balance is off by") != std::string::npos ||
              (m.find("overlap of grain ") != std::string::npos &&
               m.find("beyond the limit 0.3") != std::string::npos))
      << m;
}

TEST(TimeStep, BedBeyondTheLimitIsStoppedAtItsFirstContact) {
  for (double f : {1.2, 2.0}) {
    const BedRun b = bed_run(f);
    ASSERT_EQ(b.outcome.end, RunEnd::kFailed);
    expect_message_has(b.outcome.message, "are in contact with dt = ");
    expect_message_has(b.outcome.message, "beyond the stability limit");
  }
}

}  // namespace
}  // namespace dem::stress
