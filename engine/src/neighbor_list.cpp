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
  // (z) or the next one. The two layers are looked up in dense (x, y) grids of cell numbers,
  // O(1) per neighbour and memory of one layer whatever the height grains fly to.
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
  // The grains' centres and radii in cell order: a cell's grains are a run of these, so the
  // scan reads its candidates contiguously rather than through order_ (grains are stored in
  // another cell order, Simulation's, so order_ jumps about memory).
  sorted_.resize(n);
  over_grains([&](unsigned, std::size_t from, std::size_t to) {
    for (std::size_t p = from; p < to; ++p) {
      const std::uint32_t i = order_[p];
      sorted_[p] = {g.x[i], g.y[i], g.z[i], g.radius[i]};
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
    grid[0].assign(layer_size, kNoCell);
    grid[1].assign(layer_size, kNoCell);
    // Counted per layer and per cell, never per pair.
    NeighborBuildWork work{0, 2 * layer_size};
    // A layer's cells are entered in a grid (cell number at its (x, y) place) for the layer's
    // visit, then cleared: the grids are never swept whole.
    auto enter = [&](std::vector<std::uint32_t>& g_, std::size_t from, std::size_t to) {
      for (std::size_t c = from; c < to; ++c) g_[cell_keys_[c] % layer_size] = static_cast<std::uint32_t>(c);
    };
    auto clear = [&](std::vector<std::uint32_t>& g_, std::size_t from, std::size_t to) {
      for (std::size_t c = from; c < to; ++c) g_[cell_keys_[c] % layer_size] = kNoCell;
    };
    // One cell's candidates: its own grains first, then its neighbour cells' (their centres,
    // radii and indices, as columns), padded with eight that pass no test: a NaN x is enough
    // (the squared distance is then NaN), the other columns' stale values are never kept. (All
    // five padded cost a dilute flow's build, most of whose cells hold one grain, 40 stores a
    // cell.)
    std::vector<double> cx, cy, cz, cr;
    std::vector<std::uint32_t> ci, hits;
    auto test_cell = [&](std::size_t c, const std::uint32_t* near, int count) {
      std::size_t m = 0;
      auto append = [&](std::size_t d) {
        for (std::uint32_t p = cell_start_[d]; p < cell_start_[d + 1]; ++p, ++m)
          cx[m] = sorted_[p].x, cy[m] = sorted_[p].y, cz[m] = sorted_[p].z, cr[m] = sorted_[p].radius,
          ci[m] = order_[p];
      };
      std::size_t total = cell_start_[c + 1] - cell_start_[c];
      for (int k = 0; k < count; ++k) total += cell_start_[near[k] + 1] - cell_start_[near[k]];
      if (cx.size() < total + 8)
        for (auto* v : {&cx, &cy, &cz, &cr}) v->resize(2 * total + 8);
      if (ci.size() < total + 8) ci.resize(2 * total + 8), hits.resize(2 * total + 8);
      append(c);
      const std::size_t own = m;
      for (int k = 0; k < count; ++k) append(near[k]);
      for (std::size_t q = m; q < m + 8; ++q) cx[q] = std::numeric_limits<double>::quiet_NaN();
      // Each own grain against the candidates after it: the same arithmetic as one pair at a
      // time (so the same pairs), eight candidates a vector, the hits kept without a branch.
      for (std::size_t a = 0; a < own; ++a) {
        const std::uint32_t i = ci[a];
        const Lanes8 xi = splat<Lanes8>(cx[a]), yi = splat<Lanes8>(cy[a]), zi = splat<Lanes8>(cz[a]),
                     ri = splat<Lanes8>(cr[a] + skin_);
        std::size_t found = 0;
        for (std::size_t q = a + 1; q < m; q += 8) {
          const Lanes8 dx = nearest_image(xi - load_as<Lanes8>(&cx[q]), length_);
          const Lanes8 dy = yi - load_as<Lanes8>(&cy[q]), dz = zi - load_as<Lanes8>(&cz[q]);
          const Lanes8 reach = ri + load_as<Lanes8>(&cr[q]);
          const Mask8 hit = dx * dx + dy * dy + dz * dz < reach * reach;
          found += keep_lanes(hit, &ci[q], &hits[found]);
        }
        for (std::size_t h = 0; h < found; ++h) pairs.emplace_back(std::min(i, hits[h]), std::max(i, hits[h]));
      }
    };
    if (first[t] >= first[t + 1]) return thread_pairs_[t].swap(pairs), void(thread_work[t] = work);
    // The layers that hold the part's cells: each entered whole, its cells of the part scanned.
    const std::size_t l_first = static_cast<std::size_t>(
        std::upper_bound(layer_begins_.begin(), layer_begins_.end() - 1, first[t]) - layer_begins_.begin() - 1);
    for (std::size_t l = l_first; l < layers && layer_begins_[l] < first[t + 1]; ++l) {
      const std::size_t layer_begin = layer_begins_[l], layer_end = layer_begins_[l + 1];
      const std::int64_t iz = layer_of(layer_begin);
      const std::size_t next_end =
          l + 1 < layers && layer_of(layer_end) == iz + 1 ? layer_begins_[l + 2] : layer_end;
      enter(grid[0], layer_begin, layer_end);
      enter(grid[1], layer_end, next_end);
      ++work.layers;
      work.cells += 2 * (next_end - layer_begin);  // entered, then cleared
      const std::size_t from = std::max(layer_begin, first[t]), to = std::min(layer_end, first[t + 1]);
      for (std::size_t c = from; c < to; ++c) {
        const std::uint64_t key = cell_keys_[c];
        // 32-bit divisions (a layer has fewer than 2^32 cells): several times cheaper.
        const auto column = static_cast<std::uint32_t>(key % layer_size);
        const std::int64_t ix = column % static_cast<std::uint32_t>(nx);
        const std::int64_t iy = column / static_cast<std::uint32_t>(nx);
        // Distinct neighbour columns in x and rows in y (with fewer than three cells across, a
        // cell must not be visited twice).
        std::int64_t cx3[3], cy3[3];
        int ncx = 0, ncy = 0;
        for (int d = -1; d <= 1; ++d) {
          const std::int64_t jx = ix + d < 0 ? nx - 1 : ix + d >= nx ? ix + d - nx : ix + d;
          if (std::find(cx3, cx3 + ncx, jx) == cx3 + ncx) cx3[ncx++] = jx;
          const std::int64_t jy = iy + d;
          if (jy >= 0 && jy < ny) cy3[ncy++] = jy;
        }
        work.cells += static_cast<std::uint64_t>(2 * ncy * ncx);
        // The occupied neighbour cells first, without a branch per cell (in a dilute flow most
        // are empty, and the branch was unpredictable), then their tests, in the same order.
        std::uint32_t near[18];
        int count = 0;
        for (int layer = 0; layer < 2; ++layer) {
          const std::uint32_t* const lg = grid[layer].data();
          for (int a = 0; a < ncy; ++a)
            for (int b = 0; b < ncx; ++b) {
              const std::uint32_t d = lg[static_cast<std::size_t>(cy3[a] * nx + cx3[b])];
              near[count] = d;
              // each pair of cells once (the cell itself is its first candidates)
              count += d != kNoCell && (layer == 1 || d > c);
            }
        }
        test_cell(c, near, count);
      }
      clear(grid[0], layer_begin, layer_end);
      clear(grid[1], layer_end, next_end);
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
  std::vector<Centre>().swap(sorted_);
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
  auto add = [&bytes](const auto&... v) {
    ((bytes += v.capacity() * sizeof(typename std::decay_t<decltype(v)>::value_type)), ...);
  };
  add(offsets_, partners_, pair_rows_, previous_offsets_, previous_partners_, x_at_build_, y_at_build_,
      z_at_build_, keys_, order_, cell_start_, row_count_, cell_keys_, layer_begins_, near_wall_[0],
      near_wall_[1], near_wall_[2], sorted_);
  for (const auto& v : thread_pairs_) add(v);
  for (const auto& v : thread_grids_) add(v);
  return bytes;
}

}  // namespace dem
