// DemService over gRPC: adapts requests to the JobManager and its errors to status codes.
#pragma once

#include <atomic>
#include <chrono>

#include "dem/service/job_manager.hpp"
#include "dem/v1/dem.grpc.pb.h"

namespace dem::service {

struct ServiceOptions {
  std::size_t result_chunk_bytes = 64 * 1024;
  // How long a WatchJob stream waits for an event before it checks that its client is
  // still there.
  std::chrono::milliseconds watch_poll{500};
  // A WatchJob stream with no event for this long gets a heartbeat.
  std::chrono::milliseconds heartbeat{10'000};
  // Bearer token every RPC of DemService must carry ("authorization: Bearer TOKEN"); empty:
  // no check (a loopback-only server for one user).
  std::string token;
  std::size_t max_page_size = 1000;
};

class DemServiceImpl final : public dem::v1::DemService::Service {
 public:
  DemServiceImpl(JobManager& jobs, ServiceOptions options = {});

  grpc::Status SubmitJob(grpc::ServerContext*, const dem::v1::SubmitJobRequest*,
                         dem::v1::Job*) override;
  grpc::Status GetJob(grpc::ServerContext*, const dem::v1::GetJobRequest*,
                      dem::v1::Job*) override;
  grpc::Status ListJobs(grpc::ServerContext*, const dem::v1::ListJobsRequest*,
                        dem::v1::ListJobsResponse*) override;
  grpc::Status CancelJob(grpc::ServerContext*, const dem::v1::CancelJobRequest*,
                         dem::v1::Job*) override;
  grpc::Status WatchJob(grpc::ServerContext*, const dem::v1::WatchJobRequest*,
                        grpc::ServerWriter<dem::v1::JobEvent>*) override;
  grpc::Status FetchResult(grpc::ServerContext*, const dem::v1::FetchResultRequest*,
                           grpc::ServerWriter<dem::v1::ResultChunk>*) override;

  // Ends open WatchJob streams at their next poll (server shutdown).
  void stop_streams() { stopping_ = true; }

 private:
  grpc::Status authorize(const grpc::ServerContext* context) const;
  JobManager& jobs_;
  ServiceOptions options_;
  std::atomic<bool> stopping_{false};
};

}  // namespace dem::service
