// demctl: submit DEM cases, follow them, fetch their results. `run` does it all on this
// machine through an in-process server, so a local run and a remote job look the same.
//
// Exit codes (sysexits where one fits): 0 success; 1 the job ended FAILED; 2 it ended
// CANCELLED; 64 usage; 65 bad case data (INVALID_ARGUMENT); 66 missing input (a case file, a
// job name the server does not know); 69 server unavailable; 70 internal error; 73 cannot
// write the output file; 74 a download does not match its SHA-256; 75 the server is full, try
// later (RESOURCE_EXHAUSTED); 77 the server refused the token (UNAUTHENTICATED).
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <grpcpp/grpcpp.h>
#include <spdlog/spdlog.h>

#include "dem/service/case.hpp"
#include "dem/service/server.hpp"
#include "dem/service/sha256.hpp"
#include "dem/v1/dem.grpc.pb.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "progress.hpp"

namespace {

namespace fs = std::filesystem;
using dem::v1::DemService;

constexpr int kExitFailed = 1, kExitCancelled = 2, kExitUsage = 64, kExitDataError = 65,
              kExitNoInput = 66, kExitUnavailable = 69, kExitSoftware = 70, kExitCantCreate = 73,
              kExitIoError = 74, kExitTempFail = 75, kExitNoPermission = 77;

// An error that ends the command with an exit code.
struct CommandError {
  int code;
  std::string message;
};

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

struct Session {
  std::unique_ptr<DemService::Stub> stub;
  std::string server;  // for messages
  demctl::OutputMode mode = demctl::OutputMode::kLines;
  std::string token;   // bearer token, sent with every call when set
  // Every call goes through here so that none forgets the token.
  void prepare(grpc::ClientContext& context) const {
    if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
  }
};

// How to reach a server: plaintext, or TLS checked against a CA file (or the system's roots).
struct Connection {
  std::string server;
  std::string token;
  bool tls = false;
  std::string tls_ca;  // PEM file; empty: the system's roots
};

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

dem::v1::Job submit(Session& s, const dem::v1::Case& c, const std::string& request_id) {
  dem::v1::SubmitJobRequest request;
  *request.mutable_case_() = c;
  request.set_request_id(request_id);
  dem::v1::Job job;
  grpc::ClientContext context;
  s.prepare(context);
  check(s.stub->SubmitJob(&context, request, &job), "submit", s.server);
  return job;
}

// Follows a job to its end; returns its last snapshot.
dem::v1::Job watch(Session& s, const std::string& name, std::uint64_t after = 0) {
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

// demctl run: an in-process server with one slot in a temporary data folder; the result is
// fetched through the service like any remote one. Ctrl-C cancels the job and still writes
// what was computed.
int run_local(const std::string& case_path, fs::path output, bool json) {
  const dem::v1::Case c = load_case(case_path);
  if (output.empty()) output = fs::path(case_path).stem().string() + ".h5";
  const char* tmp = std::getenv("TMPDIR");
  std::string templ = (tmp && *tmp ? std::string(tmp) : std::string("/tmp")) + "/demctl-run-XXXXXX";
  std::vector<char> folder(templ.begin(), templ.end());
  folder.push_back('\0');
  if (!mkdtemp(folder.data()))
    throw CommandError{kExitCantCreate, "cannot create a temporary folder in " +
                                            templ.substr(0, templ.rfind('/'))};
  const fs::path data_dir = folder.data();

  int code = 0;
  {
    dem::service::ServerOptions options;
    options.listen = "";  // in process only
    options.data_dir = data_dir;
    options.slots = 1;
    dem::service::Server server(options);
    Session s;
    s.server = "the in-process server";
    s.mode = demctl::output_mode(json);
    s.stub = DemService::NewStub(server.in_process_channel());

    const dem::v1::Job job = submit(s, c, {});
    // Ctrl-C and SIGTERM cancel the job: the run stops at its next check and its result file
    // keeps every sample computed so far.
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);
    std::jthread canceller([&](std::stop_token stop) {
      timespec poll{0, 200'000'000};
      while (!stop.stop_requested()) {
        if (sigtimedwait(&signals, nullptr, &poll) > 0) {
          server.jobs().cancel(job.name());
          return;
        }
      }
    });
    const dem::v1::Job last = watch(s, job.name());
    canceller.request_stop();
    canceller.join();
    code = exit_code(last.state());
    try {
      const std::uint64_t bytes = fetch(s, job.name(), output);
      if (s.mode == demctl::OutputMode::kJson)
        std::printf("{\"result\": \"%s\", \"bytes\": %llu, \"state\": \"%s\"}\n",
                    fs::absolute(output).c_str(), static_cast<unsigned long long>(bytes),
                    dem::v1::JobState_Name(last.state()).c_str());
      else
        std::printf("result: %s (%llu bytes)\n", fs::absolute(output).c_str(),
                    static_cast<unsigned long long>(bytes));
    } catch (const CommandError& e) {
      // A job that failed before its file existed has nothing to fetch.
      if (code == 0) throw;
      std::fprintf(stderr, "demctl: %s\n", e.message.c_str());
    }
    if (code == kExitFailed) std::fprintf(stderr, "demctl: job failed: %s\n", last.error().c_str());
  }
  std::error_code ec;
  fs::remove_all(data_dir, ec);
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  // The in-process server of `run` logs only what the user must see; progress is ours.
  spdlog::set_level(spdlog::level::warn);
  CLI::App app{"demctl: run DEM cases here or on a demd server, follow them, fetch results"};
  app.set_version_flag("--version", dem::service::code_version());
  app.require_subcommand(1);
  const auto env = [](const char* name) {
    const char* value = std::getenv(name);
    return std::string(value ? value : "");
  };
  Connection connection;
  connection.server = env("DEM_SERVER").empty() ? "127.0.0.1:50051" : env("DEM_SERVER");
  connection.token = env("DEM_TOKEN");
  connection.tls_ca = env("DEM_TLS_CA");
  std::string& server = connection.server;
  bool json = false;
  app.add_option("--server", server, "demd address (host:port; default $DEM_SERVER or 127.0.0.1:50051)");
  app.add_option("--token", connection.token,
                 "bearer token of the server (default $DEM_TOKEN; prefer the variable: a "
                 "command line is visible to other users of the machine)");
  app.add_flag("--tls", connection.tls, "connect over TLS, checked against the system's roots");
  app.add_option("--tls-ca", connection.tls_ca,
                 "connect over TLS, checked against this CA certificate (PEM; default $DEM_TLS_CA)");
  app.add_flag("--json", json, "machine-readable output (JSON, one object per line)");

  std::string case_path, job, output, request_id;
  bool follow = false;
  std::uint64_t after = 0;

  CLI::App* run = app.add_subcommand("run", "run a case on this machine, no server needed");
  run->add_option("CASE", case_path, "case file (.toml or .json)")->required();
  run->add_option("-o,--output", output, "result file (default: CASE's name with .h5)");

  CLI::App* submit_cmd = app.add_subcommand("submit", "submit a case to the server");
  submit_cmd->add_option("CASE", case_path, "case file (.toml or .json)")->required();
  submit_cmd->add_flag("--watch", follow, "follow the job until it ends");
  submit_cmd->add_option("--request-id", request_id,
                         "idempotency key: the same id submitted twice gives the same job");

  CLI::App* watch_cmd = app.add_subcommand("watch", "follow a job until it ends");
  watch_cmd->add_option("JOB", job, "job name (jobs/ID or ID)")->required();
  watch_cmd->add_option("--after", after, "resume after this event sequence number");

  CLI::App* get_cmd = app.add_subcommand("get", "show a job");
  get_cmd->add_option("JOB", job, "job name")->required();
  CLI::App* list_cmd = app.add_subcommand("list", "list the server's jobs");
  CLI::App* cancel_cmd = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel_cmd->add_option("JOB", job, "job name")->required();
  CLI::App* health_cmd = app.add_subcommand(
      "health", "check that the server is serving (exit 0) or not (exit 69)");
  CLI::App* fetch_cmd = app.add_subcommand("fetch", "download a job's result file");
  fetch_cmd->add_option("JOB", job, "job name")->required();
  fetch_cmd->add_option("-o,--output", output, "where to write it")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitUsage;
  }

