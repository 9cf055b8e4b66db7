#include "dem/observables/regime.hpp"

#include <algorithm>
#include <cmath>

namespace dem::observables {

std::array<NamedQuantity, 12> named_quantities(const RegimeQuantities& q) {
  return {{{"phi_max", q.phi_max},
           {"z_phi_max", q.z_phi_max},
           {"phi_max_bin", q.phi_max_bin},
           {"z_phi_max_bin", q.z_phi_max_bin},
           {"bed_height", q.bed_height},
           {"peak_height", q.peak_height},
           {"phi_base", q.phi_base},
           {"base_ratio", q.base_ratio},
           {"phi_wall", q.phi_wall},
           {"phi_core", q.phi_core},
           {"wall_ratio", q.wall_ratio},
           {"secondary_strength", q.secondary_strength}}};
}

const char* regime_name(Regime regime) {
  switch (regime) {
    case Regime::kUnidirectional: return "unidirectional";
    case Regime::kRolls: return "rolls";
    case Regime::kSupported: return "supported";
    case Regime::kUnknown: return "unknown";
  }
  return "unknown";
}

// A mean over bins thinner than a grain resolves the layers of an ordered bed (0.5 D bins
// alternate ~0.56 / 0.81 there), and the largest bin is then a slab through one layer, not the
// packing fraction of the bed; the mean over one period of the layering is that packing
// fraction wherever the window sits.
ProfileMaximum largest_mean(std::span<const double> phi, std::span<const double> z,
                            double bin_height, double average) {
  ProfileMaximum peak;
  const std::size_t bins = std::min(phi.size(), z.size());
  if (bins == 0) return peak;
  const double ratio = bin_height > 0 ? average / bin_height : 1;  // 0: a profile without bins
  const std::size_t n = std::clamp<std::size_t>(
      static_cast<std::size_t>(std::lround(std::min(ratio, 1e6))), 1, bins);
  for (std::size_t k = 0; k + n <= bins; ++k) {
    double sum = 0, sum_z = 0;
    for (std::size_t j = k; j < k + n; ++j) {
      sum += phi[j];
      sum_z += z[j];
    }
    if (sum / static_cast<double>(n) > peak.value) {
      peak.value = sum / static_cast<double>(n);
      peak.z = sum_z / static_cast<double>(n);
    }
  }
  return peak;
}

RegimeQuantities regime_quantities(const HeightProfiles& p, const CrossSectionMaps& m,
                                   double width, double centre_half_width,
                                   double phi_max_average, const RegimeThresholds& th) {
  RegimeQuantities q;
  const auto& phi = p.centre.phi;
  double sum = 0, moment = 0;
  for (std::size_t k = 0; k < phi.size(); ++k) {
    sum += phi[k];
    moment += phi[k] * p.z[k];
    if (phi[k] > q.phi_max_bin) {
      q.phi_max_bin = phi[k];
      q.z_phi_max_bin = p.z[k];
    }
  }
  const ProfileMaximum peak = largest_mean(phi, p.z, p.bin_height, phi_max_average);
  q.phi_max = peak.value;
  q.z_phi_max = peak.z;
  if (sum <= 0) return q;
  q.bed_height = 2 * moment / sum;
  q.peak_height = q.z_phi_max / q.bed_height;
  double base = 0;
  std::size_t base_bins = 0;
  for (std::size_t k = 0; k < phi.size(); ++k)
    if (p.z[k] <= th.base_layer) {
      base += phi[k];
      ++base_bins;
    }
  q.phi_base = base_bins ? base / static_cast<double>(base_bins) : 0;
  q.base_ratio = q.phi_max > 0 ? q.phi_base / q.phi_max : 0;

  const std::size_t ny = m.y.size(), nz = m.z.size();
  double wall = 0, core = 0, w_vx = 0, w_sec = 0, w_all = 0;
  std::size_t wall_cells = 0, core_cells = 0;
  for (std::size_t iz = 0; iz < nz; ++iz)
    for (std::size_t iy = 0; iy < ny; ++iy) {
      const std::size_t c = iz * ny + iy;
      const double f = m.phi[c], y = m.y[iy];
      if (m.z[iz] <= q.bed_height) {
        if (y <= th.wall_layer || y >= width - th.wall_layer) {
          wall += f;
          ++wall_cells;
        }
        if (std::abs(y - 0.5 * width) <= centre_half_width) {
          core += f;
          ++core_cells;
        }
      }
      if (f >= th.min_phi && std::isfinite(m.vx[c])) {
        w_all += f;
        w_vx += f * std::abs(m.vx[c]);
        w_sec += f * (m.vy[c] * m.vy[c] + m.vz[c] * m.vz[c]);
      }
    }
  q.phi_wall = wall_cells ? wall / static_cast<double>(wall_cells) : 0;
  q.phi_core = core_cells ? core / static_cast<double>(core_cells) : 0;
  q.wall_ratio = q.phi_core > 0 ? q.phi_wall / q.phi_core : 0;
  if (w_all > 0 && w_vx > 0) q.secondary_strength = std::sqrt(w_sec / w_all) / (w_vx / w_all);
  return q;
}

Regime classify(const RegimeQuantities& q, const RegimeThresholds& th) {
  if (!(q.phi_max > 0) || !(q.bed_height > 0)) return Regime::kUnknown;
  if (q.base_ratio < th.supported_base_ratio && q.z_phi_max > th.supported_peak_z)
    return Regime::kSupported;
  if (q.secondary_strength > th.rolls_secondary_strength) return Regime::kRolls;
  return Regime::kUnidirectional;
}

}  // namespace dem::observables
