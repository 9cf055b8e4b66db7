// Conservation laws and invariances (physics.md, "checks with known answers"): energy of an
// elastic, frictionless gas to O(dt^2); momentum without walls; independence of the periodic
// seam; bitwise reproducibility; contact history across neighbour-list rebuilds; the energy
// audit of a dense flowing case.
#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <random>
#include <stdexcept>
#include <vector>

#include "dem/materials.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

using test::kPi;

// ---- Elastic, frictionless gas, no gravity, no walls --------------------------------------

// 125 grains on a cubic lattice of spacing 1.1 D in the middle of the box, random velocities
// in [-1, 1]^3 sqrt(gD): they collide while the cloud expands in y and z (no walls there, the
// engine lets y and z be unbounded) and across the periodic seam in x (L = 12).
Scene elastic_gas(double dt) {
  Scene s = test::empty_scene(12, 20);
  s.grain_grain = restitution_form(1.0, 1.0, 0.0, 2e5);  // e_n = 1 (no damping), mu = 0
  s.dt = dt;
  std::mt19937_64 rng(7);
  auto u = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53 * 2 - 1; };
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k)
        s.initial_grains.push_back(
            test::grain(Vec3(3.5 + 1.1 * i, 7.8 + 1.1 * j, 7.8 + 1.1 * k), Vec3(u(), u(), u())));
  return s;
}

struct Drift {
  double max_energy_error = 0;  // max |E(t) - E(0)| / E(0), E = kinetic + elastic
  double max_momentum_error = 0;  // max |P(t) - P(0)| / sum m |v(0)|
  std::uint64_t contacts_seen = 0;
};

Drift run_gas(double dt, double duration) {
  Simulation sim(elastic_gas(dt));
  auto mechanical = [&] {
    const EnergyAudit e = sim.energy();
    return e.kinetic_translational + e.kinetic_rotational + e.elastic;
  };
  auto momentum = [&] {
    const GrainArrays& g = sim.grains();
    Vec3 p = Vec3::Zero();
    for (std::size_t i = 0; i < g.size(); ++i) p += g.mass[i] * Vec3(g.vx[i], g.vy[i], g.vz[i]);
    return p;
  };
  double scale = 0;
  for (std::size_t i = 0; i < sim.grains().size(); ++i)
    scale += sim.grains().mass[i] *
             Vec3(sim.grains().vx[i], sim.grains().vy[i], sim.grains().vz[i]).norm();
  const double e0 = mechanical();
  const Vec3 p0 = momentum();
  Drift d;
  const auto steps = static_cast<std::uint64_t>(std::llround(duration / dt));
  for (std::uint64_t k = 0; k < steps; ++k) {
    sim.step(1);
    d.max_energy_error = std::max(d.max_energy_error, std::abs(mechanical() - e0) / e0);
    d.max_momentum_error = std::max(d.max_momentum_error, (momentum() - p0).norm() / scale);
    d.contacts_seen += sim.contact_count();
  }
  return d;
}

// 20 isolated binary collisions of elastic, frictionless grains (no gravity, no walls):
// impact parameters 0 to 0.9 D, relative speeds 0.5 to 2.4 sqrt(gD), each pair 3 D from the
// next. Not chaotic, so the same collisions happen at both time steps. For each pair the
// energy E = kinetic + (1/2) k_n delta^2 (computed here from the positions) is watched through
// its collision; velocity-Verlet keeps it to a bounded error of order (omega dt)^2.
Scene elastic_pairs(double dt) {
  Scene s = test::empty_scene(20, 20);
  s.grain_grain = restitution_form(1.0, 1.0, 0.0, 2e5);
  s.dt = dt;
  for (int k = 0; k < 20; ++k) {
    const double b = 0.9 * k / 19.0, v = 0.5 + 0.1 * k, gap = 0.01 + 0.013 * k;
    s.initial_grains.push_back(test::grain(Vec3(5, 3 * k, 10), Vec3(v / 2, 0, 0)));
    s.initial_grains.push_back(
        test::grain(Vec3(5 + std::sqrt(1 - b * b) + gap, 3 * k + b, 10), Vec3(-v / 2, 0, 0)));
  }
  return s;
}

