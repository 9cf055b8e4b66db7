#include "dem/service/grpc_service.hpp"

#include <openssl/crypto.h>

#include <fstream>
#include <vector>

namespace dem::service {
namespace {

// Status messages travel in a header, whose size gRPC bounds (8 KiB by default).
std::string bounded(const char* message) {
  constexpr std::size_t kLongest = 2000;
  std::string text = message;
  if (text.size() > kLongest) text = text.substr(0, kLongest) + "... (cut)";
  return text;
}

grpc::Status to_status(const ServiceError& e) {
  const std::string message = bounded(e.what());
  switch (e.code()) {
    case ServiceError::Code::kInvalidArgument:
      return {grpc::StatusCode::INVALID_ARGUMENT, message};
    case ServiceError::Code::kNotFound: return {grpc::StatusCode::NOT_FOUND, message};
    case ServiceError::Code::kFailedPrecondition:
      return {grpc::StatusCode::FAILED_PRECONDITION, message};
    case ServiceError::Code::kResourceExhausted:
      return {grpc::StatusCode::RESOURCE_EXHAUSTED, message};
  }
  return {grpc::StatusCode::INTERNAL, message};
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
    return {grpc::StatusCode::INTERNAL, bounded(e.what())};
  }
}

std::int64_t now_unix_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

grpc::Status DemServiceImpl::authorize(const grpc::ServerContext* context) const {
  if (options_.token.empty()) return grpc::Status::OK;
  const auto& metadata = context->client_metadata();
  const auto it = metadata.find("authorization");
  if (it == metadata.end())
    return {grpc::StatusCode::UNAUTHENTICATED,
            "this server needs a token: demctl --token or DEM_TOKEN"};
  const std::string_view given(it->second.data(), it->second.size());
  const std::string expected = "Bearer " + options_.token;
  // Constant time: how long a refusal takes says nothing of how much of a guess was right.
  if (given.size() != expected.size() ||
      CRYPTO_memcmp(given.data(), expected.data(), expected.size()) != 0)
    return {grpc::StatusCode::UNAUTHENTICATED, "wrong token"};
  return grpc::Status::OK;
}

DemServiceImpl::DemServiceImpl(JobManager& jobs, ServiceOptions options)
    : jobs_(jobs), options_(options) {}

grpc::Status DemServiceImpl::SubmitJob(grpc::ServerContext* context,
                                       const dem::v1::SubmitJobRequest* request,
                                       dem::v1::Job* job) {
  if (grpc::Status denied = authorize(context); !denied.ok()) return denied;
  return guarded([&] {
    *job = jobs_.submit(request->case_(), request->request_id(), request->retry_failed());
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::GetJob(grpc::ServerContext* context, const dem::v1::GetJobRequest* request,
                                    dem::v1::Job* job) {
  if (grpc::Status denied = authorize(context); !denied.ok()) return denied;
  return guarded([&] {
    *job = jobs_.get(request->name());
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::ListJobs(grpc::ServerContext* context,
                                      const dem::v1::ListJobsRequest* request,
                                      dem::v1::ListJobsResponse* response) {
  if (grpc::Status denied = authorize(context); !denied.ok()) return denied;
  return guarded([&] {
    if (request->page_size() < 0 ||
        static_cast<std::size_t>(request->page_size()) > options_.max_page_size)
      return grpc::Status(grpc::StatusCode::INVALID_ARGUMENT,
                          "page_size: allowed 0 <= page_size <= " +
                              std::to_string(options_.max_page_size) + " (0: the largest)");
    const std::size_t page_size =
        request->page_size() == 0 ? options_.max_page_size : request->page_size();
    std::string next;
    for (dem::v1::Job& job : jobs_.list(page_size, request->page_token(), &next))
      *response->add_jobs() = std::move(job);
    response->set_next_page_token(next);
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::CancelJob(grpc::ServerContext* context,
                                       const dem::v1::CancelJobRequest* request,
                                       dem::v1::Job* job) {
  if (grpc::Status denied = authorize(context); !denied.ok()) return denied;
  return guarded([&] {
    *job = jobs_.cancel(request->name());
    return grpc::Status::OK;
  });
}

grpc::Status DemServiceImpl::WatchJob(grpc::ServerContext* context,
                                      const dem::v1::WatchJobRequest* request,
                                      grpc::ServerWriter<dem::v1::JobEvent>* writer) {
  if (grpc::Status denied = authorize(context); !denied.ok()) return denied;
  return guarded([&] {
    // The snapshot first (sequence 0: it is not an event of the log), then the log from
    // after_sequence on, live, until the job has ended and everything was sent.
    dem::v1::JobEvent snapshot;
    *snapshot.mutable_job() = jobs_.get(request->name());
    if (!writer->Write(snapshot)) return grpc::Status::OK;
    std::uint64_t after = request->after_sequence();
    auto last_write = std::chrono::steady_clock::now();
    for (;;) {
      if (context->IsCancelled()) return grpc::Status::CANCELLED;
      if (stopping_) return grpc::Status(grpc::StatusCode::UNAVAILABLE, "server shutting down");
      JobManager::EventBatch batch = jobs_.events_after(
          request->name(), after, std::chrono::steady_clock::now() + options_.watch_poll);
      for (const dem::v1::JobEvent& event : batch.events) {
        if (!writer->Write(event)) return grpc::Status::OK;  // the client went away
        after = event.sequence();
      }
      const auto now = std::chrono::steady_clock::now();
      if (!batch.events.empty()) {
        last_write = now;
      } else if (now - last_write >= options_.heartbeat) {
        dem::v1::JobEvent heartbeat;
        heartbeat.mutable_heartbeat()->set_server_time_unix_ms(now_unix_ms());
        if (!writer->Write(heartbeat)) return grpc::Status::OK;
        last_write = now;
      }
      if (batch.ended) return grpc::Status::OK;
    }
  });
}

grpc::Status DemServiceImpl::FetchResult(grpc::ServerContext* context,
                                         const dem::v1::FetchResultRequest* request,
                                         grpc::ServerWriter<dem::v1::ResultChunk>* writer) {
  if (grpc::Status denied = authorize(context); !denied.ok()) return denied;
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
