// The periodic direction x of the scene (period L): every place that takes a separation or
// moves a grain across the seam goes through these, so they agree to the last bit. T is a
// double or eight of them (lanes.hpp: the kick/drift pass), with the same operations.
#pragma once

#include "lanes.hpp"

namespace dem {

// The nearest image of a separation dx = x_i - x_j of two positions in [0, L): at most one
// period away, so one comparison each way does what dx - L round(dx / L) does.
template <typename T>
inline T nearest_image(T dx, double period) {
  const double half = 0.5 * period;
  return dx + select(dx > half, splat<T>(-period), select(dx < -half, splat<T>(period), T{}));
}

// A position moved by less than one period, brought back into [0, L).
template <typename T>
inline T wrap_into_period(T x, double period) {
  return select(x >= period, x - period, select(x < 0.0, x + period, x));
}

}  // namespace dem