// Mean over the pairs of max_t |E_pair(t) - E_pair(0)| / E_pair(0).
double pair_energy_error(double dt) {
  Simulation sim(elastic_pairs(dt));
  const GrainArrays& g = sim.grains();
  auto energy = [&](int k) {
    // The pair's grains by their start index (the engine keeps them in its own memory order).
    const std::size_t a = sim.place_of(2 * k), b = sim.place_of(2 * k + 1);
    double e = 0;
    for (std::size_t i : {a, b}) e += 0.5 * g.mass[i] * (g.vx[i] * g.vx[i] + g.vy[i] * g.vy[i] + g.vz[i] * g.vz[i]);
    const double r = Vec3(g.x[a] - g.x[b], g.y[a] - g.y[b], g.z[a] - g.z[b]).norm();
    if (r < 1) e += 0.5 * 2e5 * (1 - r) * (1 - r);
    return e;
  };
  std::vector<double> e0(20), worst(20, 0.0);
  for (int k = 0; k < 20; ++k) e0[k] = energy(k);
  const auto steps = static_cast<std::uint64_t>(std::llround(0.25 / dt));  // all collisions done
  std::size_t contacts = 0;
  for (std::uint64_t s = 0; s < steps; ++s) {
    sim.step(1);
    contacts += sim.contact_count();
    for (int k = 0; k < 20; ++k) worst[k] = std::max(worst[k], std::abs(energy(k) - e0[k]) / e0[k]);
  }
  EXPECT_GT(contacts, 20 * 10u) << "every pair must collide";
  double mean = 0;
  for (double w : worst) mean += w / 20;
  return mean;
}

TEST(Conservation, ElasticEnergyErrorShrinksAsDtSquared) {
  // t_c = pi sqrt(m_eff / k_n) = 4.97e-3 for e_n = 1: dt = t_c / 20 and t_c / 40.
  const double t_c = kPi * std::sqrt(0.5 / 2e5);
  const double coarse = pair_energy_error(t_c / 20), fine = pair_energy_error(t_c / 40);
  test::report("energy_error_dt_tc/20", coarse);
  test::report("energy_error_dt_tc/40", fine);
  test::report("ratio", coarse / fine);
  EXPECT_LT(coarse, 5e-3);
  EXPECT_GE(coarse / fine, 3.0);
  EXPECT_LE(coarse / fine, 5.0);
}

// The many-body gas: chaotic, so dt and dt/2 do not follow the same collisions, but the
// energy error stays bounded (no drift) through hundreds of collisions.
TEST(Conservation, ElasticGasEnergyStaysBounded) {
  const double t_c = kPi * std::sqrt(0.5 / 2e5);
  const Drift d = run_gas(t_c / 20, 1.0);
  test::report("max_energy_error", d.max_energy_error);
  ASSERT_GT(d.contacts_seen, 1000u) << "the gas must collide";
  EXPECT_LT(d.max_energy_error, 1e-3);
}

TEST(Conservation, MomentumWithoutWalls) {
  const Drift d = run_gas(kPi * std::sqrt(0.5 / 2e5) / 20, 1.0);
  test::report("momentum_error", d.max_momentum_error);
  ASSERT_GT(d.contacts_seen, 1000u);
  // Pairwise forces cancel exactly up to the rounding of each addition.
  EXPECT_LT(d.max_momentum_error, 1e-13);
}

// ---- A small dense flowing bed -----------------------------------------------------------

// The FCC bed (288 grains, 6 x 4 x 3 cells, L = 8.49, W = 6.26) at theta = 30 degrees, run for
// 0.5 time units from the lattice so that it is dense (about 1.7 contacts per grain) and flowing.
const std::vector<GrainInit>& flowing_bed_state() {
  static const std::vector<GrainInit> state = [] {
    Simulation sim(test::bed_scene(test::fcc_bed(6, 4, 3, 0.1, 11)));
    sim.step(5000);
    return sim.grain_states();
  }();
  return state;
}

Scene flowing_bed_scene() {
  Scene s = test::bed_scene(test::fcc_bed(6, 4, 3, 0.1, 11));
  s.initial_grains = flowing_bed_state();
  return s;
}

