#include "dem/service/grpc_service.hpp"

#include <fstream>
#include <vector>

namespace dem::service {
namespace {

grpc::Status to_status(const ServiceError& e) {
  switch (e.code()) {
    case ServiceError::Code::kInvalidArgument:
      return {grpc::StatusCode::INVALID_ARGUMENT, e.what()};
    case ServiceError::Code::kNotFound: return {grpc::StatusCode::NOT_FOUND, e.what()};
    case ServiceError::Code::kFailedPrecondition:
      return {grpc::StatusCode::FAILED_PRECONDITION, e.what()};
    case ServiceError::Code::kResourceExhausted:
      return {grpc::StatusCode::RESOURCE_EXHAUSTED, e.what()};
  }
  return {grpc::StatusCode::INTERNAL, e.what()};
}

// Runs a handler, turning what it throws into a status: nothing a request does may take the
// server down.
template <typename F>
grpc::Status guarded(F&& f) {
  try {
    return f();
  } catch (const ServiceError& e) {
    return to_status(e);
  } catch (const std::exception& e) {
    return {grpc::StatusCode::INTERNAL, e.what()};
  }
}

}  // namespace

DemServiceImpl::DemServiceImpl(JobManager& jobs, ServiceOptions options)
    : jobs_(jobs), options_(options) {}

grpc::Status DemServiceImpl::SubmitJob(grpc::ServerContext*,
                                       const dem::v1::SubmitJobRequest* request,
                                       dem::v1::Job* job) {
  return guarded([&] {
    *job = jobs_.submit(request->case_(), request->request_id());
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::GetJob(grpc::ServerContext*, const dem::v1::GetJobRequest* request,
                                    dem::v1::Job* job) {
  return guarded([&] {
    *job = jobs_.get(request->name());
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::ListJobs(grpc::ServerContext*,
                                      const dem::v1::ListJobsRequest* request,
                                      dem::v1::ListJobsResponse* response) {
  return guarded([&] {
    if (request->page_size() < 0)
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT, "page_size: must be >= 0");
    std::string next;
    for (dem::v1::Job& job : jobs_.list(request->page_size(), request->page_token(), &next))
      *response->add_jobs() = std::move(job);
    response->set_next_page_token(next);
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::CancelJob(grpc::ServerContext*,
                                       const dem::v1::CancelJobRequest* request,
                                       dem::v1::Job* job) {
  return guarded([&] {
    *job = jobs_.cancel(request->name());
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::WatchJob(grpc::ServerContext* context,
                                      const dem::v1::WatchJobRequest* request,
                                      grpc::ServerWriter<dem::v1::JobEvent>* writer) {
  return guarded([&] {
    // The snapshot first (sequence 0: it is not an event of the log), then the log from
    // after_sequence on, live, until the job has ended and everything was sent.
    dem::v1::JobEvent snapshot;
    *snapshot.mutable_job() = jobs_.get(request->name());
    if (!writer->Write(snapshot)) return grpc::Status::OK;
    std::uint64_t after = request->after_sequence();
    for (;;) {
      if (context->IsCancelled()) return grpc::Status::CANCELLED;
      if (stopping_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down");
      JobManager::EventBatch batch = jobs_.events_after(
          request->name(), after, std::chrono::steady_clock::now() + options_.watch_poll);
      for (const dem::v1::JobEvent& event : batch.events) {
        if (!writer->Write(event)) return grpc::Status::OK;  // the client went away
        after = event.sequence();
      }
      if (batch.ended) return grpc::Status::OK;
    }
  });
}

grpc::Status DemServiceImpl::FetchResult(grpc::ServerContext* context,
                                         const dem::v1::FetchResultRequest* request,
                                         grpc::ServerWriter<dem::v1::ResultChunk>* writer) {
  return guarded([&] {
    const JobManager::ResultFile result = jobs_.result_file(request->name());
    const std::filesystem::path& path = result.path;
    std::ifstream file(path, std::ios::binary);
    if (!file) return grpc::Status(grpc::StatusCode::INTERNAL, "cannot open the result file");
    const std::uint64_t total = std::filesystem::file_size(path);
    if (request->offset() > total)
      return grpc::Status(grpc::StatusCode::OUT_OF_RANGE,
                          "offset: " + std::to_string(request->offset()) +
                              " is beyond the end of the result (" + std::to_string(total) +
                              " bytes)");
    file.seekg(static_cast<std::streamoff>(request->offset()));
    std::vector<char> buffer(options_.result_chunk_bytes);
    std::uint64_t offset = request->offset();
    dem::v1::ResultChunk chunk;
    do {
      if (context->IsCancelled()) return grpc::Status::CANCELLED;
      file.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      const std::size_t n = static_cast<std::size_t>(file.gcount());
      chunk.set_offset(offset);
      chunk.set_total_size(total);
      chunk.set_sha256(result.sha256);
      chunk.set_data(buffer.data(), n);
      if (!writer->Write(chunk)) return grpc::Status::OK;
      offset += n;
    } while (offset < total && file);
    return grpc::Status::OK;
  });
}

}  // namespace dem::service
