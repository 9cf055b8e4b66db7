// Retrying a request id whose job ended FAILED or CANCELLED (SubmitJobRequest.retry_failed):
// a new attempt under the same id, the earlier job kept as it ended, a queued, running or
// succeeded job returned as it is (idempotence), and the store's record of which job holds the
// id, across a restart and a failed transaction.
#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <mutex>
#include <thread>

#include "dem/service/case.hpp"
#include "dem/service/job_manager.hpp"
#include "dem/service/job_store.hpp"
#include "store_test_util.hpp"

namespace dem::service {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

using test::temp_dir;

// The request_id column of a job's row, "NULL" if it has none ("" if there is no such row).
std::string stored_request_id(const fs::path& store, const std::string& name) {
  return test::sql(store, "SELECT IFNULL(request_id, 'NULL') FROM jobs WHERE name = '" + name + "'");
}

// A backend whose first run fails and whose later runs compute until the test releases them
// (or their job is cancelled), then succeed.
class FailOnceBackend final : public JobBackend {
 public:
  JobOutcome execute(const JobSpec& spec, std::stop_token stop, const SampleSink&,
                     const std::function<void(const std::string&)>&) override {
    spec.on_executor_state({.text = {}, .started = true});
    std::unique_lock lock(mutex_);
    if (runs_++ == 0) return {JobEnd::kFailed, "scripted failure at t = 1"};
    if (!changed_.wait(lock, stop, [&] { return released_; })) return {JobEnd::kCancelled, ""};
    return {JobEnd::kSucceeded, ""};
  }
  const char* name() const override { return "fail-once"; }
  void release() {
    {
      std::lock_guard lock(mutex_);
      released_ = true;
    }
    changed_.notify_all();
  }

 private:
  std::mutex mutex_;
  std::condition_variable_any changed_;
  int runs_ = 0;
  bool released_ = false;
};

dem::v1::Case quick() { return load_case_file(fs::path(EXAMPLES_DIR) / "quick.toml"); }

dem::v1::Job wait_for(JobManager& manager, const std::string& name, dem::v1::JobState state) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  dem::v1::Job job = manager.get(name);
  while (job.state() != state && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(5ms);
    job = manager.get(name);
  }
  return job;
}

struct Fixture {
  explicit Fixture(const std::string& what) : dir(temp_dir(what)) { start(); }
  void start() {
    auto b = std::make_unique<FailOnceBackend>();
    backend = b.get();
    manager = std::make_unique<JobManager>(JobManagerOptions{.data_dir = dir},
                                           std::make_unique<LocalExecutor>(1), std::move(b));
  }
  ~Fixture() {
    manager.reset();
    fs::remove_all(dir);
  }
  fs::path dir;
  FailOnceBackend* backend = nullptr;
  std::unique_ptr<JobManager> manager;
};

TEST(Retry, FailedJobIsRetriedAsANewAttemptAndRunningOrSucceededOnesAreNot) {
  Fixture f("retry-failed");
  const dem::v1::Case c = quick();
  const dem::v1::Job first = f.manager->submit(c, "sweep-7");
  EXPECT_EQ(first.attempt(), 1u);
  ASSERT_EQ(wait_for(*f.manager, first.name(), dem::v1::FAILED).state(), dem::v1::FAILED);

  // Without retry_failed the request id still names the failed job.
  EXPECT_EQ(f.manager->submit(c, "sweep-7").name(), first.name());

  const dem::v1::Job second = f.manager->submit(c, "sweep-7", /*retry_failed=*/true);
  EXPECT_NE(second.name(), first.name());
  EXPECT_EQ(second.attempt(), 2u);
  EXPECT_EQ(second.retry_of(), first.name());
  ASSERT_EQ(wait_for(*f.manager, second.name(), dem::v1::RUNNING).state(), dem::v1::RUNNING);
  // A running attempt is the answer to every copy of the request, retry or not.
  EXPECT_EQ(f.manager->submit(c, "sweep-7", true).name(), second.name());
  EXPECT_EQ(f.manager->submit(c, "sweep-7").name(), second.name());

  f.backend->release();
  ASSERT_EQ(wait_for(*f.manager, second.name(), dem::v1::SUCCEEDED).state(), dem::v1::SUCCEEDED);
  EXPECT_EQ(f.manager->submit(c, "sweep-7", true).name(), second.name());

  // The failed attempt is kept as it ended.
  const dem::v1::Job kept = f.manager->get(first.name());
  EXPECT_EQ(kept.state(), dem::v1::FAILED);
  EXPECT_EQ(kept.error(), "scripted failure at t = 1");
  std::string token;
  EXPECT_EQ(f.manager->list(0, "", &token).size(), 2u);

  // The store moved the request id to the new attempt, so a restarted server knows it.
  const fs::path store = f.dir / "jobs.sqlite";
  EXPECT_EQ(stored_request_id(store, first.name()), "NULL");
  EXPECT_EQ(stored_request_id(store, second.name()), "sweep-7");
  f.manager.reset();
  f.start();
  EXPECT_EQ(f.manager->submit(c, "sweep-7", true).name(), second.name());
  EXPECT_EQ(f.manager->get(first.name()).state(), dem::v1::FAILED);
  const dem::v1::Job recovered = f.manager->get(second.name());
  EXPECT_EQ(recovered.attempt(), 2u);
  EXPECT_EQ(recovered.retry_of(), first.name());
}