TEST(Conservation, PeriodicSeamIndependence) {
  // Shifting every grain by s in x (mod L) moves the seam through the bed. The physics is
  // the same; the arithmetic is not quite: x + s mod L is rounded, and the relative vectors
  // x_i - x_j - L round((x_i - x_j)/L) then differ in their last bits. The pair order (and so
  // the summation order) is the same, as the neighbour rows are sorted by grain index. Those
  // 1e-16 differences are amplified by the dense bed's chaotic dynamics: over 1000 steps they
  // stay far below 1e-10 of the mean velocity, which is the tolerance. With the grains reordered
  // by cell (the default) the shifted bed's order, and so its summation order, differs too:
  // rounding of the same size, under the same tolerance.
  for (const std::uint64_t sort_interval : {std::uint64_t{0}, std::uint64_t{250}}) {
    SCOPED_TRACE("sort_interval " + std::to_string(sort_interval));
    Scene a = flowing_bed_scene();
    a.sort_interval = sort_interval;
    Scene b = a;
    const double shift = 3.3;
    for (GrainInit& g : b.initial_grains) g.position.x() = std::fmod(g.position.x() + shift, a.length);
    Simulation sa(a), sb(b);
    ASSERT_GT(sa.contact_count(), 300u) << "the bed must be dense";
    sa.step(1000);
    sb.step(1000);
    const Vec3 va = sa.sample().mean_velocity, vb = sb.sample().mean_velocity;
    test::report("mean_vx", va.x());
    test::report("relative_difference", (va - vb).norm() / va.norm());
    EXPECT_GT(va.x(), 0.05) << "the bed must flow";
    EXPECT_LT((va - vb).norm() / va.norm(), 1e-10);
    // Positions agree too, grain by grain (start index), once the shift is undone.
    const std::vector<GrainInit> ga = sa.grain_states(), gb = sb.grain_states();
    double worst = 0;
    for (std::size_t i = 0; i < ga.size(); ++i) {
      double dx = gb[i].position.x() - shift - ga[i].position.x();
      dx -= a.length * std::round(dx / a.length);
      worst = std::max({worst, std::abs(dx), std::abs(gb[i].position.z() - ga[i].position.z())});
    }
    test::report("max_position_difference", worst);
    EXPECT_LT(worst, 1e-10);
  }
}

TEST(Reproducibility, SameCaseTwiceIsBitwiseIdentical) {
  for (unsigned threads : {1u, 2u}) {
    Scene s = flowing_bed_scene();
    s.threads = threads;
    s.duration = 0.1;
    s.sample_interval = 0.02;
    Simulation first(s), second(s);
    test::Recorder r1, r2;
    Observer* o1[] = {&r1};
    Observer* o2[] = {&r2};
    EXPECT_EQ(first.run(o1).end, RunEnd::kDuration);
    EXPECT_EQ(second.run(o2).end, RunEnd::kDuration);
    EXPECT_TRUE(test::bitwise_equal(first.grain_states(), second.grain_states())) << threads << " threads";
    ASSERT_EQ(r1.samples.size(), r2.samples.size());
    for (std::size_t k = 0; k < r1.samples.size(); ++k) {
      EXPECT_EQ(r1.samples[k].mean_velocity, r2.samples[k].mean_velocity);
      EXPECT_EQ(r1.samples[k].energy.residual, r2.samples[k].energy.residual);
    }
  }
}

// The flowing bed sliding over the base at 20 D per time unit on top of its flow, under 50 g,
// on `threads` threads (the two tests below).
Scene sliding_bed_scene(unsigned threads) {
  Scene s = flowing_bed_scene();
  s.threads = threads;
  for (GrainInit& g : s.initial_grains) g.velocity.x() += 20;
  s.gravity *= 50;
  return s;
}

// Two threads kick each one as soon as its own grains' forces are done in the steps where no
// overlap can pass the limit (Scene::max_overlap_fraction; the bound is the last evaluation's
// deepest overlap plus its largest growth in one drift), and behind barriers, once every
// thread's deepest overlap is known, in the others. The two forms must give the same bits. With
// the limit set to the run's own deepest overlap, the steps near it take the barriers (their
// bound reaches the limit) and the run still never stops; with the default limit (0.3) every
// step kicks at once. The bed slides over the base at 20 D per time unit on top of its flow
// (the bound, dt u_max / R_min, is then 0.004 of the reach a step, above the run's deepest
// overlap: the second run takes the barriers at every step), under 50 g, so that the grains
// of one thread that the other's rows touch also press on the base: their spills and walls
// are added in the same order in both forms (summed the other way round in the barriers' form,
// checked, the runs differ). Each step a call of its own, so that every evaluation's deepest
// overlap is seen.
TEST(Reproducibility, TwoThreadsKickTheSameWithOrWithoutBarriers) {
  constexpr int kSteps = 1500;
  Scene s = sliding_bed_scene(2);
  // Which form ran: only the barriers' form waits between the walls and the kicks (the start
  // state's evaluation, in the constructor, always takes it).
  auto waited = [](const Simulation& sim) {
    double sum = 0;
    for (const auto& p : sim.thread_phase_times()) sum += p.wait_walls;
    return sum;
  };
  Simulation at_once(s);
  const double at_once_start = waited(at_once);
  double deepest = at_once.deepest_overlap();
  for (int k = 0; k < kSteps; ++k) at_once.step(1), deepest = std::max(deepest, at_once.deepest_overlap());
  ASSERT_GT(deepest, 0.0);
  ASSERT_LT(deepest, s.max_overlap_fraction);
  // All the steps in one call: the threads then run the steps between list builds in one
  // parallel region, thread 0 ending each step and beginning the next there (Simulation::step).
  Simulation in_one_call(s);
  in_one_call.step(kSteps);
  EXPECT_GT(in_one_call.neighbor_rebuilds(), 2u);
  EXPECT_TRUE(test::bitwise_equal(at_once.grain_states(), in_one_call.grain_states()));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(at_once.energy().residual),
            std::bit_cast<std::uint64_t>(in_one_call.energy().residual));
  s.max_overlap_fraction = deepest;
  Simulation behind_barriers(s);
  const double behind_barriers_start = waited(behind_barriers);
  for (int k = 0; k < kSteps; ++k) behind_barriers.step(1);
  EXPECT_TRUE(test::bitwise_equal(at_once.grain_states(), behind_barriers.grain_states()));
  const EnergyAudit a = at_once.energy(), b = behind_barriers.energy();
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.residual), std::bit_cast<std::uint64_t>(b.residual));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(a.dissipated_sliding), std::bit_cast<std::uint64_t>(b.dissipated_sliding));
  EXPECT_EQ(waited(at_once), at_once_start);
  EXPECT_GT(waited(behind_barriers), behind_barriers_start);
}

