// The arrays the step reads in vector lanes start on a cache line (dem/cache_aligned.hpp): the
// allocator for every size and through growth, and a simulation's grain columns as built, after
// it reorders the grains by cell, and after a resume (the speed it buys is the benchmarks' to
// measure: docs/performance.md, twenty-eighth session).
#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "dem/cache_aligned.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

bool on_a_line(const void* p) { return reinterpret_cast<std::uintptr_t>(p) % 64 == 0; }

TEST(CacheAligned, EveryAllocationStartsOnALine) {
  // Ones of every size up to a few lines, kept alive together so that each gets its own block.
  std::vector<CacheAlignedVector<double>> kept;
  for (std::size_t n = 1; n <= 40; ++n) {
    kept.emplace_back(n, 1.0);
    EXPECT_TRUE(on_a_line(kept.back().data())) << n << " doubles";
  }
  CacheAlignedVector<std::uint8_t> grown;
  for (int k = 0; k < 5000; ++k) {
    grown.push_back(static_cast<std::uint8_t>(k));
    ASSERT_TRUE(on_a_line(grown.data())) << "after " << k + 1 << " bytes pushed";
  }
  CacheAlignedVector<double> copied(kept[6]);
  EXPECT_TRUE(on_a_line(copied.data()));
  EXPECT_EQ(copied, kept[6]);
}

void expect_columns_on_lines(const GrainArrays& g, const char* when) {
  for (const auto* column : {&g.x, &g.y, &g.z, &g.vx, &g.vy, &g.vz, &g.wx, &g.wy, &g.wz, &g.radius,
                             &g.mass, &g.inv_mass, &g.inv_inertia})
    EXPECT_TRUE(on_a_line(column->data())) << when << ": column " << column - &g.x;
}

TEST(CacheAligned, TheGrainColumnsStartOnALineAsBuiltReorderedAndResumed) {
  const test::Bed bed = test::fcc_bed(3, 3, 2, 0.01, 7);
  Scene scene = test::bed_scene(bed);
  scene.sort_interval = 2;  // reorders by cell within the run below
  Simulation sim(scene);
  expect_columns_on_lines(sim.grains(), "as built");
  sim.step(10);
  expect_columns_on_lines(sim.grains(), "after reordering");
  Simulation resumed(scene, sim.checkpoint());
  expect_columns_on_lines(resumed.grains(), "resumed");
}

}  // namespace
}  // namespace dem
