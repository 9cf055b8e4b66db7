#include "neighbor_list.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

namespace dem {

void NeighborList::build(const GrainArrays& g) {
  const std::size_t n = g.size();
  ++builds_;
  x_at_build_ = g.x;
  y_at_build_ = g.y;
  z_at_build_ = g.z;
  previous_offsets_.swap(offsets_);
  previous_partners_.swap(partners_);

  double r_max = 0;
  double z_min = 0;
  for (std::size_t i = 0; i < n; ++i) {
    r_max = std::max(r_max, g.radius[i]);
    z_min = std::min(z_min, g.z[i]);
  }
  const double cell = 2 * r_max + skin_;
  const std::int64_t nx = std::max<std::int64_t>(1, static_cast<std::int64_t>(length_ / cell));
  const std::int64_t ny = std::max<std::int64_t>(1, static_cast<std::int64_t>(width_ / cell));
  const double cx = length_ / static_cast<double>(nx), cy = width_ / static_cast<double>(ny);
  auto ix_of = [&](double x) { return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(x / cx)), 0, nx - 1); };
  auto iy_of = [&](double y) { return std::clamp<std::int64_t>(static_cast<std::int64_t>(std::floor(y / cy)), 0, ny - 1); };
  auto iz_of = [&](double z) { return static_cast<std::int64_t>(std::floor((z - z_min) / cell)); };
  auto key_of = [&](std::int64_t ix, std::int64_t iy, std::int64_t iz) {
    return static_cast<std::uint64_t>((iz * ny + iy) * nx + ix);
  };

  // Sort grains by cell; occupied cells become runs of equal keys.
  keys_.resize(n);
  order_.resize(n);
  for (std::size_t i = 0; i < n; ++i) keys_[i] = key_of(ix_of(g.x[i]), iy_of(g.y[i]), iz_of(g.z[i]));
  std::iota(order_.begin(), order_.end(), 0u);
  std::sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
    return keys_[a] != keys_[b] ? keys_[a] < keys_[b] : a < b;
  });
  cell_keys_.clear();
  cell_start_.clear();
  for (std::size_t k = 0; k < n; ++k) {
    const std::uint64_t key = keys_[order_[k]];
    if (cell_keys_.empty() || cell_keys_.back() != key) {
      cell_keys_.push_back(key);
      cell_start_.push_back(static_cast<std::uint32_t>(k));
    }
  }
  cell_start_.push_back(static_cast<std::uint32_t>(n));

  // Distinct neighbour columns in x and rows in y (fewer than three cells must not be visited twice).
  pairs_.clear();
  pairs_.reserve(partners_.capacity() + partners_.capacity() / 8);  // about the last list's size
  const std::size_t cells = cell_keys_.size();
  for (std::size_t c = 0; c < cells; ++c) {
    const std::uint64_t key = cell_keys_[c];
    const std::int64_t ix = static_cast<std::int64_t>(key % nx);
    const std::int64_t iy = static_cast<std::int64_t>((key / nx) % ny);
    const std::int64_t iz = static_cast<std::int64_t>(key / (nx * ny));
    std::int64_t xs[3], ys[3];
    int count_x = 0, count_y = 0;
    for (int d = -1; d <= 1; ++d) {
      const std::int64_t jx = (ix + d + nx) % nx;
      if (std::find(xs, xs + count_x, jx) == xs + count_x) xs[count_x++] = jx;
      const std::int64_t jy = iy + d;
      if (jy >= 0 && jy < ny) ys[count_y++] = jy;
    }
    for (std::int64_t jz = iz - 1; jz <= iz + 1; ++jz) {
      if (jz < 0) continue;
      for (int a = 0; a < count_y; ++a)
        for (int b = 0; b < count_x; ++b) {
          const std::uint64_t other = key_of(xs[b], ys[a], jz);
          if (other < key) continue;  // each pair of cells once
          const auto it = std::lower_bound(cell_keys_.begin(), cell_keys_.end(), other);
          if (it == cell_keys_.end() || *it != other) continue;
          const std::size_t d = static_cast<std::size_t>(it - cell_keys_.begin());
          for (std::uint32_t p = cell_start_[c]; p < cell_start_[c + 1]; ++p) {
            const std::uint32_t i = order_[p];
            for (std::uint32_t q = (d == c ? p + 1 : cell_start_[d]); q < cell_start_[d + 1]; ++q) {
              const std::uint32_t j = order_[q];
              double dx = g.x[i] - g.x[j];
              dx -= length_ * std::round(dx / length_);
              const double dy = g.y[i] - g.y[j], dz = g.z[i] - g.z[j];
              const double reach = g.radius[i] + g.radius[j] + skin_;
              if (dx * dx + dy * dy + dz * dz < reach * reach)
                pairs_.emplace_back(std::min(i, j), std::max(i, j));
            }
          }
        }
    }
  }

  // Rows by the lower index, partners sorted: a counting sort, then each row sorted.
  row_count_.assign(n + 1, 0);
  for (const auto& [i, j] : pairs_) ++row_count_[i + 1];
  offsets_.resize(n + 1);
  std::partial_sum(row_count_.begin(), row_count_.end(), offsets_.begin());
  partners_.resize(pairs_.size());
  std::copy(offsets_.begin(), offsets_.end() - 1, row_count_.begin());
  for (const auto& [i, j] : pairs_) partners_[row_count_[i]++] = j;
  pair_rows_.resize(partners_.size());
  for (std::size_t i = 0; i < n; ++i) {
    std::sort(partners_.begin() + offsets_[i], partners_.begin() + offsets_[i + 1]);
    std::fill(pair_rows_.begin() + offsets_[i], pair_rows_.begin() + offsets_[i + 1],
              static_cast<std::uint32_t>(i));
  }

  // The scratch of a build is half the list's memory again: give it back (a rebuild every few
  // dozen steps reallocates it at a cost the build itself dwarfs).
  for (auto* v : {&order_, &row_count_, &cell_start_}) std::vector<std::uint32_t>().swap(*v);
  for (auto* v : {&keys_, &cell_keys_}) std::vector<std::uint64_t>().swap(*v);
  decltype(pairs_)().swap(pairs_);

  // A grain moves less than half the skin before the next build: farther than R + skin/2 from
  // a wall now, it cannot touch it before then. The margin is a whole skin.
  for (auto& near : near_wall_) near.clear();
  for (std::uint32_t i = 0; i < n; ++i) {
    const double reach = g.radius[i] + skin_;
    if (g.z[i] < reach) near_wall_[0].push_back(i);
    if (g.y[i] < reach) near_wall_[1].push_back(i);
    if (width_ - g.y[i] < reach) near_wall_[2].push_back(i);
  }
}

std::size_t NeighborList::bytes() const {
  std::size_t bytes = 0;
  auto add = [&bytes](const auto&... v) {
    ((bytes += v.capacity() * sizeof(typename std::decay_t<decltype(v)>::value_type)), ...);
  };
  add(offsets_, partners_, pair_rows_, previous_offsets_, previous_partners_, x_at_build_, y_at_build_,
      z_at_build_, keys_, order_, cell_start_, row_count_, cell_keys_, pairs_, near_wall_[0],
      near_wall_[1], near_wall_[2]);
  return bytes;
}

}  // namespace dem
