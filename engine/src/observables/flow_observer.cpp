#include "dem/observables/flow_observer.hpp"

#include <algorithm>
#include <cmath>
#include <span>
#include <stdexcept>

#include "dem/simulation.hpp"
#include "saved_state.hpp"

namespace dem::observables {

FlowObserver::FlowObserver(const Scene& scene)
    : config_(scene.observables),
      width_(scene.width),
      profiles_(scene.length, scene.width, scene.observables) {}

void FlowObserver::set_live_callback(std::function<void(const LiveProfiles&)> callback) {
  std::lock_guard lock(mutex_);
  live_callback_ = std::move(callback);
}

void FlowObserver::on_start(const Simulation& sim, const Sample& first) {
  {
    std::lock_guard lock(mutex_);
    double mass = 0;
    for (double m : sim.grains().mass) mass += m;
    const double floor = config_.steady.velocity_floor;
    detector_.emplace(config_.steady, 0.5 * mass * floor * floor);
    next_live_ = first.time;
  }
  on_sample(sim, first);
}

namespace {

constexpr double kFlowStateVersion = 1;

// The options the saved accumulators depend on: a resumed run must use the same.
std::vector<double> options_of(const ObservablesConfig& c, double width) {
  return {width,
          c.bin_height,
          c.map_bin,
          c.centre_half_width,
          c.max_height,
          c.block_time,
          c.steady.window,
          c.steady.tolerance,
          static_cast<double>(c.steady.windows),
          c.steady.velocity_floor};
}

}  // namespace

// Layout: flow.state = version, next live time, detector made, end requested, its RunEnd,
// then the options (options_of); flow.end_message = its message, one char a value;
// flow.time, flow.velocity, flow.kinetic_energy = the series; flow.detector; flow.profiles.*.
void FlowObserver::save_state(ObserverData& out) const {
  std::lock_guard lock(mutex_);
  std::vector<double> state = {kFlowStateVersion, next_live_, detector_ ? 1.0 : 0.0,
                               end_ ? 1.0 : 0.0,
                               end_ ? static_cast<double>(static_cast<int>(end_->end)) : 0.0};
  const std::vector<double> options = options_of(config_, width_);
  state.insert(state.end(), options.begin(), options.end());
  out["flow.state"] = std::move(state);
  std::vector<double>& message = out["flow.end_message"];
  message.clear();
  if (end_)
    for (unsigned char c : end_->message) message.push_back(c);
  out["flow.time"] = time_;
  out["flow.velocity"] = velocity_;
  out["flow.kinetic_energy"] = kinetic_;
  if (detector_) detector_->save_state(out, "flow.detector");
  profiles_.save_state(out, "flow.profiles");
}

void FlowObserver::on_resume(const Simulation& sim, const Sample&) {
  const ObserverData& data = sim.resumed_observer_data();
  if (data.find("flow.state") == data.end()) return;  // on_sample starts the series
  std::lock_guard lock(mutex_);
  // Read into copies, then put in place: a malformed state leaves the observer as it was.
  detail::SavedArray state(data, "flow.state");
  if (state.real() != kFlowStateVersion)
    throw std::invalid_argument("observer state: flow.state is of another version");
  const double next_live = state.real();
  const bool has_detector = state.flag();
  const bool has_end = state.flag();
  const auto end = static_cast<RunEnd>(state.count());
  for (double expected : options_of(config_, width_))
    if (state.real() != expected)
      throw std::invalid_argument(
          "observer state: the flow observables of the checkpoint were measured with other "
          "options (width, bins, block time, steady criterion) than this run's");
  state.done();
  std::optional<RunOutcome> end_requested;
  if (has_end) {
    detail::SavedArray chars(data, "flow.end_message");
    std::string message;
    while (chars.left()) message.push_back(static_cast<char>(chars.count()));
    end_requested = RunOutcome{end, std::move(message)};
  }
  std::vector<double> series[3];
  const char* names[3] = {"flow.time", "flow.velocity", "flow.kinetic_energy"};
  for (int k = 0; k < 3; ++k) {
    detail::SavedArray a(data, names[k]);
    a.reals(series[k], a.size());
  }
  if (series[1].size() != series[0].size() || series[2].size() != series[0].size())
    throw std::invalid_argument("observer state: the flow series differ in length");
  std::optional<SteadyStateDetector> detector;
  if (has_detector) {
    detector.emplace(config_.steady, 0.0);
    detector->restore_state(data, "flow.detector");
  }
  ProfileAccumulator profiles = profiles_;
  profiles.restore_state(data, "flow.profiles");

  next_live_ = next_live;
  end_ = std::move(end_requested);
  time_ = std::move(series[0]);
  velocity_ = std::move(series[1]);
  kinetic_ = std::move(series[2]);
  detector_ = std::move(detector);
  profiles_ = std::move(profiles);
}

void FlowObserver::on_sample(const Simulation& sim, const Sample& s) {
  std::function<void(const LiveProfiles&)> callback;
  LiveProfiles live;
  {
    std::lock_guard lock(mutex_);
    if (!detector_) {  // on_start was not called (a resumed run): start the series here
      double mass = 0;
      for (double m : sim.grains().mass) mass += m;
      const double floor = config_.steady.velocity_floor;
      detector_.emplace(config_.steady, 0.5 * mass * floor * floor);
      next_live_ = s.time;
    }
    const double v = s.mean_velocity.x();
    time_.push_back(s.time);
    velocity_.push_back(v);
    kinetic_.push_back(s.kinetic_energy);
    // The stationary window starts with this sample: its profiles start a block.
    if (detector_->add(s.time, v, s.kinetic_energy)) profiles_.cut();
    profiles_.add(sim.grains(), s.time);

    if (config_.stop == StopMode::kUntilSteady && !end_) {
      const double eps = 1e-9 * std::max(1.0, s.time);
      if (detector_->steady() && s.time - detector_->t_steady() >= config_.average_window - eps) {
        end_ = RunOutcome{RunEnd::kSteadyWindowComplete, {}};
      } else if (sim.step_count() >= sim.total_steps()) {
        end_ = RunOutcome{RunEnd::kMaxTimeBeforeSteady,
                          detector_->steady()
                              ? "steady at t = " + std::to_string(detector_->t_steady()) +
                                    ", but the maximum time came before the end of the "
                                    "averaging window"
                              : "not steady by the maximum time (run.duration)"};
      }
    }
    // The schedule goes on without a callback too: it is a function of the sample times only,
    // whatever the run that saved a checkpoint had attached.
    if (config_.profile_interval > 0 && s.time >= next_live_ - 1e-9 * std::max(1.0, s.time)) {
      while (next_live_ <= s.time + 1e-9 * std::max(1.0, s.time))
        next_live_ += config_.profile_interval;
      if (live_callback_) {
        callback = live_callback_;
        live = live_locked();
      }
    }
  }
  if (callback) callback(live);
}

void FlowObserver::on_finish(const Simulation&, const RunOutcome&) {}

std::optional<RunOutcome> FlowObserver::requested_end() const {
  std::lock_guard lock(mutex_);
  return end_;
}

bool FlowObserver::steady() const {
  std::lock_guard lock(mutex_);
  return detector_ && detector_->steady();
}

double FlowObserver::t_steady() const {
  std::lock_guard lock(mutex_);
  return detector_ && detector_->steady() ? detector_->t_steady() : 0.0;
}

LiveProfiles FlowObserver::live_profiles() const {
  std::lock_guard lock(mutex_);
  return live_locked();
}

LiveProfiles FlowObserver::live_locked() const {
  LiveProfiles live;
  if (time_.empty()) return live;
  live.time = time_.back();
  live.steady = detector_ && detector_->steady();
  live.t_steady = live.steady ? detector_->t_steady() : 0.0;
  // Before the steady state: the whole blocks of the last steady window (at least one block).
  double begin = live.steady ? live.t_steady : live.time - config_.steady.window;
  HeightProfiles p = profiles_.profiles(begin, live.time);
  if (p.samples == 0) p = profiles_.profiles(-1e300, live.time);  // no whole block yet
  live.window_begin = p.window_begin;
  live.window_end = p.window_end;
  live.samples = p.samples;
  live.z = std::move(p.z);
  live.vx = std::move(p.centre.vx);
  live.phi = std::move(p.centre.phi);
  const ProfileMaximum peak = largest_mean(live.phi, live.z, p.bin_height, config_.phi_max_average);
  live.phi_max = peak.value;
  live.z_phi_max = peak.z;
  live.vx_full_width = std::move(p.full_width.vx);
  live.phi_full_width = std::move(p.full_width.phi);
  return live;
}

FlowSummary FlowObserver::summary() const {
  std::lock_guard lock(mutex_);
  return summary_locked();
}

FlowSummary FlowObserver::summary_locked() const {
  FlowSummary out;
  out.stop = config_.stop == StopMode::kUntilSteady ? "until_steady" : "duration";
  out.grains_above_max_height = profiles_.grains_above_max_height();
  if (time_.empty()) return out;
  const double t_first = time_.front(), t_last = time_.back();
  out.steady = detector_ && detector_->steady();
  // The window of a run that never became steady: its last min(average_window, half the run).
  const double fallback = std::min(config_.average_window, 0.5 * (t_last - t_first));
  if (out.steady) {
    out.t_steady = detector_->t_steady();
    out.window_begin = out.t_steady;
    out.window_end = config_.stop == StopMode::kUntilSteady
                         ? std::min(t_last, out.t_steady + config_.average_window)
                         : t_last;
    // Steady too late for that much window before the run's end (at the last sample, none at
    // all): the fallback window, which the criterion's own windows before t_steady overlap.
    if (out.window_end - out.window_begin < fallback) out.window_begin = out.window_end - fallback;
  } else {
    out.window_end = t_last;
    out.window_begin = t_last - fallback;
  }
  const double eps = 1e-9 * std::max(1.0, std::abs(out.window_end));
  std::vector<double> v, ke;
  std::size_t fit_end = 0;
  for (std::size_t i = 0; i < time_.size(); ++i) {
    if (time_[i] >= out.window_begin - eps && time_[i] <= out.window_end + eps) {
      v.push_back(velocity_[i]);
      ke.push_back(kinetic_[i]);
    }
    if (time_[i] <= out.window_end + eps) fit_end = i + 1;
  }
  out.window_samples = v.size();
  out.window_length = out.window_end - out.window_begin;
  out.velocity = series_stats(v);
  out.kinetic_energy = series_stats(ke);
  out.fit = fit_saturation(std::span(time_).first(fit_end), std::span(velocity_).first(fit_end));

  // Profiles over the whole blocks of the window; a window that holds none (shorter than a
  // block when not steady) falls back to the blocks that end in it.
  out.profiles = profiles_.profiles(out.window_begin, out.window_end);
  out.maps = profiles_.maps(out.window_begin, out.window_end);
  if (out.profiles.samples == 0) {
    out.profiles = profiles_.profiles(-1e300, out.window_end);
    out.maps = profiles_.maps(-1e300, out.window_end);
  }
  out.quantities = regime_quantities(out.profiles, out.maps, width_, config_.centre_half_width,
                                     config_.phi_max_average, config_.regime);
  out.phi_max_average = config_.phi_max_average;
  out.regime = classify(out.quantities, config_.regime);
  return out;
}

}  // namespace dem::observables
