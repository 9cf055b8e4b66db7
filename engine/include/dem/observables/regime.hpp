// The flow regime of a run, read from its averaged fields (physics.md, "Regimes"), and the
// measured quantities it is decided from (stored beside the label in the result file).
//
// Quantities (centre profiles and the (y, z) map of the stationary window):
//   bed_height        h = 2 sum phi(z) z / sum phi(z) (centre profile): twice the height of
//                     the centre of volume, the height of a uniform layer with the same one
//   phi_max, z_phi_max  the largest running mean of the centre phi(z) over phi_max_average
//                     (ObservablesConfig, 1 D: the bins that mean covers, round(1 D / dz)),
//                     and the mean height of those bins
//   phi_max_bin, z_phi_max_bin  the largest single bin of the centre phi(z) and its height (in
//                     an ordered bed, a slab through one layer of grains: for comparison)
//   peak_height       z_phi_max / h (for the record; the rule reads z_phi_max itself, since h
//                     grows with the dilute cloud above a supported core)
//   phi_base          mean centre phi(z) over z in [0, base_layer]
//   base_ratio        phi_base / phi_max (depletion at the base)
//   phi_wall, phi_core  map phi averaged over the cells below h within wall_layer of either
//                     side wall, and over the cells below h with |y - W/2| <= centre_half_width
//   wall_ratio        phi_wall / phi_core (depletion at the walls)
//   secondary_strength  sqrt(<v_y^2 + v_z^2>) / <|v_x|>, both phi-weighted means over the map
//                     cells with phi >= min_phi: the strength of the mean secondary flow
// Rules (thresholds in RegimeThresholds, defaults documented there):
//   supported       if base_ratio < supported_base_ratio and z_phi_max > supported_peak_z
//   rolls           else if secondary_strength > rolls_secondary_strength
//   unidirectional  otherwise
#pragma once

#include <array>
#include <span>
#include <string>

#include "dem/observables/config.hpp"
#include "dem/observables/profiles.hpp"

namespace dem::observables {

enum class Regime { kUnidirectional, kRolls, kSupported, kUnknown };

// The largest mean of phi(z) over `average` (D: round(average / bin_height) consecutive bins, at
// least one, at most all) and the mean height of those bins: phi_max and z_phi_max (zero for an
// empty profile). Used for the summary and for the live profiles alike.
struct ProfileMaximum {
  double value = 0, z = 0;
};
ProfileMaximum largest_mean(std::span<const double> phi, std::span<const double> z,
                            double bin_height, double average);
const char* regime_name(Regime regime);

struct RegimeQuantities {
  double bed_height = 0, phi_max = 0, z_phi_max = 0, peak_height = 0;
  double phi_max_bin = 0, z_phi_max_bin = 0;
  double phi_base = 0, base_ratio = 0;
  double phi_wall = 0, phi_core = 0, wall_ratio = 0;
  double secondary_strength = 0;
};

// The quantities under the names result files (/summary attributes) and sweep tables give them:
// the one list a writer or a reader loops over, so that a new quantity is named in one place.
struct NamedQuantity {
  const char* name;
  double value;
};
std::array<NamedQuantity, 12> named_quantities(const RegimeQuantities& q);

// width: W; centre_half_width as for the profiles; phi_max_average: the height phi(z) is
// averaged over before its maximum is read, D (ObservablesConfig::phi_max_average).
RegimeQuantities regime_quantities(const HeightProfiles& profiles, const CrossSectionMaps& maps,
                                   double width, double centre_half_width,
                                   double phi_max_average, const RegimeThresholds& thresholds);
// kUnknown if there is nothing to read (no grain in the window).
Regime classify(const RegimeQuantities& q, const RegimeThresholds& thresholds);

}  // namespace dem::observables
