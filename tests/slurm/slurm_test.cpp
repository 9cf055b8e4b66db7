// demd --executor slurm against a real one-node Slurm cluster (scripts/slurm_cluster.sh):
// submit and watch (samples and profiles), a job waiting in Slurm's queue (QUEUED with Slurm's
// state and reason), cancel, a worker killed mid-run and requeued from its checkpoint, the
// requeue bound, and a server restart while the Slurm job runs. Needs root (the cluster's
// daemons); skipped otherwise.
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "../server/test_server.hpp"

namespace dem::testing {
namespace {

using dem::v1::Job;
using namespace std::chrono_literals;

struct Shell {
  int exit_code = -1;
  std::string output;
};

Shell sh(const std::string& command) {
  Shell r;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return r;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = fread(buffer, 1, sizeof buffer, pipe)) > 0) r.output.append(buffer, n);
  const int status = pclose(pipe);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The cluster for the whole binary: started if it is not running (and then stopped at the
// end), left alone if it is (ctest's slurm_cluster fixture starts and stops it).
std::string g_skip;  // why the tests are skipped; empty: they run

class ClusterEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    if (geteuid() != 0) {
      g_skip = "the slurm tests start slurmctld, slurmd and munged and must run as root";
      return;
    }
    const char* dir = std::getenv("DEM_SLURM_DIR");
    setenv("SLURM_CONF",
           ((dir ? std::string(dir) : std::string("/tmp/dem-slurm")) + "/slurm.conf").c_str(), 1);
    if (sh(std::string(SLURM_CLUSTER_SCRIPT) + " status").exit_code != 0) {
      const Shell start = sh(std::string(SLURM_CLUSTER_SCRIPT) + " start");
      if (start.exit_code != 0) {
        g_skip = "cannot start the test cluster: " + start.output;
        return;
      }
      started_ = true;
    }
  }
  void TearDown() override {
    if (started_) sh(std::string(SLURM_CLUSTER_SCRIPT) + " stop");
  }

 private:
  bool started_ = false;
};

const auto* const g_environment =
    ::testing::AddGlobalTestEnvironment(new ClusterEnvironment);

// "JobState" of `scontrol show job ID`, etc.
std::string slurm_field(const std::string& id, const std::string& key) {
  const Shell r = sh("scontrol --oneliner show job " + id);
  std::istringstream fields(r.output);
  std::string field;
  while (fields >> field)
    if (field.starts_with(key + "=")) return field.substr(key.size() + 1);
  return {};
}

dem::v1::Case case_of_duration(double duration) {
  dem::v1::Case c = quick_case();
  c.mutable_run()->set_duration(duration);
  return c;
}

