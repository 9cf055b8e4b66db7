// Eight grains' values in one vector (GCC/clang vector extensions: AVX-512 registers, or two
// to four narrower ones on other builds), and the helpers that arithmetic is written with
// once, for eight grains or for one (T = Lanes8 or double, the lanes doing exactly the scalar
// operations: the same bits either way). The kick/drift pass (Simulation::step), the periodic
// seam (periodic.hpp) and the neighbour list's scan (keep_lanes) use them.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

#if defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512DQ__)
#include <immintrin.h>
#endif

namespace dem {

typedef double Lanes8 __attribute__((vector_size(64)));
typedef std::int64_t Mask8 __attribute__((vector_size(64)));
template <typename T>
constexpr bool kIsLanes = std::is_same_v<T, Lanes8>;
template <typename T>
inline T load_as(const double* at) {
  if constexpr (kIsLanes<T>) {
    T v;
    std::memcpy(&v, at, sizeof v);
    return v;
  } else {
    return *at;
  }
}
template <typename T>
inline void store_as(double* at, T v) {
  if constexpr (kIsLanes<T>)
    std::memcpy(at, &v, sizeof v);
  else
    *at = v;
}
template <typename T>
inline T splat(double v) {
  if constexpr (kIsLanes<T>)
    return T{v, v, v, v, v, v, v, v};
  else
    return v;
}
// m ? a : b, lane by lane (m a comparison's result: all bits set where true).
template <typename M, typename T>
inline T select(M m, T a, T b) {
  if constexpr (kIsLanes<T>)
    return reinterpret_cast<T>((reinterpret_cast<Mask8>(a) & m) | (reinterpret_cast<Mask8>(b) & ~m));
  else
    return m ? a : b;
}
template <typename T>
inline auto finite(T v) {
  if constexpr (kIsLanes<T>)
    return (v - v) == Lanes8{};  // inf - inf and NaN - NaN are NaN
  else
    return std::isfinite(v);
}

// Writes, in lane order, the indices of the lanes where `m` is set, from index[0..8), to out
// (which has room for eight), and returns how many: a compressing store where AVX-512 has one,
// else the lanes' bits and a loop over the set ones (no dependency from one lane to the next).
inline unsigned keep_lanes(Mask8 m, const std::uint32_t* index, std::uint32_t* out) {
#if defined(__AVX512F__) && defined(__AVX512VL__) && defined(__AVX512DQ__)
  const __mmask8 bits = _mm512_movepi64_mask(reinterpret_cast<__m512i>(m));
  __m256i indices;
  std::memcpy(&indices, index, sizeof indices);
  _mm256_mask_compressstoreu_epi32(out, bits, indices);
  return static_cast<unsigned>(__builtin_popcount(bits));
#else
  unsigned bits = 0;
  for (int l = 0; l < 8; ++l) bits |= static_cast<unsigned>(m[l] != 0) << l;
  unsigned count = 0;
  for (; bits != 0; bits &= bits - 1) out[count++] = index[__builtin_ctz(bits)];
  return count;
#endif
}

}  // namespace dem
