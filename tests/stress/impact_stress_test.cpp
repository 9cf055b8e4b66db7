// Impacts far faster than the flows of the study: 100 sqrt(gD) on the base and on another
// grain, faster ones whose overlap would exceed the engine's limit, and grains dropped from
// 100 D onto a bed. Cases go through validation (scene_from_case), as a user's would.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "stress_util.hpp"

namespace dem::stress {
namespace {

struct Impact {
  double restitution = 0;     // -v_n after / v_n before
  double contact_time = 0;    // from the overlap's zero crossings, interpolated within a step
  double max_overlap = 0;     // deepest overlap during the contact, D
  RunOutcome outcome;         // kFailed if the engine stopped the impact
};

// Theory of the linear spring-dashpot (physics.md): delta(t) = (v/w_d) exp(-b t) sin(w_d t),
// b = gamma_n / (2 m_eff), w_d^2 = k/m_eff - b^2; deepest where tan(w_d t) = w_d / b.
double theory_max_overlap(double v, double k_n, double m_eff, double e_n) {
  const double l = std::log(e_n);
  const double zeta = -l / std::sqrt(kPi * kPi + l * l);
  const double w0 = std::sqrt(k_n / m_eff);
  const double b = zeta * w0, wd = w0 * std::sqrt(1 - zeta * zeta);
  const double t = std::atan2(wd, b) / wd;
  return v / wd * std::exp(-b * t) * std::sin(wd * t);
}

// One impact in the channel (inclination 0, gravity on, through validation): on the base, a
// grain falling at `speed`; between grains, two grains at mid-height moving along x at
// +-speed/2 (gravity is normal to their line of centres). dt = 1e-4 (the study's) unless given.
Impact impact(bool wall, double speed, double dt = 1e-4, double phase = 0) {
  const double gap = (20 + phase) * speed * dt;  // 20 steps of free flight before the contact
  std::vector<GrainInit> grains;
  if (wall) grains = {test::grain(Vec3(5, 5, 0.5 + gap), Vec3(0, 0, -speed))};
  else
    grains = {test::grain(Vec3(4, 5, 20), Vec3(speed / 2, 0, 0)),
              test::grain(Vec3(5 + gap, 5, 20), Vec3(-speed / 2, 0, 0))};
  dem::v1::Case c = channel_case(10, 10, 0, grains);
  c.mutable_run()->set_dt(dt);
  c.mutable_run()->set_duration(1);
  Simulation sim(dem::service::scene_from_case(c));
  const GrainArrays& g = sim.grains();
  auto overlap = [&] { return wall ? 0.5 - g.z[0] : 1.0 - (g.x[1] - g.x[0]); };
  auto normal_velocity = [&] { return wall ? g.vz[0] : g.vx[1] - g.vx[0]; };
  Impact r;
  double previous = overlap(), t_start = -1, t_end = -1, v_before = normal_velocity();
  try {
    for (int k = 0; k < 100000 && t_end < 0; ++k) {
      const double v = normal_velocity();
      sim.step(1);
      const double now = overlap(), t = sim.time();
      if (previous <= 0 && now > 0) {
        t_start = t - dt * now / (now - previous);
        v_before = v;  // the last free-flight velocity
      }
      if (previous > 0 && now <= 0) t_end = t - dt * now / (now - previous);
      r.max_overlap = std::max(r.max_overlap, now);
      previous = now;
    }
    sim.step(1);
  } catch (const SimulationError& e) {
    r.outcome.end = RunEnd::kFailed;
    r.outcome.message = e.what();
    std::cout << "[ failed   ] " << e.what() << "\n";
    return r;
  }
  EXPECT_GT(t_end, t_start);
  r.contact_time = t_end - t_start;
  r.restitution = -normal_velocity() / v_before;
  return r;
}

// The restitution over 8 phases of the contact's start within a step, at dt = t_c/200 (the
// head-on tests of docs/validation.md: tolerance 0.5 %) and at the study's dt = 1e-4 (t_c/50
// grain/grain, t_c/70 grain/wall): there validation's O(dt) phase error (+-0.2 % at t_c/200
// for e_n = 0.8) is 3.5 times larger, so the tolerance is 1 %. Contact time within 2 %, the
// deepest overlap within 1 % of the theory above (it is speed times sqrt(m_eff/k_n)).
void check_impacts(bool wall, double speed, double e_theory, double m_eff) {
  const double tc = test::theory_collision_time(2e5, m_eff, e_theory);
  const double delta_theory = theory_max_overlap(speed, 2e5, m_eff, e_theory);
  const std::string key = std::string(wall ? "base" : "grain") + "_v" +
                          std::to_string(static_cast<int>(speed));
  report(key + "_max_overlap_theory", delta_theory);
  for (const double dt : {tc / 200, 1e-4}) {
    const double tolerance = dt < 5e-5 ? 0.005 : 0.01;
    double e_min = 1e300, e_max = 0, deepest = 0, tc_min = 1e300, tc_max = 0;
    for (int k = 0; k < 8; ++k) {
      const Impact r = impact(wall, speed, dt, (k + 0.5) / 8);
      ASSERT_NE(r.outcome.end, RunEnd::kFailed) << r.outcome.message;
      e_min = std::min(e_min, r.restitution), e_max = std::max(e_max, r.restitution);
      tc_min = std::min(tc_min, r.contact_time), tc_max = std::max(tc_max, r.contact_time);
      deepest = std::max(deepest, r.max_overlap);
      EXPECT_NEAR(r.restitution, e_theory, tolerance * e_theory) << "dt " << dt << " phase " << k;
      EXPECT_NEAR(r.contact_time, tc, 0.02 * tc);
      EXPECT_NEAR(r.max_overlap, delta_theory, 0.01 * delta_theory);
      EXPECT_LT(r.max_overlap, Scene{}.max_overlap_fraction);  // a grain's diameter is 1
    }
    const std::string at = key + (dt < 5e-5 ? "_dt_tc200" : "_dt_1e-4");
    report(at + "_restitution_min", e_min);
    report(at + "_restitution_max", e_max);
    report(at + "_contact_time_min", tc_min);
    report(at + "_contact_time_max", tc_max);
    report(at + "_max_overlap", deepest);
  }
}

// Base: grain/wall study material, e_n = 0.8, m_eff = m = 1, k_n = 2e5. At 100 sqrt(gD) the
// deepest overlap is 0.20 D (v sqrt(m_eff/k_n) = 0.224 less the damping), below the engine's
// limit 0.3: the impact must run and give e_n (the law is linear: nothing depends on the speed
// but the overlap). Gravity adds g t_c / v = 7e-5 to e: negligible.
TEST(Impact, At100OnTheBaseRestitutionHolds) { check_impacts(true, 100, 0.8, 1.0); }

// Grain/grain study material, e_n = 0.972, m_eff = 1/2: at a relative speed of 100 the
// deepest overlap is 0.156 D (100 sqrt(1/2 / 2e5) = 0.158 less the damping), half the limit.
TEST(Impact, At100OnAGrainRestitutionHolds) { check_impacts(false, 100, 0.972, 0.5); }

// Faster, the overlap would pass the limit (0.3 D): 200 on the base would reach 0.40 D, 250
// between grains 0.39 D. The linear law means nothing there (and at 450 between grains the
// centres would pass each other within a step or two), so the engine must stop the run,
// naming the step, the time, the grains and the cause.
TEST(Impact, BeyondTheOverlapLimitTheEngineStopsTheRun) {
  EXPECT_GT(theory_max_overlap(200, 2e5, 1, 0.8), 0.3);
  EXPECT_GT(theory_max_overlap(250, 2e5, 0.5, 0.972), 0.3);
  const Impact base = impact(/*wall=*/true, 200);
  ASSERT_EQ(base.outcome.end, RunEnd::kFailed);
  expect_message_has(base.outcome.message, "step ");
  expect_message_has(base.outcome.message, "t = ");
  expect_message_has(base.outcome.message, "overlap of grain 0 with the base");
  expect_message_has(base.outcome.message, "beyond the limit 0.3");
  const Impact pair = impact(/*wall=*/false, 250);
  ASSERT_EQ(pair.outcome.end, RunEnd::kFailed);
  expect_message_has(pair.outcome.message, "overlap of grain 0 and grain 1");
  expect_message_has(pair.outcome.message, "beyond the limit 0.3");
}

// Grains dropped from 100 D above a bed: they land at sqrt(2 g 100) = 14.1 sqrt(gD). The bed
// (192 grains, FCC, 3 cells deep, study materials, between the side walls) must survive: the
// run ends normally (the engine would stop it at a grain through the base, or an overlap beyond
// 0.3 D), no grain ever sits deeper than 0.05 D into the base (the bed's weight makes 1e-4 D),
// and the energy balance closes. Bound on the residual: velocity-Verlet's error on the normal
// springs is bounded per contact and O((omega dt)^2), omega dt = 0.063 at dt = 1e-4; a landing
// puts 100 mgD through a few contacts, so we allow 1e-3 of the gravity work (the dense flow of
// docs/validation.md makes 4e-5).
struct Lowest : Observer {
  double min_z = 1e300;
  double max_speed = 0;
  void on_sample(const Simulation& sim, const Sample&) override {
    const GrainArrays& g = sim.grains();
    for (std::size_t i = 0; i < g.size(); ++i) {
      min_z = std::min(min_z, g.z[i] - g.radius[i]);
      max_speed = std::max(max_speed, std::hypot(g.vx[i], g.vy[i], g.vz[i]));
    }
  }
};

TEST(Impact, GrainsDroppedFrom100DOntoABedLeaveItWhole) {
  test::Bed bed = test::fcc_bed(4, 4, 3, 1e-3, 7);
  double top = 0;
  for (const GrainInit& g : bed.grains) top = std::max(top, g.position.z() + 0.5);
  const std::size_t bed_grains = bed.grains.size();
  const double drop = 100;
  for (int k = 0; k < 4; ++k)  // over different spots of the bed
    bed.grains.push_back(test::grain(Vec3(0.7 + 1.3 * k, 1.2 + 1.2 * k, top + drop + 0.5 + k)));
  dem::v1::Case c = channel_case(bed.length, bed.width, 0, bed.grains);
  c.mutable_run()->set_dt(1e-4);
  c.mutable_run()->set_duration(16);  // fall 14.1-14.4, then 1.6 of landing
  c.mutable_run()->set_sample_interval(0.01);
  Simulation sim(dem::service::scene_from_case(c));
  test::Recorder rec;
  Lowest lowest;
  Observer* obs[] = {&rec, &lowest};
  const RunOutcome o = sim.run(obs);
  ASSERT_EQ(o.end, RunEnd::kDuration) << o.message;
  const EnergyAudit e = sim.energy();
  const double relative_residual = std::abs(e.residual) / e.gravity_work;
  report("drop_bed_grains", static_cast<double>(bed_grains));
  report("drop_max_speed", lowest.max_speed);
  report("drop_min_bottom_z", lowest.min_z);
  report("drop_gravity_work", e.gravity_work);
  report("drop_dissipated",
         e.dissipated_normal_damping + e.dissipated_tangential_damping + e.dissipated_sliding);
  report("drop_residual_relative", relative_residual);
  EXPECT_NEAR(lowest.max_speed, std::sqrt(2 * drop), 0.05 * std::sqrt(2 * drop));
  EXPECT_GT(lowest.min_z, -0.05);
  EXPECT_LT(relative_residual, 1e-3);
  // Every grain of the bed is still in the bed (none knocked out far above it, none below).
  const GrainArrays& g = sim.grains();
  for (std::size_t i = 0; i < g.size(); ++i) {
    EXPECT_GT(g.z[i], 0.45) << "grain " << i;
    if (i < bed_grains) {
      EXPECT_LT(g.z[i], top + 10) << "grain " << i;
    }
  }
}

}  // namespace
}  // namespace dem::stress