// Three threads (more than these machines have cores) over the sliding bed of the test above,
// reordered (and so its list rebuilt) every 150 steps: the steps run in one call, between list
// builds in one parallel region where thread 0 waits for the two others to kick, must give the
// bits of one step a call.
TEST(Reproducibility, ThreeThreadsStepTheSameInOneCallAsOneStepACall) {
  constexpr int kSteps = 600;
  Scene s = sliding_bed_scene(3);
  s.sort_interval = 150;
  Simulation one_by_one(s), in_one_call(s);
  for (int k = 0; k < kSteps; ++k) one_by_one.step(1);
  in_one_call.step(kSteps);
  EXPECT_GT(in_one_call.neighbor_rebuilds(), 1u);
  EXPECT_TRUE(test::bitwise_equal(one_by_one.grain_states(), in_one_call.grain_states()));
  EXPECT_EQ(std::bit_cast<std::uint64_t>(one_by_one.energy().residual),
            std::bit_cast<std::uint64_t>(in_one_call.energy().residual));
}

// The threads' split of the force rows may follow their measured speeds (Scene::thread_shares
// empty) or be fixed; either way each grain's sums are made alike (the rows' parts keep their
// spills apart), so the split leaves every bit as it is. A bed of 1,536 grains (24 of the kicks'
// blocks: the parts lie 6 % of the pairs apart around the even cut) sliding over the base at
// 20 D per time unit under 50 g, its grains reordered every 250 steps, on two and three
// threads: shares from one thread twenty times as fast as the others to the reverse. The
// shares the runs took are checked apart, so the test cannot pass by splitting alike; and no
// thread is left without rows, however slow (it could not be measured again).
TEST(Reproducibility, TheThreadsSplitLeavesTheBitsAsTheyAre) {
  constexpr int kSteps = 1200;
  Scene base = test::bed_scene(test::fcc_bed(6, 16, 4, 0.1, 5));
  base.gravity *= 50;
  base.sort_interval = 250;
  for (GrainInit& g : base.initial_grains) g.velocity.x() += 20;
  for (unsigned threads : {2u, 3u}) {
    SCOPED_TRACE(std::to_string(threads) + " threads");
    Scene s = base;
    s.threads = threads;
    std::vector<std::vector<double>> fixed = {std::vector<double>(threads, 1.0)};
    fixed.push_back(fixed[0]), fixed.back().front() = 20;  // the first thread faster
    fixed.push_back(fixed[0]), fixed.back().back() = 20;   // the last
    std::vector<std::vector<double>> shares_taken;
    Simulation measured(s);
    measured.step(kSteps);
    EXPECT_GT(measured.neighbor_rebuilds(), 4u);
    for (const std::vector<double>& shares : fixed) {
      s.thread_shares = shares;
      Simulation sim(s);
      sim.step(kSteps / 2);
      shares_taken.push_back(sim.thread_pair_shares());
      sim.step(kSteps - kSteps / 2);
      EXPECT_TRUE(test::bitwise_equal(measured.grain_states(), sim.grain_states()));
      EXPECT_EQ(std::bit_cast<std::uint64_t>(measured.energy().residual),
                std::bit_cast<std::uint64_t>(sim.energy().residual));
      EXPECT_EQ(std::bit_cast<std::uint64_t>(measured.energy().dissipated_sliding),
                std::bit_cast<std::uint64_t>(sim.energy().dissipated_sliding));
    }
    // Even: about 1 / threads each; a thread twenty times as fast holds more, to the parts'
    // limit (12 % of the pairs more for two threads), and the others at least half of even.
    const double even = 1.0 / threads;
    for (const std::vector<double>& taken : shares_taken)
      for (double share : taken) EXPECT_GT(share, 0.5 * even);
    EXPECT_NEAR(shares_taken[0].front(), even, 0.04);
    EXPECT_GT(shares_taken[1].front(), even + 0.04);
    EXPECT_LT(shares_taken[2].front(), even - 0.04);
    EXPECT_GT(shares_taken[2].back(), even + 0.04);
  }
}

