#include "dem/service/job_runner.hpp"

#include <memory>

#include <spdlog/spdlog.h>

#include "dem/io/checkpoint_file.hpp"
#include "dem/io/result_writer.hpp"
#include "dem/observables/flow_observer.hpp"
#include "dem/simulation.hpp"

namespace dem::service {
namespace {

class SampleObserver final : public dem::Observer {
 public:
  explicit SampleObserver(const SampleSink& sink) : sink_(sink) {}
  void on_sample(const dem::Simulation&, const dem::Sample& s) override {
    if (sink_) sink_(s);
  }

 private:
  const SampleSink& sink_;
};

}  // namespace

void to_proto(const dem::Sample& s, dem::v1::Sample& out) {
  out.set_step(s.step);
  out.set_time(s.time);
  out.set_end_time(s.end_time);
  out.mutable_mean_velocity()->set_x(s.mean_velocity.x());
  out.mutable_mean_velocity()->set_y(s.mean_velocity.y());
  out.mutable_mean_velocity()->set_z(s.mean_velocity.z());
  out.set_kinetic_energy(s.kinetic_energy);
  out.set_steps_per_second(s.steps_per_second);
}

dem::v1::Profiles to_proto(const dem::observables::LiveProfiles& p) {
  dem::v1::Profiles out;
  out.set_time(p.time);
  out.set_window_begin(p.window_begin);
  out.set_window_end(p.window_end);
  out.set_samples(p.samples);
  out.set_steady(p.steady);
  out.set_t_steady(p.t_steady);
  out.mutable_z()->Add(p.z.begin(), p.z.end());
  out.mutable_vx()->Add(p.vx.begin(), p.vx.end());
  out.mutable_phi()->Add(p.phi.begin(), p.phi.end());
  out.mutable_vx_full_width()->Add(p.vx_full_width.begin(), p.vx_full_width.end());
  out.mutable_phi_full_width()->Add(p.phi_full_width.begin(), p.phi_full_width.end());
  out.set_phi_max(p.phi_max);
  out.set_z_phi_max(p.z_phi_max);
  return out;
}

JobOutcome run_job(const JobSpec& spec, std::stop_token stop, const SampleSink& on_sample,
                   const ProfilesSink& on_profiles) {
  JobOutcome outcome;
  try {
    // Profiles, maps, the steady state and V_L; it also ends an until_steady run.
    dem::observables::FlowObserver flow(spec.scene);
    if (on_profiles)
      flow.set_live_callback(
          [&](const dem::observables::LiveProfiles& p) { on_profiles(to_proto(p)); });
    dem::io::ResultMetadata metadata{.case_json = spec.case_json,
                                     .code_version = spec.code_version};
    metadata.observables = &flow;
    // Resume from the last checkpoint when there is one that fits; otherwise from the start.
    std::unique_ptr<dem::Simulation> simulation;
    std::unique_ptr<dem::io::ResultWriter> writer;
    if (std::filesystem::exists(spec.checkpoint())) {
      try {
        const dem::SimulationState state = dem::io::read_checkpoint_file(spec.checkpoint());
        simulation = std::make_unique<dem::Simulation>(spec.scene, state);
        writer = dem::io::ResultWriter::resume(spec.result().string(), metadata, state.step);
        spdlog::info("{}: resumed from its checkpoint at step {} (t = {})", spec.name,
                     state.step, simulation->time());
      } catch (const std::exception& e) {
        spdlog::warn("{}: cannot resume from {} ({}); starting again from the beginning",
                     spec.name, spec.checkpoint().string(), e.what());
        simulation.reset();
        writer.reset();
      }
    }
    if (!simulation) {
      simulation = std::make_unique<dem::Simulation>(spec.scene);
      writer = std::make_unique<dem::io::ResultWriter>(spec.result().string(), metadata);
    }
    dem::io::CheckpointFileSink checkpoints(spec.checkpoint());
    SampleObserver stream(on_sample);
    dem::Observer* const observers[] = {&flow, writer.get(), &stream};
    const dem::RunOutcome run =
        simulation->run(observers, stop, &checkpoints, spec.checkpoint_every_steps);
    if (!checkpoints.error().empty())
      spdlog::warn("{}: last checkpoint failed: {}", spec.name, checkpoints.error());
    switch (run.end) {
      case dem::RunEnd::kDuration:
      case dem::RunEnd::kSteadyWindowComplete: outcome.end = JobEnd::kSucceeded; break;
      case dem::RunEnd::kMaxTimeBeforeSteady:
        // Not an error: the file has everything, and says the flow never became steady.
        outcome.end = JobEnd::kSucceeded;
        spdlog::info("{}: {}", spec.name, run.message);
        break;
      case dem::RunEnd::kCancelled: outcome.end = JobEnd::kCancelled; break;
      case dem::RunEnd::kFailed:
        outcome.end = JobEnd::kFailed;
        outcome.error = run.message;
        break;
    }
    if (!writer->error().empty()) {
      outcome.end = JobEnd::kFailed;
      outcome.error = (outcome.error.empty() ? "" : outcome.error + "; ") +
                      "writing the result file: " + writer->error();
    }
  } catch (const std::exception& e) {
    outcome.end = JobEnd::kFailed;
    outcome.error = e.what();
  }
  return outcome;
}

}  // namespace dem::service
