// Extremes of density: a very dilute hot gas (with and without gravity), a long run of a small
// elastic gas (a million steps), a dense bed at rest, and a jammed, compressed bed released.
// The elastic, frictionless cases (e_n = 1, mu = 0 for grains and walls) conserve energy
// exactly in the continuum; velocity-Verlet keeps it to a bounded error per contact of order
// (omega dt)^2 (docs/validation.md: O(dt^2), 3.5e-3 of a collision's energy at dt = t_c/20 for
// isolated pairs, 2.1e-4 for a 125-grain gas over 1 time unit). Here dt = 1e-4 = t_c/50
// (t_c = pi sqrt(m_eff/k_n) = 4.967e-3 for e_n = 1), 6.25 times smaller in (dt/t_c)^2.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "stress_util.hpp"

namespace dem::stress {
namespace {

// Random non-overlapping positions in [lo, hi] (a box), Gaussian velocities of deviation sigma.
std::vector<GrainInit> random_gas(int n, const Vec3& lo, const Vec3& hi, double sigma,
                                  std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> normal(0, sigma);
  std::vector<GrainInit> out;
  while (static_cast<int>(out.size()) < n) {
    const Vec3 p(lo.x() + u(rng) * (hi.x() - lo.x()), lo.y() + u(rng) * (hi.y() - lo.y()),
                 lo.z() + u(rng) * (hi.z() - lo.z()));
    bool free = true;
    for (const GrainInit& g : out) free &= (g.position - p).norm() > 1.2;
    if (free) out.push_back(test::grain(p, Vec3(normal(rng), normal(rng), normal(rng))));
  }
  return out;
}

// Relative energy error over a run: max_t |E(t) - E(0)| / E(0), E from `energy` at every sample.
struct Drift : Observer {
  std::function<double(const Simulation&)> energy;
  double e0 = 0, max_error = 0, last_error = 0;
  void on_start(const Simulation& sim, const Sample& s) override {
    e0 = energy(sim);
    on_sample(sim, s);
  }
  void on_sample(const Simulation& sim, const Sample&) override {
    last_error = (energy(sim) - e0) / e0;
    max_error = std::max(max_error, std::abs(last_error));
  }
};

// Kinetic + elastic, from the engine's audit (no gravity, nothing dissipates).
double kinetic_plus_elastic(const Simulation& sim) {
  const EnergyAudit e = sim.energy();
  return e.kinetic_translational + e.kinetic_rotational + e.elastic;
}

void make_elastic(dem::v1::Case& c) {
  set_elastic_frictionless(c.mutable_materials()->mutable_grain_grain());
  set_elastic_frictionless(c.mutable_materials()->mutable_grain_wall());
}

// 40 grains in 20^3 D^3 (solid fraction 0.003), speeds sqrt(3) 10 = 17 sqrt(gD) rms, no gravity,
// no walls: the overlaps reach v sqrt(m_eff/k) = 0.03-0.08 D. Energy and momentum conserved.
TEST(Gas, DiluteHotGasWithoutGravityConservesEnergy) {
  Scene s = test::empty_scene(20, 20);
  s.grain_grain = restitution_form(1.0, 0.5, 0.0, 2e5);
  s.initial_grains = random_gas(40, Vec3(0, 0, 0), Vec3(20, 20, 20), 10, 11);
  s.dt = 1e-4;
  s.duration = 3;
  s.sample_interval = 1e-3;
  Simulation sim(s);
  Drift drift;
  drift.energy = kinetic_plus_elastic;
  Vec3 p0 = Vec3::Zero();
  for (const GrainInit& g : s.initial_grains) p0 += g.velocity;
  Observer* obs[] = {&drift};
  const RunOutcome o = sim.run(obs);
  ASSERT_EQ(o.end, RunEnd::kDuration) << o.message;
  Vec3 p = Vec3::Zero();
  const GrainArrays& g = sim.grains();
  for (std::size_t i = 0; i < g.size(); ++i) p += Vec3(g.vx[i], g.vy[i], g.vz[i]);
  report("dilute_max_relative_energy_error", drift.max_error);
  report("dilute_momentum_change", (p - p0).norm());
  report("dilute_neighbor_rebuilds", static_cast<double>(sim.neighbor_rebuilds()));
  // Bound: 1e-4, half the 125-grain gas's 2.1e-4 at dt = t_c/20 (here (dt/t_c)^2 is 6 times
  // smaller, and fewer grains collide): a broken contact law or integrator is off by far more.
  EXPECT_LT(drift.max_error, 1e-4);
  EXPECT_LT((p - p0).norm(), 1e-10);  // no walls: round-off only
}

// The same kind of gas in the channel (validated case: base, side walls, gravity), elastic and
// frictionless walls too: kinetic + elastic + m g z conserved, computed from the state here.
TEST(Gas, DiluteHotGasWithGravityConservesEnergy) {
  const auto grains = random_gas(30, Vec3(0, 1, 1), Vec3(10, 9, 30), 10, 12);
  dem::v1::Case c = channel_case(10, 10, 0, grains);
  make_elastic(c);
  c.mutable_run()->set_dt(1e-4);
  c.mutable_run()->set_duration(10);
  c.mutable_run()->set_sample_interval(1e-3);
  Simulation sim(dem::service::scene_from_case(c));
  Drift drift;
  drift.energy = mechanical_energy;
  Observer* obs[] = {&drift};
  const RunOutcome o = sim.run(obs);
  ASSERT_EQ(o.end, RunEnd::kDuration) << o.message;
  const EnergyAudit e = sim.energy();
  report("dilute_gravity_max_relative_energy_error", drift.max_error);
  report("dilute_gravity_audit_residual_relative", e.residual / drift.e0);
  // Bound 3e-4 (measured 1.1e-4): the walls' contacts are stiffer (m_eff = 1, the same k_n),
  // and every grain meets the base about twice per time unit at up to 30 sqrt(gD).
  EXPECT_LT(drift.max_error, 3e-4);
  // The engine's audit says the same: its residual is the same energy error.
  EXPECT_NEAR(e.residual / drift.e0, -drift.last_error, 1e-9);
}

// A million steps (100 time units at dt = 1e-4) of 30 grains bouncing in the channel under
// gravity, elastic and frictionless: the energy error does not grow secularly (velocity-
// Verlet is symplectic; what remains is a random walk of the per-collision errors, ~1e-6 of
// a collision's energy each at t_c/50, ~2e5 collisions with each other and the walls).
// Bound: 1e-3 of the total energy at any time of the run (measured 3.8e-4; a secular drift of
// a broken integrator, e.g. forces of the previous step, is 1e-2 and more over this run).
TEST(Gas, MillionStepsOfAnElasticGasKeepEnergy) {
  const auto grains = random_gas(30, Vec3(0, 1, 1), Vec3(10, 9, 10), 3, 13);
  dem::v1::Case c = channel_case(10, 10, 0, grains);
  make_elastic(c);
  c.mutable_run()->set_dt(1e-4);
  c.mutable_run()->set_duration(100);
  c.mutable_run()->set_sample_interval(0.01);
  Simulation sim(dem::service::scene_from_case(c));
  ASSERT_EQ(sim.total_steps(), 1'000'000u);
  Drift drift;
  drift.energy = mechanical_energy;
  test::Recorder rec;
  Observer* obs[] = {&drift, &rec};
  const RunOutcome o = sim.run(obs);
  ASSERT_EQ(o.end, RunEnd::kDuration) << o.message;
  ASSERT_EQ(sim.step_count(), 1'000'000u);
  report("million_max_relative_energy_error", drift.max_error);
  report("million_final_relative_energy_error", drift.last_error);
  EXPECT_LT(drift.max_error, 1e-3);
}

// FCC lattice of nx x ny x nz cubic cells, neighbours `spacing` apart, the first rows `inset`
// into the base and the side wall y = 0 and the channel width such that the last row is as far
// into y = W: the side walls hold the lattice (with a gap it would slide into it).
struct Lattice {
  double length = 0, width = 0;
  std::vector<GrainInit> grains;
};
Lattice fcc_lattice(int nx, int ny, int nz, double spacing, double inset) {
  const double a = std::sqrt(2.0) * spacing;
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  Lattice l;
  l.length = nx * a;
  l.width = (ny - 0.5) * a + 1 - 2 * inset;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        for (const auto& b : basis)
          l.grains.push_back(test::grain(Vec3((i + b[0]) * a + 0.25, (j + b[1]) * a + 0.5 - inset,
                                              (k + b[2]) * a + 0.5 - inset)));
  return l;
}

// A dense bed at rest: FCC (solid fraction 0.74, above random close packing 0.64), grains
// touching (spacing 1 D) and touching the base and both side walls, 6 cells (12 layers) deep,
// 384 grains, study materials, under gravity for 2 time units. Nothing may move: every speed
// stays below 1e-2 sqrt(gD) (gravity compresses the column by ~12 m g / k_n = 6e-5 D at the
// base, an oscillation of speed ~ g / omega = 2e-3, damped), the base overlap is that static
// 6e-5 D, and the audit's residual stays below 3e-6 mgD (the work of gravity is 0.06 mgD).
TEST(Dense, PackedBedAtRestStaysAtRest) {
  const Lattice bed = fcc_lattice(4, 4, 6, 1.0, 0.0);
  dem::v1::Case c = channel_case(bed.length, bed.width, 0, bed.grains);
  c.mutable_run()->set_dt(1e-4);
  c.mutable_run()->set_duration(2);
  Simulation sim(dem::service::scene_from_case(c));
  const RunResult r = run_scene(sim);
  ASSERT_EQ(r.outcome.end, RunEnd::kDuration) << r.outcome.message;
  const GrainArrays& g = sim.grains();
  double max_speed = 0, base_overlap = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    max_speed = std::max(max_speed, std::hypot(g.vx[i], g.vy[i], g.vz[i]));
    base_overlap = std::max(base_overlap, g.radius[i] - g.z[i]);
  }
  const EnergyAudit e = sim.energy();
  report("dense_rest_grains", static_cast<double>(g.size()));
  report("dense_rest_max_speed", max_speed);
  report("dense_rest_base_overlap", base_overlap);
  report("dense_rest_contacts_per_grain", 2.0 * sim.contact_count() / g.size());
  report("dense_rest_residual", e.residual);
  report("dense_rest_kinetic", e.kinetic_translational + e.kinetic_rotational);
  report("dense_rest_gravity_work", e.gravity_work);
  EXPECT_LT(max_speed, 1e-2);
  EXPECT_LT(base_overlap, 2e-4);
  EXPECT_LT(std::abs(e.residual), 3e-6);  // measured 6e-7
}

// Jammed and compressed: an FCC lattice squeezed to 0.97 D between neighbours, and 0.03 D into
// the base and the side walls (solid fraction 0.74 / 0.97^3 = 0.81; validation accepts start
// overlaps up to 0.05 D). Elastic and frictionless: the stored energy (0.5 k_n 0.03^2 = 90 mgD
// per contact, ~6 contacts per grain) throws the bed up at up to ~70 sqrt(gD). The engine must stay
// stable (no overlap beyond 0.3 D, nothing non-finite) and keep kinetic + elastic + m g z:
// bound 1e-3 (the energy goes through ~3000 simultaneous stiff contacts at once, whose
// highest lattice frequency is ~4 sqrt(k_n/m), omega dt = 0.18, 3 times the pair's).
TEST(Dense, CompressedJammedBedReleasedConservesEnergy) {
  const double squeeze = 0.03;
  const Lattice l = fcc_lattice(4, 4, 4, 1 - squeeze, squeeze);
  dem::v1::Case c = channel_case(l.length, l.width, 0, l.grains);
  make_elastic(c);
  c.mutable_run()->set_dt(1e-4);
  c.mutable_run()->set_duration(1);
  c.mutable_run()->set_sample_interval(1e-3);
  Simulation sim(dem::service::scene_from_case(c));
  Drift drift;
  drift.energy = mechanical_energy;
  const double elastic0 = sim.energy().elastic;
  Observer* obs[] = {&drift};
  const RunOutcome o = sim.run(obs);
  ASSERT_EQ(o.end, RunEnd::kDuration) << o.message;
  const GrainArrays& g = sim.grains();
  double max_speed = 0;
  for (std::size_t i = 0; i < g.size(); ++i)
    max_speed = std::max(max_speed, std::hypot(g.vx[i], g.vy[i], g.vz[i]));
  report("compressed_grains", static_cast<double>(g.size()));
  report("compressed_initial_elastic_energy", elastic0);
  report("compressed_max_speed_at_end", max_speed);
  report("compressed_max_relative_energy_error", drift.max_error);
  EXPECT_GT(elastic0, 0.5 * 2e5 * squeeze * squeeze * 4 * g.size());  // it was compressed
  EXPECT_LT(drift.max_error, 1e-3);
}

}  // namespace
}  // namespace dem::stress
