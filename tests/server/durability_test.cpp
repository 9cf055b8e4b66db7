// What survives a crash of demd: kill -9 during a run, a restart on the same data folder.
#include <H5Cpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <chrono>
#include <fstream>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "dem/service/sha256.hpp"
#include "test_server.hpp"

namespace dem::testing {
namespace {

using dem::v1::Job;

Job get(dem::v1::DemService::Stub& stub, const std::string& name) {
  dem::v1::GetJobRequest request;
  request.set_name(name);
  grpc::ClientContext context;
  Job job;
  const grpc::Status status = stub.GetJob(&context, request, &job);
  EXPECT_TRUE(status.ok()) << status.error_message();
  return job;
}

Job wait_for_end(dem::v1::DemService::Stub& stub, const std::string& name) {
  dem::v1::WatchJobRequest request;
  request.set_name(name);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(4));
  auto reader = stub.WatchJob(&context, request);
  dem::v1::JobEvent event;
  Job last;
  while (reader->Read(&event))
    if (event.has_job()) last = event.job();
  EXPECT_TRUE(reader->Finish().ok());
  return last;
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

std::vector<double> read_doubles(const std::filesystem::path& file, const char* dataset) {
  H5::H5File h5(file.string(), H5F_ACC_RDONLY);
  const H5::DataSet d = h5.openDataSet(dataset);
  std::vector<double> values(static_cast<std::size_t>(d.getSpace().getSimpleExtentNpoints()));
  d.read(values.data(), H5::PredType::NATIVE_DOUBLE);
  return values;
}

std::filesystem::path result_of(const std::filesystem::path& data_dir, const std::string& name) {
  return data_dir / "jobs" / name.substr(5) / "result.h5";
}

TEST(Durability, KilledServerRestartedOnItsFolderFinishesEveryJobAndKeepsFinishedResults) {
  const std::filesystem::path folder = make_temp_dir("demd-durable");
  dem::v1::Case quick = quick_case();
  dem::v1::Case longer = quick;
  longer.mutable_run()->set_duration(quick.run().duration() * 4);
  std::string finished, running, queued;
  std::string finished_sha;
  {
    DemdProcess demd({"--slots", "1", "--checkpoint-steps", "5000"}, folder);
    auto stub = demd.stub();
    finished = submit(*stub, quick);
    ASSERT_EQ(wait_for_end(*stub, finished).state(), dem::v1::SUCCEEDED);
    finished_sha = get(*stub, finished).result_sha256();
    EXPECT_EQ(finished_sha.size(), 64u);
    running = submit(*stub, longer);
    queued = submit(*stub, quick);
    // Kill it in the middle of the run of `running`, after its first checkpoints (every 5000
    // steps, t = 0.5), with `queued` waiting.
    for (int i = 0; i < 2000 && get(*stub, running).progress().time() < 1.2; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_EQ(get(*stub, running).state(), dem::v1::RUNNING);
    ASSERT_EQ(get(*stub, queued).state(), dem::v1::QUEUED);
    demd.stop(SIGKILL);
  }
  DemdProcess demd({"--slots", "1", "--checkpoint-steps", "5000"}, folder);
  auto stub = demd.stub();
  const Job f = get(*stub, finished);
  EXPECT_EQ(f.state(), dem::v1::SUCCEEDED);
  EXPECT_EQ(service::sha256_file(result_of(folder, finished)), finished_sha);
  EXPECT_EQ(wait_for_end(*stub, running).state(), dem::v1::SUCCEEDED) << demd.log();
  EXPECT_EQ(wait_for_end(*stub, queued).state(), dem::v1::SUCCEEDED);
  EXPECT_NE(demd.log().find(running + ": resumed from its checkpoint"), std::string::npos)
      << demd.log();

  // The interrupted run gives what an uninterrupted one gives, bit for bit.
  const std::string again = submit(*stub, longer);
  ASSERT_EQ(wait_for_end(*stub, again).state(), dem::v1::SUCCEEDED);
  EXPECT_EQ(read_doubles(result_of(folder, running), "/timeseries/mean_velocity"),
            read_doubles(result_of(folder, again), "/timeseries/mean_velocity"));
  EXPECT_EQ(read_doubles(result_of(folder, running), "/grains/final"),
            read_doubles(result_of(folder, again), "/grains/final"));
  EXPECT_EQ(read_doubles(result_of(folder, running), "/timeseries/time"),
            read_doubles(result_of(folder, again), "/timeseries/time"));
  EXPECT_EQ(read_doubles(result_of(folder, running), "/energy/residual"),
            read_doubles(result_of(folder, again), "/energy/residual"));
  // A finished job keeps no checkpoint.
  EXPECT_FALSE(std::filesystem::exists(result_of(folder, running).parent_path() /
                                       "checkpoint.h5"));
  demd.stop();
  std::filesystem::remove_all(folder);
}

TEST(Durability, SigtermLeavesRunningJobsToTheNextServer) {
  const std::filesystem::path folder = make_temp_dir("demd-sigterm");
  dem::v1::Case longer = quick_case();
  longer.mutable_run()->set_duration(longer.run().duration() * 4);
  std::string running;
  {
    DemdProcess demd({}, folder);
    auto stub = demd.stub();
    running = submit(*stub, longer);
    for (int i = 0; i < 2000 && get(*stub, running).progress().time() < 0.3; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    const int status = demd.stop(SIGTERM);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
    // The shutdown checkpointed the run where it stopped.
    EXPECT_TRUE(std::filesystem::exists(result_of(folder, running).parent_path() /
                                        "checkpoint.h5"));
  }
  DemdProcess demd({}, folder);
  auto stub = demd.stub();
  EXPECT_EQ(wait_for_end(*stub, running).state(), dem::v1::SUCCEEDED);
  EXPECT_NE(demd.log().find(running + ": resumed from its checkpoint"), std::string::npos)
      << demd.log();
  demd.stop();
  std::filesystem::remove_all(folder);
}

}  // namespace
}  // namespace dem::testing
