// The periodic direction x of the scene (period L): every place that takes a separation or
// moves a grain across the seam goes through these, so they agree to the last bit.
#pragma once

namespace dem {

// The nearest image of a separation dx = x_i - x_j of two positions in [0, L): at most one
// period away, so one comparison each way does what dx - L round(dx / L) does.
inline double nearest_image(double dx, double period) {
  const double half = 0.5 * period;
  return dx + (dx > half ? -period : (dx < -half ? period : 0.0));
}

// A position moved by less than one period, brought back into [0, L).
inline double wrap_into_period(double x, double period) {
  return x >= period ? x - period : (x < 0 ? x + period : x);
}

}  // namespace dem
