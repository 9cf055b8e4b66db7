// The observables of issue 6 against known answers: exact sphere volumes in bins, the volume
// fraction of lattices, the fit of V(t), the steady criterion, block-averaged standard errors
// and the regime rules on constructed fields. Expected values are written from theory here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <vector>

#include "dem/observables/flow_observer.hpp"
#include "dem/observables/profiles.hpp"
#include "dem/observables/regime.hpp"
#include "dem/observables/steady_state.hpp"
#include "dem/observables/volume.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem::observables {
namespace {

using test::report;
constexpr double kPi = std::numbers::pi;

// Volume of a sphere of radius r between heights s0 < s1 measured from its centre (clamped to
// [-r, r]): integral of pi (r^2 - s^2) ds, written independently of the cap formula.
double theory_slab(double r, double s0, double s1) {
  s0 = std::clamp(s0, -r, r);
  s1 = std::clamp(s1, -r, r);
  const auto F = [r](double s) { return kPi * (r * r * s - s * s * s / 3); };
  return s1 > s0 ? F(s1) - F(s0) : 0;
}

// Volume of the sphere inside the prism by a fine midpoint rule over (y, z) of the chord
// length 2 sqrt(r^2 - dy^2 - dz^2): an independent, slow reference.
double brute_prism(double yc, double zc, double r, double y0, double y1, double z0, double z1,
                   int n = 2000) {
  const double ya = std::max(y0, yc - r), yb = std::min(y1, yc + r);
  const double za = std::max(z0, zc - r), zb = std::min(z1, zc + r);
  if (yb <= ya || zb <= za) return 0;
  const double hy = (yb - ya) / n, hz = (zb - za) / n;
  double sum = 0;
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) {
      const double dy = ya + (i + 0.5) * hy - yc, dz = za + (j + 0.5) * hz - zc;
      const double q = r * r - dy * dy - dz * dz;
      if (q > 0) sum += 2 * std::sqrt(q);
    }
  return sum * hy * hz;
}

TEST(Volume, SphereSplitAcrossBinsSumsToItsVolumeAndMatchesTheCapFormula) {
  const double r = 0.5, zc = 1.23, dz = 0.5;
  double total = 0;
  for (int k = 0; k < 6; ++k) {
    const double v = sphere_slab_volume(zc, r, k * dz, (k + 1) * dz);
    EXPECT_NEAR(v, theory_slab(r, k * dz - zc, (k + 1) * dz - zc), 1e-14) << "bin " << k;
    total += v;
  }
  report("slab_sum_minus_volume", total - kPi / 6);
  EXPECT_NEAR(total, kPi / 6, 1e-14);
  // A cap: the part below a plane through a quarter of the sphere's height, pi h^2 (3r - h)/3.
  EXPECT_NEAR(sphere_slab_volume(0, 1, -5, -0.5), kPi * 0.25 * (3 - 0.5) / 3, 1e-14);
}

TEST(Volume, PrismVolumeMatchesAFineIntegrationAndSumsToTheSphere) {
  const double r = 0.5, yc = 3.37, zc = 1.81;
  double total = 0, worst = 0;
  for (int iy = 2; iy <= 4; ++iy)
    for (int iz = 0; iz <= 3; ++iz) {
      const double v = sphere_prism_volume(yc, zc, r, iy, iy + 1, iz * 0.75, (iz + 1) * 0.75);
      total += v;
      const double ref = brute_prism(yc, zc, r, iy, iy + 1, iz * 0.75, (iz + 1) * 0.75);
      if (ref > 1e-3) worst = std::max(worst, std::abs(v - ref) / ref);
    }
  report("prism_sum_relative_error", total / (kPi / 6) - 1);
  report("prism_worst_relative_error_vs_fine_grid", worst);
  EXPECT_NEAR(total, kPi / 6, 1e-6 * kPi / 6);
  EXPECT_LT(worst, 1e-4);  // the reference grid itself is good to ~1e-5
  // A strip holding the whole disc gives the slab exactly.
  EXPECT_NEAR(sphere_prism_volume(5, 2, r, 0, 10, 1.9, 2.2), theory_slab(r, -0.1, 0.2), 1e-14);
}

