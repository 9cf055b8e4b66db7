// Options of the study's observables (physics.md, "What a run measures"): binning of the
// profiles and maps, the steady-state criterion, run control and the regime thresholds.
// Plain data, validated at the edge (server/case) like the rest of the Scene. Reduced units.
// Every default is a choice of ours, documented in docs/result-file.md ("Observables").
#pragma once

namespace dem::observables {

// How a run ends when nothing goes wrong.
enum class StopMode {
  kDuration,     // run for Scene::duration (default)
  kUntilSteady,  // run until the steady criterion holds, then average_window more; duration
                 // is then the maximum time
};

// Steady state of V(t) (mean velocity x) and the kinetic energy (steady_state.hpp).
// The series is cut into consecutive windows of length `window`; the run is stationary once,
// for `windows` consecutive pairs of windows, the window means of V and of KE each changed by
// at most `tolerance` relative to the later mean (with floors so that a flow at rest, V -> 0,
// counts as stationary rather than as infinitely relatively noisy).
struct SteadyCriterion {
  double window = 20;          // T_w, sqrt(D/g)
  double tolerance = 0.01;     // relative change of consecutive window means
  unsigned windows = 3;        // k consecutive passes
  double velocity_floor = 0.05;  // sqrt(gD): |V| below this counts as this for the relative test
};

// Thresholds of the regime classification (regime.hpp); case options, [observables.regime].
struct RegimeThresholds {
  // Supported: phi(z) strongly inverted, i.e. phi near the base / phi_max below this ...
  double supported_base_ratio = 0.5;
  // ... and phi_max higher above the base than this, D ("its maximum well above the base",
  // physics.md): twice base_layer, so the densest layer lies clear of the layer whose depletion
  // base_ratio measures. A height, not a fraction of the bed height h: h = 2 <z> grows with the
  // dilute cloud over a supported core (h = 36 with the core at 7.75 D, W = 34, H~ = 4, 50 deg).
  double supported_peak_z = 4;
  // Rolls: rms secondary velocity / mean |v_x| above this (and not supported). Set on the
  // W = 34 sweep's stationary maps (docs/reproduction.md, "Regimes"): 0.002-0.003 where the maps
  // show no cells (20 degrees), 0.006 for cells over an ordered, undepleted base (H~ = 8, 25),
  // 0.011-0.017 for a pair of cells filling the channel over a moderately depleted base (the
  // rolls of physics.md), 0.022 and above around a supported core. 0.05, the first guess,
  // labelled no case rolls.
  double rolls_secondary_strength = 0.008;
  // Layers that measure depletion: phi over z in [0, base_layer] and y within wall_layer of a
  // side wall, in D.
  double base_layer = 2;
  double wall_layer = 2;
  // Cells of the (y, z) map with phi below this are left out of the secondary-flow strength
  // (the dilute top of the flow has few, noisy samples).
  double min_phi = 0.05;
};

struct ObservablesConfig {
  StopMode stop = StopMode::kDuration;
  double average_window = 300;     // sqrt(D/g): the study's averaging window (until_steady)
  double bin_height = 0.5;         // dz of the height profiles, D
  // phi_max is read from phi(z) averaged over this height, D: one grain diameter, the period of
  // the layering of an ordered bed (regime.hpp). bin_height or less: the largest single bin.
  double phi_max_average = 1;
  double map_bin = 1;              // dy = dz of the (y, z) maps, D
  double centre_half_width = 2;    // centre region |y - W/2| <= this, D (the study's 2 D)
  double block_time = 5;           // profiles are summed in blocks of this time, sqrt(D/g)
  // Grains above this height are left out of profiles and maps (a runaway grain would grow
  // them without bound); counted in FlowObserver's summary as grains_above_max_height. D.
  double max_height = 200;
  double snapshot_interval = 0;    // grain snapshots in the result file every this; 0: none
  double profile_interval = 5;     // live profiles (server stream) every this; 0: none
  SteadyCriterion steady;
  RegimeThresholds regime;
};

}  // namespace dem::observables