TEST(Reproducibility, ThreadSharesAreOnePerThreadAndPositive) {
  Scene s = flowing_bed_scene();
  s.threads = 2;
  for (const std::vector<double>& shares : {std::vector<double>{1.0}, std::vector<double>{1.0, 0.0},
                                            std::vector<double>{1.0, std::nan("")}}) {
    s.thread_shares = shares;
    try {
      Simulation sim(s);
      ADD_FAILURE() << "accepted " << shares.size() << " shares";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("thread_shares"), std::string::npos) << e.what();
    }
  }
}

TEST(Reproducibility, RandomStartIsReproducibleFromTheSeed) {
  Scene s;
  s.length = 8;
  s.width = 6;
  s.grain_count = 100;
  s.seed = 42;
  const auto a = Simulation(s).grain_states();
  const auto b = Simulation(s).grain_states();
  EXPECT_TRUE(test::bitwise_equal(a, b));
  s.seed = 43;
  EXPECT_FALSE(test::bitwise_equal(a, Simulation(s).grain_states()));
}

// ---- Tangential history across neighbour-list rebuilds ------------------------------------

// The neighbour list only decides which pairs are examined; pairs out of contact contribute
// nothing, and the force loop visits the contacting pairs in the same order whatever the skin.
// So a tiny skin (a rebuild every few dozen steps) must give bitwise the same run as a large
// one, provided the springs of the lasting contacts are carried across each rebuild.
TEST(ContactHistory, SurvivesNeighbourListRebuilds) {
  Scene small = flowing_bed_scene(), large = flowing_bed_scene();
  small.neighbor_skin = 0.002;
  large.neighbor_skin = 0.4;
  small.neighbor_skin_min = large.neighbor_skin_min = 0;  // both fixed
  Simulation a(small), b(large);
  a.step(4000);
  b.step(4000);
  test::report("rebuilds_small_skin", static_cast<double>(a.neighbor_rebuilds()));
  test::report("rebuilds_large_skin", static_cast<double>(b.neighbor_rebuilds()));
  EXPECT_GT(a.neighbor_rebuilds(), 30u);
  EXPECT_LT(b.neighbor_rebuilds(), a.neighbor_rebuilds());
  EXPECT_TRUE(test::bitwise_equal(a.grain_states(), b.grain_states()));
  EXPECT_EQ(a.energy().dissipated_sliding, b.energy().dissipated_sliding);
}

// On two threads the springs are carried across a rebuild by both, each over a run of rows
// (from 4,096 grains on): every lasting contact must keep its spring as on one thread. The two
// runs add their forces in different orders, so they agree to rounding only, amplified by the
// bed's chaos; a row carried wrongly drops or misplaces springs, which moves the grains by far
// more within a few steps (the springs hold forces of order mg).
TEST(ContactHistory, CarriedAcrossRebuildsOnTwoThreadsAsOnOne) {
  Scene one = test::bed_scene(test::fcc_bed(12, 12, 9, 0.1, 13));  // 5,184 grains
  one.neighbor_skin = 0.002;                                     // a rebuild every few dozen steps
  Scene two = one;
  two.threads = 2;
  Simulation a(one), b(two);
  a.step(1000);
  b.step(1000);
  test::report("rebuilds_two_threads", static_cast<double>(b.neighbor_rebuilds()));
  test::report("contacts", static_cast<double>(b.contact_count()));
  EXPECT_GE(b.neighbor_rebuilds(), 15u);
  ASSERT_GT(b.contact_count(), 2500u) << "springs to carry";
  const std::vector<GrainInit> ga = a.grain_states(), gb = b.grain_states();
  double worst = 0;
  for (std::size_t i = 0; i < ga.size(); ++i)
    worst = std::max({worst, (ga[i].velocity - gb[i].velocity).norm(), (ga[i].spin - gb[i].spin).norm()});
  test::report("max_velocity_or_spin_difference", worst);
  EXPECT_LT(worst, 1e-9);  // 7e-12 measured; one row of a thread's run left out: 0.017
}