// N grains on a simple cubic lattice of spacing 1 (D = 1), centres at (i + 1/2) in x, y, z,
// filling L x W x layers, moving rigidly with velocity u.
GrainArrays cubic_lattice(int length, int width, int layers, const Vec3& u) {
  GrainArrays g;
  for (int i = 0; i < length; ++i)
    for (int j = 0; j < width; ++j)
      for (int k = 0; k < layers; ++k) {
        g.x.push_back(i + 0.5), g.y.push_back(j + 0.5), g.z.push_back(k + 0.5);
        g.vx.push_back(u.x()), g.vy.push_back(u.y()), g.vz.push_back(u.z());
        g.radius.push_back(0.5);
        g.mass.push_back(1);
      }
  return g;
}

TEST(Profiles, CubicLatticeHasPhiPiOverSixAndARigidTranslationAFlatVelocity) {
  ObservablesConfig c;  // bin_height 0.5, map_bin 1, centre half-width 2
  const int L = 10, W = 10, layers = 6;
  ProfileAccumulator acc(L, W, c);
  const Vec3 u(2.5, 0.1, -0.05);
  const GrainArrays g = cubic_lattice(L, W, layers, u);
  acc.add(g, 0.0);
  acc.add(g, 0.1);
  const HeightProfiles p = acc.profiles(0, 1);
  ASSERT_EQ(p.samples, 2u);
  ASSERT_EQ(p.z.size(), 2u * layers);
  // Every bin of height 1/2 holds half a sphere per lattice site of area 1: phi = pi/6.
  for (std::size_t k = 0; k < p.z.size(); ++k) {
    EXPECT_NEAR(p.full_width.phi[k], kPi / 6, 1e-12) << "z = " << p.z[k];
    EXPECT_NEAR(p.centre.phi[k], kPi / 6, 1e-12) << "z = " << p.z[k];  // 4 columns in 4 D
    EXPECT_NEAR(p.centre.vx[k], u.x(), 1e-12);
    EXPECT_NEAR(p.full_width.vy[k], u.y(), 1e-12);
    EXPECT_NEAR(p.full_width.vz[k], u.z(), 1e-12);
  }
  report("lattice_phi_bin0", p.full_width.phi[0]);
  const CrossSectionMaps m = acc.maps(0, 1);
  ASSERT_EQ(m.y.size(), static_cast<std::size_t>(W));
  ASSERT_EQ(m.z.size(), static_cast<std::size_t>(layers));
  double worst = 0;
  for (std::size_t cidx = 0; cidx < m.phi.size(); ++cidx) {
    worst = std::max(worst, std::abs(m.phi[cidx] - kPi / 6));
    EXPECT_NEAR(m.vx[cidx], u.x(), 1e-12);
  }
  report("lattice_map_phi_worst_error", worst);
  EXPECT_LT(worst, 1e-12);  // each sphere inside one y strip: exact

  // Shifted by half a spacing in y, every sphere is split between two y bins (quadrature);
  // the inner cells still hold half of two spheres per unit length: phi = pi/6.
  GrainArrays shifted = cubic_lattice(L, W - 1, layers, u);
  for (double& y : shifted.y) y += 0.5;
  ProfileAccumulator acc2(L, W, c);
  acc2.add(shifted, 0.0);
  const CrossSectionMaps m2 = acc2.maps(0, 1);
  double worst2 = 0;
  for (std::size_t iz = 0; iz < m2.z.size(); ++iz)
    for (std::size_t iy = 1; iy + 1 < m2.y.size(); ++iy)
      worst2 = std::max(worst2, std::abs(m2.phi[iz * m2.y.size() + iy] - kPi / 6));
  report("shifted_lattice_map_phi_worst_error", worst2);
  EXPECT_LT(worst2, 1e-4);
  // The edge cells hold one half sphere per unit length: phi = pi/12.
  EXPECT_NEAR(m2.phi[0], kPi / 12, 1e-4);
}

