// The executor's own state of a job (Job.executor_state) without a cluster: the job store's
// column and its migration, the job manager's QUEUED -> RUNNING on the backend's word, and the
// Slurm worker's events file carrying samples and profiles.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <thread>

#include "dem/service/case.hpp"
#include "dem/service/job_manager.hpp"
#include "dem/service/job_store.hpp"
#include "dem/service/slurm_backend.hpp"
#include "store_test_util.hpp"

namespace dem::service {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using test::sql;
using test::temp_dir;

TEST(JobStoreMigration, StoreWithoutExecutorStateColumnGainsItAndKeepsItsJobs) {
  const fs::path dir = temp_dir("store-migration");
  const fs::path path = dir / "jobs.sqlite";
  // The schema of the stores written before executor_state, with one job in it.
  dem::v1::Job old_job;
  old_job.set_name("jobs/0123abcd");
  old_job.set_state(dem::v1::RUNNING);
  old_job.set_executor("slurm");
  old_job.set_executor_id("42");
  std::string blob;
  ASSERT_TRUE(old_job.SerializeToString(&blob));
  sql(path,
      "CREATE TABLE jobs (seq INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL UNIQUE,"
      " request_id TEXT UNIQUE, state INTEGER NOT NULL, job BLOB NOT NULL)");
  sql(path, "INSERT INTO jobs(name, request_id, state, job) VALUES('jobs/0123abcd', 'r1', 2, X'" +
                [&] {
                  std::string hex;
                  static constexpr char kHex[] = "0123456789ABCDEF";
                  for (unsigned char c : blob) {
                    hex += kHex[c >> 4];
                    hex += kHex[c & 15];
                  }
                  return hex;
                }() + "')");
  ASSERT_EQ(sql(path, "SELECT COUNT(*) FROM pragma_table_info('jobs') WHERE name = "
                      "'executor_state'"),
            "0");
  {
    JobStore store(path);
    const std::vector<StoredJob> jobs = store.load();
    ASSERT_EQ(jobs.size(), 1u);
    EXPECT_EQ(jobs[0].job.name(), "jobs/0123abcd");
    EXPECT_EQ(jobs[0].job.executor_id(), "42");
    EXPECT_EQ(jobs[0].request_id, "r1");
    EXPECT_EQ(jobs[0].job.executor_state(), "");
    EXPECT_EQ(sql(path, "SELECT executor_state FROM jobs"), "");
    dem::v1::Job job = jobs[0].job;
    job.set_executor_state("PENDING (Resources)");
    store.update(job);
    dem::v1::Job other;
    other.set_name("jobs/4567ef");
    other.set_state(dem::v1::QUEUED);
    other.set_executor_state("PENDING (Priority)");
    store.insert(other, "");
  }
  EXPECT_EQ(sql(path, "SELECT executor_state FROM jobs WHERE name = 'jobs/0123abcd'"),
            "PENDING (Resources)");
  EXPECT_EQ(sql(path, "SELECT executor_state FROM jobs WHERE name = 'jobs/4567ef'"),
            "PENDING (Priority)");
  // Opened again (migrated already): nothing to add, everything there.
  JobStore again(path);
  const std::vector<StoredJob> jobs = again.load();
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs[0].job.executor_state(), "PENDING (Resources)");
  EXPECT_EQ(jobs[1].job.executor_state(), "PENDING (Priority)");
  fs::remove_all(dir);
}

// A backend with a queue of its own, driven by the test: it reports `PENDING (Resources)`
// until released, then starts the run, then ends it as told (or when stopped).
class QueueingBackend final : public JobBackend {
 public:
  JobOutcome execute(const JobSpec& spec, std::stop_token stop, const SampleSink& on_sample,
                     const std::function<void(const std::string&)>& record_executor_id) override {
    record_executor_id("7");
    spec.on_executor_state({.text = "PENDING (Priority)", .started = false});
    spec.on_executor_state({.text = "PENDING (Resources)", .started = false});
    if (!wait_for(stop, Step::kStart)) return {JobEnd::kCancelled, ""};
    spec.on_executor_state({.text = "RUNNING", .started = true});
    dem::Sample s;
    s.step = 0;
    on_sample(s);
    // Requeued: pending again, but the run has computed already.
    spec.on_executor_state({.text = "PENDING (BeginTime), requeue 1 of 3 after TIMEOUT",
                            .started = false});
    if (!wait_for(stop, Step::kEnd)) return {JobEnd::kCancelled, ""};
    spec.on_executor_state({.text = "COMPLETED", .started = true});
    return {JobEnd::kSucceeded, ""};
  }
  const char* name() const override { return "queueing"; }

