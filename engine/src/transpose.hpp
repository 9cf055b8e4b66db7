// Grain-major rows of per-grain values (Simulation's interleaved loads: kWidth values per grain)
// into one array per value over a block of grains, for the kick/drift pass's vector loop, which
// GCC 12 does not vectorise over a group of strided loads. On AVX-512 builds eight grains at a
// time in registers (twelve loads, twelve two-source permutes and 24 128-bit shuffles for
// twelve values; six loads, twelve permutes and six shuffles for six, the loads without the
// energy audit); elsewhere, and for the grains past the last eight, a scalar copy. Either way
// the values are copied, not computed: the output is the same bit for bit
// (tests/engine/unit_transpose_test.cpp).
#pragma once

#include <cstddef>

#if defined(__AVX512F__)
#include <immintrin.h>
#endif

namespace dem {

// to[c][q] = from[q * kWidth + c] for q in [0, size), c in [0, kWidth).
template <int kWidth, std::size_t kCapacity>
void transpose_rows_scalar(const double* from, std::size_t size, double (&to)[kWidth][kCapacity],
                           std::size_t first = 0) {
  for (std::size_t q = first; q < size; ++q)
    for (int c = 0; c < kWidth; ++c) to[c][q] = from[q * kWidth + c];
}

#if defined(__AVX512F__)
#define DEM_TRANSPOSE_IN_REGISTERS 1
// Eight grains' rows (kWidth values each, grain-major from `rows`) into kWidth registers of
// eight lanes: column(c, v) receives value c of the eight grains. kWidth 12 or 6.
template <int kWidth, typename Column>
inline void transpose_eight(const double* rows, Column&& column) {
  static_assert(kWidth == 12 || kWidth == 6, "rows of 12 or 6 values");
  if constexpr (kWidth == 12) {
    // Three rows of eight hold two grains a, b: a's values 0-7 in the first, 8-11 in the
    // second's low half, b's 0-3 in its high half and 4-11 in the third. Pair them up
    // (a_c, b_c) for c in 0-3, 4-7, 8-11, then gather the pairs of the four two-grain groups
    // into each value's eight lanes (a 4 x 4 transpose of 128-bit pairs).
    const __m512i pairs0 = _mm512_setr_epi64(0, 12, 1, 13, 2, 14, 3, 15);  // (P0, P1)
    const __m512i pairs1 = _mm512_setr_epi64(4, 8, 5, 9, 6, 10, 7, 11);    // (P0, P2)
    const __m512i pairs2 = _mm512_setr_epi64(0, 12, 1, 13, 2, 14, 3, 15);  // (P1, P2)
      __m512d pairs[4][3];  // [two-grain group][values 4k..4k+3]
      for (int t = 0; t < 4; ++t) {
        const __m512d p0 = _mm512_loadu_pd(rows + 24 * t);
        const __m512d p1 = _mm512_loadu_pd(rows + 24 * t + 8);
        const __m512d p2 = _mm512_loadu_pd(rows + 24 * t + 16);
        pairs[t][0] = _mm512_permutex2var_pd(p0, pairs0, p1);
        pairs[t][1] = _mm512_permutex2var_pd(p0, pairs1, p2);
        pairs[t][2] = _mm512_permutex2var_pd(p1, pairs2, p2);
      }
      for (int k = 0; k < 3; ++k) {
        const __m512d u0 = _mm512_shuffle_f64x2(pairs[0][k], pairs[1][k], 0b01000100);
        const __m512d u1 = _mm512_shuffle_f64x2(pairs[0][k], pairs[1][k], 0b11101110);
        const __m512d u2 = _mm512_shuffle_f64x2(pairs[2][k], pairs[3][k], 0b01000100);
        const __m512d u3 = _mm512_shuffle_f64x2(pairs[2][k], pairs[3][k], 0b11101110);
        column(4 * k + 0, _mm512_shuffle_f64x2(u0, u2, 0b10001000));
        column(4 * k + 1, _mm512_shuffle_f64x2(u0, u2, 0b11011101));
        column(4 * k + 2, _mm512_shuffle_f64x2(u1, u3, 0b10001000));
        column(4 * k + 3, _mm512_shuffle_f64x2(u1, u3, 0b11011101));
      }
  } else {
    // Three rows of eight hold four grains (24 values; grain k's value c at 6k + c). For each
    // pair of values (2m, 2m + 1) one register gathers the four grains' (value 2m of grains
    // 0-3, then value 2m + 1): a two-source permute from the first two rows, then the lanes
    // from the third put in with a masked one. The two four-grain halves' registers then give
    // each value's eight lanes by 256-bit halves.
    struct Plan {
      long long from01[3][8], from2[3][8];
      unsigned char third[3];
    };
    static constexpr Plan plan = [] {
      Plan p{};
      for (int m = 0; m < 3; ++m) {
        p.third[m] = 0;
        for (int lane = 0; lane < 8; ++lane) {
          const int at = 6 * (lane % 4) + 2 * m + lane / 4;
          p.from01[m][lane] = at < 16 ? at : 0;
          p.from2[m][lane] = at >= 16 ? at - 16 : 0;
          if (at >= 16) p.third[m] |= static_cast<unsigned char>(1u << lane);
        }
      }
      return p;
    }();
      __m512d pairs[2][3];  // [four-grain half][values 2m, 2m + 1]
      for (int half = 0; half < 2; ++half) {
        const __m512d r0 = _mm512_loadu_pd(rows + 24 * half);
        const __m512d r1 = _mm512_loadu_pd(rows + 24 * half + 8);
        const __m512d r2 = _mm512_loadu_pd(rows + 24 * half + 16);
        for (int m = 0; m < 3; ++m) {
          const __m512d first = _mm512_permutex2var_pd(r0, _mm512_loadu_si512(plan.from01[m]), r1);
          pairs[half][m] = _mm512_mask_permutexvar_pd(first, plan.third[m],
                                                      _mm512_loadu_si512(plan.from2[m]), r2);
        }
      }
      for (int m = 0; m < 3; ++m) {
        column(2 * m, _mm512_shuffle_f64x2(pairs[0][m], pairs[1][m], 0b01000100));
        column(2 * m + 1, _mm512_shuffle_f64x2(pairs[0][m], pairs[1][m], 0b11101110));
      }
  }
}
#else
#define DEM_TRANSPOSE_IN_REGISTERS 0
#endif

template <int kWidth, std::size_t kCapacity>
void transpose_rows(const double* from, std::size_t size, double (&to)[kWidth][kCapacity]) {
  std::size_t q = 0;
#if DEM_TRANSPOSE_IN_REGISTERS
  if constexpr (kWidth == 12 || kWidth == 6)
    for (; q + 8 <= size; q += 8)
      transpose_eight<kWidth>(from + q * kWidth, [&](int c, __m512d v) { _mm512_storeu_pd(&to[c][q], v); });
#endif
  transpose_rows_scalar(from, size, to, q);
}

}  // namespace dem