class Slurm : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!g_skip.empty()) GTEST_SKIP() << g_skip;
  }
  void TearDown() override {
    for (const std::string& id : slurm_ids_) sh("scancel " + id);
  }

  // demd with the Slurm executor, polling fast, checkpointing every `checkpoint_steps`.
  std::unique_ptr<DemdProcess> start_demd(const std::filesystem::path& data,
                                          std::vector<std::string> extra = {},
                                          std::uint64_t checkpoint_steps = 50'000) {
    std::vector<std::string> args = {"--executor",      "slurm",
                                     "--slurm-worker",  DEM_WORKER_PATH,
                                     "--slurm-poll",    "0.5",
                                     "--slurm-outcome-grace", "2",
                                     "--checkpoint-steps", std::to_string(checkpoint_steps)};
    args.insert(args.end(), extra.begin(), extra.end());
    return std::make_unique<DemdProcess>(args, data);
  }

  std::string submit(dem::v1::DemService::Stub& stub, const dem::v1::Case& c) {
    dem::v1::SubmitJobRequest request;
    *request.mutable_case_() = c;
    grpc::ClientContext context;
    Job job;
    const grpc::Status status = stub.SubmitJob(&context, request, &job);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return job.name();
  }

  Job get(dem::v1::DemService::Stub& stub, const std::string& name) {
    dem::v1::GetJobRequest request;
    request.set_name(name);
    grpc::ClientContext context;
    Job job;
    const grpc::Status status = stub.GetJob(&context, request, &job);
    EXPECT_TRUE(status.ok()) << status.error_message();
    if (!job.executor_id().empty()) remember(job.executor_id());
    return job;
  }

  void remember(const std::string& id) {
    if (std::find(slurm_ids_.begin(), slurm_ids_.end(), id) == slurm_ids_.end())
      slurm_ids_.push_back(id);
  }

  // Follows WatchJob until the job ends, or `on_sample` returns false (then returns at once).
  // Fills `samples` with every sample seen, and profiles_ and snapshots_ with every profiles
  // and Job event; returns the last Job of the stream.
  Job watch(dem::v1::DemService::Stub& stub, const std::string& name,
            std::vector<dem::v1::Sample>& samples,
            const std::function<bool(const dem::v1::Sample&)>& on_sample = {},
            std::chrono::seconds timeout = 240s) {
    dem::v1::WatchJobRequest request;
    request.set_name(name);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + timeout);
    auto reader = stub.WatchJob(&context, request);
    dem::v1::JobEvent event;
    Job last;
    while (reader->Read(&event)) {
      if (event.has_job()) {
        last = event.job();
        snapshots_.push_back(last);
        if (!last.executor_id().empty()) remember(last.executor_id());
      }
      if (event.has_profiles()) profiles_.push_back(event.profiles());
      if (event.has_sample()) {
        samples.push_back(event.sample());
        if (on_sample && !on_sample(event.sample())) {
          context.TryCancel();
          while (reader->Read(&event)) {
          }
          reader->Finish();
          return last;
        }
      }
    }
    const grpc::Status status = reader->Finish();
    EXPECT_TRUE(status.ok()) << status.error_message();
    return last;
  }

  std::filesystem::path folder_of(const std::filesystem::path& data, const std::string& name) {
    return data / "jobs" / name.substr(5);
  }

  // "STATE executor_state" of every Job event watch() saw, in order.
  std::vector<std::string> states_seen() const {
    std::vector<std::string> seen;
    for (const Job& j : snapshots_)
      seen.push_back(dem::v1::JobState_Name(j.state()) + " " + j.executor_state());
    return seen;
  }
  // The first Job event whose executor_state starts with `prefix`; null if none.
  const Job* snapshot_with(const std::string& prefix) const {
    for (const Job& j : snapshots_)
      if (j.executor_state().starts_with(prefix)) return &j;
    return nullptr;
  }

  std::vector<std::string> slurm_ids_;
  std::vector<dem::v1::Profiles> profiles_;
  std::vector<Job> snapshots_;
};

std::string joined(const std::vector<std::string>& lines) {
  std::string text;
  for (const std::string& l : lines) text += l + "\n";
  return text;
}

// Profiles at the first sample and every `interval` after it, once each, in order, as for a
// local job.
void expect_whole_profiles(const std::vector<dem::v1::Profiles>& profiles, double duration,
                           double interval) {
  ASSERT_EQ(profiles.size(), static_cast<std::size_t>(duration / interval + 0.5) + 1);
  for (std::size_t i = 0; i < profiles.size(); ++i) {
    EXPECT_NEAR(profiles[i].time(), interval * static_cast<double>(i), 1e-6) << i;
    EXPECT_GT(profiles[i].z_size(), 0) << i;
    EXPECT_EQ(profiles[i].phi_size(), profiles[i].z_size()) << i;
    EXPECT_EQ(profiles[i].vx_size(), profiles[i].z_size()) << i;
  }
}

// Every sample once, in order, from the start to the end of the run.
void expect_whole_series(const std::vector<dem::v1::Sample>& samples, double duration,
                         double interval) {
  ASSERT_FALSE(samples.empty());
  EXPECT_EQ(samples.front().step(), 0u);
  for (std::size_t i = 1; i < samples.size(); ++i)
    ASSERT_GT(samples[i].step(), samples[i - 1].step()) << "sample " << i;
  EXPECT_NEAR(samples.back().time(), duration, 1e-9);
  EXPECT_EQ(samples.size(), static_cast<std::size_t>(duration / interval + 0.5) + 1);
}

