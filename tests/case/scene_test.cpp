// Validation of a Case into an engine Scene: defaults, ranges, materials, grains, limits.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <string>

#include "case_test_util.hpp"
#include "dem/service/case.hpp"

namespace dem::service {
namespace {

using testing::expect_case_error;
using testing::kMinimalToml;

Scene scene_of(const std::string& toml, const CaseLimits& limits = {}) {
  return scene_from_case(parse_case_toml(toml), limits);
}

TEST(Scene, DefaultsArePhysicsMdStudyValues) {
  const Scene s = scene_of(kMinimalToml);
  EXPECT_EQ(s.length, 20);
  EXPECT_EQ(s.width, 34);
  EXPECT_DOUBLE_EQ(s.inclination, std::numbers::pi / 6);
  EXPECT_EQ(s.dt, 1e-4);
  EXPECT_EQ(s.duration, 600);
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(s.sample_interval, 0.1);
  EXPECT_EQ(s.threads, 1u);
  EXPECT_EQ(s.neighbor_skin, 0.2);
  EXPECT_EQ(s.sort_interval, 1000u);
  EXPECT_EQ(scene_of(std::string(kMinimalToml) + "[run]\nsort_interval = 0\n").sort_interval, 0u);
  EXPECT_EQ(scene_of(std::string(kMinimalToml) + "[run]\nsort_interval = 250\n").sort_interval,
            250u);
  EXPECT_TRUE(s.energy_audit);
  EXPECT_EQ(s.neighbor_skin_min, 0.05);  // the skin adapts by default
  EXPECT_TRUE(s.skin_adapts());
  EXPECT_EQ(scene_of(std::string(kMinimalToml) + "[run]\nneighbor_skin_min = 0.1\n").neighbor_skin_min,
            0.1);
  EXPECT_FALSE(scene_of(std::string(kMinimalToml) + "[run]\nneighbor_skin_min = 0\n").skin_adapts());
  // A skin below the default smallest one stays fixed, with no complaint about a bound the
  // case did not set.
  EXPECT_FALSE(scene_of(std::string(kMinimalToml) + "[run]\nneighbor_skin = 0.03\n").skin_adapts());
  EXPECT_FALSE(scene_of(std::string(kMinimalToml) + "[run]\nenergy_audit = false\n").energy_audit);
  EXPECT_TRUE(scene_of(std::string(kMinimalToml) + "[run]\nenergy_audit = true\n").energy_audit);
  EXPECT_TRUE(s.thread_shares.empty());  // the split follows the threads' measured speeds
  EXPECT_EQ(scene_of(std::string(kMinimalToml) + "[run]\nthreads = 2\nthread_shares = [1, 1.5]\n").thread_shares,
            (std::vector<double>{1, 1.5}));
  EXPECT_EQ(s.initial_packing_fraction, 0.3);
  EXPECT_EQ(s.polydispersity, 0);
  EXPECT_TRUE(s.initial_grains.empty());
  EXPECT_EQ(s.grain_grain.tangential, TangentialLaw::kHistory);
  EXPECT_FALSE(s.grain_grain.clip_attractive_normal);
}

TEST(Scene, InclinationAndGrainsAreRequired) {
  expect_case_error([] { scene_of("[scene]\nholdup = 4\n"); }, "scene.inclination_deg",
                    {"required"});
  expect_case_error([] { scene_of("[scene]\ninclination_deg = 30\n"); }, "scene.holdup",
                    {"required"});
}

TEST(Scene, OutOfRangeNamesFieldAndRange) {
  expect_case_error([] { scene_of("[scene]\nholdup = 4\ninclination_deg = 95\n"); },
                    "scene.inclination_deg",
                    {"95 is out of range; allowed 0 <= inclination_deg < 90"});
  expect_case_error([] { scene_of("[scene]\nholdup = 4\ninclination_deg = 90\n"); },
                    "scene.inclination_deg", {"< 90"});
  expect_case_error([] { scene_of("[scene]\nholdup = 4\ninclination_deg = nan\n"); },
                    "scene.inclination_deg", {"not a finite number"});
  expect_case_error([] { scene_of("[scene]\nholdup = -1\ninclination_deg = 30\n"); },
                    "scene.holdup", {"allowed 0 < holdup"});
  expect_case_error([] { scene_of("[scene]\nholdup = 1\nwidth = 1\ninclination_deg = 30\n"); },
                    "scene.width", {"allowed 1.5 <= width"});
  expect_case_error([] { scene_of("[scene]\nholdup = 1\nlength = inf\ninclination_deg = 30\n"); },
                    "scene.length", {"not a finite number"});
  expect_case_error(
      [] { scene_of("[scene]\nholdup = 1\npolydispersity = 0.5\ninclination_deg = 30\n"); },
      "scene.polydispersity", {"0 <= polydispersity < 0.5"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\ndt = 0\n"); }, "run.dt",
                    {"allowed 0 < dt"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nduration = -1\n"); },
                    "run.duration", {"allowed 0 < duration"});
  expect_case_error(
      [] { scene_of(std::string(kMinimalToml) + "[run]\nduration = 1\nsample_interval = 2\n"); },
      "run.sample_interval", {"allowed 0 < sample_interval <= 1"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nsample_interval = 1e-5\n"); },
                    "run.sample_interval", {"0.0001 <= sample_interval"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nthreads = 0\n"); },
                    "run.threads", {"1 <= threads <= 256"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nthreads = 257\n"); },
                    "run.threads", {"1 <= threads <= 256"});
  expect_case_error(
      [] { scene_of(std::string(kMinimalToml) + "[initial]\npacking_fraction = 0.4\n"); },
      "initial.packing_fraction", {"0 < packing_fraction <= 0.35"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nneighbor_skin = 1.5\n"); },
                    "run.neighbor_skin", {"0 < neighbor_skin <= 1"});
  expect_case_error(
      [] { scene_of(std::string(kMinimalToml) + "[run]\nneighbor_skin = 0.2\nneighbor_skin_min = 0.3\n"); },
      "run.neighbor_skin_min", {"0 < neighbor_skin_min <= 0.2", "run.neighbor_skin = 0.2"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nneighbor_skin_min = -0.1\n"); },
                    "run.neighbor_skin_min", {"0 < neighbor_skin_min"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nthreads = 2\nthread_shares = [1]\n"); },
                    "run.thread_shares", {"1 values for run.threads = 2", "one per thread"});
  expect_case_error([] { scene_of(std::string(kMinimalToml) + "[run]\nthreads = 2\nthread_shares = [1, 0]\n"); },
                    "run.thread_shares[1]", {"0 < thread_shares", "relative speed"});
  expect_case_error(
      [] { scene_of(std::string(kMinimalToml) + "[observables.regime]\nsupported_base_ratio = 1.5\n"); },
      "observables.regime.supported_base_ratio", {"0 < supported_base_ratio <= 1"});
  expect_case_error(
      [] { scene_of(std::string(kMinimalToml) + "[observables.regime]\nwall_layer = 20\n"); },
      "observables.regime.wall_layer", {"wall_layer <= 17", "scene.width / 2"});
  expect_case_error(
      [] { scene_of(std::string(kMinimalToml) + "[initial]\npacking_fraction = 0.6\n"); },
      "initial.packing_fraction", {"0 < packing_fraction <= 0.35"});
}

// The regime thresholds are options of ours ([observables.regime], docs/result-file.md): the
// documented defaults when left out, the case's values when set.
TEST(Scene, ALongNameIsRefused) {
  dem::v1::Case c = parse_case_toml(kMinimalToml);
  c.set_name(std::string(256, 'a'));
  EXPECT_NO_THROW(scene_from_case(c));
  c.set_name(std::string(1 << 20, 'a'));
  expect_case_error([&] { scene_from_case(c); }, "name", {"1048576 bytes; at most 256"});
}

TEST(Scene, RegimeThresholdsDefaultAndSet) {
  // supported_base_ratio, supported_peak_z, rolls_secondary_strength, base_layer, wall_layer,
  // min_phi.
  const auto expect = [](const observables::RegimeThresholds& t, std::array<double, 6> want) {
    const std::array<double, 6> got = {t.supported_base_ratio, t.supported_peak_z,
                                       t.rolls_secondary_strength, t.base_layer, t.wall_layer,
                                       t.min_phi};
    EXPECT_EQ(got, want);
  };
  expect(scene_of(kMinimalToml).observables.regime, {0.5, 4, 0.008, 2, 2, 0.05});
  expect(scene_of(std::string(kMinimalToml) +
                  "[observables.regime]\nsupported_base_ratio = 0.4\nsupported_peak_z = 3\n"
                  "rolls_secondary_strength = 0.02\nbase_layer = 1.5\nwall_layer = 3\n"
                  "min_phi = 0.1\n")
             .observables.regime,
         {0.4, 3, 0.02, 1.5, 3, 0.1});
}

TEST(Scene, LengthMustHoldThePeriodicImages) {
  // 2 (1 + 0.2) = 2.4 D with unit grains and the default skin.
  expect_case_error([] { scene_of("[scene]\nholdup = 1\nlength = 2.2\ninclination_deg = 30\n"); },
                    "scene.length", {"2.4"});
  EXPECT_NO_THROW(scene_of("[scene]\nholdup = 1\nlength = 2.4\ninclination_deg = 30\n"));
}

TEST(Scene, HoldupGivesPhysicsMdGrainCounts) {
  for (const auto& [h, n] : {std::pair{4, 5195u}, {6, 7792u}, {8, 10390u}}) {
    const Scene s = scene_of("[scene]\nlength = 20\nwidth = 34\ninclination_deg = 30\nholdup = " +
                             std::to_string(h) + "\n");
    EXPECT_EQ(s.grain_count, n) << "H~ = " << h;
  }
  expect_case_error([] { scene_of("[scene]\nholdup = 1e-4\ninclination_deg = 30\n"); },
                    "scene.holdup", {"no grain"});
}

TEST(Scene, PolydisperseHoldupKeepsTheMass) {
  // Mean d^3 of d uniform in [0.8, 1.2] is 1 + 0.2^2 = 1.04: round(6 4 20 34 / (1.04 pi)) =
  // round(4995.02) = 4995.
  const Scene s = scene_of("[scene]\nholdup = 4\npolydispersity = 0.2\ninclination_deg = 30\n");
  EXPECT_EQ(s.grain_count, 4995u);
}

TEST(Scene, DtAboveTheSafeFractionOfTcIsRefusedUnlessAllowed) {
  // Study materials: the shortest contact time is the tangential half period of a sticking
  // grain/grain contact, pi / sqrt(k_t / ((2/7) m_eff)) = 4.5447e-3 (k_t = 68264.15, m_eff =
  // 1/2), so the limit is 0.15 t_c = 6.8170e-4.
  const std::string base = std::string(kMinimalToml) + "[run]\ndt = 7e-4\n";
  expect_case_error([&] { scene_of(base); }, "run.dt",
                    {"t_c = 0.00454469", "0.15 t_c = 0.000681704", "set run.allow_large_dt = true"});
  EXPECT_NO_THROW(scene_of(base + "allow_large_dt = true\n"));
  EXPECT_NO_THROW(scene_of(std::string(kMinimalToml) + "[run]\ndt = 6.8e-4\n"));
}

TEST(Scene, StudyMaterialsAreThoseOfPhysicsMd) {
  // Hand-computed from physics.md: gamma_n = 2 zeta sqrt(k_n m_eff), zeta = -ln e / sqrt(pi^2 +
  // ln^2 e), k_t = (2/7) k_n (pi^2 + ln^2 e_t) / (pi^2 + ln^2 e_n), gamma_t = -(4/7) m_eff
  // ln(e_t) / t_c.
  const Scene s = scene_of(kMinimalToml);
  const PairCoefficients gg = s.grain_grain.resolve(0.5);
  EXPECT_NEAR(gg.k_n, 2e5, 1e-9);
  EXPECT_NEAR(gg.gamma_n, 5.717059117, 1e-8);
  EXPECT_NEAR(gg.k_t, 68264.15139, 1e-4);
  EXPECT_NEAR(gg.gamma_t, 79.7351455, 1e-6);
  EXPECT_NEAR(gg.mu, 0.33, 1e-15);
  const PairCoefficients gw = s.grain_wall.resolve(1.0);
  EXPECT_NEAR(gw.gamma_n, 63.37043499, 1e-7);
  EXPECT_NEAR(gw.k_t, 63205.05399, 1e-4);
  EXPECT_NEAR(gw.gamma_t, 85.18242987, 1e-7);
  EXPECT_NEAR(gw.mu, 0.596, 1e-15);
  EXPECT_NEAR(collision_time(gg.k_n, 0.5, 0.972), 4.97e-3, 5e-6);  // physics.md's t_c
  EXPECT_NEAR(collision_time(gw.k_n, 1.0, 0.8), 7.04e-3, 5e-6);
}

TEST(Scene, RestitutionFormConvertsAsPhysicsMdSays) {
  const Scene s = scene_of(std::string(kMinimalToml) +
                           "[materials.grain_grain]\ne_n = 0.9\ne_t = 0.5\nmu = 0.2\nk_n = 1e5\n");
  const PairCoefficients c = s.grain_grain.resolve(0.5);
  EXPECT_NEAR(c.gamma_n, 14.98990614, 1e-7);
  EXPECT_NEAR(c.k_t, 29928.62544, 1e-4);
  EXPECT_NEAR(c.gamma_t, 28.17594188, 1e-7);
  EXPECT_EQ(c.mu, 0.2);
}

TEST(Scene, ExplicitFormIsPerUnitEffectiveMassAsLammps) {
  // LAMMPS gran/hooke/history: F_n = k_n delta - m_eff gamma_n v_n, F_t = -(k_t xi + m_eff
  // gamma_t v_t). For m_eff = 1/2: gamma_n = 50 / 2 = 25 and gamma_t = 20 / 2 = 10 m sqrt(g/D).
  const Scene s = scene_of(std::string(kMinimalToml) +
                           "[materials.grain_grain]\nk_n = 2e5\ngamma_n = 50\nk_t = 5e4\n"
                           "gamma_t = 20\nmu = 0.4\n");
  const PairCoefficients c = s.grain_grain.resolve(0.5);
  EXPECT_EQ(c.k_n, 2e5);
  EXPECT_DOUBLE_EQ(c.gamma_n, 25);
  EXPECT_EQ(c.k_t, 5e4);
  EXPECT_DOUBLE_EQ(c.gamma_t, 10);
  EXPECT_EQ(c.mu, 0.4);
  // Against a wall, m_eff = m = 1: the same numbers per unit mass.
  EXPECT_DOUBLE_EQ(s.grain_grain.resolve(1.0).gamma_n, 50);
}

TEST(Scene, ExplicitFormDefaultsAreTheStudysForUnitGrains) {
  // Only gamma_n given: k_t, gamma_t per unit mass and mu keep the study's grain/grain values
  // (gamma_t = 79.7351455 / 0.5 = 159.470291 per unit mass).
  const Scene s = scene_of(std::string(kMinimalToml) + "[materials.grain_grain]\ngamma_n = 10\n");
  const PairCoefficients c = s.grain_grain.resolve(0.5);
  EXPECT_DOUBLE_EQ(c.gamma_n, 5);
  EXPECT_NEAR(c.k_t, 68264.15139, 1e-4);
  EXPECT_NEAR(c.gamma_t, 79.7351455, 1e-6);
  EXPECT_NEAR(c.mu, 0.33, 1e-15);
  EXPECT_EQ(s.grain_grain.damping_mass_exponent, 1.0);
}

TEST(Scene, PartialRestitutionMaterialKeepsStudyValues) {
  const Scene s = scene_of(std::string(kMinimalToml) + "[materials.grain_wall]\nmu = 0.5\n");
  const PairCoefficients c = s.grain_wall.resolve(1.0);
  EXPECT_EQ(c.mu, 0.5);
  EXPECT_NEAR(c.gamma_n, 63.37043499, 1e-7);  // e_n = 0.8, k_n = 2e5 kept
  EXPECT_NEAR(c.k_t, 63205.05399, 1e-4);      // e_t = 0.35 kept
}

TEST(Scene, MaterialErrors) {
  const std::string base = kMinimalToml;
  expect_case_error([&] { scene_of(base + "[materials.grain_grain]\ne_n = 0.9\ngamma_n = 3\n"); },
                    "materials.grain_grain",
                    {"materials.grain_grain: e_n and gamma_n belong to different forms"});
  expect_case_error([&] { scene_of(base + "[materials.grain_wall]\ne_n = 1.2\n"); },
                    "materials.grain_wall.e_n", {"0 < e_n <= 1"});
  expect_case_error([&] { scene_of(base + "[materials.grain_wall]\ne_t = 0\n"); },
                    "materials.grain_wall.e_t", {"0 < e_t <= 1"});
  expect_case_error([&] { scene_of(base + "[materials.grain_wall]\nmu = -0.1\n"); },
                    "materials.grain_wall.mu", {"0 <= mu"});
  expect_case_error([&] { scene_of(base + "[materials.grain_grain]\nk_n = 0\n"); },
                    "materials.grain_grain.k_n", {"0 < k_n"});
  expect_case_error([&] { scene_of(base + "[materials.grain_grain]\ngamma_t = -1\n"); },
                    "materials.grain_grain.gamma_t", {"0 <= gamma_t"});
  expect_case_error(
      [&] { scene_of(base + "[materials.grain_grain]\ntangential_law = \"spring\"\n"); },
      "materials.grain_grain.tangential_law", {"\"history\", \"viscous\""});
  const Scene s = scene_of(base +
                           "[materials.grain_grain]\ntangential_law = \"viscous\"\n"
                           "clip_attractive_normal = true\n");
  EXPECT_EQ(s.grain_grain.tangential, TangentialLaw::kViscous);
  EXPECT_TRUE(s.grain_grain.clip_attractive_normal);
  EXPECT_EQ(s.grain_wall.tangential, TangentialLaw::kHistory);
}

TEST(Scene, Limits) {
  const std::string study = "[scene]\nholdup = 8\ninclination_deg = 30\n";  // 10390 grains
  expect_case_error([&] { scene_of(study, {.max_grains = 10000}); }, "scene.holdup",
                    {"10390", "10000", "max_grains"});
  EXPECT_NO_THROW(scene_of(study, {.max_grains = 10390}));
  expect_case_error([&] { scene_of(study, {.max_duration = 100}); }, "run.duration",
                    {"600", "100", "max_duration"});
  expect_case_error(
      [] {
        scene_of(
            "[scene]\ninclination_deg = 30\n[[initial.grains]]\nx=1\ny=1\nz=1\n"
            "[[initial.grains]]\nx=3\ny=1\nz=1\n",
            {.max_grains = 1});
      },
      "initial.grains", {"max_grains"});
}

std::string grains_case(const std::string& grains, const std::string& scene_extra = "") {
  return "[scene]\nlength = 10\nwidth = 4\ninclination_deg = 30\n" + scene_extra + grains;
}

TEST(Scene, GivenGrainsAreValidatedAndWrapped) {
  const Scene s =
      scene_of(grains_case("[[initial.grains]]\nx = -1\ny = 1\nz = 0.5\nvx = 2\n"
                           "[[initial.grains]]\nx = 23\ny = 3.5\nz = 4\nwz = 1\ndiameter = 0.8\n"));
  ASSERT_EQ(s.grain_count, 2u);
  EXPECT_DOUBLE_EQ(s.initial_grains[0].position.x(), 9);
  EXPECT_DOUBLE_EQ(s.initial_grains[1].position.x(), 3);
  EXPECT_EQ(s.initial_grains[0].velocity.x(), 2);
  EXPECT_EQ(s.initial_grains[1].spin.z(), 1);
  EXPECT_EQ(s.initial_grains[0].diameter, 1);
  EXPECT_EQ(s.initial_grains[1].diameter, 0.8);

  // Through the side wall at y = W, and through the base.
  expect_case_error(
      [] {
        scene_of(grains_case(
            "[[initial.grains]]\nx=1\ny=1\nz=1\n[[initial.grains]]\nx=3\ny=3.8\nz=1\n"));
      },
      "initial.grains[1].y", {"3.8 is out of range", "y <= 3.55"});
  expect_case_error([] { scene_of(grains_case("[[initial.grains]]\nx=1\ny=1\nz=0.2\n")); },
                    "initial.grains[0].z", {"0.45 <= z"});
  // The small overlap of a resting contact is what a run's end state holds: accepted.
  EXPECT_NO_THROW(scene_of(grains_case("[[initial.grains]]\nx=1\ny=1\nz=0.49999\n")));
  expect_case_error(
      [] { scene_of(grains_case("[[initial.grains]]\nx=1\ny=1\nz=1\ndiameter=0\n")); },
      "initial.grains[0].diameter", {"diameter > 0"});
  expect_case_error([] { scene_of(grains_case("[[initial.grains]]\nx=1\ny=1\nz=1\nvy=nan\n")); },
                    "initial.grains[0].vy", {"not a finite number"});
}

TEST(Scene, OverlappingGrainsAreRefused) {
  // Across the periodic seam: x = 0.2 and x = 9.6 are 0.6 D apart.
  expect_case_error(
      [] {
        scene_of(
            grains_case("[[initial.grains]]\nx=5\ny=2\nz=3\n[[initial.grains]]\nx=0.2\ny=1\nz=1\n"
                        "[[initial.grains]]\nx=9.6\ny=1\nz=1\n"));
      },
      "initial.grains[1]", {"overlaps initial.grains[2] by 0.4"});
  EXPECT_NO_THROW(scene_of(
      grains_case("[[initial.grains]]\nx=0.5\ny=1\nz=1\n[[initial.grains]]\nx=9.5\ny=1\nz=1\n")));
}

TEST(Scene, HoldupAndGivenGrainsMustAgree) {
  // L W = 40: one grain is holdup pi / 240 = 0.01309 D.
  std::string grains;
  for (int i = 0; i < 10; ++i)
    grains += "[[initial.grains]]\nx=" + std::to_string(i) + ".5\ny=1\nz=0.5\n";
  EXPECT_NO_THROW(scene_of(grains_case(grains, "holdup = 0.1309\n")));  // 10 grains
  EXPECT_NO_THROW(scene_of(grains_case(grains, "holdup = 0.1440\n")));  // 11.0
  expect_case_error([&] { scene_of(grains_case(grains, "holdup = 0.1571\n")); }, "scene.holdup",
                    {"means 12 grains", "holds 10"});
}

TEST(Scene, PositionsWithoutGrainsIsRefused) {
  expect_case_error(
      [] { scene_of("[scene]\ninclination_deg = 30\n[initial]\npositions = \"p.txt\"\n"); },
      "initial.positions", {"never opens"});
}

}  // namespace
}  // namespace dem::service
