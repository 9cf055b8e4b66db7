// Unit tests of materials.hpp and scene.hpp conversions against numbers worked out by hand from
// physics.md (the literals below), not from the functions under test.
#include <gtest/gtest.h>

#include <cmath>

#include "dem/contact_law.hpp"
#include "dem/materials.hpp"
#include "dem/scene.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

using test::kPi;

TEST(Materials, CollisionTimeGrainGrainIs4p97e3) {
  // sqrt(0.5 (pi^2 + ln^2 0.972) / 2e5) = sqrt(0.5 * 9.870411 / 2e5) = 4.96750e-3
  EXPECT_NEAR(collision_time(2e5, 0.5, 0.972), 4.9675e-3, 1e-7);
  EXPECT_NEAR(collision_time(2e5, 0.5, 0.972), 4.97e-3, 5e-6);  // physics.md, 3 digits
}

TEST(Materials, CollisionTimeGrainWallIs7p04e3) {
  // sqrt(1.0 (pi^2 + ln^2 0.8) / 2e5) = sqrt(9.919397 / 2e5) = 7.04251e-3
  EXPECT_NEAR(collision_time(2e5, 1.0, 0.8), 7.0425e-3, 1e-7);
  EXPECT_NEAR(collision_time(2e5, 1.0, 0.8), 7.04e-3, 5e-6);
}

TEST(Materials, DampingRatioGivesBackTheRestitution) {
  // zeta(0.8) = 0.223144 / sqrt(9.869604 + 0.049793) = 0.0708503; e = exp(-pi zeta / sqrt(1 - zeta^2))
  EXPECT_NEAR(damping_ratio(0.8), 0.0708503, 1e-6);
  for (double e : {0.25, 0.5, 0.8, 0.972}) {
    const double z = damping_ratio(e);
    EXPECT_NEAR(std::exp(-kPi * z / std::sqrt(1 - z * z)), e, 1e-12) << "e = " << e;
  }
  EXPECT_EQ(damping_ratio(1.0), 0.0);
}

TEST(Materials, StudyGrainGrainCoefficients) {
  const PairCoefficients c = study_grain_grain().resolve(0.5);
  EXPECT_EQ(c.k_n, 2e5);
  EXPECT_EQ(c.mu, 0.33);
  // gamma_n = 2 zeta sqrt(k m) = 2 * 0.00903960 * sqrt(1e5) = 5.71706
  EXPECT_NEAR(c.gamma_n, 5.71706, 2e-4);
  // k_t = (2/7) 2e5 (9.869604 + 1.921812) / 9.870411 = 68264.2
  EXPECT_NEAR(c.k_t, 68264.2, 1.0);
  // gamma_t = -(4/7) m_eff ln(0.25) / t_c = (4/7) 0.5 1.386294 / 4.96750e-3 = 79.7351
  EXPECT_NEAR(c.gamma_t, 79.7351, 2e-3);
}

TEST(Materials, StudyGrainWallCoefficients) {
  const PairCoefficients c = study_grain_wall().resolve(1.0);
  EXPECT_EQ(c.mu, 0.596);
  // gamma_n = 2 * 0.0708503 * sqrt(2e5) = 63.3704
  EXPECT_NEAR(c.gamma_n, 63.3704, 2e-3);
  // k_t = (2/7) 2e5 (9.869604 + 1.102100) / 9.919397 = 63205.1
  EXPECT_NEAR(c.k_t, 63205.1, 1.0);
  // gamma_t = (4/7) 1.0 1.049822 / 7.04251e-3 = 85.1824
  EXPECT_NEAR(c.gamma_t, 85.1824, 2e-3);
}

TEST(Materials, TangentialOscillationHasCollisionTimeAndRestitution) {
  // A sticking contact: mass (2/7) m_eff on spring k_t with damper gamma_t must have half
  // period t_c and restitution e_t.
  const double m_eff = 1.0, e_t = 0.35, e_n = 0.8;
  const PairCoefficients c = restitution_form(e_n, e_t, 0.5, 2e5).resolve(m_eff);
  const double m = (2.0 / 7.0) * m_eff;
  const double beta = c.gamma_t / (2 * m);
  const double omega = std::sqrt(c.k_t / m - beta * beta);
  EXPECT_NEAR(kPi / omega, 7.0425e-3, 1e-7);
  EXPECT_NEAR(std::exp(-beta * kPi / omega), e_t, 1e-9);
}

