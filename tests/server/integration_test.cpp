// A case goes through the real demd over loopback gRPC and comes back as an HDF5 file.
#include <H5Cpp.h>
#include <sys/wait.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include <grpcpp/grpcpp.h>

#include "test_server.hpp"

namespace dem::testing {
namespace {

using dem::v1::Job;
using dem::v1::JobEvent;

struct WatchResult {
  std::vector<JobEvent> events;
  grpc::Status status;
  Job last;
};

WatchResult watch(dem::v1::DemService::Stub& stub, const std::string& name,
                  std::uint64_t after = 0) {
  dem::v1::WatchJobRequest request;
  request.set_name(name);
  request.set_after_sequence(after);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(4));
  auto reader = stub.WatchJob(&context, request);
  WatchResult result;
  JobEvent event;
  while (reader->Read(&event)) {
    result.events.push_back(event);
    if (event.has_job()) result.last = event.job();
  }
  result.status = reader->Finish();
  return result;
}

Job submit(dem::v1::DemService::Stub& stub, const dem::v1::Case& c, grpc::Status* status) {
  dem::v1::SubmitJobRequest request;
  *request.mutable_case_() = c;
  grpc::ClientContext context;
  Job job;
  *status = stub.SubmitJob(&context, request, &job);
  return job;
}

std::string fetch(dem::v1::DemService::Stub& stub, const std::string& name,
                  std::uint64_t offset = 0) {
  dem::v1::FetchResultRequest request;
  request.set_name(name);
  request.set_offset(offset);
  grpc::ClientContext context;
  auto reader = stub.FetchResult(&context, request);
  dem::v1::ResultChunk chunk;
  std::string bytes;
  std::uint64_t total = 0;
  while (reader->Read(&chunk)) {
    EXPECT_EQ(chunk.offset(), offset + bytes.size());
    EXPECT_LE(chunk.data().size(), 64u * 1024u);
    bytes += chunk.data();
    total = chunk.total_size();
  }
  const grpc::Status status = reader->Finish();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(offset + bytes.size(), total);
  return bytes;
}

std::string string_attribute(const H5::H5File& file, const char* name) {
  const H5::Attribute attribute = file.openAttribute(name);
  std::string value;
  attribute.read(attribute.getStrType(), value);
  return value;
}

TEST(Integration, QuickCaseRunsToSucceededAndItsResultHasTheTimeSeries) {
  DemdProcess demd;
  auto stub = demd.stub();
  const dem::v1::Case c = quick_case();
  grpc::Status status;
  const Job job = submit(*stub, c, &status);
  ASSERT_TRUE(status.ok()) << status.error_message();
  ASSERT_TRUE(job.name().starts_with("jobs/"));
  // 128 bits in hex: not guessable from another job's name.
  EXPECT_EQ(job.name().size(), 5u + 32u);
  EXPECT_GT(job.grain_count(), 0u);

  const WatchResult watched = watch(*stub, job.name());
  ASSERT_TRUE(watched.status.ok()) << watched.status.error_message();
  ASSERT_EQ(watched.last.state(), dem::v1::SUCCEEDED) << watched.last.error();
  // The snapshot first, then states in order, samples in between with increasing time.
  ASSERT_TRUE(watched.events.front().has_job());
  std::vector<dem::v1::JobState> states;
  double previous_time = -1;
  std::size_t samples = 0, profiles = 0;
  for (std::size_t k = 1; k < watched.events.size(); ++k) {
    const JobEvent& e = watched.events[k];
    EXPECT_EQ(e.sequence(), k);
    if (e.has_profiles()) {
      // Live profiles: bins in z with a volume fraction between 0 and random close packing.
      ++profiles;
      EXPECT_GT(e.profiles().z_size(), 0);
      EXPECT_EQ(e.profiles().phi_size(), e.profiles().z_size());
      double largest_pair = 0;
      for (int b = 0; b < e.profiles().phi_size(); ++b) {
        const double phi = e.profiles().phi(b);
        EXPECT_GE(phi, 0.0);
        EXPECT_LT(phi, 0.75);
        // The default phi_max: the largest mean of two adjacent 0.5 D bins (1 D).
        if (b > 0) largest_pair = std::max(largest_pair, 0.5 * (phi + e.profiles().phi(b - 1)));
      }
      if (e.profiles().phi_size() == 1) largest_pair = e.profiles().phi(0);
      EXPECT_NEAR(e.profiles().phi_max(), largest_pair, 1e-12);
    }
    if (e.has_job()) states.push_back(e.job().state());
    if (e.has_sample()) {
      EXPECT_GT(e.sample().time(), previous_time);
      previous_time = e.sample().time();
      ++samples;
    }
  }
  EXPECT_EQ(states, (std::vector<dem::v1::JobState>{dem::v1::QUEUED, dem::v1::RUNNING,
                                                      dem::v1::SUCCEEDED}));
  const double duration = c.run().duration();
  const double interval = c.run().sample_interval();
  const std::size_t expected = static_cast<std::size_t>(std::llround(duration / interval)) + 1;
  EXPECT_EQ(samples, expected);
  EXPECT_NEAR(previous_time, duration, 1e-9);
  EXPECT_GE(profiles, 1u);

  const std::string bytes = fetch(*stub, job.name());
  const std::filesystem::path local = demd.data_dir() / "fetched.h5";
  std::ofstream(local, std::ios::binary).write(bytes.data(), bytes.size());
  H5::H5File file(local.string(), H5F_ACC_RDONLY);
  const H5::DataSet time = file.openDataSet("/timeseries/time");
  hsize_t dims[2] = {0, 0};
  time.getSpace().getSimpleExtentDims(dims);
  EXPECT_EQ(dims[0], expected);
  std::vector<double> times(dims[0]);
  time.read(times.data(), H5::PredType::NATIVE_DOUBLE);
  EXPECT_DOUBLE_EQ(times.front(), 0.0);
  EXPECT_NEAR(times.back(), duration, 1e-9);
  const H5::DataSet velocity = file.openDataSet("/timeseries/mean_velocity");
  ASSERT_EQ(velocity.getSpace().getSimpleExtentNdims(), 2);
  velocity.getSpace().getSimpleExtentDims(dims);
  EXPECT_EQ(dims[0], expected);
  EXPECT_EQ(dims[1], 3u);
  std::vector<double> v(dims[0] * 3);
  velocity.read(v.data(), H5::PredType::NATIVE_DOUBLE);
  // Grains start at rest and gravity pulls them down the slope.
  EXPECT_EQ(v[0], 0.0);
  EXPECT_GT(v[3 * (dims[0] - 1)], 0.0);
  file.openDataSet("/timeseries/kinetic_energy").getSpace().getSimpleExtentDims(dims);
  EXPECT_EQ(dims[0], expected);
  EXPECT_NE(string_attribute(file, "case").find("inclination_deg"), std::string::npos);
  EXPECT_FALSE(string_attribute(file, "code_version").empty());
  EXPECT_NE(string_attribute(file, "units").find("sqrt(D/g)"), std::string::npos);
  EXPECT_EQ(string_attribute(file, "end"), "duration");
  EXPECT_TRUE(file.nameExists("/profiles/phi"));
  EXPECT_TRUE(file.nameExists("/maps/vx"));
  EXPECT_TRUE(file.nameExists("/summary"));

  // A resumed download gives the tail of the same bytes.
  const std::string tail = fetch(*stub, job.name(), bytes.size() / 2);
  EXPECT_EQ(tail, bytes.substr(bytes.size() / 2));

  // A watcher that resumes after the last event it saw gets the snapshot and nothing else.
  const WatchResult resumed = watch(*stub, job.name(), watched.events.back().sequence());
  ASSERT_TRUE(resumed.status.ok());
  ASSERT_EQ(resumed.events.size(), 1u);
  EXPECT_EQ(resumed.events[0].job().state(), dem::v1::SUCCEEDED);
}

TEST(Integration, BadCaseIsInvalidArgumentNamingTheField) {
  DemdProcess demd;
  auto stub = demd.stub();
  dem::v1::Case c = quick_case();
  c.mutable_scene()->set_inclination_deg(95);
  grpc::Status status;
  submit(*stub, c, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("scene.inclination_deg"), std::string::npos)
      << status.error_message();

  c = quick_case();
  c.mutable_run()->set_dt(0.01);  // far above the collision time (about 5e-3)
  submit(*stub, c, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("run.dt"), std::string::npos) << status.error_message();

  // Nothing was queued.
  dem::v1::ListJobsRequest request;
  dem::v1::ListJobsResponse response;
  grpc::ClientContext context;
  ASSERT_TRUE(stub->ListJobs(&context, request, &response).ok());
  EXPECT_EQ(response.jobs_size(), 0);
}

TEST(Integration, CancelledRunningJobEndsCancelledAndKeepsItsSamples) {
  DemdProcess demd;
  auto stub = demd.stub();
  dem::v1::Case c = quick_case();
  c.mutable_run()->set_duration(1e4);  // would take hours
  grpc::Status status;
  const Job job = submit(*stub, c, &status);
  ASSERT_TRUE(status.ok()) << status.error_message();

  // Wait for the run to deliver a few samples, then cancel it.
  dem::v1::WatchJobRequest request;
  request.set_name(job.name());
  grpc::ClientContext context;
  auto reader = stub->WatchJob(&context, request);
  JobEvent event;
  int samples = 0;
  while (samples < 3 && reader->Read(&event)) samples += event.has_sample();
  ASSERT_EQ(samples, 3);
  {
    dem::v1::CancelJobRequest cancel;
    cancel.set_name(job.name());
    grpc::ClientContext cancel_context;
    Job cancelled;
    ASSERT_TRUE(stub->CancelJob(&cancel_context, cancel, &cancelled).ok());
  }
  Job last;
  while (reader->Read(&event))
    if (event.has_job()) last = event.job();
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_EQ(last.state(), dem::v1::CANCELLED);
  EXPECT_LT(last.progress().time(), 1e4);

  const std::string bytes = fetch(*stub, job.name());
  const std::filesystem::path local = demd.data_dir() / "cancelled.h5";
  std::ofstream(local, std::ios::binary).write(bytes.data(), bytes.size());
  H5::H5File file(local.string(), H5F_ACC_RDONLY);
  hsize_t dims[1] = {0};
  file.openDataSet("/timeseries/time").getSpace().getSimpleExtentDims(dims);
  EXPECT_GE(dims[0], 3u);
  EXPECT_EQ(string_attribute(file, "end"), "cancelled");
}

TEST(Integration, UnknownJobIsNotFoundAndAMalformedNameIsInvalid) {
  DemdProcess demd;
  auto stub = demd.stub();
  dem::v1::GetJobRequest request;
  Job job;
  request.set_name("jobs/0123456789abcdef0123456789abcdef");
  {
    grpc::ClientContext context;
    EXPECT_EQ(stub->GetJob(&context, request, &job).error_code(), grpc::StatusCode::NOT_FOUND);
  }
  request.set_name("../../etc/passwd");
  {
    grpc::ClientContext context;
    EXPECT_EQ(stub->GetJob(&context, request, &job).error_code(),
              grpc::StatusCode::INVALID_ARGUMENT);
  }
}

TEST(Integration, SameRequestIdGivesTheSameJob) {
  DemdProcess demd;
  auto stub = demd.stub();
  dem::v1::SubmitJobRequest request;
  *request.mutable_case_() = quick_case();
  request.set_request_id("sweep-7");
  Job first, second;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub->SubmitJob(&context, request, &first).ok());
  }
  {
    grpc::ClientContext context;
    ASSERT_TRUE(stub->SubmitJob(&context, request, &second).ok());
  }
  EXPECT_EQ(first.name(), second.name());
}

