// The neighbour list against its definition: every pair i < j with |r_ij| < R_i + R_j + skin
// (nearest periodic image in x), found by brute force over all pairs, and the same list
// whatever the number of threads that build it.
#include <gtest/gtest.h>

#include <algorithm>
#include <random>
#include <utility>
#include <vector>

#include "neighbor_list.hpp"

namespace dem {
namespace {

// A channel `length` x `width` with a dense bed (z < 6) and a dilute gas far above it (up to
// z = 80), diameters 0.9 to 1.1: many layers, empty ones among them.
GrainArrays channel_grains(std::size_t n, std::uint64_t seed, double length = 20, double width = 12) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  GrainArrays g;
  for (std::size_t i = 0; i < n; ++i) {
    const bool gas = i % 5 == 0;
    g.x.push_back(length * u(rng));
    g.y.push_back(0.5 + (width - 1) * u(rng));
    g.z.push_back(gas ? 6 + 74 * u(rng) : 0.5 + 5.5 * u(rng));
    g.radius.push_back(0.45 + 0.1 * u(rng));
  }
  for (auto* v : {&g.vx, &g.vy, &g.vz, &g.wx, &g.wy, &g.wz, &g.mass, &g.inv_mass, &g.inv_inertia})
    v->assign(n, 0.0);
  return g;
}

std::vector<std::pair<std::uint32_t, std::uint32_t>> listed(const NeighborList& list) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> out;
  const auto off = list.offsets(), part = list.partners();
  for (std::uint32_t i = 0; i + 1 < off.size(); ++i)
    for (std::uint32_t k = off[i]; k < off[i + 1]; ++k) out.emplace_back(i, part[k]);
  return out;
}

// Every pair i < j within reach, by brute force over all pairs.
std::vector<std::pair<std::uint32_t, std::uint32_t>> within_reach(const GrainArrays& g, double length,
                                                                  double skin) {
  std::vector<std::pair<std::uint32_t, std::uint32_t>> expected;
  for (std::uint32_t i = 0; i < g.size(); ++i)
    for (std::uint32_t j = i + 1; j < g.size(); ++j) {
      double dx = g.x[i] - g.x[j];
      dx -= length * std::round(dx / length);
      const double dy = g.y[i] - g.y[j], dz = g.z[i] - g.z[j];
      const double reach = g.radius[i] + g.radius[j] + skin;
      if (dx * dx + dy * dy + dz * dz < reach * reach) expected.emplace_back(i, j);
    }
  return expected;
}

TEST(NeighbourList, HoldsExactlyThePairsWithinReachWhateverTheThreads) {
  constexpr double kLength = 20, kWidth = 12, kSkin = 0.2;
  // Enough grains (past 2 x 2048) that the build's passes over all grains run on two threads.
  const GrainArrays g = channel_grains(5000, 5);
  const auto expected = within_reach(g, kLength, kSkin);
  ASSERT_GT(expected.size(), 3000u) << "the bed must be dense";
  for (const unsigned threads : {1u, 2u, 3u, 8u}) {
    SCOPED_TRACE(std::to_string(threads) + " threads");
    NeighborList list(kLength, kWidth, kSkin, threads);
    list.build(g);
    const auto pairs = listed(list);
    EXPECT_EQ(pairs, expected);
    ASSERT_EQ(list.pair_rows().size(), pairs.size());
    for (std::size_t k = 0; k < pairs.size(); ++k) ASSERT_EQ(list.pair_rows()[k], pairs[k].first);
    list.build(g);  // again, from its own scratch
    EXPECT_EQ(listed(list), expected);
  }
}

// Narrow channels: one, two and three cells along the period (cells of 2 x 0.55 + 0.2 = 1.3 D),
// where a row of cells wraps onto itself or its neighbour past the seam and the scan must meet
// each cell once; one and two cells across.
TEST(NeighbourList, HoldsExactlyThePairsWithinReachInNarrowChannels) {
  constexpr double kSkin = 0.2;
  for (const double length : {1.5, 2.8, 4.0, 5.3})
    for (const double width : {1.5, 2.8, 4.0}) {
      SCOPED_TRACE("channel " + std::to_string(length) + " x " + std::to_string(width));
      const GrainArrays g = channel_grains(static_cast<std::size_t>(12 * length * width), 7, length, width);
      const auto expected = within_reach(g, length, kSkin);
      ASSERT_GT(expected.size(), g.size()) << "the bed must be dense";
      for (const unsigned threads : {1u, 2u}) {
        NeighborList list(length, width, kSkin, threads);
        list.build(g);
        EXPECT_EQ(listed(list), expected) << threads << " threads";
      }
    }
}

}  // namespace
}  // namespace dem