TEST(Materials, ExplicitFormTakesGammaPerUnitMass) {
  // LAMMPS gran/hooke/history: F = k delta - m_eff gamma v.
  const MaterialPair p = explicit_form(2e5, 50, 5e4, 20, 0.5);
  const PairCoefficients c = p.resolve(0.5);
  EXPECT_EQ(c.gamma_n, 25);
  EXPECT_EQ(c.gamma_t, 10);
  EXPECT_EQ(c.k_t, 5e4);
}

TEST(Materials, ResolveScalesDampingAsSqrtMassInRestitutionForm) {
  const MaterialPair p = study_grain_wall();
  EXPECT_NEAR(p.resolve(4.0).gamma_n, 2 * p.resolve(1.0).gamma_n, 1e-9);
  EXPECT_NEAR(p.resolve(0.25).gamma_t, 0.5 * p.resolve(1.0).gamma_t, 1e-9);
}

TEST(Scene, GrainsForHoldupW34) {
  EXPECT_EQ(grains_for_holdup(4, 20, 34), 5195u);
  EXPECT_EQ(grains_for_holdup(6, 20, 34), 7792u);
  EXPECT_EQ(grains_for_holdup(8, 20, 34), 10390u);
}

TEST(Scene, GrainsForHoldupW68) {
  EXPECT_EQ(grains_for_holdup(4, 20, 68), 10390u);
  EXPECT_EQ(grains_for_holdup(6, 20, 68), 15584u);
  EXPECT_EQ(grains_for_holdup(8, 20, 68), 20779u);
}

TEST(Scene, GravityVector) {
  Scene s;
  s.inclination = kPi / 6;
  const Vec3 g = s.gravity_vector();
  EXPECT_NEAR(g.x(), 0.5, 1e-15);
  EXPECT_EQ(g.y(), 0.0);
  EXPECT_NEAR(g.z(), -std::sqrt(3.0) / 2, 1e-15);
}

TEST(Scene, ShortestCollisionTimeIsTheStickingTangentialHalfPeriod) {
  // Grain/grain tangential, undamped: pi sqrt((2/7) m_eff / k_t)
  //   = t_c,gg pi / sqrt(pi^2 + ln^2 0.25) = 4.96750e-3 * 3.141593 / 3.433863 = 4.54469e-3.
  Scene s;
  EXPECT_NEAR(shortest_collision_time(s), 4.54469e-3, 2e-8);
  // Without friction only the normal half period is left (the smaller, grain/grain).
  s.grain_grain.mu = 0;
  s.grain_wall.mu = 0;
  EXPECT_NEAR(shortest_collision_time(s), 4.9675e-3, 1e-7);
}

// The contact law as a pure function.
TEST(ContactLaw, NormalForceIsSpringPlusDashpot) {
  const PairCoefficients c{1000, 10, 0, 0, 0};
  Vec3 spring = Vec3::Zero();
  const Vec3 n(0, 0, 1);
  // Approaching at 2 (v_rel . n = -2), overlap 0.01: F = 1000 * 0.01 + 10 * 2 = 30.
  const ContactForce f = evaluate_contact(c, TangentialLaw::kHistory, false, n, 0.01,
                                          Vec3(0, 0, -2), spring, 1e-4);
  EXPECT_DOUBLE_EQ(f.normal, 30);
  EXPECT_DOUBLE_EQ(f.force.z(), 30);
  EXPECT_DOUBLE_EQ(f.elastic_energy, 0.5 * 1000 * 1e-4);
  EXPECT_DOUBLE_EQ(f.dissipated.normal_damping, 10 * 4 * 1e-4);
}

TEST(ContactLaw, AttractiveTailIsClippedOnlyWhenAsked) {
  const PairCoefficients c{1000, 10, 0, 0, 0};
  Vec3 spring = Vec3::Zero();
  const Vec3 n(0, 0, 1);
  // Separating at 2, overlap 0.01: 10 - 20 = -10 (attractive).
  EXPECT_DOUBLE_EQ(evaluate_contact(c, TangentialLaw::kHistory, false, n, 0.01, Vec3(0, 0, 2),
                                    spring, 1e-4).normal, -10);
  EXPECT_DOUBLE_EQ(evaluate_contact(c, TangentialLaw::kHistory, true, n, 0.01, Vec3(0, 0, 2),
                                    spring, 1e-4).normal, 0);
}

