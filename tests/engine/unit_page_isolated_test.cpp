// The arrays the step reads in vector lanes and several threads write parts of lie on pages of
// their own, each starting on a cache line, consecutive ones on different lines of their pages
// (dem/page_isolated.hpp): the allocator for every size and through growth, with ordinary
// allocations made between them, and a simulation's grain columns as built, after it reorders
// the grains by cell, and after a resume (the speed this buys is the benchmarks' to measure:
// docs/performance.md, twenty-eighth session).
#include <gtest/gtest.h>

#include <cstdint>
#include <memory>
#include <set>
#include <vector>

#include "dem/page_isolated.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"

namespace dem {
namespace {

constexpr std::uintptr_t kPage = 4096, kLine = 64;

std::uintptr_t address(const void* p) { return reinterpret_cast<std::uintptr_t>(p); }

TEST(PageIsolated, EachVectorHasItsPagesToItselfFromALine) {
  // Vectors of every size up to a few pages, each followed by small ordinary allocations that
  // the heap would otherwise put right after it; all kept alive together.
  std::vector<PageIsolatedVector<double>> isolated;
  std::vector<std::unique_ptr<double[]>> ordinary;
  for (std::size_t n = 1; n <= 1100; n += 37) {
    isolated.emplace_back(n, 1.0);
    ordinary.emplace_back(new double[3]);
    ordinary.emplace_back(new double[40]);
  }
  std::set<std::uintptr_t> offsets;
  for (const auto& v : isolated) {
    const std::uintptr_t at = address(v.data());
    EXPECT_EQ(at % kLine, 0u) << v.size() << " doubles";
    offsets.insert(at % kPage);
    const std::uintptr_t first_page = at - at % kPage;
    const std::uintptr_t end = (at + v.size() * sizeof(double) + kPage - 1) / kPage * kPage;
    for (const auto& o : ordinary)
      EXPECT_FALSE(address(o.get()) >= first_page && address(o.get()) < end)
          << "an ordinary allocation on the pages of a vector of " << v.size() << " doubles";
  }
  // Consecutive allocations start on different lines of their pages (no aliasing of columns
  // read at the same index).
  EXPECT_EQ(offsets.size(), isolated.size());
  PageIsolatedVector<std::uint8_t> grown;
  for (int k = 0; k < 20000; ++k) {
    grown.push_back(static_cast<std::uint8_t>(k));
    ASSERT_EQ(address(grown.data()) % kLine, 0u) << "after " << k + 1 << " bytes pushed";
  }
  PageIsolatedVector<double> copied(isolated[6]);
  EXPECT_EQ(address(copied.data()) % kLine, 0u);
  EXPECT_EQ(copied, isolated[6]);
}

// What state_bytes counts of such a vector: whole pages, at least the ones it spans, and the
// same for equal capacities.
TEST(PageIsolated, HeldBytesCountTheWholePagesAVectorSpans) {
  for (std::size_t n = 1; n <= 2000; n += 93) {
    const PageIsolatedVector<double> a(n, 0.0), b(n, 0.0);
    const std::uintptr_t at = address(a.data());
    const std::uintptr_t spanned =
        (at + n * sizeof(double) + kPage - 1) / kPage * kPage - (at - at % kPage);
    EXPECT_EQ(held_bytes(a) % kPage, 0u) << n << " doubles";
    EXPECT_GE(held_bytes(a), spanned) << n << " doubles";
    EXPECT_LE(held_bytes(a), spanned + kPage) << n << " doubles";
    EXPECT_EQ(held_bytes(a), held_bytes(b)) << n << " doubles";
  }
  EXPECT_EQ(held_bytes(PageIsolatedVector<double>{}), 0u);
  EXPECT_EQ(held_bytes(std::vector<double>(10)), 10 * sizeof(double));
}

void expect_columns_on_lines(const GrainArrays& g, const char* when) {
  for (const auto* column : {&g.x, &g.y, &g.z, &g.vx, &g.vy, &g.vz, &g.wx, &g.wy, &g.wz, &g.radius,
                             &g.mass, &g.inv_mass, &g.inv_inertia})
    EXPECT_EQ(address(column->data()) % kLine, 0u) << when << ": column " << column - &g.x;
}

TEST(PageIsolated, TheGrainColumnsStartOnALineAsBuiltReorderedAndResumed) {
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