TEST(Profiles, BinsGrowWithTheHighestGrainAndWindowsSelectBlocks) {
  ObservablesConfig c;
  c.block_time = 1;
  ProfileAccumulator acc(10, 10, c);
  GrainArrays g = cubic_lattice(2, 2, 1, Vec3(1, 0, 0));
  acc.add(g, 0.0);  // block 1: grains low, v_x = 1
  g.z[0] = 40.5;    // a grain flies 40 D up
  for (auto& v : g.vx) v = 3;
  acc.add(g, 1.0);  // block 2
  const HeightProfiles all = acc.profiles(0, 1);
  EXPECT_EQ(all.z.size(), 82u);  // up to z = 41
  EXPECT_EQ(all.samples, 2u);
  const HeightProfiles second = acc.profiles(0.5, 1);
  EXPECT_EQ(second.samples, 1u);
  EXPECT_NEAR(second.full_width.vx[0], 3, 1e-12);
  // Volume-weighted: 4 grains at v_x = 1, then 3 at v_x = 3 (the fourth is 40 D up).
  EXPECT_NEAR(all.full_width.vx[0], (4 * 1.0 + 3 * 3.0) / 7, 1e-12);
}

TEST(Fit, SyntheticSaturationGivesVLAndTauBackWithinTheStatedUncertainty) {
  const double v_l = 8, tau = 25, sigma = 0.05;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0, sigma);
  std::vector<double> t, v;
  for (int i = 0; i <= 3000; ++i) {
    t.push_back(0.1 * i);
    v.push_back(v_l * (1 - std::exp(-t.back() / tau)) + noise(rng));
  }
  const SaturationFit f = fit_saturation(t, v);
  ASSERT_TRUE(f.ok);
  report("fit_v_limit", f.v_limit);
  report("fit_v_limit_error", f.v_limit_error);
  report("fit_tau", f.tau);
  report("fit_tau_error", f.tau_error);
  report("fit_rms_residual", f.rms_residual);
  EXPECT_NEAR(f.v_limit, v_l, 3 * f.v_limit_error);
  EXPECT_NEAR(f.tau, tau, 3 * f.tau_error);
  EXPECT_NEAR(f.rms_residual, sigma, 0.05 * sigma);
  EXPECT_LT(f.v_limit_error, 0.01);  // sanity: the errors are not vacuous
  EXPECT_LT(f.tau_error, 0.2);
}

TEST(SteadyState, FiresOnAStationarySeriesAtTheFirstPossibleWindow) {
  SteadyCriterion c;  // window 20, tolerance 1 %, 3 passes
  SteadyStateDetector d(c, 0.0);
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0, 0.02);
  double fired_at = -1;
  for (int i = 0; i <= 5000; ++i) {
    const double t = 0.1 * i;
    if (d.add(t, 5 + noise(rng), 1000 * (1 + noise(rng))) && fired_at < 0) fired_at = t;
  }
  report("stationary_t_steady", fired_at);
  // Windows [0,20) [20,40) [40,60) [60,80): three passes complete at t = 80.
  EXPECT_NEAR(fired_at, 80, 1e-9);
  EXPECT_TRUE(d.steady());
}

TEST(SteadyState, DoesNotFireOnATrend) {
  SteadyCriterion c;
  SteadyStateDetector d(c, 0.0);
  // V grows by 2 % of itself per window at least: never within the 1 % tolerance.
  for (int i = 0; i <= 10000; ++i) {
    const double t = 0.1 * i;
    const double v = 5 * std::exp(0.001 * t);  // 2 % per 20 time units
    EXPECT_FALSE(d.add(t, v, 0.5 * v * v)) << "t = " << t;
  }
  EXPECT_FALSE(d.steady());
}

