#include "dem/service/server.hpp"

#include <stdexcept>

#include <grpcpp/health_check_service_interface.h>

#include "dem/service/version.hpp"

namespace dem::service {

const char* code_version() { return DEM_CODE_VERSION; }

Server::Server(ServerOptions options) : options_(std::move(options)) {
  jobs_ = std::make_unique<JobManager>(
      JobManagerOptions{.data_dir = options_.data_dir,
                        .limits = options_.limits,
                        .max_queued = options_.max_queued,
                        .code_version = code_version()},
      std::make_unique<LocalExecutor>(options_.slots));
  service_ = std::make_unique<DemServiceImpl>(*jobs_);
  // The standard grpc.health.v1 service, for `demctl health`, container health checks and
  // load balancers; it says NOT_SERVING from the start of a shutdown.
  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder builder;
  if (!options_.listen.empty())
    builder.AddListeningPort(options_.listen, grpc::InsecureServerCredentials(), &port_);
  builder.RegisterService(service_.get());
  // Result chunks are 64 KiB; a case with its grains can be a few MiB.
  builder.SetMaxReceiveMessageSize(256 * 1024 * 1024);
  server_ = builder.BuildAndStart();
  if (!server_ || (!options_.listen.empty() && port_ == 0))
    throw std::runtime_error("cannot listen on " + options_.listen +
                             " (in use, or not an address this machine has)");
}

Server::~Server() { shutdown(); }

std::shared_ptr<grpc::Channel> Server::in_process_channel() {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(256 * 1024 * 1024);
  return server_->InProcessChannel(args);
}

void Server::wait() { server_->Wait(); }

void Server::shutdown() {
  if (shut_down_) return;
  shut_down_ = true;
  if (auto* health = server_->GetHealthCheckService()) health->SetServingStatus(false);
  jobs_->shutdown();
  service_->stop_streams();
  server_->Shutdown(std::chrono::system_clock::now() + std::chrono::seconds(5));
}

}  // namespace dem::service
