#include "dem/observables/volume.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>

namespace dem::observables {
namespace {

double cap(double r, double h) {
  h = std::clamp(h, 0.0, 2 * r);
  return std::numbers::pi * h * h * (3 * r - h) / 3;
}

// Area of the disc of radius a with u <= t: integral of 2 sqrt(a^2 - s^2) from -a to t.
double disc_below(double a, double t) {
  if (t <= -a) return 0;
  if (t >= a) return std::numbers::pi * a * a;
  return t * std::sqrt(a * a - t * t) + a * a * std::asin(t / a) + 0.5 * std::numbers::pi * a * a;
}

// 8-point Gauss-Legendre on [-1, 1].
constexpr std::array<double, 8> kNodes{-0.9602898564975363, -0.7966664774136267,
                                       -0.5255324099163290, -0.1834346424956498,
                                       0.1834346424956498,  0.5255324099163290,
                                       0.7966664774136267,  0.9602898564975363};
constexpr std::array<double, 8> kWeights{0.1012285362903763, 0.2223810344533745,
                                         0.3137066458778873, 0.3626837833783620,
                                         0.3626837833783620, 0.3137066458778873,
                                         0.2223810344533745, 0.1012285362903763};

}  // namespace

double sphere_slab_volume(double zc, double r, double z0, double z1) {
  if (z1 <= z0) return 0;
  const double bottom = zc - r;
  return cap(r, z1 - bottom) - cap(r, z0 - bottom);
}

double disc_strip_area(double a, double u0, double u1) {
  if (a <= 0 || u1 <= u0) return 0;
  return disc_below(a, u1) - disc_below(a, u0);
}

double sphere_prism_volume(double yc, double zc, double r, double y0, double y1, double z0,
                           double z1) {
  const double lo = std::max(z0, zc - r), hi = std::min(z1, zc + r);
  if (hi <= lo || y1 <= y0) return 0;
  const double u0 = y0 - yc, u1 = y1 - yc;
  // The whole disc is in the strip at every height: the slab volume, exactly.
  if (u0 <= -r && u1 >= r) return sphere_slab_volume(zc, r, lo, hi);
  if (u0 >= r || u1 <= -r) return 0;
  // Split [lo, hi] where a(z) = |u0| or |u1| (the disc's edge meets a side of the strip).
  std::array<double, 6> cuts{lo, hi, lo, lo, lo, lo};
  int count = 2;
  for (double u : {u0, u1}) {
    if (std::abs(u) < r) {
      const double s = std::sqrt(r * r - u * u);
      for (double z : {zc - s, zc + s})
        if (z > lo && z < hi) cuts[count++] = z;
    }
  }
  for (int a = 1; a < count; ++a)  // insertion sort of at most 6 values
    for (int b = a; b > 0 && cuts[b - 1] > cuts[b]; --b) std::swap(cuts[b - 1], cuts[b]);
  double volume = 0;
  for (int p = 0; p + 1 < count; ++p) {
    const double a = cuts[p], b = cuts[p + 1];
    if (b <= a) continue;
    const double mid = 0.5 * (a + b), half = 0.5 * (b - a);
    double sum = 0;
    for (std::size_t k = 0; k < kNodes.size(); ++k) {
      const double z = mid + half * kNodes[k];
      const double d = z - zc;
      const double radius = std::sqrt(std::max(0.0, r * r - d * d));
      sum += kWeights[k] * disc_strip_area(radius, u0, u1);
    }
    volume += half * sum;
  }
  return volume;
}

}  // namespace dem::observables
