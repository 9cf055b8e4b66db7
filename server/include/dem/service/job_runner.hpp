// Running one job: the engine with its result file, checkpoints and live samples. The same
// function runs in demd (the local backend) and in the worker program a cluster backend
// starts on a compute node; a backend decides where it runs.
#pragma once

#include <atomic>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <stop_token>
#include <string>

#include "dem/observer.hpp"
#include "dem/scene.hpp"
#include "dem/v1/dem.pb.h"

namespace dem::service {

// What a backend says about a run in its executor's own terms (JobSpec::on_executor_state).
struct ExecutorState {
  // Job.executor_state: e.g. "PENDING (Resources)", "RUNNING, requeue 1 of 3 after TIMEOUT";
  // empty for an executor that has no states of its own (the local one).
  std::string text;
  // The run has begun computing (now or in an earlier attempt): the job is RUNNING from the
  // first such report on. Before it the job stays QUEUED: waiting in the executor's queue is
  // still waiting, whoever's queue it is.
  bool started = false;
};

struct JobSpec {
  std::string name;  // jobs/{id}, for logs
  dem::v1::Case case_message;
  dem::Scene scene;  // validated from case_message
  std::string case_json;
  std::string code_version;
  std::filesystem::path folder;  // the job's folder: result.h5, checkpoint.h5, backend files
  std::filesystem::path result() const { return folder / "result.h5"; }
  std::filesystem::path checkpoint() const { return folder / "checkpoint.h5"; }
  std::uint64_t checkpoint_every_steps = 50'000;
  // The backend's id of an earlier attempt (a Slurm job id), from the job store: a backend
  // re-attaches to it instead of starting the job again.
  std::string executor_id;
  // Set (by the job manager) before `stop` is requested when the stop is its user's cancel;
  // unset, a stop is a server shutdown. A backend whose runs outlive the server (Slurm) must
  // then end the real run on a cancel only. Null: every stop is a cancel.
  const std::atomic<bool>* user_cancel = nullptr;
  // Where the live height profiles go (the WatchJob stream); empty: nowhere. A backend that
  // cannot bring them back from where the job runs leaves them out.
  std::function<void(const dem::v1::Profiles&)> on_profiles;
  // Where the backend reports the executor's state of the run, each time it changes. Every
  // backend reports started = true once the run computes (the local one at once), before its
  // first sample. Empty: nowhere.
  std::function<void(const ExecutorState&)> on_executor_state;
};

enum class JobEnd { kSucceeded, kCancelled, kFailed };

struct JobOutcome {
  JobEnd end = JobEnd::kFailed;
  std::string error;
};

using SampleSink = std::function<void(const dem::Sample&)>;
// A sample as the WatchJob stream and the Slurm worker's events file carry it.
void to_proto(const dem::Sample& s, dem::v1::Sample& out);
// Live height profiles, as they go into a WatchJob stream.
using ProfilesSink = std::function<void(const dem::v1::Profiles&)>;

// Runs the job from its checkpoint if it has one that fits, else from the start; checkpoints
// every spec.checkpoint_every_steps and when `stop` is requested. Never throws.
JobOutcome run_job(const JobSpec& spec, std::stop_token stop, const SampleSink& on_sample,
                   const ProfilesSink& on_profiles = {});

// Where jobs run. execute() blocks its executor slot until the job has ended or `stop` is
// requested (then the job must stop and keep a checkpoint, so that it can be resumed). The job
// is QUEUED until the backend reports, through spec.on_executor_state, that the run started.
class JobBackend {
 public:
  virtual ~JobBackend() = default;
  // `record_executor_id` makes the backend's id of the run durable (in the job store) as soon
  // as it is known.
  virtual JobOutcome execute(const JobSpec& spec, std::stop_token stop,
                             const SampleSink& on_sample,
                             const std::function<void(const std::string&)>& record_executor_id) = 0;
  virtual const char* name() const = 0;
};

// Runs jobs in this process, on the executor's thread.
class LocalBackend final : public JobBackend {
 public:
  JobOutcome execute(const JobSpec& spec, std::stop_token stop, const SampleSink& on_sample,
                     const std::function<void(const std::string&)>&) override {
    // No queue of its own: the run starts in this slot, now.
    if (spec.on_executor_state) spec.on_executor_state({.text = {}, .started = true});
    return run_job(spec, stop, on_sample, spec.on_profiles);
  }
  const char* name() const override { return "local"; }
};

}  // namespace dem::service
