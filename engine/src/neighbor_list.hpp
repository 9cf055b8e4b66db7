// Which pairs of grains may touch: cells plus a Verlet list with a skin. Knows nothing of
// forces. The channel is periodic in x, bounded in y, and unbounded in z (the top is open):
// cells are kept as a sorted list of the occupied ones, so memory and time grow with the
// number of grains, never with how high they fly.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <vector>

#include "dem/simulation.hpp"

namespace dem {

// The cells the channel is cut into, of side about `side`: nx along the period and ny across
// (each at least 1, sized to tile L and W exactly), and layers of height `side` up from a floor
// the caller chooses. The neighbour list's build and cell_order both index cells through it. A
// position past the period or a wall (x = L by rounding, a grain pressed into a wall) falls in
// the edge cell.
struct CellGrid {
  CellGrid(double length, double width, double side)
      : nx(std::max<std::int64_t>(1, static_cast<std::int64_t>(length / side))),
        ny(std::max<std::int64_t>(1, static_cast<std::int64_t>(width / side))),
        cell(side),
        cx(length / static_cast<double>(nx)),
        cy(width / static_cast<double>(ny)) {}
  std::int64_t nx, ny;
  double cell;    // the side asked for, and the layers' height
  double cx, cy;  // the sides along x and y
  std::int64_t ix_of(double x) const {
    return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(x / cx)), 0, nx - 1);
  }
  std::int64_t iy_of(double y) const {
    return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(y / cy)), 0, ny - 1);
  }
  // Not clamped: the layer of a grain above z_min, counted from z_min.
  std::int64_t iz_of(double z, double z_min) const {
    return static_cast<std::int64_t>(std::floor((z - z_min) / cell));
  }
};

// The grains' indices in cell order: cells of side about `cell` taken
// across the channel first (y), then up (z), then along it (x), ties by index. Grains stored in
// this order have their partners close by in memory, and the contiguous ranges the threads own
// are slabs across the channel (their shared boundary is the smallest plane of the channel,
// H x L, and each holds the same mix of dense bed and dilute gas).
std::vector<std::uint32_t> cell_order(const GrainArrays& g, double length, double width, double cell);

class NeighborList {
 public:
  // `threads`: how many OpenMP threads a build may use (the list does not depend on it).
  NeighborList(double length, double width, double skin, unsigned threads = 1)
      : length_(length), width_(width), skin_(skin), threads_(threads) {}

  // Lists the pairs i < j with |r_ij| < R_i + R_j + skin. The previous list stays readable
  // through previous_*() until the next build, so contact history can be carried over.
  // The list (its pairs and their order) must stay a function of the positions and radii it is
  // built from: resuming a checkpoint rebuilds it from the saved reference positions and
  // relies on getting the same list as the run that saved it (checkpoint.hpp).
  void build(const GrainArrays& g);

  // Positions at the last build: once some grain is more than half the skin from where a
  // common translation along x would have taken it, a pair outside the list may touch (the
  // simulation measures that in its drift).
  std::span<const double> x_at_build() const { return x_at_build_; }
  std::span<const double> y_at_build() const { return y_at_build_; }
  std::span<const double> z_at_build() const { return z_at_build_; }
  // Rebuilds the list a checkpoint saved: built from `at_build` (the saved reference positions
  // and the radii), and counted as `builds` builds so far.
  void restore(const GrainArrays& at_build, std::uint64_t builds) {
    build(at_build);
    builds_ = builds;
  }

  // Compressed rows: partners of i are partners()[offsets()[i] .. offsets()[i+1]), sorted, > i.
  std::span<const std::uint32_t> offsets() const { return offsets_; }
  std::span<const std::uint32_t> partners() const { return partners_; }
  // The row (the lower grain i) of each pair, aligned with partners(): lets the force loop run
  // over pairs in blocks that span rows.
  std::span<const std::uint32_t> pair_rows() const { return pair_rows_; }
  std::span<const std::uint32_t> previous_offsets() const { return previous_offsets_; }
  std::span<const std::uint32_t> previous_partners() const { return previous_partners_; }
  std::uint64_t builds() const { return builds_; }
  // What the last build visited (its cell scan; the sort and the rows are O(N + pairs)).
  NeighborBuildWork last_build_work() const { return work_; }
  // The skin of the list built last; set_skin takes effect at the next build (the simulation
  // adapts it, Scene::neighbor_skin_min: the list's pairs change, no contact does).
  double skin() const { return skin_; }
  void set_skin(double skin) { skin_ = skin; }
  std::size_t bytes() const;  // held, scratch included
  // Frees the previous list once the contact history has been carried over from it.
  void release_previous() {
    std::vector<std::uint32_t>().swap(previous_offsets_);
    std::vector<std::uint32_t>().swap(previous_partners_);
  }
  // Grains whose centre was, at the last build, within R + skin of the plane z = 0 (wall 0),
  // y = 0 (1) or y = W (2), ascending: until the next build only they can touch that wall.
  std::span<const std::uint32_t> near_wall(int wall) const { return near_wall_[wall]; }

 private:
  double length_, width_, skin_;
  unsigned threads_ = 1;
  std::vector<std::uint32_t> offsets_, partners_, pair_rows_, previous_offsets_, previous_partners_;
  PageIsolatedVector<double> x_at_build_, y_at_build_, z_at_build_;  // read beside the columns in the kicks
  std::uint64_t builds_ = 0;
  NeighborBuildWork work_;
  // Scratch, kept to avoid reallocating at every build.
  std::vector<std::uint64_t> keys_;
  std::vector<std::uint32_t> order_, cell_start_, row_count_;
  std::vector<std::uint64_t> cell_keys_;
  std::vector<std::uint32_t> layer_begins_;  // first cell of each z layer, and the end
  // The grains' centres and radii in cell order (order_), D: four columns of N + 8.
  std::vector<double> sorted_;
  // Per thread of a build: the pairs it found, and for one z layer and the next, by column
  // (x, y), the first grain of the layer's cells at that column or after (two grids per thread).
  std::vector<std::vector<std::pair<std::uint32_t, std::uint32_t>>> thread_pairs_;
  std::vector<std::vector<std::uint32_t>> thread_grids_;
  std::vector<std::uint32_t> near_wall_[3];
};

}  // namespace dem
