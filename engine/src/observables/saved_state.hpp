// Reading and writing the observables' running state as arrays of doubles (dem::ObserverData,
// checkpoint.hpp). Integers and bools are stored as doubles, exact up to 2^53; every double is
// stored as is (NaN and -0 included), so that a restored state is bit for bit the saved one.
// Internal to engine/src/observables.
#pragma once

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/checkpoint.hpp"

namespace dem::observables::detail {

inline constexpr double kMaxExactInteger = 9007199254740992.0;  // 2^53

inline double encode_count(std::uint64_t n) {
  if (static_cast<double>(n) > kMaxExactInteger)
    throw std::overflow_error("observer state: integer too large for a double");
  return static_cast<double>(n);
}

// Reads back, in order, the values of one saved array; throws std::invalid_argument naming the
// array if it is missing, too short, too long or holds a count that is not an integer.
class SavedArray {
 public:
  SavedArray(const ObserverData& data, const std::string& name) : name_(name) {
    const auto it = data.find(name);
    if (it == data.end()) throw std::invalid_argument("observer state: no array " + name);
    values_ = &it->second;
  }

  std::size_t size() const { return values_->size(); }
  std::size_t left() const { return values_->size() - at_; }

  double real() {
    if (at_ >= values_->size())
      throw std::invalid_argument("observer state: array " + name_ + " is too short");
    return (*values_)[at_++];
  }
  std::uint64_t count() {
    const double d = real();
    if (!(d >= 0 && d <= kMaxExactInteger && std::floor(d) == d))
      throw std::invalid_argument("observer state: array " + name_ + " holds " + std::to_string(d) +
                                  " where a count is expected");
    return static_cast<std::uint64_t>(d);
  }
  long integer() {
    const double d = real();
    if (!(std::abs(d) <= kMaxExactInteger && std::floor(d) == d))
      throw std::invalid_argument("observer state: array " + name_ + " holds " + std::to_string(d) +
                                  " where an integer is expected");
    return static_cast<long>(d);
  }
  bool flag() { return count() != 0; }
  void reals(std::vector<double>& out, std::size_t n) {
    if (n > left()) throw std::invalid_argument("observer state: array " + name_ + " is too short");
    out.assign(values_->begin() + static_cast<std::ptrdiff_t>(at_),
               values_->begin() + static_cast<std::ptrdiff_t>(at_ + n));
    at_ += n;
  }
  // Every value read.
  void done() const {
    if (at_ != values_->size())
      throw std::invalid_argument("observer state: array " + name_ + " is too long");
  }

 private:
  std::string name_;
  const std::vector<double>* values_ = nullptr;
  std::size_t at_ = 0;
};

}  // namespace dem::observables::detail