TEST_F(Slurm, SubmittedJobRunsAsABatchJobAndStreamsItsSamples) {
  const std::filesystem::path data = make_temp_dir("slurm-submit");
  auto demd = start_demd(data);
  auto stub = demd->stub();
  dem::v1::Case c = quick_case();
  c.mutable_observables()->set_profile_interval(1);
  const std::string name = submit(*stub, c);
  std::vector<dem::v1::Sample> samples;
  const Job end = watch(*stub, name, samples);
  ASSERT_EQ(end.state(), dem::v1::SUCCEEDED) << end.error() << "\n" << demd->log();
  EXPECT_EQ(end.executor(), "slurm");
  ASSERT_FALSE(end.executor_id().empty());
  EXPECT_EQ(slurm_field(end.executor_id(), "JobState"), "COMPLETED");
  EXPECT_EQ(slurm_field(end.executor_id(), "JobName"), "dem-" + name.substr(5));
  expect_whole_series(samples, c.run().duration(), c.run().sample_interval());
  // The live profiles come back from the worker through the events file.
  expect_whole_profiles(profiles_, c.run().duration(), 1);
  EXPECT_EQ(end.executor_state(), "COMPLETED") << joined(states_seen());
  // demctl watch replays them, with Slurm's state on the job's lines.
  const ProcessResult watched = run_process({DEMCTL_PATH, "--server", demd->address(), "watch",
                                             name});
  EXPECT_EQ(watched.exit_code, 0) << watched.output;
  EXPECT_NE(watched.output.find("profiles t 5.000"), std::string::npos) << watched.output;
  EXPECT_NE(watched.output.find("SUCCEEDED, slurm: COMPLETED"), std::string::npos)
      << watched.output;
  const std::filesystem::path folder = folder_of(data, name);
  EXPECT_TRUE(std::filesystem::exists(folder / "result.h5"));
  EXPECT_GT(end.result_size(), 0u);
  EXPECT_EQ(read_text(folder / "outcome").substr(0, 9), "succeeded");
  EXPECT_NE(read_text(folder / "worker.log").find("the run ended: succeeded"), std::string::npos);
  // The result is fetched as for a local job.
  const ProcessResult fetch = run_process({DEMCTL_PATH, "--server", demd->address(), "fetch",
                                           name, "-o", (data / "fetched.h5").string()});
  EXPECT_EQ(fetch.exit_code, 0) << fetch.output;
  demd.reset();
  std::filesystem::remove_all(data);
}

