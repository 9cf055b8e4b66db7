#include "initial_packing.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>

#include "random.hpp"

namespace dem {

std::vector<GrainInit> random_loose_packing(const Scene& scene) {
  const std::size_t n = scene.grain_count;
  RandomStream random(scene.seed);
  std::vector<double> diameters(n, 1.0);
  if (scene.polydispersity > 0)
    for (double& d : diameters) d = random.uniform(1 - scene.polydispersity, 1 + scene.polydispersity);

  double volume = 0, d_max = 0;
  for (double d : diameters) {
    volume += std::numbers::pi * d * d * d / 6;
    d_max = std::max(d_max, d);
  }
  // The layer spans the channel between the walls (centres at least a radius away from them).
  const double y_lo = scene.side_walls ? d_max / 2 : 0.0;
  const double y_hi = scene.side_walls ? scene.width - d_max / 2 : scene.width;
  const double z_lo = d_max / 2;
  const double height = volume / (scene.initial_packing_fraction * scene.length * scene.width);
  const double z_hi = z_lo + std::max(height, d_max);

  // A grid of cells of side >= d_max over the layer: a new grain can only overlap grains in
  // its own and the 26 surrounding cells.
  const int nx = std::max(1, static_cast<int>(scene.length / d_max));
  const int ny = std::max(1, static_cast<int>(scene.width / d_max));
  const int nz = std::max(1, static_cast<int>((z_hi - z_lo + d_max) / d_max));
  const double cx = scene.length / nx, cy = scene.width / ny, cz = (z_hi - z_lo + d_max) / nz;
  std::vector<std::vector<std::uint32_t>> cells(static_cast<std::size_t>(nx) * ny * nz);
  auto cell_of = [&](const Vec3& p) {
    const int ix = std::clamp(static_cast<int>(p.x() / cx), 0, nx - 1);
    const int iy = std::clamp(static_cast<int>(p.y() / cy), 0, ny - 1);
    const int iz = std::clamp(static_cast<int>((p.z() - z_lo) / cz), 0, nz - 1);
    return std::array<int, 3>{ix, iy, iz};
  };

  std::vector<GrainInit> grains;
  grains.reserve(n);
  const std::size_t max_attempts = 1000 * n + 10000;
  std::size_t attempts = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double d = diameters[k];
    bool placed = false;
    while (!placed) {
      if (++attempts > max_attempts)
        throw std::runtime_error(
            "cannot place " + std::to_string(n) + " grains at random in a layer of solid fraction " +
            std::to_string(scene.initial_packing_fraction) + " (placed " + std::to_string(k) +
            "): lower initial.packing_fraction");
      const Vec3 p(random.uniform(0, scene.length),
                   random.uniform(y_lo + (d_max - d) / 2, y_hi - (d_max - d) / 2),
                   random.uniform(z_lo, z_hi));
      const auto c = cell_of(p);
      bool free = true;
      for (int dx = -1; dx <= 1 && free; ++dx)
        for (int dy = -1; dy <= 1 && free; ++dy)
          for (int dz = -1; dz <= 1 && free; ++dz) {
            const int ix = (c[0] + dx + nx) % nx, iy = c[1] + dy, iz = c[2] + dz;
            if (iy < 0 || iy >= ny || iz < 0 || iz >= nz) continue;
            if (nx < 3 && dx != 0 && ((c[0] + dx + nx) % nx == c[0])) continue;
            for (std::uint32_t j : cells[(static_cast<std::size_t>(iz) * ny + iy) * nx + ix]) {
              Vec3 r = p - grains[j].position;
              r.x() -= scene.length * std::round(r.x() / scene.length);
              const double contact = 0.5 * (d + grains[j].diameter);
              if (r.squaredNorm() < contact * contact) {
                free = false;
                break;
              }
            }
          }
      if (!free) continue;
      GrainInit g;
      g.position = p;
      g.diameter = d;
      cells[(static_cast<std::size_t>(c[2]) * ny + c[1]) * nx + c[0]].push_back(
          static_cast<std::uint32_t>(grains.size()));
      grains.push_back(g);
      placed = true;
    }
  }
  return grains;
}

}  // namespace dem
