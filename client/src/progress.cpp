#include "progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include <google/protobuf/util/json_util.h>

namespace demctl {

OutputMode output_mode(bool json) {
  if (json) return OutputMode::kJson;
  return isatty(fileno(stdout)) ? OutputMode::kTerminal : OutputMode::kLines;
}

std::string to_json(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return json;
}

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  char text[32];
  const long s = std::lround(seconds);
  if (s < 60)
    std::snprintf(text, sizeof text, "%ld s", s);
  else if (s < 3600)
    std::snprintf(text, sizeof text, "%ld min %02ld s", s / 60, s % 60);
  else
    std::snprintf(text, sizeof text, "%ld h %02ld min", s / 3600, (s / 60) % 60);
  return text;
}

void ProgressDisplay::event(const dem::v1::JobEvent& event) {
  if (mode_ == OutputMode::kJson) {
    std::fprintf(out_, "%s\n", to_json(event).c_str());
    std::fflush(out_);
    return;
  }
  if (event.has_sample()) {
    sample(event.sample());
    return;
  }
  if (event.has_profiles()) {
    profiles(event.profiles());
    return;
  }
  if (!event.has_job()) return;
  const dem::v1::Job& job = event.job();
  if (job.state() == last_state_ && job.executor_state() == last_executor_state_) return;
  if (event.sequence() == 0 && replaying_) return;
  finish();
  last_state_ = job.state();
  last_executor_state_ = job.executor_state();
  std::fprintf(out_, "%s %s", job.name().c_str(), dem::v1::JobState_Name(job.state()).c_str());
  if (job.state() == dem::v1::QUEUED || job.state() == dem::v1::RUNNING)
    std::fprintf(out_, " (%llu grains)", static_cast<unsigned long long>(job.grain_count()));
  if (!job.executor_state().empty())
    std::fprintf(out_, ", %s: %s", job.executor().c_str(), job.executor_state().c_str());
  if (!job.error().empty()) std::fprintf(out_, ": %s", job.error().c_str());
  std::fprintf(out_, "\n");
  std::fflush(out_);
}

void ProgressDisplay::sample(const dem::v1::Sample& s) {
  // Remaining wall time from the engine's current rate: steps left over steps per second.
  const double dt = s.step() > 0 ? s.time() / static_cast<double>(s.step()) : 0;
  const double eta = dt > 0 && s.steps_per_second() > 0
                         ? (s.end_time() - s.time()) / dt / s.steps_per_second()
                         : NAN;
  const auto& v = s.mean_velocity();
  const double percent = s.end_time() > 0 ? 100 * s.time() / s.end_time() : 0;
  char line[256];
  std::snprintf(line, sizeof line,
                "t %.3f / %.3f (%3.0f%%)  V (%.4f, %.4f, %.4f)  KE %.4g  %.0f steps/s  ETA %s",
                s.time(), s.end_time(), percent, v.x(), v.y(), v.z(), s.kinetic_energy(),
                s.steps_per_second(), format_duration(eta).c_str());
  if (mode_ == OutputMode::kTerminal) {
    std::fprintf(out_, "\r%s\033[K", line);
    line_open_ = true;
  } else {
    std::fprintf(out_, "%s\n", line);
  }
  std::fflush(out_);
}

void ProgressDisplay::profiles(const dem::v1::Profiles& p) {
  // One line: where the bed is densest and how fast its top moves; the full profiles are in
  // the JSON output and in the result file.
  // phi_max as the server's analysis reads it (over observables.phi_max_average).
  double vx_max = 0;
  for (double vx : p.vx()) vx_max = std::max(vx_max, vx);
  finish();
  std::fprintf(out_,
               "profiles t %.3f: window [%.3f, %.3f]%s  phi_max %.3f at z %.2f  max v_x %.4f\n",
               p.time(), p.window_begin(), p.window_end(), p.steady() ? " steady" : "",
               p.phi_max(), p.z_phi_max(), vx_max);
  std::fflush(out_);
}

void ProgressDisplay::finish() {
  if (line_open_) std::fprintf(out_, "\n");
  line_open_ = false;
}

}  // namespace demctl
