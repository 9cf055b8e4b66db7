#include "neighbor_list.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <numeric>

#include "grain_runs.hpp"
#include "lanes.hpp"
#include "periodic.hpp"

#ifdef _OPENMP
#include <omp.h>
#endif

namespace dem {

void NeighborList::build(const GrainArrays& g) {
  const std::size_t n = g.size();
  ++builds_;
  previous_offsets_.swap(offsets_);
  previous_partners_.swap(partners_);

  // The passes over all grains run on the build's threads (grain_runs.hpp; run by the main
  // thread alone, they were a fifth of a dilute flow's build on two threads).
  const unsigned grain_parts = grain_runs(threads_, n);
  auto over_grains = [&](auto&& body) { over_grain_runs(grain_parts, n, body); };
  x_at_build_.resize(n), y_at_build_.resize(n), z_at_build_.resize(n);
  std::vector<double> part_r_max(grain_parts, 0.0), part_z_min(grain_parts, 0.0);
  over_grains([&](unsigned t, std::size_t from, std::size_t to) {
    double r = 0, zm = 0;
    for (std::size_t i = from; i < to; ++i) {
      x_at_build_[i] = g.x[i], y_at_build_[i] = g.y[i], z_at_build_[i] = g.z[i];
      r = std::max(r, g.radius[i]);
      zm = std::min(zm, g.z[i]);
    }
    part_r_max[t] = r, part_z_min[t] = zm;
  });
  double r_max = 0;
  double z_min = 0;
  for (unsigned t = 0; t < grain_parts; ++t) r_max = std::max(r_max, part_r_max[t]), z_min = std::min(z_min, part_z_min[t]);
  // Layers from the base (or the lowest grain, if one is below it), without an upper bound.
  const CellGrid cell_grid(length_, width_, 2 * r_max + skin_);
  const std::int64_t nx = cell_grid.nx, ny = cell_grid.ny;
  auto key_of = [&](std::int64_t ix, std::int64_t iy, std::int64_t iz) {
    return static_cast<std::uint64_t>((iz * ny + iy) * nx + ix);
  };

  // Sort grains by cell; occupied cells become runs of equal keys. Key and index packed in one
  // integer when the key fits in 32 bits (always, short of grains a billion diameters up): a
  // plain integer sort, several times faster than comparing through the keys.
  keys_.resize(n);
  order_.resize(n);
  std::vector<std::uint64_t> part_key_max(grain_parts, 0);
  over_grains([&](unsigned t, std::size_t from, std::size_t to) {
    std::uint64_t most = 0;
    for (std::size_t i = from; i < to; ++i) {
      keys_[i] =
          key_of(cell_grid.ix_of(g.x[i]), cell_grid.iy_of(g.y[i]), cell_grid.iz_of(g.z[i], z_min));
      most = std::max(most, keys_[i]);
    }
    part_key_max[t] = most;
  });
  const std::uint64_t key_max = *std::max_element(part_key_max.begin(), part_key_max.end());
  if (key_max < (std::uint64_t{1} << 32)) {
    // A stable radix sort of the packed values by their key, eight bits a pass and only the
    // passes key_max needs (two for a few tens of thousands of cells): from index order, so
    // equal keys stay in index order, as a sort of the packed values leaves them. std::sort
    // of the packed values took 6 % of a dilute flow's time (scene c rebuilds every 20 to 40
    // steps); this sort made the whole run 1.08x faster (docs/performance.md).
    std::vector<std::uint64_t> packed(n), sorted(n);
    for (std::size_t i = 0; i < n; ++i) packed[i] = keys_[i] << 32 | i;
    const int key_bits = std::bit_width(key_max);
    for (int shift = 32; shift < 32 + key_bits; shift += 8) {
      std::uint32_t start[257] = {};
      for (std::size_t k = 0; k < n; ++k) ++start[((packed[k] >> shift) & 255) + 1];
      for (int d = 0; d < 256; ++d) start[d + 1] += start[d];
      for (std::size_t k = 0; k < n; ++k) sorted[start[(packed[k] >> shift) & 255]++] = packed[k];
      packed.swap(sorted);
    }
    for (std::size_t k = 0; k < n; ++k) order_[k] = static_cast<std::uint32_t>(packed[k]);
    // The keys in cell order are the packed values' upper halves: read in order, not gathered.
    for (std::size_t k = 0; k < n; ++k) sorted[k] = packed[k] >> 32;
    keys_.swap(sorted);
  } else {
    std::iota(order_.begin(), order_.end(), 0u);
    std::sort(order_.begin(), order_.end(), [&](std::uint32_t a, std::uint32_t b) {
      return keys_[a] != keys_[b] ? keys_[a] < keys_[b] : a < b;
    });
    std::vector<std::uint64_t> in_order(n);
    for (std::size_t k = 0; k < n; ++k) in_order[k] = keys_[order_[k]];
    keys_.swap(in_order);
  }
  // keys_ is in cell order from here on. The occupied cells: runs of equal keys, counted first
  // so that each array is allocated once.
  auto starts_cell = [&](std::size_t k) { return k == 0 || keys_[k] != keys_[k - 1]; };
  std::size_t occupied = 0;
  for (std::size_t k = 0; k < n; ++k) occupied += starts_cell(k);
  cell_keys_.resize(occupied);
  cell_start_.resize(occupied + 1);
  for (std::size_t k = 0, c = 0; k < n; ++k)
    if (starts_cell(k)) cell_keys_[c] = keys_[k], cell_start_[c++] = static_cast<std::uint32_t>(k);
  cell_start_[occupied] = static_cast<std::uint32_t>(n);

  // Each pair of cells once: a cell meets the cells of larger key, which are in its own layer
  // (z) or the next one. The two layers are looked up in dense (x, y) grids of where their
  // grains begin, O(1) per row of neighbours and memory of one layer whatever the height
  // grains fly to.
  // Threads take contiguous runs of cells (balanced by their work, below), each with its own
  // grids and pairs; the rows below sort each row's partners, so the list is the same whatever
  // the number of threads.
  const std::size_t layer_size = static_cast<std::size_t>(nx * ny);
  const std::size_t cells = cell_keys_.size();
  auto layer_of = [&](std::size_t c) { return static_cast<std::int64_t>(cell_keys_[c] / layer_size); };
  // The keys are sorted: a layer begins at the first key past the last layer's, one division
  // a layer instead of two a cell (a fast dilute flow holds thousands of cells and rebuilds
  // every few dozen steps).
  layer_begins_.clear();
  for (std::uint64_t c = 0, next_layer_key = 0; c < cells; ++c)
    if (cell_keys_[c] >= next_layer_key) {
      layer_begins_.push_back(static_cast<std::uint32_t>(c));
      next_layer_key = (cell_keys_[c] / layer_size + 1) * layer_size;
    }
  layer_begins_.push_back(static_cast<std::uint32_t>(cells));
  const std::size_t layers = layer_begins_.size() - 1;
  const unsigned parts = static_cast<unsigned>(std::clamp<std::size_t>(threads_, 1, std::max<std::size_t>(cells, 1)));
  // Part t: cells [first[t], first[t + 1]) (whole layers or not), cut where the work of the
  // cells before reaches t / parts of the whole. A cell of c grains costs about c^2 (its
  // grains against candidates as dense as it is): a dense layer costs several times what a
  // dilute one does per grain, and a fast dilute flow holds most of its grains in a few dense
  // layers at the base, so whole layers cut by grains left one part with twice the other's
  // work (scene c: 0.037 s and 0.017 s of scans; by c^2, 0.056 and 0.058 s;
  // docs/performance.md, seventeenth session).
  std::vector<std::size_t> first(parts + 1, cells);
  first[0] = 0;
  if (parts > 1) {
    double all = 0;
    auto cell_work = [&](std::size_t c) {
      const double grains = cell_start_[c + 1] - cell_start_[c];
      return grains * grains;
    };
    for (std::size_t c = 0; c < cells; ++c) all += cell_work(c);
    double before = 0;
    std::size_t c = 0;
    for (unsigned t = 1; t < parts; ++t) {
      const double target = all * t / parts;
      while (c < cells && before < target) before += cell_work(c++);
      first[t] = c;
    }
  }
  // The grains' centres and radii in cell order, as columns: a row of cells is a run of these,
  // so the scan loads its candidates eight at a time where they lie, rather than through
  // order_ (grains are stored in another cell order, Simulation's, so order_ jumps about
  // memory). Eight more at the end (and in order_), which the scan's last loads read and its
  // masks drop.
  // One allocation for the four columns.
  sorted_.assign(4 * (n + 8), 0.0);
  double* const sorted_x = sorted_.data();
  double* const sorted_y = sorted_x + (n + 8);
  double* const sorted_z = sorted_y + (n + 8);
  double* const sorted_r = sorted_z + (n + 8);
  order_.resize(n + 8, 0);
  over_grains([&](unsigned, std::size_t from, std::size_t to) {
    for (std::size_t p = from; p < to; ++p) {
      const std::uint32_t i = order_[p];
      sorted_x[p] = g.x[i], sorted_y[p] = g.y[i], sorted_z[p] = g.z[i], sorted_r[p] = g.radius[i];
    }
  });
  thread_pairs_.resize(parts);
  thread_grids_.resize(2 * parts);
  std::vector<NeighborBuildWork> thread_work(parts);
  const std::size_t expected = partners_.capacity() + partners_.capacity() / 8;  // about the last list
  auto scan = [&](unsigned t) {
    // The thread's pairs in a vector of its own while it scans (handed back at the end): the
    // vectors of thread_pairs_ sit side by side, and their ends, written at every pair, would
    // share a cache line between the threads.
    std::vector<std::pair<std::uint32_t, std::uint32_t>> pairs;
    pairs.swap(thread_pairs_[t]);
    std::vector<std::uint32_t>* const grid = &thread_grids_[2 * t];
    pairs.clear();
    pairs.reserve(expected / parts + 64);
    grid[0].resize(layer_size + 1);
    grid[1].resize(layer_size + 1);
    // Counted per layer and per cell, never per pair.
    NeighborBuildWork work{0, 0};
    // A layer's grid, for its visit: at each column (x, y) of the layer, the first grain (in
    // cell order) of the layer's cells at that column or after it, and the layer's end at
    // layer_size. The cells of a row's consecutive columns are consecutive keys, so their
    // grains are one run: [grid[column], grid[last column + 1]), empty where no grain is.
    auto fill = [&](std::vector<std::uint32_t>& g_, std::size_t from, std::size_t to, std::uint64_t base) {
      std::uint32_t* const out = g_.data();
      std::size_t column = 0;
      for (std::size_t c = from; c < to; ++c)
        for (const std::size_t at = cell_keys_[c] - base; column <= at;) out[column++] = cell_start_[c];
      for (const std::uint32_t end = cell_start_[to]; column <= layer_size;) out[column++] = end;
    };
    // The columns of the cells a cell meets in a row, as intervals [lo, hi] (two where the
    // row wraps around the period; all columns with fewer than three, none visited twice).
    struct Columns {
      std::uint32_t lo[2], hi[2];
      int count;
    };
    const auto nx32 = static_cast<std::uint32_t>(nx);
    auto columns_of = [nx32](std::uint32_t ix) {
      if (nx32 < 3) return Columns{{0, 0}, {nx32 - 1, 0}, 1};
      if (ix == 0) return Columns{{0, nx32 - 1}, {1, nx32 - 1}, 2};
      if (ix == nx32 - 1) return Columns{{nx32 - 2, 0}, {nx32 - 1, 0}, 2};
      return Columns{{ix - 1, 0}, {ix + 1, 0}, 1};
    };
    const Mask8 lane = {0, 1, 2, 3, 4, 5, 6, 7};
    std::vector<std::uint32_t> hits;
    std::int64_t held[2] = {-1, -1};  // the layer each grid holds (none yet)
    if (first[t] >= first[t + 1]) return thread_pairs_[t].swap(pairs), void(thread_work[t] = work);
    // The layers that hold the part's cells: each entered whole, its cells of the part scanned.
    const std::size_t l_first = static_cast<std::size_t>(
        std::upper_bound(layer_begins_.begin(), layer_begins_.end() - 1, first[t]) - layer_begins_.begin() - 1);
    for (std::size_t l = l_first; l < layers && layer_begins_[l] < first[t + 1]; ++l) {
      const std::size_t layer_begin = layer_begins_[l], layer_end = layer_begins_[l + 1];
      const std::int64_t iz = layer_of(layer_begin);
      const std::size_t next_end =
          l + 1 < layers && layer_of(layer_end) == iz + 1 ? layer_begins_[l + 2] : layer_end;
      const std::uint64_t base = static_cast<std::uint64_t>(iz) * layer_size;
      // The layer's grid is the last layer's `above` when that was this one (the layers of a
      // flow are mostly consecutive): each layer's grid filled once.
      if (held[1] == iz) std::swap(grid[0], grid[1]), std::swap(held[0], held[1]);
      if (held[0] != iz) fill(grid[0], layer_begin, layer_end, base), held[0] = iz, work.cells += layer_size + 1;
      fill(grid[1], layer_end, next_end, base + layer_size);  // empty without a next layer
      held[1] = iz + 1, work.cells += layer_size + 1;
      ++work.layers;
      const std::uint32_t* const here = grid[0].data();
      const std::uint32_t* const above = grid[1].data();
      const std::size_t from = std::max(layer_begin, first[t]), to = std::min(layer_end, first[t + 1]);
      for (std::size_t c = from; c < to; ++c) {
        // 32-bit divisions (a layer has fewer than 2^32 cells): several times cheaper.
        const auto column = static_cast<std::uint32_t>(cell_keys_[c] - base);
        const std::uint32_t ix = column % nx32, iy = column / nx32;
        const Columns near = columns_of(ix);
        // Each pair of cells once: the cell meets the cells of larger key, in its own layer
        // (its own row's next columns and the next row) and in the next layer (three rows).
        // The runs of their grains, the empty ones dropped without a branch (in a dilute flow
        // most are empty); the cell's own grains and its row's next column are one run.
        std::uint32_t run_begin[9], run_end[9];  // 1 + 2 + 3 x 2 at most
        int runs = 0;
        auto add_row = [&](const std::uint32_t* g_, std::uint32_t row) {
          for (int k = 0; k < near.count; ++k) {
            const std::uint32_t b = g_[row * nx32 + near.lo[k]], e = g_[row * nx32 + near.hi[k] + 1];
            run_begin[runs] = b, run_end[runs] = e;
            runs += b != e;
          }
          work.cells += static_cast<std::uint64_t>(2 * near.count);
        };
        const std::uint32_t own_begin = cell_start_[c], own_end = cell_start_[c + 1];
        // With three columns or more, column 0 meets the last one, past the period's seam.
        const std::uint32_t run_own_end = ix + 1 < nx32 ? here[column + 2] : own_end;
        if (nx32 >= 3 && ix == 0) {
          const std::uint32_t b = here[column + nx32 - 1], e = here[column + nx32];
          run_begin[runs] = b, run_end[runs] = e;
          runs += b != e;
        }
        if (iy + 1 < static_cast<std::uint32_t>(ny)) add_row(here, iy + 1);
        for (std::uint32_t row = iy == 0 ? 0 : iy - 1; row <= iy + 1 && row < static_cast<std::uint32_t>(ny); ++row)
          add_row(above, row);
        std::size_t total = run_own_end - own_begin;
        for (int r = 0; r < runs; ++r) total += run_end[r] - run_begin[r];
        if (hits.size() < total + 8) hits.resize(2 * total + 8);
        // Each own grain against the candidates after it: the same arithmetic as one pair at a
        // time (so the same pairs), eight candidates a vector, the hits kept without a branch,
        // the lanes past a run's end masked.
        for (std::uint32_t a = own_begin; a < own_end; ++a) {
          const std::uint32_t i = order_[a];
          const Lanes8 xi = splat<Lanes8>(sorted_x[a]), yi = splat<Lanes8>(sorted_y[a]),
                       zi = splat<Lanes8>(sorted_z[a]), ri = splat<Lanes8>(sorted_r[a] + skin_);
          std::size_t found = 0;
          auto test_run = [&](std::uint32_t b, std::uint32_t e) {
            for (std::uint32_t q = b; q < e; q += 8) {
              const Lanes8 dx = nearest_image(xi - load_as<Lanes8>(&sorted_x[q]), length_);
              const Lanes8 dy = yi - load_as<Lanes8>(&sorted_y[q]), dz = zi - load_as<Lanes8>(&sorted_z[q]);
              const Lanes8 reach = ri + load_as<Lanes8>(&sorted_r[q]);
              const Mask8 hit = (dx * dx + dy * dy + dz * dz < reach * reach) &
                                (lane < static_cast<std::int64_t>(e - q));
              found += keep_lanes(hit, &order_[q], &hits[found]);
            }
          };
          test_run(a + 1, run_own_end);
          for (int r = 0; r < runs; ++r) test_run(run_begin[r], run_end[r]);
          for (std::size_t h = 0; h < found; ++h) pairs.emplace_back(std::min(i, hits[h]), std::max(i, hits[h]));
        }
      }
    }
    thread_pairs_[t].swap(pairs);
    thread_work[t] = work;
  };
#ifdef _OPENMP
  if (parts > 1) {
#pragma omp parallel num_threads(parts)
    scan(static_cast<unsigned>(omp_get_thread_num()));
  } else {
    scan(0);
  }
#else
  for (unsigned t = 0; t < parts; ++t) scan(t);
#endif

  work_ = {};
  for (const NeighborBuildWork& w : thread_work) work_.layers += w.layers, work_.cells += w.cells;

  // Rows by the lower index, partners sorted: a counting sort, then each row sorted.
  row_count_.assign(n + 1, 0);
  for (const auto& pairs : thread_pairs_)
    for (const auto& [i, j] : pairs) ++row_count_[i + 1];
  offsets_.resize(n + 1);
  std::partial_sum(row_count_.begin(), row_count_.end(), offsets_.begin());
  partners_.resize(offsets_[n]);
  std::copy(offsets_.begin(), offsets_.end() - 1, row_count_.begin());
  for (const auto& pairs : thread_pairs_)
    for (const auto& [i, j] : pairs) partners_[row_count_[i]++] = j;
  pair_rows_.resize(partners_.size());
  over_grains([&](unsigned, std::size_t from, std::size_t to) {
    for (std::size_t i = from; i < to; ++i) {
      std::sort(partners_.begin() + offsets_[i], partners_.begin() + offsets_[i + 1]);
      std::fill(pair_rows_.begin() + offsets_[i], pair_rows_.begin() + offsets_[i + 1],
                static_cast<std::uint32_t>(i));
    }
  });

  // The scratch of a build is half the list's memory again: give it back (a rebuild every few
  // dozen steps reallocates it at a cost the build itself dwarfs).
  for (auto* v : {&order_, &row_count_, &cell_start_, &layer_begins_}) std::vector<std::uint32_t>().swap(*v);
  std::vector<double>().swap(sorted_);
  for (auto& v : thread_grids_) std::vector<std::uint32_t>().swap(v);
  for (auto* v : {&keys_, &cell_keys_}) std::vector<std::uint64_t>().swap(*v);
  for (auto& v : thread_pairs_) std::vector<std::pair<std::uint32_t, std::uint32_t>>().swap(v);

  // A grain moves less than half the skin along y and z before the next build (the common
  // translation the rebuild test allows is along x, parallel to the walls): farther than
  // R + skin/2 from a wall now, it cannot touch it before then. The margin is a whole skin.
  for (auto& near : near_wall_) near.clear();
  for (std::uint32_t i = 0; i < n; ++i) {
    const double reach = g.radius[i] + skin_;
    if (g.z[i] < reach) near_wall_[0].push_back(i);
    if (g.y[i] < reach) near_wall_[1].push_back(i);
    if (width_ - g.y[i] < reach) near_wall_[2].push_back(i);
  }
}

std::vector<std::uint32_t> cell_order(const GrainArrays& g, double length, double width, double cell) {
  const std::size_t n = g.size();
  std::vector<std::uint32_t> order(n);
  std::iota(order.begin(), order.end(), 0u);
  if (n == 0) return order;
  double z_min = g.z[0], z_max = g.z[0];
  for (std::size_t i = 0; i < n; ++i) z_min = std::min(z_min, g.z[i]), z_max = std::max(z_max, g.z[i]);
  // Layers from the lowest grain; their count is a stride of the key, capped so it cannot overflow.
  const CellGrid cell_grid(length, width, cell);
  const std::int64_t nx = cell_grid.nx;
  const std::int64_t nz = static_cast<std::int64_t>(std::min((z_max - z_min) / cell, 1e9)) + 1;
  std::vector<std::uint64_t> key(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::int64_t ix = cell_grid.ix_of(g.x[i]), iy = cell_grid.iy_of(g.y[i]);
    const std::int64_t iz = std::clamp<std::int64_t>(cell_grid.iz_of(g.z[i], z_min), 0, nz - 1);
    key[i] = static_cast<std::uint64_t>((iy * nz + iz) * nx + ix);
  }
  std::stable_sort(order.begin(), order.end(), [&](std::uint32_t a, std::uint32_t b) { return key[a] < key[b]; });
  return order;
}

std::size_t NeighborList::bytes() const {
  std::size_t bytes = 0;
  auto add = [&bytes](const auto&... v) { ((bytes += held_bytes(v)), ...); };
  add(offsets_, partners_, pair_rows_, previous_offsets_, previous_partners_, x_at_build_, y_at_build_,
      z_at_build_, keys_, order_, cell_start_, row_count_, cell_keys_, layer_begins_, near_wall_[0],
      near_wall_[1], near_wall_[2], sorted_);
  for (const auto& v : thread_pairs_) add(v);
  for (const auto& v : thread_grids_) add(v);
  return bytes;
}

}  // namespace dem
