// Reordering the grains in memory by cell (Scene::sort_interval) is bookkeeping: it must
// change neither which grain is which nor the physics, only the order of the force sums. The
// expected values come from the same scene run with the grains left in their start order
// (sort_interval = 0): the two runs differ by rounding alone, which a short run keeps far
// below any physical scale, while a wrongly carried grain, spring or wall spring differs by
// a whole displacement.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <tuple>
#include <vector>

#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

// The FCC bed of the integration tests (288 grains) at theta = 30 degrees with the study's
// frictional materials, diameters 0.97, 0.985 and 1 D in turn (a grain given another's radius
// or mass shows): from the agitated lattice it collapses and flows, about 1.7 contacts per
// grain, grain/grain and grain/wall springs loaded, the list rebuilt along the way.
Scene bed_scene(std::uint64_t sort_interval) {
  test::Bed bed = test::fcc_bed(6, 4, 3, 0.1, 11);
  for (std::size_t i = 0; i < bed.grains.size(); ++i) bed.grains[i].diameter = 0.97 + 0.015 * (i % 3);
  Scene s = test::bed_scene(bed);
  s.sort_interval = sort_interval;
  return s;
}

bool is_identity(std::span<const std::uint32_t> ids) {
  for (std::size_t k = 0; k < ids.size(); ++k)
    if (ids[k] != k) return false;
  return true;
}

TEST(Reordering, KeepsEachGrainAndChangesOnlyRounding) {
  constexpr std::uint64_t kSteps = 3000;
  Simulation kept(bed_scene(0)), sorted(bed_scene(100));  // 30 reorderings
  EXPECT_TRUE(is_identity(kept.grain_ids()));
  EXPECT_FALSE(is_identity(sorted.grain_ids())) << "the lattice is listed x first, not y";
  kept.step(kSteps);
  sorted.step(kSteps);
  EXPECT_FALSE(is_identity(sorted.grain_ids()));
  const std::vector<GrainInit> a = kept.grain_states(), b = sorted.grain_states();
  ASSERT_EQ(a.size(), b.size());
  double worst_position = 0, worst_velocity = 0, worst_spin = 0, fastest = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].diameter, b[i].diameter) << "grain " << i;  // the same grain, by start index
    worst_position = std::max(worst_position, (a[i].position - b[i].position).norm());
    worst_velocity = std::max(worst_velocity, (a[i].velocity - b[i].velocity).norm());
    worst_spin = std::max(worst_spin, (a[i].spin - b[i].spin).norm());
    fastest = std::max(fastest, a[i].velocity.norm());
  }
  test::report("largest_position_difference", worst_position);
  test::report("largest_velocity_difference", worst_velocity);
  test::report("largest_spin_difference", worst_spin);
  test::report("contacts_at_end", static_cast<double>(kept.contact_count()));
  // The run must have touched what reordering carries: contacts, springs, the base.
  EXPECT_GT(kept.contact_count(), 20u);
  EXPECT_GT(fastest, 0.3);
  // Rounding grows through the collisions but stays many orders below a grain's motion (a
  // mislaid grain, spring or force would show at 1e-3 or more).
  EXPECT_LT(worst_position, 1e-10);
  EXPECT_LT(worst_velocity, 1e-8);
  EXPECT_LT(worst_spin, 1e-8);
  EXPECT_EQ(kept.contact_count(), sorted.contact_count());
  const EnergyAudit ea = kept.energy(), eb = sorted.energy();
  EXPECT_NEAR(ea.gravity_work, eb.gravity_work, 1e-9 * std::abs(ea.gravity_work));
  EXPECT_NEAR(ea.dissipated_sliding, eb.dissipated_sliding, 1e-6 * std::abs(ea.gravity_work));
  EXPECT_NEAR(ea.elastic, eb.elastic, 1e-6 * std::abs(ea.gravity_work));
}

