// The kick/drift pass's transposition of the grains' loads (engine/src/transpose.hpp): every
// value lands where the definition to[c][q] = from[q * width + c] puts it, for every block size
// 0..64 (the vector form's eight-grain steps and the scalar remainder) and both widths, and
// nothing else in the output is written.
#include <gtest/gtest.h>

#include <cstddef>
#include <vector>

#include "transpose.hpp"

namespace dem {
namespace {

// Both widths the engine uses: twelve values per grain with the energy audit, six without.
template <int kWidth>
void expect_every_value_where_the_definition_puts_it() {
  constexpr std::size_t kCapacity = 64;
  std::vector<double> from(kCapacity * kWidth + 3);
  // Distinct values, unaligned start (the loads' rows of a block begin anywhere).
  for (std::size_t k = 0; k < from.size(); ++k) from[k] = 1000.0 + static_cast<double>(k);
  const double* const rows = from.data() + 1;
  for (std::size_t size = 0; size <= kCapacity; ++size) {
    alignas(64) double to[kWidth][kCapacity];
    for (auto& row : to)
      for (double& v : row) v = -1.0;
    transpose_rows(rows, size, to);
    for (int c = 0; c < kWidth; ++c)
      for (std::size_t q = 0; q < kCapacity; ++q) {
        const double expected = q < size ? rows[q * kWidth + c] : -1.0;
        ASSERT_EQ(to[c][q], expected) << "width " << kWidth << ", size " << size << ", value "
                                      << c << ", grain " << q;
      }
  }
}

TEST(TransposeRows, EveryValueWhereTheDefinitionPutsIt) {
  expect_every_value_where_the_definition_puts_it<12>();
  expect_every_value_where_the_definition_puts_it<6>();
}

}  // namespace
}  // namespace dem
