// A reproducible random stream: the same seed gives the same numbers on every platform
// (std::uniform_real_distribution is not specified bit for bit).
#pragma once

#include <cstdint>
#include <random>

namespace dem {

class RandomStream {
 public:
  explicit RandomStream(std::uint64_t seed) : engine_(seed) {}
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::mt19937_64 engine_;
};

}  // namespace dem
