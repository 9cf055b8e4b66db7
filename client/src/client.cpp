#include "client.hpp"
#include "plot.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "dem/service/case.hpp"
#include "dem/service/sha256.hpp"

namespace demctl {

namespace fs = std::filesystem;
using dem::v1::DemService;



int exit_code(const grpc::Status& status) {
  switch (status.error_code()) {
    case grpc::StatusCode::INVALID_ARGUMENT:
    case grpc::StatusCode::OUT_OF_RANGE: return kExitDataError;
    case grpc::StatusCode::NOT_FOUND: return kExitNoInput;
    case grpc::StatusCode::UNAVAILABLE:
    case grpc::StatusCode::DEADLINE_EXCEEDED: return kExitUnavailable;
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return kExitTempFail;
    case grpc::StatusCode::UNAUTHENTICATED:
    case grpc::StatusCode::PERMISSION_DENIED: return kExitNoPermission;
    default: return kExitSoftware;
  }
}

void check(const grpc::Status& status, const std::string& what, const std::string& server) {
  if (status.ok()) return;
  std::string message = what + ": " + status.error_message();
  if (status.error_code() == grpc::StatusCode::UNAVAILABLE)
    message = what + ": cannot reach the server at " + server + " (" + status.error_message() +
              "); is demd running there? (--server or DEM_SERVER)";
  throw CommandError{exit_code(status), message};
}

std::string as_job_name(const std::string& job) {
  return job.starts_with("jobs/") ? job : "jobs/" + job;
}

int exit_code(dem::v1::JobState state) {
  switch (state) {
    case dem::v1::SUCCEEDED: return 0;
    case dem::v1::CANCELLED: return kExitCancelled;
    default: return kExitFailed;
  }
}

dem::v1::Case load_case(const std::string& path) {
  try {
    return dem::service::load_case_file(path);
  } catch (const dem::service::CaseError& e) {
    throw CommandError{kExitDataError, e.what()};
  } catch (const dem::service::CaseFileMissing& e) {
    throw CommandError{kExitNoInput, e.what()};
  }
}



std::shared_ptr<grpc::ChannelCredentials> credentials(const Connection& c) {
  if (!c.tls && c.tls_ca.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  if (!c.tls_ca.empty()) {
    std::ifstream in(c.tls_ca);
    if (!in) throw CommandError{kExitNoInput, "cannot read the CA file " + c.tls_ca};
    std::stringstream text;
    text << in.rdbuf();
    ssl.pem_root_certs = text.str();
  }
  return grpc::SslCredentials(ssl);
}

dem::v1::Job submit(Session& s, const dem::v1::Case& c, const std::string& request_id,
                    bool retry_failed) {
  dem::v1::SubmitJobRequest request;
  *request.mutable_case_() = c;
  request.set_request_id(request_id);
  request.set_retry_failed(retry_failed);
  dem::v1::Job job;
  grpc::ClientContext context;
  s.prepare(context);
  check(s.stub->SubmitJob(&context, request, &job), "submit", s.server);
  return job;
}

// Follows a job to its end; returns its last snapshot.
dem::v1::Job watch(Session& s, const std::string& name, std::uint64_t after) {
  demctl::ProgressDisplay display(s.mode, /*replaying=*/after == 0);
  dem::v1::WatchJobRequest request;
  request.set_name(name);
  request.set_after_sequence(after);
  grpc::ClientContext context;
  s.prepare(context);
  auto reader = s.stub->WatchJob(&context, request);
  dem::v1::JobEvent event;
  dem::v1::Job last;
  while (reader->Read(&event)) {
    display.event(event);
    if (event.has_job()) last = event.job();
    if (event.has_sample()) *last.mutable_progress() = event.sample();
  }
  display.finish();
  check(reader->Finish(), "watch " + name, s.server);
  return last;
}

// Downloads the result into `output`, through output.partial so that an interrupted
// download resumes where it stopped and never leaves a truncated file under the real name.
std::uint64_t fetch(Session& s, const std::string& name, const fs::path& output) {
  fs::path partial = output;
  partial += ".partial";
  std::error_code ec;
  std::uint64_t offset = fs::exists(partial, ec) ? fs::file_size(partial, ec) : 0;
  std::ofstream file(partial, std::ios::binary | std::ios::app);
  if (!file) throw CommandError{kExitCantCreate, "cannot write " + partial.string()};
  dem::v1::FetchResultRequest request;
  request.set_name(name);
  request.set_offset(offset);
  grpc::ClientContext context;
  s.prepare(context);
  auto reader = s.stub->FetchResult(&context, request);
  dem::v1::ResultChunk chunk;
  std::uint64_t total = 0;
  std::string sha256;
  while (reader->Read(&chunk)) {
    sha256 = chunk.sha256();
    if (chunk.offset() != offset)
      throw CommandError{kExitSoftware, "fetch: the server sent bytes out of order"};
    file.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
    offset += chunk.data().size();
    total = chunk.total_size();
  }
  grpc::Status status = reader->Finish();
  if (status.error_code() == grpc::StatusCode::OUT_OF_RANGE) {
    // The partial file is longer than the result: it belongs to something else. Start over.
    file.close();
    fs::remove(partial, ec);
    return fetch(s, name, output);
  }
  check(status, "fetch " + name, s.server);
  file.close();
  if (!file || offset != total)
    throw CommandError{kExitCantCreate, "fetch " + name + ": wrote " + std::to_string(offset) +
                                            " of " + std::to_string(total) + " bytes to " +
                                            partial.string()};
  if (!sha256.empty() && dem::service::sha256_file(partial) != sha256) {
    // Resumed onto bytes of another file, or corrupted on the way: nothing of it can be kept.
    fs::remove(partial, ec);
    throw CommandError{kExitIoError, "fetch " + name + ": the download does not match the "
                                     "result's SHA-256 " + sha256 + "; removed it, fetch again"};
  }
  fs::rename(partial, output, ec);
  if (ec) throw CommandError{kExitCantCreate, "cannot move the result to " + output.string()};
  // Grain snapshots open in ParaView through an XDMF sidecar written beside the file.
  write_xdmf_sidecar(output.string());
  return total;
}

void print_job(const Session& s, const dem::v1::Job& job) {
  if (s.mode == demctl::OutputMode::kJson) {
    std::printf("%s\n", demctl::to_json(job).c_str());
    return;
  }
  std::printf("%s\n  state: %s\n  grains: %llu\n", job.name().c_str(),
              dem::v1::JobState_Name(job.state()).c_str(),
              static_cast<unsigned long long>(job.grain_count()));
  if (job.case_().has_name()) std::printf("  case: %s\n", job.case_().name().c_str());
  if (job.attempt() > 1)
    std::printf("  attempt: %u (retry of %s)\n", job.attempt(), job.retry_of().c_str());
  if (!job.executor().empty()) {
    // "slurm job 42: PENDING (Resources)": where it runs, and the executor's own state.
    std::printf("  executor: %s", job.executor().c_str());
    if (!job.executor_id().empty()) std::printf(" job %s", job.executor_id().c_str());
    if (!job.executor_state().empty()) std::printf(": %s", job.executor_state().c_str());
    std::printf("\n");
  }
  if (job.has_progress()) {
    const auto& p = job.progress();
    std::printf("  time: %.4g / %.4g\n  mean velocity: (%.5g, %.5g, %.5g)\n  kinetic energy: %.5g\n",
                p.time(), p.end_time(), p.mean_velocity().x(), p.mean_velocity().y(),
                p.mean_velocity().z(), p.kinetic_energy());
  }
  if (job.result_size() > 0)
    std::printf("  result: %llu bytes (demctl fetch %s -o FILE)\n",
                static_cast<unsigned long long>(job.result_size()), job.name().c_str());
  if (!job.error().empty()) std::printf("  error: %s\n", job.error().c_str());
}

Session connect(const Connection& c, bool json) {
  Session s;
  s.server = c.server;
  s.token = c.token;
  s.mode = demctl::output_mode(json);
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  s.stub = DemService::NewStub(grpc::CreateCustomChannel(c.server, credentials(c), args));
  return s;
}

}  // namespace demctl
