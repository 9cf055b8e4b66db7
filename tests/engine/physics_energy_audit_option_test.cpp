// Scene::energy_audit = false (run.energy_audit) drops the per-grain sums the audit measures
// the losses with; it must drop nothing else. The expected trajectory is the audited run's
// (which the physics tests hold to theory): the force and torque of every grain are summed
// from the same contacts in the same order either way, so the two runs agree bit for bit, for
// every kernel the scene chooses (frictional or not, equal grains or not) and thread count.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <string>
#include <vector>

#include "dem/materials.hpp"
#include "dem/observer.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

struct Variant {
  const char* name;
  bool equal_grains;
  bool friction;
  unsigned threads;
};

// The FCC bed of the integration tests (288 grains) at theta = 30 degrees: it collapses and
// flows, with grain/grain and grain/wall contacts, springs, rebuilds and reorderings.
Scene bed(const Variant& v, bool audit) {
  test::Bed b = test::fcc_bed(6, 4, 3, 0.1, 11);
  if (!v.equal_grains)
    for (std::size_t i = 0; i < b.grains.size(); ++i) b.grains[i].diameter = 0.97 + 0.015 * (i % 3);
  Scene s = test::bed_scene(b);
  if (!v.friction) {
    s.grain_grain = restitution_form(0.9, 0.5, 0.0, 2e5);
    s.grain_wall = restitution_form(0.8, 0.5, 0.0, 2e5);
  }
  s.threads = v.threads;
  s.sort_interval = 700;
  s.energy_audit = audit;
  return s;
}

bool same_bits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

class EnergyAuditOption : public ::testing::TestWithParam<Variant> {};

TEST_P(EnergyAuditOption, OffKeepsTheTrajectoryBitForBit) {
  const Variant v = GetParam();
  constexpr std::uint64_t kSteps = 3000;
  Simulation audited(bed(v, true)), plain(bed(v, false));
  // Two calls: the last step of a call kicks once, the next call's first pass drifts.
  audited.step(1200), plain.step(1200);
  audited.step(kSteps - 1200), plain.step(kSteps - 1200);
  EXPECT_GT(audited.contact_count(), 15u);
  EXPECT_GT(audited.neighbor_rebuilds(), 2u);
  EXPECT_EQ(audited.contact_count(), plain.contact_count());
  const std::vector<GrainInit> a = audited.grain_states(), b = plain.grain_states();
  ASSERT_EQ(a.size(), b.size());
  std::size_t differing = 0;
  double fastest = 0, spin = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int c = 0; c < 3; ++c)
      differing += !same_bits(a[i].position[c], b[i].position[c]) +
                   !same_bits(a[i].velocity[c], b[i].velocity[c]) +
                   !same_bits(a[i].spin[c], b[i].spin[c]);
    fastest = std::max(fastest, a[i].velocity.norm());
    spin = std::max(spin, a[i].spin.norm());
  }
  EXPECT_EQ(differing, 0u) << "values of the trajectory that differ";
  EXPECT_GT(fastest, 0.15);  // the bed moved
  if (v.friction) EXPECT_GT(spin, 0.1);  // the torques acted
  else EXPECT_EQ(spin, 0.0);

  // What the samples still measure is the same; the losses and the residual are not measured.
  const EnergyAudit ea = audited.energy(), eb = plain.energy();
  EXPECT_TRUE(same_bits(ea.gravity_work, eb.gravity_work));
  EXPECT_TRUE(same_bits(ea.kinetic_translational, eb.kinetic_translational));
  EXPECT_TRUE(same_bits(ea.kinetic_rotational, eb.kinetic_rotational));
  EXPECT_TRUE(same_bits(ea.elastic, eb.elastic));
  EXPECT_GT(ea.dissipated_normal_damping, 0.0);
  EXPECT_TRUE(std::isfinite(ea.residual));
  EXPECT_TRUE(std::isnan(eb.dissipated_normal_damping));
  EXPECT_TRUE(std::isnan(eb.dissipated_tangential_damping));
  EXPECT_TRUE(std::isnan(eb.dissipated_sliding));
  EXPECT_TRUE(std::isnan(eb.residual));
  // Half the loads per grain: less memory.
  EXPECT_LT(plain.state_bytes(), audited.state_bytes());
}

INSTANTIATE_TEST_SUITE_P(
    Kernels, EnergyAuditOption,
    ::testing::Values(Variant{"unequal_frictional", false, true, 1},
                      Variant{"equal_frictional", true, true, 1},
                      Variant{"unequal_frictionless", false, false, 1},
                      Variant{"unequal_frictional_two_threads", false, true, 2},
                      Variant{"equal_frictionless_two_threads", true, false, 2}),
    [](const ::testing::TestParamInfo<Variant>& info) { return std::string(info.param.name); });

// Without the audit a run is not stopped by the energy balance, whatever it reads (NaN), and
// its samples carry the measured energies.
TEST(EnergyAuditOptionRun, RunsToTheEndWithUnmeasuredLossesInItsSamples) {
  Scene s = bed({"equal_frictional", true, true, 1}, false);
  s.duration = 0.3;
  Simulation sim(s);
  struct Samples : Observer {
    std::vector<Sample> seen;
    void on_sample(const Simulation&, const Sample& sample) override { seen.push_back(sample); }
  } samples;
  Observer* observers[] = {&samples};
  const RunOutcome outcome = sim.run(observers);
  EXPECT_EQ(outcome.end, RunEnd::kDuration) << outcome.message;
  ASSERT_EQ(samples.seen.size(), 4u);  // the start state's, then every 0.1
  for (std::size_t k = 1; k < samples.seen.size(); ++k) {
    EXPECT_GT(samples.seen[k].energy.gravity_work, samples.seen[k - 1].energy.gravity_work);
    EXPECT_GT(samples.seen[k].kinetic_energy, 0.0);
    EXPECT_TRUE(std::isnan(samples.seen[k].energy.residual));
  }
}

}  // namespace
}  // namespace dem
