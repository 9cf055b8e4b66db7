// The pair loop's contact test (engine/src/find_contacts.hpp) against its definition: pair k
// of the list touches when the distance of its centres, to the nearest periodic image along x,
// is below R_i + R_j, computed here directly, with dx - L round(dx / L) for the image; the
// springs of the pairs held but no longer touching are zeroed, the others kept; each contact's
// separation is reported. The vector form (AVX-512 builds) must give the scalar form's output
// bit for bit, blocks of every size 1..64 included (its lane masks), and rows near together or
// far apart (its two ways of loading the rows' centres).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "find_contacts.hpp"

namespace dem {
namespace {

constexpr double kPeriod = 10.0;

// Grains in a box 10 x 4 x 4 (periodic in x) and all their pairs i < j within R_i + R_j + 0.4,
// seam pairs included; a few pairs placed exactly at contact distance (not touching: the test
// is strict) and across the seam.
struct Cloud {
  std::vector<double> x, y, z, radius;
  std::vector<std::uint32_t> row, partner;
  bool monodisperse = true;
  double reach = 1.0;  // of equal grains
};

double image(double dx) { return dx - kPeriod * std::round(dx / kPeriod); }

double distance(const Cloud& c, std::uint32_t i, std::uint32_t j) {
  const double dx = image(c.x[i] - c.x[j]), dy = c.y[i] - c.y[j], dz = c.z[i] - c.z[j];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

// row_step > 1: only the rows i that are multiples of it (the vector form loads a block's rows
// in one go when they lie within eight grains, and gathers them otherwise).
Cloud make_cloud(bool monodisperse, std::uint64_t seed, std::uint32_t row_step = 1) {
  Cloud c;
  c.monodisperse = monodisperse;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 300; ++i) {
    c.x.push_back(kPeriod * u(rng));
    c.y.push_back(4 * u(rng));
    c.z.push_back(4 * u(rng));
    c.radius.push_back(monodisperse ? 0.5 : 0.4 + 0.2 * u(rng));
  }
  // Exactly at contact (equal grains), then just inside, across the seam both ways.
  auto add = [&](double x, double y, double z) {
    c.x.push_back(x), c.y.push_back(y), c.z.push_back(z), c.radius.push_back(0.5);
  };
  add(1.0, 10.0, 10.0), add(2.0, 10.0, 10.0);                // |r| = 1 = reach: open
  add(0.2, 20.0, 20.0), add(kPeriod - 0.7, 20.0, 20.0);      // |r| = 0.9 through the seam
  add(kPeriod - 0.1, 30.0, 30.0), add(0.85, 30.0, 30.0);     // |r| = 0.95 the other way
  const auto n = static_cast<std::uint32_t>(c.x.size());
  for (std::uint32_t i = 0; i < n; i += row_step)
    for (std::uint32_t j = i + 1; j < n; ++j)
      if (distance(c, i, j) < c.radius[i] + c.radius[j] + 0.4) c.row.push_back(i), c.partner.push_back(j);
  return c;
}

struct Outcome {
  std::vector<std::uint8_t> held_before;  // the springs' flags at start
  std::vector<std::uint32_t> contacts;
  std::vector<std::uint8_t> held;
  std::vector<double> sx, sy, sz;
  // The contacts' separations as the test reports them, in contact order.
  std::vector<double> rx, ry, rz, r2;
};

// The whole list in blocks of `block` pairs through `test`, the springs' flags random at start.
template <typename Test>
Outcome run_blocks(const Cloud& c, std::uint32_t block, bool history, Test test) {
  const auto pairs = static_cast<std::uint32_t>(c.row.size());
  Outcome out;
  std::mt19937_64 rng(7);
  for (std::uint32_t k = 0; k < pairs; ++k) {
    out.held.push_back(static_cast<std::uint8_t>(rng() & 1));
    out.sx.push_back(1.0 + k), out.sy.push_back(2.0 + k), out.sz.push_back(3.0 + k);
  }
  out.held_before = out.held;
  const PairTestInput in{c.row.data(), c.partner.data(), c.x.data(), c.y.data(), c.z.data(),
                         c.radius.data(), c.monodisperse, c.reach, kPeriod};
  const PairSpringsView springs{out.held.data(), out.sx.data(), out.sy.data(), out.sz.data()};
  std::vector<std::uint32_t> pair(64 + 8);
  std::vector<double> rx(64 + 8), ry(64 + 8), rz(64 + 8), r2(64 + 8);
  const PairSeparations separation{rx.data(), ry.data(), rz.data(), r2.data()};
  for (std::uint32_t k0 = 0; k0 < pairs; k0 += block) {
    const std::uint32_t size = std::min(block, pairs - k0);
    const std::uint32_t count = test(in, k0, size, pair.data(), springs, separation, history);
    out.contacts.insert(out.contacts.end(), pair.begin(), pair.begin() + count);
    out.rx.insert(out.rx.end(), rx.begin(), rx.begin() + count);
    out.ry.insert(out.ry.end(), ry.begin(), ry.begin() + count);
    out.rz.insert(out.rz.end(), rz.begin(), rz.begin() + count);
    out.r2.insert(out.r2.end(), r2.begin(), r2.begin() + count);
  }
  return out;
}

std::uint32_t scalar(const PairTestInput& in, std::uint32_t k0, std::uint32_t size,
                     std::uint32_t* pair, const PairSpringsView& s, const PairSeparations& r,
                     bool history) {
  return history ? find_contacts_scalar<true>(in, k0, size, pair, s, r)
                 : find_contacts_scalar<false>(in, k0, size, pair, s, r);
}

TEST(FindContacts, ScalarFormMatchesTheDefinition) {
  for (const bool mono : {true, false}) {
    const Cloud c = make_cloud(mono, mono ? 11 : 12);
    const Outcome out = run_blocks(c, 64, true, scalar);
    std::vector<std::uint32_t> expected;
    std::size_t opened = 0, kept = 0;
    for (std::uint32_t k = 0; k < c.row.size(); ++k) {
      const bool was_held = out.held_before[k];
      const bool touching = distance(c, c.row[k], c.partner[k]) < c.radius[c.row[k]] + c.radius[c.partner[k]];
      if (touching) expected.push_back(k);
      EXPECT_EQ(out.held[k], touching ? 1 : 0) << "pair " << k;
      const bool zeroed = was_held && !touching;
      EXPECT_EQ(out.sx[k], zeroed ? 0.0 : 1.0 + k) << "pair " << k;
      EXPECT_EQ(out.sy[k], zeroed ? 0.0 : 2.0 + k) << "pair " << k;
      EXPECT_EQ(out.sz[k], zeroed ? 0.0 : 3.0 + k) << "pair " << k;
      opened += zeroed, kept += was_held && touching;
    }
    EXPECT_EQ(out.contacts, expected) << (mono ? "equal grains" : "unequal grains");
    // Each contact's separation: x_i - x_j to the nearest image (dx - L round(dx / L) here).
    ASSERT_EQ(out.rx.size(), expected.size());
    for (std::size_t q = 0; q < expected.size(); ++q) {
      const std::uint32_t i = c.row[expected[q]], j = c.partner[expected[q]];
      const double dx = image(c.x[i] - c.x[j]), dy = c.y[i] - c.y[j], dz = c.z[i] - c.z[j];
      EXPECT_NEAR(out.rx[q], dx, 1e-12) << "contact " << q;
      EXPECT_EQ(out.ry[q], dy) << "contact " << q;
      EXPECT_EQ(out.rz[q], dz) << "contact " << q;
      EXPECT_NEAR(out.r2[q], dx * dx + dy * dy + dz * dz, 1e-12) << "contact " << q;
    }
    // The cloud exercises every case: contacts, open pairs, opened and kept springs.
    EXPECT_GT(expected.size(), 50u);
    EXPECT_GT(c.row.size(), expected.size() + 50);
    EXPECT_GT(opened, 10u);
    EXPECT_GT(kept, 10u);
  }
}

// The form this build runs (find_contacts: the vector one on AVX-512 builds).
std::uint32_t built(const PairTestInput& in, std::uint32_t k0, std::uint32_t size,
                    std::uint32_t* pair, const PairSpringsView& s, const PairSeparations& r,
                    bool history) {
  return history ? find_contacts<true>(in, k0, size, pair, s, r)
                 : find_contacts<false>(in, k0, size, pair, s, r);
}

TEST(FindContacts, SeamAndExactContactDistance) {
  const Cloud c = make_cloud(true, 13);
  const Outcome out = run_blocks(c, 64, false, built);
  const auto n = static_cast<std::uint32_t>(c.x.size());
  auto found = [&](std::uint32_t i, std::uint32_t j) {
    for (const std::uint32_t k : out.contacts)
      if (c.row[k] == i && c.partner[k] == j) return true;
    return false;
  };
  EXPECT_FALSE(found(n - 6, n - 5)) << "|r| = R_i + R_j exactly is not a contact";
  EXPECT_TRUE(found(n - 4, n - 3)) << "a contact through the seam";
  EXPECT_TRUE(found(n - 2, n - 1)) << "a contact through the seam, the other way";
}

TEST(FindContacts, VectorFormGivesTheScalarFormsOutput) {
#if DEM_AVX512_CONTACT_TEST
  auto vector = [](const PairTestInput& in, std::uint32_t k0, std::uint32_t size,
                   std::uint32_t* pair, const PairSpringsView& s, const PairSeparations& r,
                   bool history) {
    return history ? find_contacts_avx512<true>(in, k0, size, pair, s, r)
                   : find_contacts_avx512<false>(in, k0, size, pair, s, r);
  };
  for (const std::uint32_t row_step : {1u, 3u, 9u})
  for (const bool mono : {true, false})
    for (const bool history : {true, false})
      for (std::uint32_t block = 1; block <= 64; ++block) {
        const Cloud c = make_cloud(mono, 20 + block, row_step);
        const Outcome a = run_blocks(c, block, history, scalar);
        const Outcome b = run_blocks(c, block, history, vector);
        ASSERT_EQ(a.contacts, b.contacts) << "block " << block << (mono ? " equal" : " unequal");
        ASSERT_EQ(a.held, b.held) << "block " << block;
        ASSERT_EQ(a.sx, b.sx) << "block " << block;
        ASSERT_EQ(a.sy, b.sy) << "block " << block;
        ASSERT_EQ(a.sz, b.sz) << "block " << block;
        // Bit for bit: the force loop's normals come from these.
        ASSERT_EQ(a.rx, b.rx) << "block " << block;
        ASSERT_EQ(a.ry, b.ry) << "block " << block;
        ASSERT_EQ(a.rz, b.rz) << "block " << block;
        ASSERT_EQ(a.r2, b.r2) << "block " << block;
      }
#else
  GTEST_SKIP() << "this build does not target AVX-512 (DEM_SIMD): only the scalar form is compiled";
#endif
}

}  // namespace
}  // namespace dem