// The adaptive skin (Scene::neighbor_skin_min) changes only which open pairs are listed: with
// one thread the run is the fixed skin's bit for bit, while a bed that moves little lists its
// pairs with a smaller skin (fewer pairs to test).
TEST(AdaptiveSkin, OneThreadIsBitwiseTheFixedSkinsRun) {
  Scene fixed = flowing_bed_scene(), adaptive = flowing_bed_scene();
  fixed.neighbor_skin_min = 0;
  adaptive.neighbor_skin_min = 0.02;
  fixed.sort_interval = adaptive.sort_interval = 500;
  Simulation a(fixed), b(adaptive);
  double smallest = adaptive.neighbor_skin, largest = 0, fewest_pairs = 1;
  for (int chunk = 0; chunk < 40; ++chunk) {
    a.step(100);
    b.step(100);
    smallest = std::min(smallest, b.neighbor_skin());
    largest = std::max(largest, b.neighbor_skin());
    EXPECT_EQ(a.neighbor_skin(), fixed.neighbor_skin);
    fewest_pairs = std::min(fewest_pairs, static_cast<double>(b.checkpoint().neighbor_pairs) /
                                              static_cast<double>(a.checkpoint().neighbor_pairs));
  }
  test::report("adaptive_over_fixed_pairs_fewest", fewest_pairs);
  EXPECT_LT(fewest_pairs, 0.98) << "the lists never differed: the comparison would be trivial";
  test::report("adaptive_skin_smallest", smallest);
  test::report("adaptive_skin_largest", largest);
  test::report("rebuilds_fixed", static_cast<double>(a.neighbor_rebuilds()));
  test::report("rebuilds_adaptive", static_cast<double>(b.neighbor_rebuilds()));
  EXPECT_GE(smallest, adaptive.neighbor_skin_min);
  EXPECT_LE(largest, adaptive.neighbor_skin);
  EXPECT_LT(smallest, 0.5 * adaptive.neighbor_skin) << "the skin never adapted";
  EXPECT_GT(a.contact_count(), 50u);
  EXPECT_TRUE(test::bitwise_equal(a.grain_states(), b.grain_states()));
  EXPECT_EQ(a.energy().dissipated_sliding, b.energy().dissipated_sliding);
}

// Grains that move fast relative to each other keep the largest skin: each list of the elastic
// gas at twice its speeds (up to 2 sqrt(3) sqrt(gD), 3.5e-4 D per step at dt = 1e-4) is used
// up, half its skin moved, in fewer than the 0.5 x 1000 steps a list is to last without
// reordering (about 290 steps for the 0.2 D skin).
TEST(AdaptiveSkin, FastGrainsKeepTheLargestSkin) {
  Scene s = elastic_gas(1e-4);
  for (GrainInit& g : s.initial_grains) g.velocity *= 2;
  s.neighbor_skin_min = 0.02;
  s.sort_interval = 0;
  Simulation sim(s);
  for (int chunk = 0; chunk < 20; ++chunk) {
    sim.step(250);
    ASSERT_EQ(sim.neighbor_skin(), s.neighbor_skin) << "after " << (chunk + 1) * 250 << " steps";
  }
  EXPECT_GT(sim.neighbor_rebuilds(), 3u);
}

// The rule the skin adapts by (docs/model.md): each list gets the skin its grains, moving as
// fast as they did over the last list's life, use half of in half the steps to the next
// reordering, i.e. skin = (displacement per step) x (steps to the next reordering). One grain
// drifting up at u (no gravity, no contacts) moves u dt a step: the list built at the
// reordering of step 1000 gets u dt x 1000, and the one built when the grain has moved half of
// that (500 steps on) u dt x 500.
TEST(AdaptiveSkin, ListsLastHalfTheStepsToTheNextReordering) {
  Scene s = test::empty_scene(20, 20);
  s.dt = 1e-4;
  s.sort_interval = 1000;
  s.neighbor_skin = 0.2;
  s.neighbor_skin_min = 0.01;
  const double u = 0.5;  // sqrt(gD): 5e-5 D a step
  for (int k = 0; k < 4; ++k)
    s.initial_grains.push_back(test::grain(Vec3(2 + 5 * k, 10, 10), k == 0 ? Vec3(0, 0, u) : Vec3::Zero()));
  Simulation sim(s);
  const double per_step = u * s.dt;
  EXPECT_EQ(sim.neighbor_skin(), s.neighbor_skin);  // the first list: no motion seen yet
  sim.step(1001);  // the reordering at step 1000 rebuilt the list
  EXPECT_NEAR(sim.neighbor_skin(), per_step * 1000, 1e-9) << "rebuilds " << sim.neighbor_rebuilds();
  const std::uint64_t after_sort = sim.neighbor_rebuilds();
  sim.step(600);  // half of 0.05 moved by step 1500: a rebuild, 500 steps before the next sort
  EXPECT_EQ(sim.neighbor_rebuilds(), after_sort + 1);
  EXPECT_NEAR(sim.neighbor_skin(), per_step * 500, 0.01 * per_step * 500);
  EXPECT_GE(sim.neighbor_skin(), s.neighbor_skin_min);
}

