#include "dem/service/job_manager.hpp"

#include <algorithm>
#include <array>
#include <fstream>
#include <system_error>

#include <spdlog/spdlog.h>

#include "dem/service/sha256.hpp"
#include "dem/simulation.hpp"

namespace dem::service {
namespace {

using dem::v1::Job;
using dem::v1::JobEvent;
using dem::v1::JobState;

std::int64_t now_unix_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// 128 random bits from the kernel's generator: a job name is a capability to read its results,
// so it must not be guessable from other names.
std::string random_id() {
  std::array<unsigned char, 16> bytes{};
  std::ifstream urandom("/dev/urandom", std::ios::binary);
  urandom.read(reinterpret_cast<char*>(bytes.data()), bytes.size());
  if (!urandom) throw std::runtime_error("cannot read /dev/urandom for a job id");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id;
  for (unsigned char b : bytes) {
    id.push_back(kHex[b >> 4]);
    id.push_back(kHex[b & 15]);
  }
  return id;
}

bool terminal(JobState s) {
  return s == dem::v1::SUCCEEDED || s == dem::v1::FAILED || s == dem::v1::CANCELLED;
}

}  // namespace

std::string job_name(std::string_view id) { return "jobs/" + std::string(id); }

std::string job_id(std::string_view name) {
  constexpr std::string_view kPrefix = "jobs/";
  if (!name.starts_with(kPrefix) || name.size() == kPrefix.size()) return {};
  const std::string_view id = name.substr(kPrefix.size());
  for (char c : id)
    if (!std::isalnum(static_cast<unsigned char>(c))) return {};
  return std::string(id);
}

struct JobManager::Record {
  Job job;
  dem::Scene scene;
  std::string case_json;
  std::filesystem::path result;
  std::filesystem::path checkpoint;
  std::vector<JobEvent> events;  // event k has sequence sequence_base_ + k + 1
  std::atomic<bool> cancel_requested = false;  // JobSpec::user_cancel points here
  // run() has taken the job from the executor's queue and handed it to the backend. It may
  // still be QUEUED (waiting in Slurm's queue), but it is no longer in demd's.
  bool handed_over = false;
};

// Feeds the live stream: every sample becomes an event and the job's progress.
JobManager::JobManager(JobManagerOptions options, std::unique_ptr<Executor> executor,
                       std::unique_ptr<JobBackend> backend)
    : options_(std::move(options)),
      executor_(std::move(executor)),
      backend_(backend ? std::move(backend) : std::make_unique<LocalBackend>()) {
  std::filesystem::create_directories(options_.data_dir / "jobs");
  store_ = std::make_unique<JobStore>(options_.data_dir / "jobs.sqlite");
  // 2^40 events per job and server start: a restarted server's sequence numbers are larger
  // than any its predecessor gave out, so a resuming watcher never skips a new event.
  sequence_base_ = (store_->incarnation() - 1) << 40;
  recover();
}

void JobManager::recover() {
  std::lock_guard lock(mutex_);
  for (StoredJob& stored : store_->load()) {
    auto record = std::make_shared<Record>();
    record->job = std::move(stored.job);
    const std::string& name = record->job.name();
    const std::string id = job_id(name);
    record->result = options_.data_dir / "jobs" / id / "result.h5";
    record->checkpoint = options_.data_dir / "jobs" / id / "checkpoint.h5";
    record->case_json = case_to_json(record->job.case_());
    jobs_.emplace(name, record);
    order_.push_back(name);
    if (!stored.request_id.empty()) by_request_id_.emplace(stored.request_id, name);
    const dem::v1::JobState state = record->job.state();
    if (terminal(state)) {
      JobEvent event;
      *event.mutable_job() = record->job;
      publish(*record, std::move(event));
      continue;
    }
    try {
      record->scene = scene_from_case(record->job.case_(), options_.limits);
    } catch (const CaseError& e) {
      change_state(*record, dem::v1::FAILED,
                   std::string("no longer accepted by this server: ") + e.what());
      continue;
    }
    // A job that was running goes on from its last checkpoint (run() finds it), or starts again
    // from the beginning if it has none.
    spdlog::info("{}: taken over from an earlier server ({}{})", name,
                 dem::v1::JobState_Name(state),
                 std::filesystem::exists(record->checkpoint) ? ", has a checkpoint" : "");
    change_state(*record, dem::v1::QUEUED);
    executor_->post(id, [this, record](std::stop_token stop) { run(record, stop); });
  }
}

JobManager::~JobManager() { shutdown(); }

JobManager::Record& JobManager::find(std::string_view name) const {
  const auto it = jobs_.find(name);
  if (it == jobs_.end()) {
    const std::string shown(name.substr(0, 80));
    if (job_id(name).empty())
      throw ServiceError(ServiceError::Code::kInvalidArgument,
                         "name: '" + shown + "' is not a job name (jobs/{id})");
    throw ServiceError(ServiceError::Code::kNotFound, "no job " + shown);
  }
  return *it->second;
}

void JobManager::publish(Record& r, JobEvent event) {
  event.set_sequence(sequence_base_ + r.events.size() + 1);
  r.events.push_back(std::move(event));
  changed_.notify_all();
}

void JobManager::change_state(Record& r, JobState state, const std::string& error) {
  r.job.set_state(state);
  if (!error.empty()) r.job.set_error(error);
  if (state == dem::v1::RUNNING) r.job.set_start_time_unix_ms(now_unix_ms());
  if (terminal(state)) {
    r.job.set_end_time_unix_ms(now_unix_ms());
    std::error_code ec;
    const auto size = std::filesystem::file_size(r.result, ec);
    if (!ec) {
      r.job.set_result_size(size);
      try {
        r.job.set_result_sha256(sha256_file(r.result));
      } catch (const std::exception& e) {
        spdlog::warn("{}: {}", r.job.name(), e.what());
      }
    }
  }
  // The store first: a state a watcher has seen is one a restarted server knows.
  store_->update(r.job);
  spdlog::info("{}: {}{}{}", r.job.name(), dem::v1::JobState_Name(state), error.empty() ? "" : ": ",
               error);
  JobEvent event;
  *event.mutable_job() = r.job;
  publish(r, std::move(event));
}

Job JobManager::submit(const dem::v1::Case& c, const std::string& request_id,
                       bool retry_failed) {
  dem::Scene scene;
  try {
    scene = scene_from_case(c, options_.limits);
  } catch (const CaseError& e) {
    throw ServiceError(ServiceError::Code::kInvalidArgument, e.what());
  }
  auto record = std::make_shared<Record>();
  Job submitted;
  {
    std::lock_guard lock(mutex_);
    if (stopping_)
      throw ServiceError(ServiceError::Code::kFailedPrecondition, "the server is shutting down");
    // The job this submission repeats, if it is a retry of an ended, unsuccessful one.
    const Record* previous = nullptr;
    if (!request_id.empty()) {
      const auto known = by_request_id_.find(request_id);
      if (known != by_request_id_.end()) {
        const Record& r = *jobs_.at(known->second);
        const JobState state = r.job.state();
        // Only an attempt that can no longer succeed is repeated: a queued, running or
        // succeeded job is the answer to every copy of the request, retry or not.
        if (!retry_failed || (state != dem::v1::FAILED && state != dem::v1::CANCELLED))
          return r.job;
        previous = &r;
      }
    }
    if (options_.max_queued > 0) {
      std::size_t queued = 0;
      // Jobs waiting for one of demd's slots; those waiting in Slurm's queue are not ours to
      // bound (the cluster's limits do).
      for (const auto& [name, r] : jobs_)
        queued += r->job.state() == dem::v1::QUEUED && !r->handed_over;
      if (queued >= options_.max_queued)
        throw ServiceError(ServiceError::Code::kResourceExhausted,
                           "the queue is full (" + std::to_string(options_.max_queued) +
                               " jobs waiting, the server's --max-queued)");
    }
    const std::string id = random_id();
    const std::string name = job_name(id);
    record->job.set_name(name);
    *record->job.mutable_case_() = c;
    record->job.set_create_time_unix_ms(now_unix_ms());
    record->job.set_executor(backend_->name());
    record->job.set_grain_count(scene.initial_grains.empty() ? scene.grain_count
                                                             : scene.initial_grains.size());
    record->scene = std::move(scene);
    record->case_json = case_to_json(c);
    const std::filesystem::path folder = options_.data_dir / "jobs" / id;
    std::filesystem::create_directories(folder);
    record->result = folder / "result.h5";
    record->checkpoint = folder / "checkpoint.h5";
    record->job.set_state(dem::v1::QUEUED);
    if (previous) {
      // Jobs made before attempts were counted say 0: they were the first.
      record->job.set_attempt(std::max(previous->job.attempt(), 1u) + 1);
      record->job.set_retry_of(previous->job.name());
      store_->insert_retry(previous->job.name(), record->job, request_id);
      spdlog::info("{}: attempt {} of request id {}, retrying {} ({}{}{})", name,
                   record->job.attempt(), request_id, previous->job.name(),
                   dem::v1::JobState_Name(previous->job.state()),
                   previous->job.error().empty() ? "" : ": ", previous->job.error());
    } else {
      record->job.set_attempt(1);
      store_->insert(record->job, request_id);
    }
    jobs_.emplace(name, record);
    order_.push_back(name);
    if (!request_id.empty()) by_request_id_[request_id] = name;
    change_state(*record, dem::v1::QUEUED);
    // Copied under the lock: once posted, the job may start and change on an executor thread.
    submitted = record->job;
  }
  executor_->post(job_id(submitted.name()),
                  [this, record](std::stop_token stop) { run(record, stop); });
  return submitted;
}

void JobManager::run(std::shared_ptr<Record> record, std::stop_token stop) {
  {
    std::lock_guard lock(mutex_);
    if (record->job.state() != dem::v1::QUEUED) return;
    // RUNNING once the backend says the run started (on_executor_state below).
    record->handed_over = true;
  }
  JobSpec spec;
  {
    std::lock_guard lock(mutex_);
    spec.name = record->job.name();
    spec.case_message = record->job.case_();
    spec.executor_id = record->job.executor_id();
  }
  spec.scene = record->scene;
  spec.case_json = record->case_json;
  spec.code_version = options_.code_version;
  spec.folder = record->result.parent_path();
  spec.checkpoint_every_steps = options_.checkpoint_every_steps;
  spec.user_cancel = &record->cancel_requested;
  const SampleSink on_sample = [this, &record](const dem::Sample& s) {
    JobEvent event;
    to_proto(s, *event.mutable_sample());
    std::lock_guard lock(mutex_);
    *record->job.mutable_progress() = event.sample();
    publish(*record, std::move(event));
  };
  spec.on_profiles = [this, &record](const dem::v1::Profiles& p) {
    JobEvent event;
    *event.mutable_profiles() = p;
    std::lock_guard lock(mutex_);
    publish(*record, std::move(event));
  };
  spec.on_executor_state = [this, &record](const ExecutorState& s) {
    std::lock_guard lock(mutex_);
    if (terminal(record->job.state())) return;
    // A job never goes back to QUEUED: one requeued by Slurm after it ran stays RUNNING, and
    // its executor_state says it is pending again.
    const bool starts = s.started && record->job.state() == dem::v1::QUEUED;
    if (!starts && s.text == record->job.executor_state()) return;
    record->job.set_executor_state(s.text);
    if (starts) {
      change_state(*record, dem::v1::RUNNING);  // stores and publishes the job
      return;
    }
    store_->update(record->job);
    JobEvent event;
    *event.mutable_job() = record->job;
    publish(*record, std::move(event));
  };
  const auto record_executor_id = [this, &record](const std::string& id) {
    std::lock_guard lock(mutex_);
    record->job.set_executor_id(id);
    store_->update(record->job);
  };
  JobOutcome outcome;
  try {
    outcome = backend_->execute(spec, stop, on_sample, record_executor_id);
  } catch (const std::exception& e) {
    outcome = {JobEnd::kFailed, e.what()};
  }
  const JobState end_state = outcome.end == JobEnd::kSucceeded   ? dem::v1::SUCCEEDED
                             : outcome.end == JobEnd::kCancelled ? dem::v1::CANCELLED
                                                                 : dem::v1::FAILED;
  const std::string& error = outcome.error;
  std::lock_guard lock(mutex_);
  if (end_state == dem::v1::CANCELLED && stopping_ && !record->cancel_requested) {
    // Stopped by a server shutdown, not by its user: it stays RUNNING (or QUEUED, if its
    // backend had not started it) in the store and the next server on this folder runs it
    // again.
    store_->update(record->job);
    spdlog::info("{}: interrupted by the shutdown at t = {}", record->job.name(),
                 record->job.progress().time());
    return;
  }
  // An ended job is never resumed: its checkpoint would only take space.
  std::error_code ec;
  std::filesystem::remove(record->checkpoint, ec);
  change_state(*record, end_state, error);
}

Job JobManager::get(std::string_view name) const {
  std::lock_guard lock(mutex_);
  return find(name).job;
}

std::vector<Job> JobManager::list(std::size_t page_size, std::string_view page_token,
                                  std::string* next_page_token) const {
  std::lock_guard lock(mutex_);
  std::size_t begin = 0;
  if (!page_token.empty()) {
    const auto it = std::find(order_.begin(), order_.end(), page_token);
    if (it == order_.end())
      throw ServiceError(ServiceError::Code::kInvalidArgument,
                         "page_token: not a token this server gave");
    begin = static_cast<std::size_t>(it - order_.begin()) + 1;
  }
  if (page_size == 0) page_size = order_.size();
  std::vector<Job> jobs;
  for (std::size_t i = begin; i < order_.size() && jobs.size() < page_size; ++i)
    jobs.push_back(jobs_.at(order_[i])->job);
  if (next_page_token) {
    next_page_token->clear();
    if (!jobs.empty() && begin + jobs.size() < order_.size())
      *next_page_token = jobs.back().name();
  }
  return jobs;
}

Job JobManager::cancel(std::string_view name) {
  std::unique_lock lock(mutex_);
  Record& r = find(name);
  if (terminal(r.job.state())) return r.job;
  const JobState before = r.job.state();
  r.cancel_requested = true;
  const std::string id = job_id(r.job.name());
  lock.unlock();
  // A job still in demd's queue is dropped by the executor and never runs, so it is marked
  // here; one handed to its backend (running, or queued in Slurm) stops at its next check and
  // run() records CANCELLED with what it computed so far.
  executor_->cancel(id);
  lock.lock();
  if (before == dem::v1::QUEUED && r.job.state() == dem::v1::QUEUED && !r.handed_over)
    change_state(r, dem::v1::CANCELLED);
  return r.job;
}

JobManager::EventBatch JobManager::events_after(
    std::string_view name, std::uint64_t after,
    std::chrono::steady_clock::time_point deadline) const {
  std::unique_lock lock(mutex_);
  const Record& r = find(name);
  // An after_sequence from before this server started replays this server's whole log.
  const std::size_t first =
      after <= sequence_base_ ? 0 : static_cast<std::size_t>(after - sequence_base_);
  changed_.wait_until(lock, deadline, [&] { return r.events.size() > first; });
  EventBatch batch;
  for (std::size_t k = first; k < r.events.size(); ++k) batch.events.push_back(r.events[k]);
  batch.ended = terminal(r.job.state()) && first + batch.events.size() >= r.events.size();
  return batch;
}

JobManager::ResultFile JobManager::result_file(std::string_view name) const {
  std::lock_guard lock(mutex_);
  const Record& r = find(name);
  if (!terminal(r.job.state()))
    throw ServiceError(ServiceError::Code::kFailedPrecondition,
                       std::string(name) + " is " + dem::v1::JobState_Name(r.job.state()) +
                           "; its result exists once it has ended");
  if (!std::filesystem::exists(r.result))
    throw ServiceError(ServiceError::Code::kFailedPrecondition,
                       std::string(name) + " ended without a result file: " + r.job.error());
  return {r.result, r.job.result_sha256()};
}

void JobManager::shutdown() {
  {
    std::lock_guard lock(mutex_);
    if (stopping_) return;
    stopping_ = true;
  }
  executor_->shutdown();
}

}  // namespace dem::service
