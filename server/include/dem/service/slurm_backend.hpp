// Jobs on a Slurm cluster: each job becomes a batch job (sbatch) that runs `dem-worker` on a
// compute node. The server and the worker talk only through files in the job's folder, which
// must be on a filesystem both see (docs/slurm.md):
//
//   case.binpb     the case (a serialized dem.v1.Case)                        server -> worker
//   worker.spec    name, code version, checkpoint interval (key=value lines) server -> worker
//   job.sbatch     the batch script (sbatch options, then `exec dem-worker`)  server -> Slurm
//   events.jsonl   one dem.v1.JobEvent a line (protobuf JSON) holding a       worker -> server
//                  sample or live profiles, appended and fsync'ed as the run
//                  goes; the server follows it by offset
//   outcome        how the run ended, written once, atomically (tmp + rename)  worker -> server
//                  first line `succeeded` or `failed`, then the error text
//   worker.log     the worker's stdout and stderr, appended by every attempt   (for people)
//   worker.host    host and pid of the running worker                         (for people)
//   requeues       how many times the server has requeued the job             server
//   result.h5, checkpoint.h5   written by the worker (run_job), as for a local job
//
// A worker stopped by SIGTERM (scancel, the time limit, preemption) checkpoints and exits
// without an outcome; the server then requeues it (TIMEOUT, NODE_FAIL, a worker that died) or
// records the cancellation (a CancelJob), and a requeued worker resumes from the checkpoint.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "dem/service/job_runner.hpp"

namespace dem::service {

struct SlurmOptions {
  std::string partition;   // sbatch --partition; empty: the cluster's default
  std::string account;     // sbatch --account; empty: the user's default
  std::string time_limit;  // sbatch --time (e.g. "2:00:00", "1-00:00:00"); empty: partition's
  unsigned cpus_per_job = 0;  // sbatch --cpus-per-task; 0: the case's run.threads (at least 1)
  // The worker program as the compute nodes see it (an absolute path on a shared or
  // identically installed filesystem).
  std::filesystem::path worker = "dem-worker";
  // How often the server asks Slurm for the state of each job it follows (scontrol). The
  // events file is read at least every half second whatever this is.
  std::chrono::milliseconds poll_interval{5000};
  std::vector<std::string> extra_sbatch_args;  // given to sbatch as they are, after ours
  // A job killed by its time limit, a node failure or a dead worker is requeued from its last
  // checkpoint at most this many times, then FAILED with the Slurm state that ended it.
  unsigned max_requeues = 3;
  // Folder of sbatch, scontrol, scancel; empty: found on PATH.
  std::filesystem::path slurm_bin_dir;
  // On a CancelJob: how long to wait, after scancel, for the worker to have stopped (its
  // result file then holds everything computed) before the job is recorded CANCELLED.
  std::chrono::seconds cancel_wait{30};
  // A Slurm job that has ended without an outcome file is taken for a dead worker only after
  // this long: on NFS a file another client created can stay invisible for up to the
  // directory attribute cache time (acdirmax, 60 s by default).
  std::chrono::milliseconds outcome_grace{60'000};
};

class SlurmBackend final : public JobBackend {
 public:
  explicit SlurmBackend(SlurmOptions options);
  // Submits the job (or, with spec.executor_id set, re-attaches to that Slurm job), records the
  // Slurm job id, streams the samples and profiles from the events file, reports Slurm's state
  // of the job (spec.on_executor_state: started once Slurm runs it or its first event arrives)
  // and returns once the worker has written its outcome. On `stop`: with *spec.user_cancel set, scancel and kCancelled; without
  // (a server shutdown), kCancelled at once and the Slurm job keeps running for the next
  // server to re-attach to. Never throws.
  JobOutcome execute(const JobSpec& spec, std::stop_token stop, const SampleSink& on_sample,
                     const std::function<void(const std::string&)>& record_executor_id) override;
  const char* name() const override { return "slurm"; }

 private:
  SlurmOptions options_;
};

// The job-folder protocol, shared by the backend and dem-worker.
namespace slurm_files {

inline constexpr char kCase[] = "case.binpb";
inline constexpr char kSpec[] = "worker.spec";
inline constexpr char kScript[] = "job.sbatch";
inline constexpr char kEvents[] = "events.jsonl";
inline constexpr char kOutcome[] = "outcome";
inline constexpr char kLog[] = "worker.log";
inline constexpr char kHost[] = "worker.host";
inline constexpr char kRequeues[] = "requeues";

// Writes `bytes` to `path` through path.tmp, fsync and rename (a reader sees all or nothing).
void write_file_atomically(const std::filesystem::path& path, const std::string& bytes);

// case.binpb and worker.spec for a job (the JobSpec without its scene, which the worker
// rebuilds from the case). Throws std::runtime_error.
void write_worker_input(const JobSpec& spec);
// The JobSpec of a job folder as the worker sees it (scene validated from the case with the
// case library; CaseError if it is refused), folder = `folder`.
JobSpec read_worker_input(const std::filesystem::path& folder);

void write_outcome(const std::filesystem::path& folder, const JobOutcome& outcome);
std::optional<JobOutcome> read_outcome(const std::filesystem::path& folder);

// The worker's side of events.jsonl: cuts a partial last line an earlier attempt may have left,
// then appends one line per sample or profiles (a dem.v1.JobEvent with one of them); fsyncs at
// most every `sync_every` (and in flush()).
class EventWriter {
 public:
  explicit EventWriter(const std::filesystem::path& path,
                       std::chrono::milliseconds sync_every = std::chrono::milliseconds(500));
  ~EventWriter();
  EventWriter(const EventWriter&) = delete;
  EventWriter& operator=(const EventWriter&) = delete;
  void append(const dem::Sample& sample);
  void append(const dem::v1::Profiles& profiles);
  void flush();  // write and fsync what is buffered

 private:
  void append(const dem::v1::JobEvent& event);
  int fd_ = -1;
  std::string pending_;
  std::chrono::steady_clock::time_point last_sync_;
  std::chrono::milliseconds sync_every_;
};

// The server's side: reads the lines added since the last call (reopening the file each time,
// which also gives NFS's close-to-open consistency), keeps a partial last line for later.
// Samples at or before the last step delivered, and profiles at or before the time of the last
// profiles delivered, are skipped: a resumed worker repeats those between its checkpoint and
// where it was killed. A line that is a bare dem.v1.Sample (a worker older than profiles in
// the file) is read as a sample.
class EventReader {
 public:
  explicit EventReader(std::filesystem::path path) : path_(std::move(path)) {}
  // Calls `on_sample` for each new sample and `on_profiles` for new profiles, in the file's
  // order; returns how many events were delivered.
  std::size_t poll(const SampleSink& on_sample, const ProfilesSink& on_profiles = {});
  std::uint64_t last_step() const { return last_step_; }

 private:
  std::filesystem::path path_;
  std::uint64_t offset_ = 0;
  std::uint64_t last_step_ = 0;
  bool any_ = false;
  double last_profiles_time_ = 0;
  bool any_profiles_ = false;
};

}  // namespace slurm_files

}  // namespace dem::service