  try {
    if (*run) return run_local(case_path, output, json);
    Session s = connect(connection, json);
    if (*submit_cmd) {
      const dem::v1::Job j = submit(s, load_case(case_path), request_id);
      if (!follow) {
        if (s.mode == demctl::OutputMode::kJson)
          print_job(s, j);
        else
          std::printf("%s\n", j.name().c_str());
        return 0;
      }
      return exit_code(watch(s, j.name()).state());
    }
    if (*health_cmd) {
      auto health = grpc::health::v1::Health::NewStub(
          grpc::CreateChannel(server, credentials(connection)));
      grpc::health::v1::HealthCheckRequest request;
      grpc::health::v1::HealthCheckResponse response;
      grpc::ClientContext context;
      context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
      check(health->Check(&context, request, &response), "health", server);
      const std::string status =
          grpc::health::v1::HealthCheckResponse::ServingStatus_Name(response.status());
      if (s.mode == demctl::OutputMode::kJson)
        std::printf("%s\n", demctl::to_json(response).c_str());
      else
        std::printf("%s %s\n", server.c_str(), status.c_str());
      return response.status() == grpc::health::v1::HealthCheckResponse::SERVING
                 ? 0
                 : kExitUnavailable;
    }
    if (*watch_cmd) return exit_code(watch(s, as_job_name(job), after).state());
    if (*get_cmd || *cancel_cmd) {
      dem::v1::Job j;
      grpc::ClientContext context;
      s.prepare(context);
      if (*get_cmd) {
        dem::v1::GetJobRequest request;
        request.set_name(as_job_name(job));
        check(s.stub->GetJob(&context, request, &j), "get " + job, s.server);
      } else {
        dem::v1::CancelJobRequest request;
        request.set_name(as_job_name(job));
        check(s.stub->CancelJob(&context, request, &j), "cancel " + job, s.server);
      }
      print_job(s, j);
      return 0;
    }
    if (*list_cmd) {
      std::string token;
      do {
        dem::v1::ListJobsRequest request;
        request.set_page_token(token);
        request.set_page_size(100);
        dem::v1::ListJobsResponse response;
        grpc::ClientContext context;
        s.prepare(context);
        check(s.stub->ListJobs(&context, request, &response), "list", s.server);
        for (const dem::v1::Job& j : response.jobs()) {
          if (s.mode == demctl::OutputMode::kJson)
            std::printf("%s\n", demctl::to_json(j).c_str());
          else
            std::printf("%-40s %-10s t %9.3f / %-9.3f %7llu grains  %s\n", j.name().c_str(),
                        dem::v1::JobState_Name(j.state()).c_str(), j.progress().time(),
                        j.progress().end_time(),
                        static_cast<unsigned long long>(j.grain_count()),
                        j.case_().name().c_str());
        }
        token = response.next_page_token();
      } while (!token.empty());
      return 0;
    }
    if (*fetch_cmd) {
      const std::uint64_t bytes = fetch(s, as_job_name(job), output);
      if (s.mode == demctl::OutputMode::kJson)
        std::printf("{\"result\": \"%s\", \"bytes\": %llu}\n", fs::absolute(output).c_str(),
                    static_cast<unsigned long long>(bytes));
      else
        std::printf("result: %s (%llu bytes)\n", fs::absolute(output).c_str(),
                    static_cast<unsigned long long>(bytes));
      return 0;
    }
  } catch (const CommandError& e) {
    std::fprintf(stderr, "demctl: %s\n", e.message.c_str());
    return e.code;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "demctl: %s\n", e.what());
    return kExitSoftware;
  }
  return kExitUsage;
}
