#include "dem/service/server.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <spdlog/spdlog.h>

#include <grpcpp/health_check_service_interface.h>

#include "dem/service/version.hpp"

namespace dem::service {

const char* code_version() { return DEM_CODE_VERSION; }

namespace {

std::string read_pem(const std::filesystem::path& path, const char* what) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(std::string("cannot read the TLS ") + what + " " + path.string());
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

bool is_loopback_address(const std::string& address) {
  if (address.starts_with("unix:")) return true;
  std::string host = address;
  if (host.starts_with("ipv4:") || host.starts_with("ipv6:")) host = host.substr(5);
  if (host.starts_with("[")) {
    host = host.substr(1, host.find(']') - 1);
  } else if (const auto colon = host.rfind(':'); colon != std::string::npos) {
    host = host.substr(0, colon);
  }
  return host == "localhost" || host == "::1" || host.starts_with("127.");
}

Server::Server(ServerOptions options) : options_(std::move(options)) {
  jobs_ = std::make_unique<JobManager>(
      JobManagerOptions{.data_dir = options_.data_dir,
                        .limits = options_.limits,
                        .max_queued = options_.max_queued,
                        .code_version = code_version(),
                        .checkpoint_every_steps = options_.checkpoint_every_steps},
      std::make_unique<LocalExecutor>(options_.slots),
      options_.backend ? options_.backend() : nullptr);
  const bool tls = !options_.tls_cert.empty() || !options_.tls_key.empty();
  if (tls && (options_.tls_cert.empty() || options_.tls_key.empty()))
    throw std::runtime_error("TLS needs both a certificate (--tls-cert) and a key (--tls-key)");
  if (!tls && !options_.listen.empty() && !is_loopback_address(options_.listen) &&
      !options_.allow_plaintext_remote)
    throw std::runtime_error(
        options_.listen +
        " is not a loopback address, and without TLS tokens and results would cross the "
        "network in the clear: give --tls-cert and --tls-key, or --allow-plaintext-remote");
  ServiceOptions service_options;
  service_options.token = options_.token;
  service_ = std::make_unique<DemServiceImpl>(*jobs_, service_options);
  if (options_.reflection) grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  // The standard grpc.health.v1 service, for `demctl health`, container health checks and
  // load balancers; it says NOT_SERVING from the start of a shutdown.
  grpc::EnableDefaultHealthCheckService(true);
  grpc::ServerBuilder builder;
  if (!options_.listen.empty()) {
    std::shared_ptr<grpc::ServerCredentials> credentials = grpc::InsecureServerCredentials();
    if (tls) {
      grpc::SslServerCredentialsOptions ssl;
      ssl.pem_key_cert_pairs.push_back(
          {read_pem(options_.tls_key, "key"), read_pem(options_.tls_cert, "certificate")});
      credentials = grpc::SslServerCredentials(ssl);
    }
    builder.AddListeningPort(options_.listen, credentials, &port_);
  }
  builder.RegisterService(service_.get());
  builder.SetMaxReceiveMessageSize(static_cast<int>(options_.max_request_bytes));
  // Transport keepalive: pings every 20 s find dead peers and keep NAT and proxies open;
  // clients may ping as often as every 10 s, also with no call open.
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, 20'000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS, 10'000);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10'000);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PING_STRIKES, 0);
  server_ = builder.BuildAndStart();
  if (!server_ || (!options_.listen.empty() && port_ == 0))
    throw std::runtime_error("cannot listen on " + options_.listen +
                             " (in use, or not an address this machine has)");
}

Server::~Server() { shutdown(); }

std::shared_ptr<grpc::Channel> Server::in_process_channel() {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(static_cast<int>(options_.max_request_bytes));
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