  enum class Step { kNone, kStart, kEnd };
  void release(Step step) {
    {
      std::lock_guard lock(mutex_);
      released_ = step;
    }
    changed_.notify_all();
  }

 private:
  bool wait_for(std::stop_token stop, Step step) {
    std::unique_lock lock(mutex_);
    return changed_.wait(lock, stop, [&] { return released_ >= step; });
  }
  std::mutex mutex_;
  std::condition_variable_any changed_;
  Step released_ = Step::kNone;
};

dem::v1::Case quick() {
  return load_case_file(fs::path(EXAMPLES_DIR) / "quick.toml");
}

// The job's state and executor_state a little later (the backend runs on an executor thread).
dem::v1::Job settled(JobManager& manager, const std::string& name, const std::string& state) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  dem::v1::Job job = manager.get(name);
  while (job.executor_state() != state && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(5ms);
    job = manager.get(name);
  }
  return job;
}

struct Fixture {
  explicit Fixture(const std::string& what) : dir(temp_dir(what)) {
    auto b = std::make_unique<QueueingBackend>();
    backend = b.get();
    manager = std::make_unique<JobManager>(JobManagerOptions{.data_dir = dir},
                                           std::make_unique<LocalExecutor>(2), std::move(b));
  }
  ~Fixture() {
    manager.reset();
    fs::remove_all(dir);
  }
  fs::path dir;
  QueueingBackend* backend = nullptr;
  std::unique_ptr<JobManager> manager;
};

TEST(ExecutorState, JobPendingInItsBackendIsQueuedUntilTheBackendStartsItAndNeverGoesBack) {
  Fixture f("executor-state");
  const std::string name = f.manager->submit(quick()).name();
  dem::v1::Job job = settled(*f.manager, name, "PENDING (Resources)");
  EXPECT_EQ(job.state(), dem::v1::QUEUED);
  EXPECT_EQ(job.executor_state(), "PENDING (Resources)");
  EXPECT_EQ(job.start_time_unix_ms(), 0);
  f.backend->release(QueueingBackend::Step::kStart);
  job = settled(*f.manager, name, "PENDING (BeginTime), requeue 1 of 3 after TIMEOUT");
  EXPECT_EQ(job.state(), dem::v1::RUNNING) << "a requeued job went back to QUEUED";
  EXPECT_GT(job.start_time_unix_ms(), 0);
  f.backend->release(QueueingBackend::Step::kEnd);
  job = settled(*f.manager, name, "COMPLETED");
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (job.state() != dem::v1::SUCCEEDED && std::chrono::steady_clock::now() < deadline)
    job = f.manager->get(name);
  EXPECT_EQ(job.state(), dem::v1::SUCCEEDED);
  EXPECT_EQ(job.executor_state(), "COMPLETED");

  // The log a watcher replays: a snapshot for every change of state or executor state, in
  // order, and the sample after RUNNING.
  const JobManager::EventBatch batch =
      f.manager->events_after(name, 0, std::chrono::steady_clock::now());
  std::vector<std::string> seen;
  for (const dem::v1::JobEvent& e : batch.events) {
    if (e.has_job())
      seen.push_back(dem::v1::JobState_Name(e.job().state()) + " " + e.job().executor_state());
    if (e.has_sample()) seen.push_back("sample");
  }
  const std::vector<std::string> expected = {
      "QUEUED ",
      "QUEUED PENDING (Priority)",
      "QUEUED PENDING (Resources)",
      "RUNNING RUNNING",
      "sample",
      "RUNNING PENDING (BeginTime), requeue 1 of 3 after TIMEOUT",
      "RUNNING COMPLETED",
      "SUCCEEDED COMPLETED"};
  EXPECT_EQ(seen, expected);
  EXPECT_TRUE(batch.ended);
}