TEST(Integration, FullQueueAndCasesBeyondTheLimitsAreRefusedNamingTheLimit) {
  DemdProcess demd({"--slots", "1", "--max-queued", "1", "--max-grains", "1000",
                    "--max-duration", "1000", "--max-result-mib", "10"});
  auto stub = demd.stub();
  dem::v1::Case c = quick_case();
  c.mutable_run()->set_duration(900);  // runs for minutes: the slot stays busy
  grpc::Status status;
  submit(*stub, c, &status);  // runs
  ASSERT_TRUE(status.ok()) << status.error_message();
  for (int i = 0; i < 400; ++i) {  // until it has left the queue for the slot
    dem::v1::ListJobsRequest request;
    dem::v1::ListJobsResponse response;
    grpc::ClientContext context;
    stub->ListJobs(&context, request, &response);
    if (response.jobs(0).state() == dem::v1::RUNNING) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  submit(*stub, c, &status);  // waits
  ASSERT_TRUE(status.ok()) << status.error_message();
  submit(*stub, c, &status);  // one too many
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(status.error_message().find("max-queued"), std::string::npos)
      << status.error_message();

  dem::v1::Case big = quick_case();
  big.mutable_scene()->set_holdup(20);  // about 2300 grains
  submit(*stub, big, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("max_grains"), std::string::npos)
      << status.error_message();
  dem::v1::Case longer = quick_case();
  longer.mutable_run()->set_duration(2000);
  submit(*stub, longer, &status);
  EXPECT_NE(status.error_message().find("max_duration"), std::string::npos)
      << status.error_message();
  dem::v1::Case chatty = quick_case();
  chatty.mutable_run()->set_duration(900);
  chatty.mutable_run()->set_sample_interval(1e-4);  // 9 million samples
  submit(*stub, chatty, &status);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("max_result_bytes"), std::string::npos)
      << status.error_message();
}

TEST(Integration, SigtermStopsTheServerPromptly) {
  DemdProcess demd;
  auto stub = demd.stub();
  dem::v1::Case c = quick_case();
  c.mutable_run()->set_duration(1e4);
  grpc::Status status;
  submit(*stub, c, &status);
  ASSERT_TRUE(status.ok());
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const auto start = std::chrono::steady_clock::now();
  const int wait_status = demd.stop();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10));
  EXPECT_TRUE(WIFEXITED(wait_status));
  EXPECT_EQ(WEXITSTATUS(wait_status), 0);
}

}  // namespace
}  // namespace dem::testing
