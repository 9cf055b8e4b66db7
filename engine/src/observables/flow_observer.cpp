#include "dem/observables/flow_observer.hpp"

#include <algorithm>
#include <cmath>
#include <span>

#include "dem/simulation.hpp"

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
    if (config_.profile_interval > 0 && live_callback_ &&
        s.time >= next_live_ - 1e-9 * std::max(1.0, s.time)) {
      while (next_live_ <= s.time + 1e-9 * std::max(1.0, s.time))
        next_live_ += config_.profile_interval;
      callback = live_callback_;
      live = live_locked();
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
  if (out.steady) {
    out.t_steady = detector_->t_steady();
    out.window_begin = out.t_steady;
    out.window_end = config_.stop == StopMode::kUntilSteady
                         ? std::min(t_last, out.t_steady + config_.average_window)
                         : t_last;
  } else {
    const double length = std::min(config_.average_window, 0.5 * (t_last - t_first));
    out.window_end = t_last;
    out.window_begin = t_last - length;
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
                                     config_.regime);
  out.phi_max = out.quantities.phi_max;
  out.z_phi_max = out.quantities.z_phi_max;
  out.regime = classify(out.quantities, config_.regime);
  return out;
}

}  // namespace dem::observables