TEST(NeighbourList, BlockTranslationAlongThePeriodNeedsNoRebuild) {
  // Grains moving together along x keep every separation and every distance to the walls
  // (normals y and z): the list built at the start stays exact however far they go. A test on
  // each grain's own displacement would rebuild every skin/2 = 0.1 D, 60 times over these 6 D.
  test::Bed bed = test::fcc_bed(10, 4, 3, 0.0, 3);
  Scene s = test::empty_scene(bed.length, bed.width);
  s.base = true;
  s.side_walls = true;
  s.dt = 1e-4;
  for (GrainInit& g : bed.grains) g.velocity = Vec3(3, 0, 0);  // D / sqrt(D/g)
  s.initial_grains = bed.grains;
  ASSERT_GT(bed.length / 2, 6.5) << "the translation must stay within half a period";
  s.sort_interval = 0;  // reordering would rebuild on its own cadence: the rebuild test alone
  Simulation sim(s);
  sim.step(20000);  // 2 time units, 6 D
  test::report("neighbour_list_builds", static_cast<double>(sim.neighbor_rebuilds()));
  EXPECT_EQ(sim.neighbor_rebuilds(), 1u);
  EXPECT_NEAR(sim.sample().mean_velocity.x(), 3.0, 1e-12);
}

TEST(NeighbourList, EachGrainsOwnDisplacementHoldsTheList) {
  // A block of grains 3 D apart moving along x at 3 sqrt(gD), one grain 0.7 faster, one 0.7
  // slower and one drifting across (y) at 0.7: none touches another over these steps, and every
  // grain stays within 0.7 t of where the block's translation took it. So the list holds while
  // 0.7 k dt <= skin / 2 = 0.1, k the steps since the build: a build every ceil(0.1 / 0.7e-4) =
  // 1429 steps. A bound that takes the x spread's half (0.7 t, the fast and slow grains) and the
  // largest y-z displacement (0.7 t, the drifting one) from different grains, sqrt(2) 0.7 t,
  // would build every ceil(0.1 / (sqrt(2) 0.7e-4)) = 1011 steps.
  Scene s = test::empty_scene(30, 20);
  s.dt = 1e-4;
  s.neighbor_skin = 0.2;
  s.neighbor_skin_min = 0;  // a fixed skin
  s.sort_interval = 0;      // the rebuild test alone
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 4; ++j)
      for (int k = 0; k < 2; ++k)
        s.initial_grains.push_back(test::grain(Vec3(2 + 3 * i, 2 + 3 * j, 2 + 3 * k), Vec3(3, 0, 0)));
  s.initial_grains[0].velocity = Vec3(3.7, 0, 0);
  s.initial_grains[1].velocity = Vec3(2.3, 0, 0);
  s.initial_grains[2].velocity = Vec3(3, 0.7, 0);
  for (const unsigned threads : {1u, 2u}) {
    s.threads = threads;
    Simulation sim(s);
    std::vector<std::uint64_t> built_at;
    for (int k = 0; k < 6000; ++k) {
      const std::uint64_t before = sim.neighbor_rebuilds();
      sim.step(1);
      if (sim.neighbor_rebuilds() != before) built_at.push_back(sim.step_count());
    }
    ASSERT_GE(built_at.size(), 4u) << threads << " thread(s)";
    for (std::size_t b = 2; b < built_at.size(); ++b)
      EXPECT_EQ(built_at[b] - built_at[b - 1], 1429u) << threads << " thread(s), build " << b;
    EXPECT_EQ(sim.contact_count(), 0u);
  }
}

