// Which pairs of grains may touch: cells plus a Verlet list with a skin. Knows nothing of
// forces. The channel is periodic in x, bounded in y, and unbounded in z (the top is open):
// cells are kept as a sorted list of the occupied ones, so memory and time grow with the
// number of grains, never with how high they fly.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "dem/simulation.hpp"

namespace dem {

class NeighborList {
 public:
  NeighborList(double length, double width, double skin) : length_(length), width_(width), skin_(skin) {}

  // True once some grain has moved more than half the skin since the last build: only then can
  // a pair outside the list have come into contact.
  bool needs_rebuild(const GrainArrays& g) const;

  // Lists the pairs i < j with |r_ij| < R_i + R_j + skin. The previous list stays readable
  // through previous_*() until the next build, so contact history can be carried over.
  void build(const GrainArrays& g);

  // Compressed rows: partners of i are partners()[offsets()[i] .. offsets()[i+1]), sorted, > i.
  std::span<const std::uint32_t> offsets() const { return offsets_; }
  std::span<const std::uint32_t> partners() const { return partners_; }
  std::span<const std::uint32_t> previous_offsets() const { return previous_offsets_; }
  std::span<const std::uint32_t> previous_partners() const { return previous_partners_; }
  std::uint64_t builds() const { return builds_; }
  double skin() const { return skin_; }

 private:
  double length_, width_, skin_;
  std::vector<std::uint32_t> offsets_, partners_, previous_offsets_, previous_partners_;
  std::vector<double> x_at_build_, y_at_build_, z_at_build_;
  std::uint64_t builds_ = 0;
  // Scratch, kept to avoid reallocating at every build.
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> order_, cell_start_, row_count_;
  std::vector<std::uint64_t> cell_keys_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs_;
};

}  // namespace dem
