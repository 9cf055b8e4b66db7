// The jobs of a server: validation at submission, the queue, the state machine
// QUEUED -> RUNNING -> SUCCEEDED | FAILED | CANCELLED (QUEUED until the backend says the run
// started: a job waiting in Slurm's queue is QUEUED), the event log that watchers follow, and
// the result files in the data folder. Knows the proto messages, not gRPC.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "dem/scene.hpp"
#include "dem/service/case.hpp"
#include "dem/service/executor.hpp"
#include "dem/service/job_runner.hpp"
#include "dem/service/job_store.hpp"
#include "dem/v1/dem.pb.h"

namespace dem::service {

// An error a request can cause, with the gRPC code the service maps it to.
class ServiceError : public std::runtime_error {
 public:
  enum class Code { kInvalidArgument, kNotFound, kFailedPrecondition, kResourceExhausted };
  ServiceError(Code code, const std::string& message) : std::runtime_error(message), code_(code) {}
  Code code() const { return code_; }

 private:
  Code code_;
};

struct JobManagerOptions {
  // Results go to data_dir/jobs/{id}/result.h5, the job store is data_dir/jobs.sqlite. A
  // manager started on the folder of an earlier one takes its jobs over: finished ones as they
  // are, queued ones queued again, running ones run again.
  std::filesystem::path data_dir;
  CaseLimits limits;
  std::size_t max_queued = 0;  // jobs waiting beyond the running ones; 0: no limit
  std::string code_version;
  // A running job writes a checkpoint (data_dir/jobs/{id}/checkpoint.h5) this often, in steps
  // (rounded up to a sampling step), and when a shutdown stops it; 0: never.
  std::uint64_t checkpoint_every_steps = 50'000;
};

class JobManager {
 public:
  // Without a backend, jobs run in this process (LocalBackend).
  JobManager(JobManagerOptions options, std::unique_ptr<Executor> executor,
             std::unique_ptr<JobBackend> backend = nullptr);
  ~JobManager();
  JobManager(const JobManager&) = delete;
  JobManager& operator=(const JobManager&) = delete;

  // Validates the case (ServiceError kInvalidArgument naming the field) and queues it. The
  // same non-empty request id gives the same job, unless `retry_failed` and that job ended
  // FAILED or CANCELLED: then this case is queued as the request id's next attempt (attempt,
  // retry_of), and the earlier job stays as it ended, under its own name.
  dem::v1::Job submit(const dem::v1::Case& c, const std::string& request_id = {},
                      bool retry_failed = false);
  dem::v1::Job get(std::string_view name) const;  // kNotFound
  // Jobs in order of submission, from after `page_token` (a job name), at most page_size.
  std::vector<dem::v1::Job> list(std::size_t page_size, std::string_view page_token,
                                 std::string* next_page_token) const;
  // Cancels a queued or running job; a finished job is returned unchanged.
  dem::v1::Job cancel(std::string_view name);

  // Events of a job with sequence > after, waiting until `deadline` for one if none is there.
  // `ended` is set once the job is terminal and every event has been returned.
  struct EventBatch {
    std::vector<dem::v1::JobEvent> events;
    bool ended = false;
  };
  EventBatch events_after(std::string_view name, std::uint64_t after,
                          std::chrono::steady_clock::time_point deadline) const;

  // The result file of a job once it exists (kNotFound for an unknown job,
  // kFailedPrecondition while it is queued or running, or if it has no file).
  struct ResultFile {
    std::filesystem::path path;
    std::string sha256;  // recorded when the job ended
  };
  ResultFile result_file(std::string_view name) const;

  // Stops taking jobs, stops the running ones and waits for them. They stay QUEUED or
  // RUNNING in the job store, so a server started on the same folder takes them up again.
  void shutdown();

 private:
  struct Record;
  Record& find(std::string_view name) const;  // caller holds mutex_
  void run(std::shared_ptr<Record> record, std::stop_token stop);
  void publish(Record& r, dem::v1::JobEvent event);  // caller holds mutex_
  void change_state(Record& r, dem::v1::JobState state, const std::string& error = {});
  void recover();  // jobs of an earlier server on the same folder

  JobManagerOptions options_;
  std::unique_ptr<Executor> executor_;
  std::unique_ptr<JobBackend> backend_;
  std::unique_ptr<JobStore> store_;
  std::uint64_t sequence_base_ = 0;  // event k of a job has sequence sequence_base_ + k + 1
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::map<std::string, std::shared_ptr<Record>, std::less<>> jobs_;  // by name
  std::vector<std::string> order_;                                    // names by submission
  std::map<std::string, std::string, std::less<>> by_request_id_;
  bool stopping_ = false;
};

// Resource name of a job id, and back (empty if not of the form jobs/{id}).
std::string job_name(std::string_view id);
std::string job_id(std::string_view name);

}  // namespace dem::service
