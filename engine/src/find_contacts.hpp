// The first step of the pair loop (Simulation::compute_forces_impl): which pairs of a block of
// the neighbour list are in contact. The list holds every pair within the skin, about twice as
// many as touch, in no predictable pattern, so this test runs over more pairs than any other
// loop of a step. Two forms of one test: a scalar one, and one in AVX-512 lanes whose masks do
// the compaction and the springs' flags that GCC 12 leaves scalar (its vectorised form of the
// scalar loop gives up on the byte flags beside doubles). Both do the same arithmetic in the
// same order: the same pairs come out, bit for bit (tests/engine/unit_find_contacts_test.cpp).
#pragma once

#include <algorithm>
#include <bit>
#include <cstdint>

#include "periodic.hpp"

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__) && \
    !defined(DEM_NO_AVX512_CONTACT_TEST)
#include <immintrin.h>
#define DEM_AVX512_CONTACT_TEST 1
#else
#define DEM_AVX512_CONTACT_TEST 0
#endif

namespace dem {

// What the test reads: the list's pairs (row i and partner j of pair k), the grains' centres
// (D), their radii, unless all are equal (then reach = R_i + R_j of every pair), and the period L
// along x (D).
struct PairTestInput {
  const std::uint32_t* pair_row;
  const std::uint32_t* partner;
  const double* x;
  const double* y;
  const double* z;
  const double* radius;
  bool monodisperse;
  double uniform_reach;
  double period;
};

// The springs of the history law, per pair (D), and whether each may be non-zero: a pair found
// open zeroes its spring only in the evaluation its contact opened.
struct PairSpringsView {
  std::uint8_t* held;
  double* x;
  double* y;
  double* z;
};

// The contacts' separations as the test found them, in the order of their indices: r_ij =
// x_i - x_j to the nearest image (D) and |r_ij|^2. The force loop takes the normal and the
// overlap from these instead of loading both centres again.
struct PairSeparations {
  double* x;
  double* y;
  double* z;
  double* squared;
};

// Pairs [k0, k0 + size) of the list, size at most 64: writes the indices of those in contact
// (|r_ij| < R_i + R_j, r_ij to the nearest image) to pair, in order, and their separations to
// separation, and returns their count; pair and each of separation's arrays must have room for
// size + 8 (the vector form stores eight lanes at a time). kHistory: held[k] becomes whether
// pair k touches, and the spring of a pair held but no longer touching is zeroed (an open
// contact loses its history).
template <bool kHistory>
std::uint32_t find_contacts_scalar(const PairTestInput& in, std::uint32_t k0, std::uint32_t size,
                                   std::uint32_t* pair, const PairSpringsView& springs,
                                   const PairSeparations& separation) {
  alignas(64) std::uint8_t touch[64], opened[64];
  alignas(64) double sx[64], sy[64], sz[64], s2[64];
#pragma omp simd
  for (std::uint32_t p = 0; p < size; ++p) {
    const std::uint32_t k = k0 + p, i = in.pair_row[k], j = in.partner[k];
    const double rx = nearest_image(in.x[i] - in.x[j], in.period);
    const double ry = in.y[i] - in.y[j], rz = in.z[i] - in.z[j];
    const double reach = in.monodisperse ? in.uniform_reach : in.radius[i] + in.radius[j];
    const double r2 = rx * rx + ry * ry + rz * rz;
    const bool in_contact = r2 < reach * reach;
    sx[p] = rx, sy[p] = ry, sz[p] = rz, s2[p] = r2;
    touch[p] = in_contact;
    if constexpr (kHistory) {
      opened[p] = springs.held[k] & !in_contact;
      springs.held[k] = in_contact;
    }
  }
  std::uint32_t count = 0;
  for (std::uint32_t p = 0; p < size; ++p) {
    pair[count] = k0 + p;
    separation.x[count] = sx[p], separation.y[count] = sy[p], separation.z[count] = sz[p];
    separation.squared[count] = s2[p];
    count += touch[p];
    if constexpr (kHistory)
      if (opened[p]) springs.x[k0 + p] = springs.y[k0 + p] = springs.z[k0 + p] = 0.0;
  }
  return count;
}

#if DEM_AVX512_CONTACT_TEST
// The same test, eight pairs at a time: gathers of the centres, nearest_image as two masked
// selects, the squared distance summed in the scalar form's order, and the contacts' indices
// and separations compressed out of the lane mask (in registers, then stored whole: a
// compressing store to memory is microcoded on Zen 4). The gathers take signed 32-bit indices:
// grains below 2^31.
template <bool kHistory>
std::uint32_t find_contacts_avx512(const PairTestInput& in, std::uint32_t k0, std::uint32_t size,
                                   std::uint32_t* pair, const PairSpringsView& springs,
                                   const PairSeparations& separation) {
  const __m512d half = _mm512_set1_pd(0.5 * in.period), minus_half = _mm512_set1_pd(-0.5 * in.period);
  const __m512d plus_period = _mm512_set1_pd(in.period), minus_period = _mm512_set1_pd(-in.period);
  const __m512d zero = _mm512_setzero_pd();
  const __m512d uniform_reach2 = _mm512_set1_pd(in.uniform_reach * in.uniform_reach);
  const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
  std::uint32_t count = 0;
  std::uint64_t opened = 0;
  for (std::uint32_t p = 0; p < size; p += 8) {
    const std::uint32_t lanes = std::min<std::uint32_t>(8, size - p);
    const auto live = static_cast<__mmask8>((1u << lanes) - 1);
    const std::uint32_t k = k0 + p;
    const __m256i i = _mm256_maskz_loadu_epi32(live, in.pair_row + k);
    const __m256i j = _mm256_maskz_loadu_epi32(live, in.partner + k);
    auto at = [&](__m256i index, const double* a) {
      return _mm512_mask_i32gather_pd(zero, live, index, a, 8);
    };
    // The rows of a block's pairs come in order and a row has a few pairs: the eight pairs'
    // rows almost always lie within eight consecutive grains, whose values one load and a
    // permute give instead of a gather.
    const std::uint32_t i_first = in.pair_row[k], i_span = in.pair_row[k + lanes - 1] - i_first;
    const bool rows_near = i_span < 8;
    const __m512i i_lane =
        _mm512_cvtepu32_epi64(_mm256_sub_epi32(i, _mm256_set1_epi32(static_cast<int>(i_first))));
    const auto row_lanes = static_cast<__mmask8>((2u << (rows_near ? i_span : 0)) - 1);
    auto at_row = [&](const double* a) {
      if (!rows_near) return at(i, a);
      return _mm512_maskz_permutexvar_pd(live, i_lane, _mm512_maskz_loadu_pd(row_lanes, a + i_first));
    };
    const __m512d dx = _mm512_sub_pd(at_row(in.x), at(j, in.x));
    // dx + (dx > L/2 ? -L : (dx < -L/2 ? L : 0)), as nearest_image.
    const __m512d shift = _mm512_mask_blend_pd(
        _mm512_cmp_pd_mask(dx, half, _CMP_GT_OQ),
        _mm512_mask_blend_pd(_mm512_cmp_pd_mask(dx, minus_half, _CMP_LT_OQ), zero, plus_period),
        minus_period);
    const __m512d rx = _mm512_add_pd(dx, shift);
    const __m512d ry = _mm512_sub_pd(at_row(in.y), at(j, in.y));
    const __m512d rz = _mm512_sub_pd(at_row(in.z), at(j, in.z));
    const __m512d r2 = _mm512_add_pd(_mm512_add_pd(_mm512_mul_pd(rx, rx), _mm512_mul_pd(ry, ry)),
                                     _mm512_mul_pd(rz, rz));
    __m512d reach2 = uniform_reach2;
    if (!in.monodisperse) {
      const __m512d reach = _mm512_add_pd(at_row(in.radius), at(j, in.radius));
      reach2 = _mm512_mul_pd(reach, reach);
    }
    const __mmask8 touch = _mm512_mask_cmp_pd_mask(live, r2, reach2, _CMP_LT_OQ);
    if constexpr (kHistory) {
      const __m128i held = _mm_maskz_loadu_epi8(live, springs.held + k);
      const __mmask8 was_held = _mm_test_epi8_mask(held, held);
      opened |= std::uint64_t{static_cast<std::uint8_t>(was_held & ~touch)} << p;
      _mm_mask_storeu_epi8(springs.held + k, live, _mm_maskz_mov_epi8(touch, _mm_set1_epi8(1)));
    }
    const __m256i index = _mm256_add_epi32(_mm256_set1_epi32(static_cast<int>(k)), lane);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(pair + count),
                        _mm256_maskz_compress_epi32(touch, index));
    _mm512_storeu_pd(separation.x + count, _mm512_maskz_compress_pd(touch, rx));
    _mm512_storeu_pd(separation.y + count, _mm512_maskz_compress_pd(touch, ry));
    _mm512_storeu_pd(separation.z + count, _mm512_maskz_compress_pd(touch, rz));
    _mm512_storeu_pd(separation.squared + count, _mm512_maskz_compress_pd(touch, r2));
    count += static_cast<std::uint32_t>(std::popcount(static_cast<unsigned>(touch)));
  }
  for (; opened; opened &= opened - 1) {
    const std::uint32_t k = k0 + static_cast<std::uint32_t>(std::countr_zero(opened));
    springs.x[k] = springs.y[k] = springs.z[k] = 0.0;
  }
  return count;
}
#endif

// The form the build can run: the vector one where the compiler targets AVX-512 (measured
// 1.05x on scene a and 1.11x on the study's mixed flowing state, docs/performance.md).
template <bool kHistory>
std::uint32_t find_contacts(const PairTestInput& in, std::uint32_t k0, std::uint32_t size,
                            std::uint32_t* pair, const PairSpringsView& springs,
                            const PairSeparations& separation) {
#if DEM_AVX512_CONTACT_TEST
  return find_contacts_avx512<kHistory>(in, k0, size, pair, springs, separation);
#else
  return find_contacts_scalar<kHistory>(in, k0, size, pair, springs, separation);
#endif
}

}  // namespace dem
