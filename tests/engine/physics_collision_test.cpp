// Binary collisions against the theory of the linear spring-dashpot and rigid-body impact
// theory (physics.md, "checks with known answers").
#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "dem/materials.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

using test::kPi;

struct ImpactResult {
  double restitution = 0;   // |v_n after| / |v_n before|
  double contact_time = 0;  // from the overlap's zero crossings, interpolated within a step
  double tangential_after = 0, tangential_before = 0;  // wall impacts: v_x
  double spin_after = 0;    // wall impacts: w_y
};

// Head-on (or oblique, for walls) impact with no gravity. For grain/grain the two grains move
// along x towards each other at +-speed/2 (relative speed `speed`); for grain/wall the grain
// moves down onto the base at `speed` (and along x at `tangential`).
ImpactResult impact(const MaterialPair& pair, bool wall, double speed, double dt,
                    double tangential = 0) {
  Scene s = test::empty_scene();
  s.dt = dt;
  const double gap = 20 * speed * dt;  // a few steps of free flight before the contact
  if (wall) {
    s.base = true;
    s.grain_wall = pair;
    s.initial_grains = {test::grain(Vec3(5, 10, 0.5 + gap), Vec3(tangential, 0, -speed))};
  } else {
    s.grain_grain = pair;
    s.initial_grains = {test::grain(Vec3(5, 10, 10), Vec3(speed / 2, 0, 0)),
                        test::grain(Vec3(6 + gap, 10, 10), Vec3(-speed / 2, 0, 0))};
  }
  Simulation sim(s);
  const GrainArrays& g = sim.grains();
  auto overlap = [&] { return wall ? 0.5 - g.z[0] : 1.0 - (g.x[1] - g.x[0]); };
  double previous = overlap(), t_start = -1, t_end = -1;
  for (int k = 0; k < 1'000'000 && t_end < 0; ++k) {
    sim.step(1);
    const double now = overlap();
    const double t = sim.time();
    if (previous <= 0 && now > 0) t_start = t - dt * now / (now - previous);
    if (previous > 0 && now <= 0) t_end = t - dt * now / (now - previous);
    previous = now;
  }
  EXPECT_GT(t_start, 0);
  EXPECT_GT(t_end, t_start);
  sim.step(3);  // free flight again: the velocities are final
  ImpactResult r;
  r.contact_time = t_end - t_start;
  if (wall) {
    r.restitution = g.vz[0] / speed;
    r.tangential_before = tangential;
    r.tangential_after = g.vx[0];
    r.spin_after = g.wy[0];
  } else {
    r.restitution = (g.vx[1] - g.vx[0]) / speed;
  }
  return r;
}

// ---- Head-on impacts: e_n and t_c for any impact speed ------------------------------------

struct HeadOnCase {
  std::string name;
  bool wall;
  double e_n;
  double speed;  // sqrt(gD)
  bool clip;
};
void PrintTo(const HeadOnCase& c, std::ostream* os) { *os << c.name; }

MaterialPair material(const HeadOnCase& c) {
  MaterialPair p = c.e_n == 0.972 ? study_grain_grain()
                 : c.e_n == 0.8   ? study_grain_wall()
                                  : restitution_form(c.e_n, 0.35, 0.5, 2e5);
  p.clip_attractive_normal = c.clip;
  return p;
}

class HeadOn : public ::testing::TestWithParam<HeadOnCase> {};

TEST_P(HeadOn, RestitutionAndContactTime) {
  const HeadOnCase& c = GetParam();
  const double m_eff = c.wall ? 1.0 : 0.5;
  const double t_c = test::theory_collision_time(2e5, m_eff, c.e_n);
  const ImpactResult r = impact(material(c), c.wall, c.speed, t_c / 200);
  test::report("restitution", r.restitution);
  test::report("contact_time", r.contact_time);
  if (!c.clip) {
    // Unclipped: the formula's e_n, and t_c = pi / omega exactly (delta = A e^{-bt} sin wt).
    EXPECT_NEAR(r.restitution / c.e_n, 1, 0.005) << "expected e_n = " << c.e_n;
    EXPECT_NEAR(r.contact_time / t_c, 1, 0.02) << "expected t_c = " << t_c;
  } else {
    // Clipped at zero: the grain leaves when k delta + gamma delta' = 0, faster than e_n.
    const double e_clip = test::theory_clipped_restitution(c.e_n);
    test::report("restitution_theory", e_clip);
    EXPECT_NEAR(r.restitution / e_clip, 1, 0.005) << "expected e_clip = " << e_clip;
    EXPECT_GT(r.restitution, c.e_n);
  }
}