TEST(SteadyState, ExponentialApproachFiresWhenTheAnalyticWindowMeansSettle) {
  SteadyCriterion c;
  const double v_l = 6, tau = 40, T = c.window;
  SteadyStateDetector d(c, 0.0);
  double fired_at = -1;
  for (int i = 0; i <= 100000 && fired_at < 0; ++i) {
    const double t = 0.01 * i;
    const double v = v_l * (1 - std::exp(-t / tau));
    if (d.add(t, v, 0.5 * 1000 * v * v)) fired_at = t;
  }
  // Theory: window k's mean of V_L(1 - e^{-t/tau}) is V_L (1 - (tau/T) e^{-kT/tau} (1 - e^{-T/tau}));
  // KE ~ V^2 changes about twice as fast relatively. Expected firing: the end of the third
  // consecutive window pair whose relative changes of both means are <= tol.
  const auto mean_v = [&](int k) {
    return v_l * (1 - tau / T * std::exp(-k * T / tau) * (1 - std::exp(-T / tau)));
  };
  const auto mean_ke = [&](int k) {  // of 500 V^2 over window k, analytically
    const double a = std::exp(-k * T / tau), b = std::exp(-T / tau);
    return 500 * v_l * v_l *
           (1 - 2 * tau / T * a * (1 - b) + tau / (2 * T) * a * a * (1 - b * b));
  };
  int passes = 0, k = 1;
  for (; k < 200; ++k) {
    const bool pass = std::abs(mean_v(k) - mean_v(k - 1)) <= c.tolerance * mean_v(k) &&
                      std::abs(mean_ke(k) - mean_ke(k - 1)) <= c.tolerance * mean_ke(k);
    passes = pass ? passes + 1 : 0;
    if (passes == 3) break;
  }
  const double expected = (k + 1) * T;  // the sample that closes window k
  report("exponential_t_steady", fired_at);
  report("exponential_t_steady_theory", expected);
  EXPECT_NEAR(fired_at, expected, 0.02);  // sampled every 0.01: sums of samples vs integrals
}

TEST(BlockAverage, StandardErrorOfAnAr1SeriesMatchesTheAnalyticValue) {
  const double rho = 0.9;
  const std::size_t n = 1u << 17;
  std::mt19937_64 rng(11);
  std::normal_distribution<double> e(0, 1);
  std::vector<double> x(n);
  double a = e(rng) / std::sqrt(1 - rho * rho);  // start in the stationary distribution
  for (double& v : x) {
    v = a;
    a = rho * a + e(rng);
  }
  // var(mean) = sigma_x^2 / n * (1 + rho) / (1 - rho) for n >> 1/(1 - rho).
  const double sigma_x2 = 1 / (1 - rho * rho);
  const double theory = std::sqrt(sigma_x2 / n * (1 + rho) / (1 - rho));
  std::size_t block = 0;
  const double se = block_standard_error(x, &block);
  report("ar1_block_stderr", se);
  report("ar1_theory_stderr", theory);
  report("ar1_block_size", static_cast<double>(block));
  EXPECT_NEAR(se, theory, 0.1 * theory);
  // Independent samples: std / sqrt(n).
  std::vector<double> w(n);
  for (double& v : w) v = e(rng);
  const double se_iid = block_standard_error(w);
  report("iid_block_stderr_times_sqrt_n", se_iid * std::sqrt(double(n)));
  EXPECT_NEAR(se_iid, 1 / std::sqrt(double(n)), 0.1 / std::sqrt(double(n)));
}

