// The client side of DemService as demctl uses it: connections, calls with their errors
// turned into exit codes, watching, fetching with resume and hash check.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "dem/v1/dem.grpc.pb.h"
#include "progress.hpp"

namespace demctl {

// Exit codes (sysexits where one fits); see demctl.cpp.
constexpr int kExitFailed = 1, kExitCancelled = 2, kExitUsage = 64, kExitDataError = 65,
              kExitNoInput = 66, kExitUnavailable = 69, kExitSoftware = 70, kExitCantCreate = 73,
              kExitIoError = 74, kExitTempFail = 75, kExitNoPermission = 77;

// An error that ends the command with an exit code.
struct CommandError {
  int code;
  std::string message;
};

struct Session {
  std::unique_ptr<dem::v1::DemService::Stub> stub;
  std::string server;  // for messages
  OutputMode mode = OutputMode::kLines;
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

int exit_code(const grpc::Status& status);
int exit_code(dem::v1::JobState state);
// Throws CommandError for a failed call, naming what was tried.
void check(const grpc::Status& status, const std::string& what, const std::string& server);
std::string as_job_name(const std::string& job);
// Reads a case file; CommandError 65 or 66.
dem::v1::Case load_case(const std::string& path);
std::shared_ptr<grpc::ChannelCredentials> credentials(const Connection& c);
Session connect(const Connection& c, bool json);

// retry_failed: a request id whose job ended FAILED or CANCELLED gets a new attempt.
dem::v1::Job submit(Session& s, const dem::v1::Case& c, const std::string& request_id,
                    bool retry_failed = false);
// Follows a job to its end, showing its progress; returns its last snapshot.
dem::v1::Job watch(Session& s, const std::string& name, std::uint64_t after = 0);
// Downloads a result into `output` (through output.partial, resumed if interrupted, checked
// against the server's SHA-256); returns its size.
std::uint64_t fetch(Session& s, const std::string& name, const std::filesystem::path& output);
void print_job(const Session& s, const dem::v1::Job& job);

}  // namespace demctl