std::vector<HeadOnCase> head_on_cases() {
  std::vector<HeadOnCase> cases;
  auto speed_name = [](double v) {
    return v == 0.1 ? std::string("v0p1") : v == 1 ? std::string("v1") : std::string("v10");
  };
  for (bool clip : {false, true})
    for (double v : {0.1, 1.0, 10.0}) {
      const std::string suffix = "_" + speed_name(v) + (clip ? "_Clipped" : "");
      cases.push_back({"GrainGrain_Study_e0p972" + suffix, false, 0.972, v, clip});
      cases.push_back({"GrainWall_Study_e0p8" + suffix, true, 0.8, v, clip});
      cases.push_back({"GrainGrain_e0p5" + suffix, false, 0.5, v, clip});
      cases.push_back({"GrainWall_e0p5" + suffix, true, 0.5, v, clip});
    }
  return cases;
}

INSTANTIATE_TEST_SUITE_P(Collision, HeadOn, ::testing::ValuesIn(head_on_cases()),
                         [](const auto& info) { return info.param.name; });

// The clipped grain/wall restitution is the unclipped one raised, as physics.md says
// (0.80 -> about 0.81), measured with the same time step.
TEST(Collision, ClippingRaisesGrainWallRestitution) {
  const double dt = test::theory_collision_time(2e5, 1.0, 0.8) / 200;
  MaterialPair clipped = study_grain_wall();
  clipped.clip_attractive_normal = true;
  const double e = impact(study_grain_wall(), true, 1.0, dt).restitution;
  const double e_clip = impact(clipped, true, 1.0, dt).restitution;
  test::report("restitution_unclipped", e);
  test::report("restitution_clipped", e_clip);
  EXPECT_GT(e_clip, e + 0.005);
  EXPECT_NEAR(e_clip, 0.81, 0.005);
}

// ---- Oblique impacts on the base in gross sliding ------------------------------------------

struct ObliqueCase {
  std::string name;
  double ratio;  // v_t / v_n
  double v_n;
  bool clip;
};
void PrintTo(const ObliqueCase& c, std::ostream* os) { *os << c.name; }

class Oblique : public ::testing::TestWithParam<ObliqueCase> {};

// Rigid-body theory: the grain slides throughout the contact when v_t/v_n > (7/2) mu (1 + e);
// the Coulomb impulse mu J_n then gives v_t' = v_t - mu J_n/m, R w' = (5/2) mu J_n / m.
// J_n/m = (1 + e) v_n for a purely repulsive normal force (clipped: e = e_clip). Unclipped,
// the friction cap is mu |F_n| (as in LAMMPS), so the attractive tail (impulse (e_clip - e) m v_n,
// see theory_clipped_restitution) also brakes: J/m = (1 + e + 2 (e_clip - e)) v_n; for e = 0.8
// that is 1.8162 instead of 1.8, a 0.9% difference the 1% tolerance could not resolve.
TEST_P(Oblique, GrossSlidingFollowsRigidBodyTheory) {
  const ObliqueCase& c = GetParam();
  MaterialPair pair = study_grain_wall();
  pair.clip_attractive_normal = c.clip;
  const double e = 0.8, mu = 0.596, e_clip = test::theory_clipped_restitution(e);
  const double impulse = c.clip ? 1 + e_clip : 1 + e + 2 * (e_clip - e);  // J_n / (m v_n)
  ASSERT_GT(c.ratio, 3.5 * mu * impulse);
  const double v_t = c.ratio * c.v_n;
  const double dt = test::theory_collision_time(2e5, 1.0, e) / 200;
  const ImpactResult r = impact(pair, true, c.v_n, dt, v_t);

  const double expected_ratio = 1 - mu * impulse * c.v_n / v_t;
  const double expected_spin = 2.5 * mu * impulse * c.v_n;  // R w'
  test::report("vt_ratio", r.tangential_after / v_t);
  test::report("vt_ratio_theory", expected_ratio);
  test::report("R_spin", 0.5 * r.spin_after);
  test::report("R_spin_theory", expected_spin);
  test::report("textbook_R_spin_(1+e_n)", 2.5 * mu * (1 + e) * c.v_n);
  EXPECT_NEAR(r.tangential_after / v_t / expected_ratio, 1, 0.01);
  EXPECT_NEAR(0.5 * r.spin_after / expected_spin, 1, 0.01);
  EXPECT_NEAR(r.restitution / (c.clip ? e_clip : e), 1, 0.005);
  // Still sliding at the end: the contact point moves forward.
  EXPECT_GT(r.tangential_after - 0.5 * r.spin_after, 0);
}

INSTANTIATE_TEST_SUITE_P(Collision, Oblique,
                         ::testing::Values(ObliqueCase{"Ratio5_vn1", 5, 1, false},
                                           ObliqueCase{"Ratio10_vn1", 10, 1, false},
                                           ObliqueCase{"Ratio5_vn0p1", 5, 0.1, false},
                                           ObliqueCase{"Ratio5_vn1_Clipped", 5, 1, true},
                                           ObliqueCase{"Ratio10_vn1_Clipped", 10, 1, true}),
                         [](const auto& info) { return info.param.name; });

}  // namespace
}  // namespace dem