// Fields of a channel W = 20, 10 D deep, built to be one regime or another.
struct Fields {
  HeightProfiles p;
  CrossSectionMaps m;
};
Fields constructed(double width, const std::function<double(double)>& phi_of_z, double roll) {
  Fields f;
  f.p.bin_height = 0.5;
  for (int k = 0; k < 40; ++k) {
    const double z = (k + 0.5) * 0.5;
    f.p.z.push_back(z);
    f.p.centre.phi.push_back(phi_of_z(z));
    f.p.centre.vx.push_back(5);
  }
  f.m.bin = 1;
  for (int iy = 0; iy < width; ++iy) f.m.y.push_back(iy + 0.5);
  for (int iz = 0; iz < 20; ++iz) f.m.z.push_back(iz + 0.5);
  for (double z : f.m.z)
    for (double y : f.m.y) {
      f.m.phi.push_back(phi_of_z(z));
      f.m.vx.push_back(5);
      // A pair of counter-rotating rolls of amplitude `roll` (a stream function sin sin).
      const double ky = 2 * kPi / width, kz = kPi / 10;
      f.m.vy.push_back(roll * std::sin(ky * y) * std::cos(kz * z));
      f.m.vz.push_back(-roll * ky / kz * std::cos(ky * y) * std::sin(kz * z));
    }
  return f;
}

TEST(Regime, RulesOnConstructedFields) {
  const RegimeThresholds th;
  const double W = 20;
  const auto dense = [](double z) { return z < 8 ? 0.6 : 0.0; };
  const auto inverted = [](double z) {
    return z < 10 ? 0.05 + 0.5 * std::exp(-(z - 6) * (z - 6) / 4) : 0.0;
  };
  {
    const Fields f = constructed(W, dense, 0);
    const RegimeQuantities q = regime_quantities(f.p, f.m, W, 2, 1.0, th);
    report("unidirectional_bed_height", q.bed_height);
    EXPECT_NEAR(q.bed_height, 8, 1e-9);  // a uniform layer of height 8
    EXPECT_NEAR(q.base_ratio, 1, 1e-12);
    EXPECT_NEAR(q.secondary_strength, 0, 1e-12);
    EXPECT_EQ(classify(q, th), Regime::kUnidirectional);
  }
  {
    const Fields f = constructed(W, dense, 1.0);  // secondary speeds ~ 0.1-0.2 of v_x = 5
    const RegimeQuantities q = regime_quantities(f.p, f.m, W, 2, 1.0, th);
    report("rolls_secondary_strength", q.secondary_strength);
    EXPECT_GT(q.secondary_strength, th.rolls_secondary_strength);
    EXPECT_EQ(classify(q, th), Regime::kRolls);
  }
  {
    const Fields f = constructed(W, inverted, 0);
    const RegimeQuantities q = regime_quantities(f.p, f.m, W, 2, 1.0, th);
    report("supported_base_ratio", q.base_ratio);
    report("supported_peak_height", q.peak_height);
    EXPECT_NEAR(q.z_phi_max, 6, 0.3);  // the pair of bins about z = 6
    EXPECT_LT(q.base_ratio, th.supported_base_ratio);
    EXPECT_EQ(classify(q, th), Regime::kSupported);
  }
  {
    // The same core under a tall dilute cloud (phi 0.02 up to z = 80): the bed height
    // h = 2 <z> is dominated by the cloud, so z_phi_max / h falls far below a quarter,
    // yet the core still floats 6 D above a depleted base: supported.
    const auto clouded = [&inverted](double z) { return z < 10 ? inverted(z) : z < 80 ? 0.02 : 0; };
    Fields f = constructed(W, clouded, 0);
    for (int k = 40; k < 160; ++k) {
      const double z = (k + 0.5) * 0.5;
      f.p.z.push_back(z);
      f.p.centre.phi.push_back(clouded(z));
      f.p.centre.vx.push_back(5);
    }
    const RegimeQuantities q = regime_quantities(f.p, f.m, W, 2, 1.0, th);
    report("clouded_peak_height", q.peak_height);
    report("clouded_bed_height", q.bed_height);
    EXPECT_LT(q.peak_height, 0.25);
    EXPECT_NEAR(q.z_phi_max, 6, 0.3);
    EXPECT_EQ(classify(q, th), Regime::kSupported);
  }
  {
    // A dense bed whose base is not depleted stays unidirectional however high its maximum.
    const auto deep = [](double z) { return z < 20 ? 0.55 + 0.05 * std::exp(-(z - 12) * (z - 12)) : 0.0; };
    const Fields f = constructed(W, deep, 0);
    const RegimeQuantities q = regime_quantities(f.p, f.m, W, 2, 1.0, th);
    EXPECT_GT(q.z_phi_max, th.supported_peak_z);
    EXPECT_GT(q.base_ratio, th.supported_base_ratio);
    EXPECT_EQ(classify(q, th), Regime::kUnidirectional);
  }
}