TEST(Retry, CancelledJobIsRetriedAndAThirdAttemptCountsOn) {
  Fixture f("retry-cancelled");
  const dem::v1::Case c = quick();
  // The backend's first run fails; the second computes until cancelled.
  const dem::v1::Job first = f.manager->submit(c, "r");
  ASSERT_EQ(wait_for(*f.manager, first.name(), dem::v1::FAILED).state(), dem::v1::FAILED);
  const dem::v1::Job second = f.manager->submit(c, "r", true);
  ASSERT_EQ(wait_for(*f.manager, second.name(), dem::v1::RUNNING).state(), dem::v1::RUNNING);
  f.manager->cancel(second.name());
  ASSERT_EQ(wait_for(*f.manager, second.name(), dem::v1::CANCELLED).state(),
            dem::v1::CANCELLED);
  EXPECT_EQ(f.manager->submit(c, "r").name(), second.name());
  const dem::v1::Job third = f.manager->submit(c, "r", true);
  EXPECT_NE(third.name(), second.name());
  EXPECT_EQ(third.attempt(), 3u);
  EXPECT_EQ(third.retry_of(), second.name());
  f.backend->release();
  EXPECT_EQ(wait_for(*f.manager, third.name(), dem::v1::SUCCEEDED).state(), dem::v1::SUCCEEDED);
  // No request id: nothing to retry, every submission is a new job.
  EXPECT_NE(f.manager->submit(c, {}, true).name(), f.manager->submit(c, {}, true).name());
}

TEST(Retry, StoreMovesTheRequestIdInOneTransaction) {
  const fs::path dir = temp_dir("retry-store");
  const fs::path path = dir / "jobs.sqlite";
  {
    JobStore store(path);
    dem::v1::Job a, b;
    a.set_name("jobs/aa");
    a.set_state(dem::v1::FAILED);
    b.set_name("jobs/bb");
    b.set_state(dem::v1::QUEUED);
    store.insert(a, "r1");
    // The id held by another job, or by none: refused, naming both, and nothing changes.
    try {
      store.insert_retry("jobs/zz", b, "r1");
      ADD_FAILURE() << "a retry of a job that does not hold the id was accepted";
    } catch (const JobStoreError& e) {
      EXPECT_NE(std::string(e.what()).find("r1 is not held by jobs/zz"), std::string::npos)
          << e.what();
    }
    // A new job whose insertion fails (its name is taken) leaves the id where it was.
    EXPECT_THROW(store.insert_retry("jobs/aa", a, "r1"), JobStoreError);
    EXPECT_EQ(stored_request_id(path, "jobs/aa"), "r1");
    store.insert_retry("jobs/aa", b, "r1");
  }
  JobStore again(path);
  const std::vector<StoredJob> jobs = again.load();
  ASSERT_EQ(jobs.size(), 2u);
  EXPECT_EQ(jobs[0].job.name(), "jobs/aa");
  EXPECT_EQ(jobs[0].request_id, "");
  EXPECT_EQ(jobs[1].job.name(), "jobs/bb");
  EXPECT_EQ(jobs[1].request_id, "r1");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace dem::service