TEST_F(Slurm, JobWaitingInSlurmsQueueIsQueuedWithSlurmsReasonThenRunning) {
  const std::filesystem::path data = make_temp_dir("slurm-pending");
  auto demd = start_demd(data);
  auto stub = demd->stub();
  // The whole node taken by a job that computes nothing: ours must wait for it.
  const Shell blocker = sh("sbatch --parsable --exclusive --job-name=dem-test-blocker "
                           "--output=/dev/null --wrap 'sleep 300'");
  ASSERT_EQ(blocker.exit_code, 0) << blocker.output;
  const std::string blocker_id = blocker.output.substr(0, blocker.output.find_first_of(";\n"));
  remember(blocker_id);
  for (int i = 0; i < 100 && slurm_field(blocker_id, "JobState") != "RUNNING"; ++i)
    std::this_thread::sleep_for(100ms);
  ASSERT_EQ(slurm_field(blocker_id, "JobState"), "RUNNING");

  const dem::v1::Case c = quick_case();
  const std::string name = submit(*stub, c);
  // Slurm gives the reason once its scheduler has looked at the job (at once, or at its next
  // pass): "PENDING (Resources)", or "PENDING (Priority)".
  Job pending;
  for (int i = 0; i < 200; ++i) {
    pending = get(*stub, name);
    if (pending.executor_state().starts_with("PENDING (")) break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(pending.executor_state().starts_with("PENDING (")) << pending.executor_state();
  EXPECT_EQ(pending.state(), dem::v1::QUEUED);
  EXPECT_EQ(pending.start_time_unix_ms(), 0);
  ASSERT_FALSE(pending.executor_id().empty());
  EXPECT_EQ(slurm_field(pending.executor_id(), "JobState"), "PENDING");
  const std::string shown = pending.executor_state();
  // demctl shows it: get with the Slurm id, list on the job's line.
  const ProcessResult got = run_process({DEMCTL_PATH, "--server", demd->address(), "get", name});
  EXPECT_NE(got.output.find("state: QUEUED"), std::string::npos) << got.output;
  EXPECT_NE(got.output.find("executor: slurm job " + pending.executor_id() + ": " + shown),
            std::string::npos)
      << got.output;
  const ProcessResult listed = run_process({DEMCTL_PATH, "--server", demd->address(), "list"});
  EXPECT_NE(listed.output.find("QUEUED"), std::string::npos) << listed.output;
  EXPECT_NE(listed.output.find("slurm: " + shown), std::string::npos) << listed.output;

  ASSERT_EQ(sh("scancel " + blocker_id).exit_code, 0);
  std::vector<dem::v1::Sample> samples;
  const Job end = watch(*stub, name, samples);
  ASSERT_EQ(end.state(), dem::v1::SUCCEEDED) << end.error() << "\n" << demd->log();
  expect_whole_series(samples, c.run().duration(), c.run().sample_interval());
  // QUEUED while Slurm has it pending, RUNNING from when Slurm runs it, never back.
  const std::vector<std::string> seen = states_seen();
  const auto running = std::find(seen.begin(), seen.end(), "RUNNING RUNNING");
  ASSERT_NE(running, seen.end()) << joined(seen);
  EXPECT_NE(std::find(seen.begin(), running, "QUEUED " + shown), running) << joined(seen);
  for (auto it = seen.begin(); it != running; ++it)
    EXPECT_TRUE(it->starts_with("QUEUED")) << joined(seen);
  for (auto it = running; it != seen.end(); ++it)
    EXPECT_FALSE(it->starts_with("QUEUED")) << joined(seen);
  EXPECT_EQ(seen.back(), "SUCCEEDED COMPLETED") << joined(seen);
  demd.reset();
  std::filesystem::remove_all(data);
}

TEST_F(Slurm, CancelJobScancelsTheBatchJob) {
  const std::filesystem::path data = make_temp_dir("slurm-cancel");
  auto demd = start_demd(data);
  auto stub = demd->stub();
  const std::string name = submit(*stub, case_of_duration(300));
  std::vector<dem::v1::Sample> samples;
  watch(*stub, name, samples, [](const dem::v1::Sample& s) { return s.time() < 0.5; });
  ASSERT_FALSE(samples.empty());
  const std::string id = get(*stub, name).executor_id();
  ASSERT_FALSE(id.empty());
  EXPECT_EQ(slurm_field(id, "JobState"), "RUNNING");
  const ProcessResult cancel =
      run_process({DEMCTL_PATH, "--server", demd->address(), "cancel", name});
  EXPECT_EQ(cancel.exit_code, 0) << cancel.output;
  const Job end = watch(*stub, name, samples, {}, 60s);
  EXPECT_EQ(end.state(), dem::v1::CANCELLED) << end.error() << "\n" << demd->log();
  EXPECT_EQ(slurm_field(id, "JobState"), "CANCELLED");
  const std::filesystem::path folder = folder_of(data, name);
  EXPECT_FALSE(std::filesystem::exists(folder / "outcome"));
  EXPECT_NE(read_text(folder / "worker.log").find("signal 15"), std::string::npos)
      << read_text(folder / "worker.log");
  EXPECT_NE(demd->log().find("scancel " + id), std::string::npos);
  demd.reset();
  std::filesystem::remove_all(data);
}

TEST_F(Slurm, KilledWorkerIsRequeuedAndFinishesFromItsCheckpoint) {
  const std::filesystem::path data = make_temp_dir("slurm-kill");
  auto demd = start_demd(data);
  auto stub = demd->stub();
  // The quick case runs 30,000 to 60,000 steps/s on one core: 1,000,000 steps, 15 s or more.
  const dem::v1::Case c = case_of_duration(100);
  const std::string name = submit(*stub, c);
  const std::filesystem::path folder = folder_of(data, name);
  std::vector<dem::v1::Sample> samples;
  // Past the checkpoints at steps 50,000 and 100,000.
  watch(*stub, name, samples, [](const dem::v1::Sample& s) { return s.time() < 12; });
  ASSERT_TRUE(std::filesystem::exists(folder / "checkpoint.h5"));
  const std::string id = get(*stub, name).executor_id();
  ASSERT_FALSE(id.empty());
  const Shell kill = sh("scancel --batch --signal=KILL " + id);
  ASSERT_EQ(kill.exit_code, 0) << kill.output;
  samples.clear();  // a new WatchJob replays the job's events from the start
  profiles_.clear();
  snapshots_.clear();
  const Job end = watch(*stub, name, samples, {}, 240s);
  ASSERT_EQ(end.state(), dem::v1::SUCCEEDED) << end.error() << "\n" << demd->log();
  EXPECT_EQ(end.executor_id(), id);  // requeued, not submitted again
  // The requeue shows in executor_state: Slurm's FAILED, demd's requeue, Slurm's next attempt,
  // and it stays there to the end; the job stays RUNNING throughout.
  const std::string seen = joined(states_seen());
  EXPECT_NE(snapshot_with("FAILED"), nullptr) << seen;
  const Job* requeued = snapshot_with("REQUEUED, requeue 1 of 3 after FAILED");
  ASSERT_NE(requeued, nullptr) << seen;
  EXPECT_EQ(requeued->state(), dem::v1::RUNNING);
  EXPECT_NE(seen.find("RUNNING RUNNING, requeue 1 of 3 after FAILED"), std::string::npos) << seen;
  EXPECT_EQ(end.executor_state(), "COMPLETED, requeue 1 of 3 after FAILED") << seen;
  // Profiles, as samples, once each although the second attempt repeated some.
  expect_whole_profiles(profiles_, c.run().duration(), 5);
  EXPECT_EQ(slurm_field(id, "Restarts"), "1");
  EXPECT_EQ(read_text(folder / "requeues"), "1\n");
  const std::string worker_log = read_text(folder / "worker.log");
  const auto resumed = worker_log.find("resumed from its checkpoint at step ");
  ASSERT_NE(resumed, std::string::npos) << worker_log;
  const std::uint64_t step = std::stoull(worker_log.substr(resumed + 35));
  EXPECT_GE(step, 100'000u) << worker_log.substr(resumed, 80);
  EXPECT_EQ(step % 50'000, 0u) << worker_log.substr(resumed, 80);
  EXPECT_NE(demd->log().find("requeueing from the last checkpoint"), std::string::npos);
  // The stream has every sample once, though the second attempt repeated those after its
  // checkpoint that the first had sent before it was killed.
  expect_whole_series(samples, c.run().duration(), c.run().sample_interval());
  demd.reset();
  std::filesystem::remove_all(data);
}

TEST_F(Slurm, JobThatReachesItsTimeLimitIsRequeuedFromItsCheckpoint) {
  const std::filesystem::path data = make_temp_dir("slurm-timeout");
  // sbatch --time=1: one minute; Slurm's time-limit check runs every 30 s or so.
  auto demd = start_demd(data, {"--slurm-time", "1"});
  auto stub = demd->stub();
  const std::string name = submit(*stub, case_of_duration(100'000));  // far longer than that
  const std::filesystem::path folder = folder_of(data, name);
  std::vector<dem::v1::Sample> samples;
  const auto started = std::chrono::steady_clock::now();
  watch(
      *stub, name, samples,
      [&](const dem::v1::Sample&) {
        return read_text(folder / "worker.log").find("resumed from its checkpoint") ==
               std::string::npos;
      },
      200s);
  const double waited =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count();
  const std::string id = get(*stub, name).executor_id();
  ASSERT_FALSE(id.empty());
  const std::string worker_log = read_text(folder / "worker.log");
  ASSERT_NE(worker_log.find("resumed from its checkpoint"), std::string::npos)
      << "after " << waited << " s:\n" << worker_log << "\n" << demd->log();
  EXPECT_GE(waited, 55.0);
  // The worker had SIGTERM at the limit, and checkpointed before it stopped.
  EXPECT_NE(worker_log.find("signal 15"), std::string::npos) << worker_log;
  EXPECT_NE(demd->log().find("ended TIMEOUT"), std::string::npos) << demd->log();
  EXPECT_EQ(slurm_field(id, "Restarts"), "1");
  EXPECT_EQ(read_text(folder / "requeues"), "1\n");
  EXPECT_EQ(get(*stub, name).state(), dem::v1::RUNNING);
  // Slurm's TIMEOUT was shown, then the requeue; Slurm runs it again (demd polls every 0.5 s).
  EXPECT_NE(snapshot_with("TIMEOUT"), nullptr) << joined(states_seen());
  std::string state;
  for (int i = 0; i < 50; ++i) {
    state = get(*stub, name).executor_state();
    if (state == "RUNNING, requeue 1 of 3 after TIMEOUT") break;
    std::this_thread::sleep_for(100ms);
  }
  EXPECT_EQ(state, "RUNNING, requeue 1 of 3 after TIMEOUT") << joined(states_seen());
  // Done here: cancel it.
  dem::v1::CancelJobRequest request;
  request.set_name(name);
  grpc::ClientContext context;
  Job job;
  ASSERT_TRUE(stub->CancelJob(&context, request, &job).ok());
  samples.clear();
  EXPECT_EQ(watch(*stub, name, samples, {}, 60s).state(), dem::v1::CANCELLED);
  demd.reset();
  std::filesystem::remove_all(data);
}

TEST_F(Slurm, WorkerThatKeepsDyingFailsNamingTheSlurmState) {
  const std::filesystem::path data = make_temp_dir("slurm-bound");
  auto demd = start_demd(data, {"--slurm-max-requeues", "0"});
  auto stub = demd->stub();
  const std::string name = submit(*stub, case_of_duration(300));
  std::vector<dem::v1::Sample> samples;
  watch(*stub, name, samples, [](const dem::v1::Sample& s) { return s.time() < 0.2; });
  const std::string id = get(*stub, name).executor_id();
  ASSERT_FALSE(id.empty());
  ASSERT_EQ(sh("scancel --batch --signal=KILL " + id).exit_code, 0);
  const Job end = watch(*stub, name, samples, {}, 60s);
  EXPECT_EQ(end.state(), dem::v1::FAILED);
  EXPECT_NE(end.error().find("Slurm job " + id + " ended FAILED"), std::string::npos)
      << end.error();
  EXPECT_NE(end.error().find("requeue"), std::string::npos) << end.error();
  demd.reset();
  std::filesystem::remove_all(data);
}

TEST_F(Slurm, RestartedServerReattachesToTheRunningBatchJob) {
  const std::filesystem::path data = make_temp_dir("slurm-restart");
  // Long enough to be still running when the second server starts (some 20 s or more).
  const dem::v1::Case c = case_of_duration(300);
  std::string name, id;
  std::filesystem::path folder;
  {
    auto demd = start_demd(data);
    auto stub = demd->stub();
    name = submit(*stub, c);
    folder = folder_of(data, name);
    std::vector<dem::v1::Sample> samples;
    watch(*stub, name, samples, [](const dem::v1::Sample& s) { return s.time() < 2; });
    id = get(*stub, name).executor_id();
    ASSERT_FALSE(id.empty());
    const int status = demd->stop(SIGTERM);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << demd->log();
    EXPECT_NE(demd->log().find("left running in Slurm as job " + id), std::string::npos)
        << demd->log();
  }
  // No server: the batch job goes on, its samples pile up in the job folder.
  EXPECT_EQ(slurm_field(id, "JobState"), "RUNNING");
  const auto lines = [&] {
    const std::string events = read_text(folder / "events.jsonl");
    return std::count(events.begin(), events.end(), '\n');
  };
  const auto before = lines();
  std::this_thread::sleep_for(1500ms);
  EXPECT_GT(lines(), before) << "the worker stopped with the server";

  ASSERT_EQ(slurm_field(id, "JobState"), "RUNNING") << "the run ended before the restart";
  auto demd = start_demd(data);
  auto stub = demd->stub();
  std::vector<dem::v1::Sample> samples;
  const Job end = watch(*stub, name, samples);
  ASSERT_EQ(end.state(), dem::v1::SUCCEEDED) << end.error() << "\n" << demd->log();
  EXPECT_EQ(end.executor_id(), id);
  EXPECT_EQ(slurm_field(id, "Restarts"), "0");  // the same run, never requeued
  EXPECT_FALSE(std::filesystem::exists(folder / "requeues"));
  EXPECT_NE(demd->log().find("re-attaching to Slurm job " + id), std::string::npos);
  // The new server's stream has the whole run, from before it started too.
  expect_whole_series(samples, c.run().duration(), c.run().sample_interval());
  demd.reset();
  std::filesystem::remove_all(data);
}

}  // namespace
}  // namespace dem::testing