TEST(Regime, PhiMaxOfALayeredBedIsItsPackingFractionNotTheDensestSlab) {
  // Square layers one diameter apart with their centres a quarter of a 0.5 D bin off the bin
  // edges (z = k + 0.75): the bins alternate between a slab through the middle of a layer
  // and one through the gaps, while any mean over one layer spacing is the lattice's packing
  // fraction pi/6 (one sphere per unit cell of volume 1).
  ObservablesConfig c;  // bin_height 0.5
  const int L = 10, W = 10, layers = 6;
  GrainArrays g = cubic_lattice(L, W, layers, Vec3(0, 0, 0));
  for (double& z : g.z) z += 0.25;
  ProfileAccumulator acc(L, W, c);
  acc.add(g, 0.0);
  const HeightProfiles p = acc.profiles(0, 1);
  const CrossSectionMaps m = acc.maps(0, 1);
  const RegimeThresholds th;
  // Middle slab of a sphere of radius 1/2, |s| <= 1/4, per unit area, over a bin of 1/2.
  const double slab = theory_slab(0.5, -0.25, 0.25) / 0.5;
  const RegimeQuantities one_diameter = regime_quantities(p, m, W, 2, 1.0, th);
  report("layered_phi_max", one_diameter.phi_max);
  report("layered_phi_max_bin", one_diameter.phi_max_bin);
  EXPECT_NEAR(one_diameter.phi_max, kPi / 6, 1e-12);
  EXPECT_NEAR(one_diameter.phi_max_bin, slab, 1e-12);
  EXPECT_GT(one_diameter.phi_max_bin, 0.7);  // the layering peak the mean removes
  // Over one bin the mean is the largest bin.
  const RegimeQuantities one_bin = regime_quantities(p, m, W, 2, 0.5, th);
  EXPECT_NEAR(one_bin.phi_max, slab, 1e-12);
  EXPECT_EQ(one_bin.phi_max, one_bin.phi_max_bin);
  EXPECT_EQ(one_bin.z_phi_max, one_bin.z_phi_max_bin);
  // Over two layer spacings too, away from the top and bottom of the bed.
  EXPECT_NEAR(regime_quantities(p, m, W, 2, 2.0, th).phi_max, kPi / 6, 1e-12);
  // Nothing to average: zero; no bin height (a profile never filled): the largest bin; a
  // length beyond the profile: the mean of all of it.
  EXPECT_EQ(largest_mean({}, {}, 0.5, 1).value, 0.0);
  const std::vector<double> phi = {0.2, 0.6, 0.4}, z = {0.25, 0.75, 1.25};
  EXPECT_EQ(largest_mean(phi, z, 0, 1).value, 0.6);
  EXPECT_NEAR(largest_mean(phi, z, 0.5, 100).value, 0.4, 1e-15);
  EXPECT_NEAR(largest_mean(phi, z, 0.5, 100).z, 0.75, 1e-15);
}

}  // namespace
}  // namespace dem::observables
