// The flow regime of a run, read from its averaged fields (physics.md, "Regimes"), and the
// measured quantities it is decided from (stored beside the label in the result file).
//
// Quantities (centre profiles and the (y, z) map of the stationary window):
//   bed_height        h = 2 sum phi(z) z / sum phi(z) (centre profile): twice the height of
//                     the centre of volume, the height of a uniform layer with the same one
//   phi_max, z_phi_max  the largest phi(z) of the centre profile and the height of its bin
//   peak_height       z_phi_max / h (inversion: a dense bed has its maximum low, ~0.1-0.3;
//                     a supported core floats at ~0.5 and above)
//   phi_base          mean centre phi(z) over z in [0, base_layer]
//   base_ratio        phi_base / phi_max (depletion at the base)
//   phi_wall, phi_core  map phi averaged over the cells below h within wall_layer of either
//                     side wall, and over the cells below h with |y - W/2| <= centre_half_width
//   wall_ratio        phi_wall / phi_core (depletion at the walls)
//   secondary_strength  sqrt(<v_y^2 + v_z^2>) / <|v_x|>, both phi-weighted means over the map
//                     cells with phi >= min_phi: the strength of the mean secondary flow
// Rules (thresholds in RegimeThresholds, defaults documented there):
//   supported       if base_ratio < supported_base_ratio and peak_height > supported_peak_height
//   rolls           else if secondary_strength > rolls_secondary_strength
//   unidirectional  otherwise
#pragma once

#include <string>

#include "dem/observables/config.hpp"
#include "dem/observables/profiles.hpp"

namespace dem::observables {

enum class Regime { kUnidirectional, kRolls, kSupported, kUnknown };
const char* regime_name(Regime regime);

struct RegimeQuantities {
  double bed_height = 0, phi_max = 0, z_phi_max = 0, peak_height = 0;
  double phi_base = 0, base_ratio = 0;
  double phi_wall = 0, phi_core = 0, wall_ratio = 0;
  double secondary_strength = 0;
};

// width: W; centre_half_width as for the profiles.
RegimeQuantities regime_quantities(const HeightProfiles& profiles, const CrossSectionMaps& maps,
                                   double width, double centre_half_width,
                                   const RegimeThresholds& thresholds);
// kUnknown if there is nothing to read (no grain in the window).
Regime classify(const RegimeQuantities& q, const RegimeThresholds& thresholds);

}  // namespace dem::observables
