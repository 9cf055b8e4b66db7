// Eight grains' values in one vector (GCC/clang vector extensions: AVX-512 registers, or two
// to four narrower ones on other builds), and the helpers that arithmetic is written with
// once, for eight grains or for one (T = Lanes8 or double, the lanes doing exactly the scalar
// operations: the same bits either way). The kick/drift pass (Simulation::step) and the
// periodic seam (periodic.hpp) use them.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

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

}  // namespace dem