TEST(ExecutorState, CancelledJobPendingInItsBackendIsCancelledThroughTheBackendOnce) {
  Fixture f("executor-cancel");
  const std::string name = f.manager->submit(quick()).name();
  settled(*f.manager, name, "PENDING (Resources)");
  // The job is QUEUED but handed over: only the backend can end it (scancel, for Slurm).
  f.manager->cancel(name);
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  dem::v1::Job job = f.manager->get(name);
  while (job.state() != dem::v1::CANCELLED && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(5ms);
    job = f.manager->get(name);
  }
  EXPECT_EQ(job.state(), dem::v1::CANCELLED);
  std::this_thread::sleep_for(50ms);
  const JobManager::EventBatch batch =
      f.manager->events_after(name, 0, std::chrono::steady_clock::now());
  int cancelled = 0;
  for (const dem::v1::JobEvent& e : batch.events)
    cancelled += e.has_job() && e.job().state() == dem::v1::CANCELLED;
  EXPECT_EQ(cancelled, 1);
}

TEST(ExecutorState, LocalJobsHaveNoExecutorStateAndRunAtOnce) {
  const fs::path dir = temp_dir("executor-local");
  {
    JobManager manager(JobManagerOptions{.data_dir = dir}, std::make_unique<LocalExecutor>(1));
    dem::v1::Case c = quick();
    c.mutable_run()->set_duration(0.1);
    const std::string name = manager.submit(c).name();
    dem::v1::Job job = manager.get(name);
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (job.state() != dem::v1::SUCCEEDED && job.state() != dem::v1::FAILED &&
           std::chrono::steady_clock::now() < deadline) {
      std::this_thread::sleep_for(10ms);
      job = manager.get(name);
    }
    EXPECT_EQ(job.state(), dem::v1::SUCCEEDED) << job.error();
    EXPECT_EQ(job.executor_state(), "");
    EXPECT_GT(job.start_time_unix_ms(), 0);
  }
  fs::remove_all(dir);
}

dem::v1::Profiles profiles_at(double time) {
  dem::v1::Profiles p;
  p.set_time(time);
  p.add_z(0.25);
  p.add_phi(0.55);
  p.add_vx(1.5);
  return p;
}

dem::Sample sample_at(std::uint64_t step) {
  dem::Sample s;
  s.step = step;
  s.time = 1e-4 * static_cast<double>(step);
  return s;
}

TEST(EventsFile, CarriesSamplesAndProfilesInOrderOnceEachAcrossAResumedWorker) {
  const fs::path dir = temp_dir("events-file");
  const fs::path path = dir / slurm_files::kEvents;
  // A worker that wrote up to step 300 and profiles at t = 0.02, then was killed; its successor
  // resumed from step 100 and repeats steps 200, 300 and the profiles at 0.02.
  {
    slurm_files::EventWriter first(path);
    first.append(sample_at(100));
    first.append(sample_at(200));
    first.append(profiles_at(0.02));
    first.append(sample_at(300));
  }
  std::vector<std::string> seen;
  slurm_files::EventReader reader(path);
  const auto on_sample = [&](const dem::Sample& s) { seen.push_back("s" + std::to_string(s.step)); };
  const auto on_profiles = [&](const dem::v1::Profiles& p) {
    EXPECT_EQ(p.phi_size(), 1);
    EXPECT_DOUBLE_EQ(p.vx(0), 1.5);
    seen.push_back("p" + std::to_string(p.time()));
  };
  EXPECT_EQ(reader.poll(on_sample, on_profiles), 4u);
  {
    slurm_files::EventWriter second(path);
    second.append(sample_at(200));
    second.append(profiles_at(0.02));
    second.append(sample_at(300));
    second.append(sample_at(400));
    second.append(profiles_at(0.04));
  }
  EXPECT_EQ(reader.poll(on_sample, on_profiles), 2u);
  const std::vector<std::string> expected = {"s100", "s200", "p0.020000", "s300",
                                             "s400", "p0.040000"};
  EXPECT_EQ(seen, expected);
  fs::remove_all(dir);
}

TEST(EventsFile, BareSampleLinesOfAnOlderWorkerAreReadAsSamples) {
  const fs::path dir = temp_dir("events-old");
  const fs::path path = dir / slurm_files::kEvents;
  {
    std::ofstream out(path);
    out << "{\"step\":\"0\",\"time\":0,\"endTime\":5}\n"
        << "{\"step\":\"500\",\"time\":0.05,\"endTime\":5,\"kineticEnergy\":2.5}\n";
  }
  std::vector<dem::Sample> samples;
  slurm_files::EventReader reader(path);
  EXPECT_EQ(reader.poll([&](const dem::Sample& s) { samples.push_back(s); }), 2u);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[1].step, 500u);
  EXPECT_DOUBLE_EQ(samples[1].kinetic_energy, 2.5);
  EXPECT_DOUBLE_EQ(samples[1].end_time, 5);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace dem::service
