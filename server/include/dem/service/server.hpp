// A DEM server: the job manager, a local executor and the gRPC service, listening on an
// address or only in process (what `demctl run` uses, so that a local run goes through the
// very same service as a remote one).
#pragma once

#include <functional>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "dem/service/grpc_service.hpp"
#include "dem/service/job_manager.hpp"

namespace dem::service {

struct ServerOptions {
  std::string listen = "127.0.0.1:50051";  // empty: in process only
  std::filesystem::path data_dir;
  std::size_t slots = 1;  // jobs running at once
  std::size_t max_queued = 0;
  CaseLimits limits;
  std::string token;  // bearer token for DemService; empty: none
  // TLS: PEM files of the server's certificate (chain) and private key; both or neither.
  std::filesystem::path tls_cert, tls_key;
  // Without TLS, only loopback addresses are accepted unless this is set: a token sent in
  // the clear over a network is a token given away.
  bool allow_plaintext_remote = false;
  bool reflection = false;  // gRPC server reflection (schema only; not token-checked)
  std::size_t max_request_bytes = 64 << 20;  // a case with 40,000 grains is about 4 MB
  std::uint64_t checkpoint_every_steps = 50'000;
  // Where jobs run: made once when the server starts; unset, in this process (LocalBackend).
  // `demd --executor slurm` gives a SlurmBackend.
  std::function<std::unique_ptr<JobBackend>()> backend;
};

// True for 127.0.0.0/8, [::1], localhost, and unix sockets.
bool is_loopback_address(const std::string& address);

class Server {
 public:
  // Throws std::runtime_error if the address cannot be bound.
  explicit Server(ServerOptions options);
  ~Server();

  int port() const { return port_; }  // the bound port (useful with port 0)
  std::shared_ptr<grpc::Channel> in_process_channel();
  JobManager& jobs() { return *jobs_; }
  // Blocks until shutdown() is called from another thread.
  void wait();
  // Stops the jobs (they end CANCELLED), ends the streams, stops the gRPC server.
  void shutdown();

 private:
  ServerOptions options_;
  std::unique_ptr<JobManager> jobs_;
  std::unique_ptr<DemServiceImpl> service_;
  std::unique_ptr<grpc::Server> server_;
  int port_ = 0;
  bool shut_down_ = false;
};

// "0.1.0 (git 1a2b3c4)": the version written into every result file.
const char* code_version();

}  // namespace dem::service
