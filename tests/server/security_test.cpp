// Strangers are kept out: bearer tokens, TLS, plaintext only on loopback.
#include <gtest/gtest.h>

#include <fstream>

#include <grpcpp/grpcpp.h>

#include "grpc/health/v1/health.grpc.pb.h"
#include "test_server.hpp"

namespace dem::testing {
namespace {

namespace fs = std::filesystem;

constexpr const char* kToken = "s3cret-token-for-tests";

struct TokenServer {
  TokenServer() : folder(make_temp_dir("demd-token")), token_file(folder / "token") {
    std::ofstream(token_file) << kToken << "\n";
    demd = std::make_unique<DemdProcess>(std::vector<std::string>{"--token-file", token_file});
  }
  ~TokenServer() { fs::remove_all(folder); }
  fs::path folder, token_file;
  std::unique_ptr<DemdProcess> demd;
};

grpc::StatusCode list_with(dem::v1::DemService::Stub& stub, const std::string& authorization) {
  grpc::ClientContext context;
  if (!authorization.empty()) context.AddMetadata("authorization", authorization);
  dem::v1::ListJobsRequest request;
  dem::v1::ListJobsResponse response;
  return stub.ListJobs(&context, request, &response).error_code();
}

TEST(Security, EveryRpcNeedsTheTokenButHealth) {
  TokenServer server;
  auto stub = server.demd->stub();
  EXPECT_EQ(list_with(*stub, ""), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(list_with(*stub, "Bearer wrong"), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(list_with(*stub, std::string("Bearer ") + kToken + "x"),
            grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(list_with(*stub, kToken), grpc::StatusCode::UNAUTHENTICATED);  // no scheme
  EXPECT_EQ(list_with(*stub, std::string("Bearer ") + kToken), grpc::StatusCode::OK);

  // Each RPC of DemService, without a token.
  {
    grpc::ClientContext context;
    dem::v1::SubmitJobRequest request;
    *request.mutable_case_() = quick_case();
    dem::v1::Job job;
    EXPECT_EQ(stub->SubmitJob(&context, request, &job).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  const std::string name = "jobs/0123456789abcdef0123456789abcdef";
  {
    grpc::ClientContext context;
    dem::v1::GetJobRequest request;
    request.set_name(name);
    dem::v1::Job job;
    EXPECT_EQ(stub->GetJob(&context, request, &job).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    dem::v1::CancelJobRequest request;
    request.set_name(name);
    dem::v1::Job job;
    EXPECT_EQ(stub->CancelJob(&context, request, &job).error_code(),
              grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    dem::v1::WatchJobRequest request;
    request.set_name(name);
    auto reader = stub->WatchJob(&context, request);
    dem::v1::JobEvent event;
    EXPECT_FALSE(reader->Read(&event));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  {
    grpc::ClientContext context;
    dem::v1::FetchResultRequest request;
    request.set_name(name);
    auto reader = stub->FetchResult(&context, request);
    dem::v1::ResultChunk chunk;
    EXPECT_FALSE(reader->Read(&chunk));
    EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  }
  // Health answers anyone: it is what a load balancer or a container runtime asks.
  auto health = grpc::health::v1::Health::NewStub(
      grpc::CreateChannel(server.demd->address(), grpc::InsecureChannelCredentials()));
  grpc::ClientContext context;
  grpc::health::v1::HealthCheckRequest request;
  grpc::health::v1::HealthCheckResponse response;
  ASSERT_TRUE(health->Check(&context, request, &response).ok());
  EXPECT_EQ(response.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

TEST(Security, DemctlTakesTheTokenFromTheEnvironmentOrTheCommandLine) {
  TokenServer server;
  const std::string address = server.demd->address();
  const ProcessResult missing = run_process({DEMCTL_PATH, "--server", address, "list"});
  EXPECT_EQ(missing.exit_code, 77) << missing.output;
  EXPECT_NE(missing.output.find("token"), std::string::npos) << missing.output;
  EXPECT_EQ(run_process({DEMCTL_PATH, "--server", address, "--token", "nope", "list"}).exit_code,
            77);
  EXPECT_EQ(run_process({DEMCTL_PATH, "--server", address, "list"},
                        {std::string("DEM_TOKEN=") + kToken})
                .exit_code,
            0);
  EXPECT_EQ(run_process({DEMCTL_PATH, "--server", address, "--token", kToken, "list"}).exit_code,
            0);
}

TEST(Security, PlaintextIsRefusedOnANonLoopbackAddress) {
  const fs::path folder = make_temp_dir("demd-any");
  const ProcessResult r = run_process(
      {DEMD_PATH, "--listen", "0.0.0.0:0", "--data", (folder / "data").string()});
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--tls-cert"), std::string::npos) << r.output;
  fs::remove_all(folder);
}

TEST(Security, TlsWithACertificateGivenOnTheCommandLine) {
  const fs::path folder = make_temp_dir("demd-tls");
  const fs::path cert = folder / "cert.pem", key = folder / "key.pem";
  const ProcessResult made = run_process(
      {"/usr/bin/openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2",
       "-subj", "/CN=localhost", "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost",
       "-keyout", key.string(), "-out", cert.string()});
  ASSERT_EQ(made.exit_code, 0) << made.output;
  DemdProcess demd({"--tls-cert", cert.string(), "--tls-key", key.string()}, {}, cert);
  const std::string address = demd.address();
  const ProcessResult ok =
      run_process({DEMCTL_PATH, "--server", address, "--tls-ca", cert.string(), "list"});
  EXPECT_EQ(ok.exit_code, 0) << ok.output;
  const ProcessResult health =
      run_process({DEMCTL_PATH, "--server", address, "--tls-ca", cert.string(), "health"});
  EXPECT_EQ(health.exit_code, 0) << health.output;
  // A plaintext client cannot talk to it.
  const ProcessResult plain = run_process({DEMCTL_PATH, "--server", address, "list"});
  EXPECT_EQ(plain.exit_code, 69) << plain.output;
  fs::remove_all(folder);
}

}  // namespace
}  // namespace dem::testing