TEST(NeighbourList, AFastGasMissesNoContactBetweenBuilds) {
  // The elastic gas moving through the periodic seam at 30 sqrt(gD), its random velocities
  // four times theirs (speeds up to 6.9 sqrt(gD) about the flow): a list built every few dozen
  // steps. At every step the contacts the engine counted are those of all pairs closer than a
  // diameter (brute force over all pairs, nearest image in x), on one thread and two.
  for (const unsigned threads : {1u, 2u}) {
    Scene s = elastic_gas(kPi * std::sqrt(0.5 / 2e5) / 20);
    for (GrainInit& g : s.initial_grains) g.velocity = 4 * g.velocity + Vec3(30, 0, 0);
    s.threads = threads;
    s.neighbor_skin_min = 0;  // a fixed skin: builds every few dozen steps
    Simulation sim(s);
    const GrainArrays& g = sim.grains();
    std::uint64_t contacts = 0;
    for (int k = 0; k < 3000; ++k) {
      sim.step(1);
      std::size_t touching = 0;
      for (std::size_t i = 0; i < g.size(); ++i)
        for (std::size_t j = i + 1; j < g.size(); ++j) {
          double dx = g.x[i] - g.x[j];
          dx -= s.length * std::round(dx / s.length);
          const double dy = g.y[i] - g.y[j], dz = g.z[i] - g.z[j];
          touching += dx * dx + dy * dy + dz * dz < 1.0;
        }
      ASSERT_EQ(sim.contact_count(), touching) << threads << " thread(s), step " << sim.step_count();
      contacts += touching;
    }
    test::report("fast_gas_list_builds", static_cast<double>(sim.neighbor_rebuilds()));
    EXPECT_GT(contacts, 500u) << threads << " thread(s)";
    EXPECT_GT(sim.neighbor_rebuilds(), 30u) << threads << " thread(s)";
  }
}

// ---- Energy audit of a dense flowing case -------------------------------------------------

struct Audit {
  double final_relative = 0;         // |residual| / gravity_work at the end
  double worst_budget_relative = 0;  // max over samples of |residual| / (gravity_work + E(0))
  EnergyAudit last;
};

Audit audit(double dt, double duration) {
  Scene s = test::bed_scene(test::fcc_bed(6, 4, 3, 0.3, 11));
  s.dt = dt;
  s.duration = duration;
  s.sample_interval = 0.05;
  Simulation sim(s);
  const EnergyAudit start = sim.energy();
  const double e0 = start.kinetic_translational + start.kinetic_rotational + start.elastic;
  test::Recorder rec;
  Observer* obs[] = {&rec};
  EXPECT_EQ(sim.run(obs).end, RunEnd::kDuration);
  Audit a;
  for (const Sample& x : rec.samples)
    a.worst_budget_relative = std::max(a.worst_budget_relative,
                                       std::abs(x.energy.residual) / (x.energy.gravity_work + e0));
  a.last = rec.samples.back().energy;
  a.final_relative = std::abs(a.last.residual) / a.last.gravity_work;
  return a;
}

// The agitated FCC bed (288 grains, random velocities up to 0.3 sqrt(gD)) collapsing and
// flowing at theta = 30 degrees for 2 time units: hundreds of collisions, sliding and rolling
// contacts, with the bed and the walls. The dissipation is measured as the work the
// dissipative forces do in the kicks, so the residual is velocity-Verlet's error on the
// normal springs: O(dt^2). Bound (docs/validation.md): |residual| < 2e-4 of the gravity work
// at dt = 1e-4 (measured 4.1e-5), and it shrinks by 3 to 5 when dt halves.
TEST(EnergyAudit, ResidualOfDenseFlowIsSmallAndShrinksAsDtSquared) {
  const Audit coarse = audit(1e-4, 2.0), fine = audit(5e-5, 2.0);
  const EnergyAudit& e = coarse.last;
  test::report("gravity_work", e.gravity_work);
  test::report("kinetic", e.kinetic_translational + e.kinetic_rotational);
  test::report("elastic", e.elastic);
  test::report("dissipated_normal_damping", e.dissipated_normal_damping);
  test::report("dissipated_tangential_damping", e.dissipated_tangential_damping);
  test::report("dissipated_sliding", e.dissipated_sliding);
  test::report("residual_dt1e-4", e.residual);
  test::report("residual_dt5e-5", fine.last.residual);
  test::report("residual_over_gravity_work_dt1e-4", coarse.final_relative);
  test::report("residual_over_gravity_work_dt5e-5", fine.final_relative);
  test::report("ratio", coarse.final_relative / fine.final_relative);
  EXPECT_GT(e.dissipated_sliding, 0);
  EXPECT_GT(e.dissipated_normal_damping, 0);
  EXPECT_GT(e.dissipated_tangential_damping, 0);
  EXPECT_LT(coarse.final_relative, 2e-4);
  EXPECT_GE(std::abs(e.residual / fine.last.residual), 3.0);
  EXPECT_LE(std::abs(e.residual / fine.last.residual), 5.0);
  // Through the whole run, including the collapse when the gravity work is still small: the
  // residual stays below 1e-3 of the energy that went through the system (gravity work plus
  // the initial kinetic energy, 12.7 mgD).
  EXPECT_LT(coarse.worst_budget_relative, 1e-3);
  test::report("worst_residual_over_budget_dt1e-4", coarse.worst_budget_relative);
}

}  // namespace
}  // namespace dem