// An oblique collision of two frictional grains that drift together across a cell boundary
// in y while in contact, so that the reordering puts them the other way round in memory with
// their tangential spring loaded: the pair's spring must follow (it flips sign with the pair's
// order). One contact per grain: no sum changes order, so the collision is the same, bit for
// bit, as with the grains left in place.
TEST(Reordering, CarriesASpringWhoseGrainsSwapPlaces) {
  auto run = [](std::uint64_t sort_interval) {
    Scene s = test::empty_scene(20, 20);
    s.dt = 1e-4;
    s.sort_interval = sort_interval;
    // Cells of one diameter: A (x = 6.1, y = 2.995) is in the row y in [2, 3), B (x = 5.2,
    // y = 3.39) in [3, 4): A comes first. Once A crosses y = 3 both are in one row, and B's
    // column x in [5, 6) comes before A's [6, 7): the order swaps.
    const Vec3 drift(0, 10, 0);  // common, sqrt(gD): 0.001 D per step
    const Vec3 a(6.1, 2.995, 5), b(5.2, 3.39, 5);
    const Vec3 n = (a - b).normalized();
    const Vec3 a0 = b + 0.999 * n;  // just apart, closing at 0.5 along n, sliding along z
    s.initial_grains = {test::grain(a0, drift - 0.25 * n + Vec3(0, 0, 0.5)),
                        test::grain(b, drift + 0.25 * n - Vec3(0, 0, 0.5))};
    Simulation sim(s);
    std::vector<std::uint32_t> order_seen;
    std::size_t contact_steps = 0;
    for (int k = 0; k < 400; ++k) {
      sim.step(1);
      contact_steps += sim.contact_count();
      order_seen.push_back(sim.grain_ids()[0]);
    }
    return std::tuple(sim.grain_states(), contact_steps, order_seen);
  };
  const auto [kept, kept_contacts, kept_order] = run(0);
  const auto [sorted, sorted_contacts, sorted_order] = run(5);
  EXPECT_GT(kept_contacts, 20u) << "the grains must collide";
  EXPECT_EQ(sorted_order.front(), 0u) << "A first at the start";
  EXPECT_NE(std::find(sorted_order.begin(), sorted_order.end(), 1u), sorted_order.end())
      << "the reordering never put B first: the test does not test the swap";
  EXPECT_EQ(kept_contacts, sorted_contacts);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(kept[i].position, sorted[i].position) << "grain " << i;
    EXPECT_EQ(kept[i].velocity, sorted[i].velocity) << "grain " << i;
    EXPECT_EQ(kept[i].spin, sorted[i].spin) << "grain " << i;
  }
}

// A grain rolling down the base, its base spring loaded, changes places in memory when a grain
// in flight crosses into its row of cells: its wall spring must go with it. Each grain has at
// most one contact, so the run is the same, bit for bit, as with the grains left in place.
TEST(Reordering, CarriesTheWallSpringOfAGrainThatChangesPlaces) {
  auto run = [](std::uint64_t sort_interval) {
    Scene s = test::empty_scene(20, 20);
    s.gravity = 1;
    // A sphere on a 10 degree incline rolls without slipping (tan theta < 7 mu / 2): its base
    // spring holds the static friction (2/7) m g sin theta, which a lost spring would drop.
    s.inclination = 10 * test::kPi / 180;
    s.base = true;
    s.dt = 1e-4;
    s.sort_interval = sort_interval;
    // The roller A in the row y in [3, 4), the flier B in [2, 3) (first), crossing into A's row
    // higher up, where A (lower cell in z) then comes first.
    s.initial_grains = {test::grain(Vec3(5, 3.5, 0.5)),
                        test::grain(Vec3(12, 2.95, 4), Vec3(0, 2, 0))};
    Simulation sim(s);
    std::vector<std::uint32_t> first_seen;
    for (int k = 0; k < 300; ++k) {
      sim.step(1);
      first_seen.push_back(sim.grain_ids()[0]);
    }
    return std::tuple(sim.grain_states(), sim.contact_count(), first_seen);
  };
  const auto [kept, kept_contacts, kept_first] = run(0);
  const auto [sorted, sorted_contacts, sorted_first] = run(5);
  EXPECT_EQ(kept_contacts, 1u) << "the slider must stay on the base";
  EXPECT_EQ(sorted_first.front(), 1u) << "the flier first at the start";
  EXPECT_EQ(sorted_first.back(), 0u) << "the slider never moved to the front: no swap tested";
  EXPECT_GT(kept[0].spin.y(), 0.0) << "the slider must roll";
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(kept[i].position, sorted[i].position) << "grain " << i;
    EXPECT_EQ(kept[i].velocity, sorted[i].velocity) << "grain " << i;
    EXPECT_EQ(kept[i].spin, sorted[i].spin) << "grain " << i;
  }
}

// The same run twice: reordering is a function of the state and the step alone.
TEST(Reordering, IsBitwiseReproducible) {
  Simulation first(bed_scene(50)), second(bed_scene(50));
  first.step(1000);
  second.step(1000);
  const std::vector<GrainInit> a = first.grain_states(), b = second.grain_states();
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].position, b[i].position) << "grain " << i;
    ASSERT_EQ(a[i].velocity, b[i].velocity) << "grain " << i;
  }
  EXPECT_TRUE(std::equal(first.grain_ids().begin(), first.grain_ids().end(),
                         second.grain_ids().begin(), second.grain_ids().end()));
}

// A grain that goes through the base is named by its index in the start state, not by its
// place in memory: grain 0 sits at the far side of the channel, so reordering puts it last.
TEST(Reordering, ErrorsNameTheStartStatesGrain) {
  Scene s = test::empty_scene(10, 10);
  s.base = true;
  s.side_walls = true;
  s.initial_grains = {test::grain(Vec3(5, 9, 3), Vec3(0, 0, -4e4)),  // through the base in a step
                      test::grain(Vec3(5, 1, 3)), test::grain(Vec3(2, 1, 5))};
  Simulation sim(s);
  ASSERT_EQ(sim.grain_ids().back(), 0u) << "the test needs grain 0 moved by the reordering";
  try {
    sim.step(1);
    FAIL() << "the grain went through the base without an error";
  } catch (const SimulationError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("grain 0 at"), std::string::npos) << what;
    EXPECT_NE(what.find("went through the base"), std::string::npos) << what;
  }
}

}  // namespace
}  // namespace dem