TEST(ContactLaw, HistorySpringSticksThenSlidesAtCoulomb) {
  const PairCoefficients c{1000, 0, 100, 0, 0.5};
  const Vec3 n(0, 0, 1);
  Vec3 spring = Vec3::Zero();
  // F_n = 1000 * 0.01 = 10, so |F_t| <= 5. One step at v_t = 1 with dt = 0.01: xi = 0.01,
  // F_t = -1 (sticking).
  ContactForce f = evaluate_contact(c, TangentialLaw::kHistory, false, n, 0.01, Vec3(1, 0, 0),
                                    spring, 0.01);
  EXPECT_NEAR(f.tangential.x(), -1, 1e-12);
  EXPECT_NEAR(spring.x(), 0.01, 1e-15);
  // Ten more steps would give xi = 0.11, F_t = -11: capped at -5 and xi reset to 0.05.
  for (int k = 0; k < 10; ++k)
    f = evaluate_contact(c, TangentialLaw::kHistory, false, n, 0.01, Vec3(1, 0, 0), spring, 0.01);
  EXPECT_NEAR(f.tangential.x(), -5, 1e-12);
  EXPECT_NEAR(spring.x(), 0.05, 1e-12);
  EXPECT_GT(f.dissipated.sliding, 0);
}

TEST(ContactLaw, HistorySpringIsKeptInTheTangentPlane) {
  const PairCoefficients c{1000, 0, 100, 0, 10};
  Vec3 spring(0.01, 0, 0);
  // The normal tilts by 45 degrees about y: the old spring (along x) has a normal part now;
  // it is projected into the new tangent plane and rescaled to its old length.
  const Vec3 n = Vec3(1, 0, 1).normalized();
  evaluate_contact(c, TangentialLaw::kHistory, false, n, 0.01, Vec3::Zero(), spring, 0.01);
  EXPECT_NEAR(spring.dot(n), 0, 1e-15);
  EXPECT_NEAR(spring.norm(), 0.01, 1e-15);  // its length is kept
}

TEST(ContactLaw, ViscousTangentialLaw) {
  const PairCoefficients c{1000, 0, 0, 2, 0.5};
  const Vec3 n(0, 0, 1);
  Vec3 spring = Vec3::Zero();
  // F_n = 10: cap 5. v_t = 1: F_t = -2; v_t = 10: capped at -5.
  EXPECT_NEAR(evaluate_contact(c, TangentialLaw::kViscous, false, n, 0.01, Vec3(1, 0, 0), spring,
                               1e-3).tangential.x(), -2, 1e-12);
  EXPECT_NEAR(evaluate_contact(c, TangentialLaw::kViscous, false, n, 0.01, Vec3(10, 0, 0), spring,
                               1e-3).tangential.x(), -5, 1e-12);
  EXPECT_EQ(spring, Vec3::Zero());
}

TEST(ContactLaw, ContactVelocityOfRollingSphereIsZero) {
  // A sphere of radius 0.5 rolling on the base (n = +z) with v = 1 x, w = 2 y.
  // Against the base (a wall at rest): v = v_i, s = R w_i.
  double vx = 1, vy = 0, vz = 0;
  to_contact_points(vx, vy, vz, 0, 0.5 * 2, 0, 0, 0, 1);
  EXPECT_NEAR(std::hypot(vx, vy, vz), 0, 1e-15);
  // Two spheres touching along n = +z (i above j), i spinning w_i = 2 y (R_i = 0.5) and j
  // w_j = -2 y (R_j = 0.25), centres at rest: i's contact point (arm -R_i n) moves at
  // w_i x (-R_i n) = -1 x, j's (arm +R_j n) at w_j x (R_j n) = -0.5 x: relative -0.5 x.
  vx = vy = vz = 0;
  to_contact_points(vx, vy, vz, 0, 0.5 * 2 + 0.25 * -2, 0, 0, 0, 1);
  EXPECT_NEAR(vx, -0.5, 1e-15);
  EXPECT_NEAR(vy, 0, 1e-15);
  EXPECT_NEAR(vz, 0, 1e-15);
  // Torque of a backward friction force at the contact point: (-R n) x F = +y for F = -x.
  double tx, ty, tz;
  contact_torque(0.5, 0, 0, 1, -1, 0, 0, tx, ty, tz);
  EXPECT_NEAR(tx, 0, 1e-15);
  EXPECT_NEAR(ty, 0.5, 1e-15);
  EXPECT_NEAR(tz, 0, 1e-15);
}

