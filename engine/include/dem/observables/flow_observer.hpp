// The study's observables of a run, measured as it goes (physics.md, "What a run measures"):
// V(t) and KE(t) into the steady-state detector, the profile accumulator fed at every sample,
// run control for stop = until_steady, and at any time a summary (V_L, tau, profiles, maps,
// regime) and a snapshot of the running profiles for a live stream.
//
// Attach it to Simulation::run with the other observers; give it to the result writer
// (io::ResultMetadata::observables) to write /profiles, /maps and /summary at the end.
// The live accessors (live_profiles, summary) may be called from another thread while the
// run goes: they lock; on_sample holds the lock while it adds a sample.
#pragma once

#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "dem/observables/config.hpp"
#include "dem/observables/profiles.hpp"
#include "dem/observables/regime.hpp"
#include "dem/observables/steady_state.hpp"
#include "dem/observer.hpp"

namespace dem {
struct Scene;
}

namespace dem::observables {

// The running profiles of the current window: before the steady state, the last steady
// window (SteadyCriterion::window) of whole blocks; from t_steady on, the stationary window so
// far. Plain data, copied out.
struct LiveProfiles {
  double time = 0;                          // of the last sample added
  double window_begin = 0, window_end = 0;  // the samples averaged
  std::size_t samples = 0;
  bool steady = false;
  double t_steady = 0;  // when steady
  std::vector<double> z;                    // bin centres, D
  std::vector<double> vx, phi;              // centre region
  std::vector<double> vx_full_width, phi_full_width;
  // The centre phi(z)'s maximum as the summary reads it (phi_max_average, regime.hpp).
  double phi_max = 0, z_phi_max = 0;
};

struct FlowSummary {
  std::string stop;  // "duration" or "until_steady"
  bool steady = false;
  double t_steady = 0;  // NaN-free: 0 when not steady
  // The averaging window: [window_begin, window_end], its length and sample count. Not steady:
  // the last min(average_window, half the run) of the run.
  double window_begin = 0, window_end = 0, window_length = 0;
  std::size_t window_samples = 0;
  SeriesStats velocity;        // V over the window: mean = V_L, std = V_L_std, stderr
  SeriesStats kinetic_energy;  // KE over the window
  SaturationFit fit;           // V(t) = V_L (1 - exp(-t/tau)) over [first sample, window_end]
  HeightProfiles profiles;
  CrossSectionMaps maps;
  double phi_max_average = 0;  // D (ObservablesConfig): what quantities.phi_max averages over
  Regime regime = Regime::kUnknown;
  RegimeQuantities quantities;
  std::uint64_t grains_above_max_height = 0;  // grain-samples left out (config.max_height)
};

class FlowObserver final : public Observer {
 public:
  // The options are scene.observables.
  explicit FlowObserver(const Scene& scene);

  void on_start(const Simulation& sim, const Sample& first) override;
  // Checkpoints: save_state adds everything a later sample or summary reads (the V and KE
  // series, the detector, every profile block with its sums, the live-callback schedule, the
  // end requested) under names "flow.*"; on_resume puts it back from
  // sim.resumed_observer_data(), so that the resumed run's outputs are bit for bit those of the
  // uninterrupted run. A checkpoint without it (none was attached to the run that saved it)
  // starts the series at the next sample. Throws std::invalid_argument if the saved state is
  // malformed or was measured with other observables options (bins, criterion).
  void save_state(ObserverData& out) const override;
  void on_resume(const Simulation& sim, const Sample& first) override;
  void on_sample(const Simulation& sim, const Sample& sample) override;
  void on_finish(const Simulation& sim, const RunOutcome& outcome) override;
  std::optional<RunOutcome> requested_end() const override;

  // Called from on_sample (the engine's thread) every config.profile_interval of simulated
  // time (if > 0), with the running profiles: for a live stream.
  void set_live_callback(std::function<void(const LiveProfiles&)> callback);

  LiveProfiles live_profiles() const;
  // Everything measured so far; after on_finish, of the whole run. O(blocks * bins).
  FlowSummary summary() const;

  const ObservablesConfig& config() const { return config_; }
  bool steady() const;
  double t_steady() const;

 private:
  LiveProfiles live_locked() const;
  FlowSummary summary_locked() const;

  ObservablesConfig config_;
  double width_;
  mutable std::mutex mutex_;
  ProfileAccumulator profiles_;
  std::optional<SteadyStateDetector> detector_;  // made at on_start (needs the total mass)
  std::vector<double> time_, velocity_, kinetic_;
  std::optional<RunOutcome> end_;
  double next_live_ = 0;
  std::function<void(const LiveProfiles&)> live_callback_;
};

}  // namespace dem::observables
