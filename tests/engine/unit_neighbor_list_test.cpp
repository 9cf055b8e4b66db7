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

// A channel 20 x 12 with a dense bed (z < 6) and a dilute gas far above it (up to z = 80),
// diameters 0.9 to 1.1: many layers, empty ones among them, and every cell size case.
GrainArrays channel_grains(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  GrainArrays g;
  for (std::size_t i = 0; i < n; ++i) {
    const bool gas = i % 5 == 0;
    g.x.push_back(20 * u(rng));
    g.y.push_back(0.5 + 11 * u(rng));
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

TEST(NeighbourList, HoldsExactlyThePairsWithinReachWhateverTheThreads) {
  constexpr double kLength = 20, kWidth = 12, kSkin = 0.2;
  // Enough grains (past 2 x 2048) that the build's passes over all grains run on two threads.
  const GrainArrays g = channel_grains(5000, 5);
  std::vector<std::pair<std::uint32_t, std::uint32_t>> expected;
  for (std::uint32_t i = 0; i < g.size(); ++i)
    for (std::uint32_t j = i + 1; j < g.size(); ++j) {
      double dx = g.x[i] - g.x[j];
      dx -= kLength * std::round(dx / kLength);
      const double dy = g.y[i] - g.y[j], dz = g.z[i] - g.z[j];
      const double reach = g.radius[i] + g.radius[j] + kSkin;
      if (dx * dx + dy * dy + dz * dz < reach * reach) expected.emplace_back(i, j);
    }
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

}  // namespace
}  // namespace dem