// The pair loop asks the batch law for fewer outputs (no dissipation estimates without the
// energy audit, never the two only evaluate_contact returns): the forces, springs and elastic
// energies must not depend on what else is written, bit for bit, and what is asked for must be
// the full form's. Contacts that stick, slide, approach and separate (clipped and not), both
// laws.
template <TangentialLaw Law, bool kAuditTerms, bool kOtherEstimates>
void expect_outputs_match_full_form() {
  constexpr std::size_t kCount = 37;  // four vectors of eight lanes and a remainder
  ContactBatch<64> full;
  for (std::size_t q = 0; q < kCount; ++q) {
    const double a = 0.37 * static_cast<double>(q), b = 0.11 * static_cast<double>(q * q % 17);
    const Vec3 n = Vec3(std::sin(a) * std::cos(b), std::sin(a) * std::sin(b), std::cos(a)).normalized();
    full.nx[q] = n.x(), full.ny[q] = n.y(), full.nz[q] = n.z();
    full.overlap[q] = 1e-4 * static_cast<double>(1 + q % 5);
    full.vx[q] = std::sin(3.0 * a) * static_cast<double>(q % 7), full.vy[q] = std::cos(a + b) - 0.5;
    full.vz[q] = (q % 3 == 0 ? 1.0 : -1.0) * 0.3 * static_cast<double>(q % 4);
    full.sx[q] = 1e-4 * std::cos(b), full.sy[q] = q % 4 == 0 ? 0.0 : 2e-4, full.sz[q] = -1e-4 * std::sin(a);
  }
  const PairCoefficients c{2e5, 60, 5.7e4, 30, 0.5};
  for (bool clip : {false, true}) {
    ContactBatch<64> f = full, g = full;
    evaluate_contacts<Law, true>(c, clip, 1e-4, kCount, f);
    evaluate_contacts<Law, true, false, kAuditTerms, kOtherEstimates>(c, clip, 1e-4, kCount, g);
    int sliding = 0, clipped = 0;
    for (std::size_t q = 0; q < kCount; ++q) sliding += f.sliding[q] != 0, clipped += f.normal[q] == 0;
    EXPECT_GT(sliding, 3);  // both outcomes of the Coulomb cap
    EXPECT_LT(sliding, static_cast<int>(kCount) - 3);
    EXPECT_EQ(clipped > 0, clip);
    for (std::size_t q = 0; q < kCount; ++q) {
      SCOPED_TRACE(testing::Message() << "contact " << q << (clip ? ", clipped" : ""));
      EXPECT_EQ(g.normal[q], f.normal[q]);
      EXPECT_EQ(g.tx[q], f.tx[q]);
      EXPECT_EQ(g.ty[q], f.ty[q]);
      EXPECT_EQ(g.tz[q], f.tz[q]);
      EXPECT_EQ(g.sx[q], f.sx[q]);
      EXPECT_EQ(g.sy[q], f.sy[q]);
      EXPECT_EQ(g.sz[q], f.sz[q]);
      EXPECT_EQ(g.elastic[q], f.elastic[q]);
      if constexpr (kAuditTerms) {
        EXPECT_EQ(g.normal_dissipative[q], f.normal_dissipative[q]);
        EXPECT_EQ(g.spring_energy[q], f.spring_energy[q]);
        EXPECT_EQ(g.tangential_damping[q], f.tangential_damping[q]);
      }
      if constexpr (kOtherEstimates) {
        EXPECT_EQ(g.normal_damping[q], f.normal_damping[q]);
        EXPECT_EQ(g.sliding[q], f.sliding[q]);
      }
    }
  }
}

TEST(ContactLaw, BatchOutputsLeftOutChangeNoForceSpringOrEnergy) {
  expect_outputs_match_full_form<TangentialLaw::kHistory, false, false>();
  expect_outputs_match_full_form<TangentialLaw::kHistory, true, false>();
  expect_outputs_match_full_form<TangentialLaw::kHistory, false, true>();
  expect_outputs_match_full_form<TangentialLaw::kViscous, false, false>();
  expect_outputs_match_full_form<TangentialLaw::kViscous, true, false>();
}

}  // namespace
}  // namespace dem
