// demd: the DEM server. Hosts runs as jobs on a local pool and serves DemService over gRPC.
#include <csignal>
#include <cctype>
#include <cstdlib>
#include <fstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "dem/service/server.hpp"

int main(int argc, char** argv) {
  dem::service::ServerOptions options;
  options.data_dir = "dem-data";
  std::uint64_t max_result_mib = 0;
  CLI::App app{"demd: DEM simulation server (gRPC service dem.v1.DemService)"};
  app.set_version_flag("--version", dem::service::code_version());
  app.add_option("--listen", options.listen, "address to listen on (host:port)")
      ->capture_default_str();
  app.add_option("--data", options.data_dir, "folder for results (created if missing)")
      ->capture_default_str();
  app.add_option("--slots", options.slots, "jobs that run at once")
      ->check(CLI::Range(1, 256))
      ->capture_default_str();
  app.add_option("--max-queued", options.max_queued,
                 "jobs that may wait beyond the running ones (0: no limit)")
      ->capture_default_str();
  app.add_option("--max-grains", options.limits.max_grains, "largest case accepted (0: no limit)")
      ->capture_default_str();
  app.add_option("--max-duration", options.limits.max_duration,
                 "longest simulated duration accepted, sqrt(D/g) (0: no limit)")
      ->capture_default_str();
  app.add_option("--max-result-mib", max_result_mib,
                 "largest estimated result file accepted, MiB (0: no limit)")
      ->capture_default_str();
  app.add_option("--checkpoint-steps", options.checkpoint_every_steps,
                 "steps between checkpoints of a running job (0: none; one is also written "
                 "when a shutdown stops it)")
      ->capture_default_str();
  std::filesystem::path token_file;
  app.add_option("--token-file", token_file,
                 "file holding the bearer token every client must send (first line)")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-cert", options.tls_cert, "PEM certificate chain: serve over TLS")
      ->check(CLI::ExistingFile);
  app.add_option("--tls-key", options.tls_key, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile);
  app.add_flag("--allow-plaintext-remote", options.allow_plaintext_remote,
               "listen on a non-loopback address without TLS (tokens and results in the clear)");
  app.add_flag("--reflection", options.reflection,
               "serve gRPC server reflection (the schema; not token-checked)");
  CLI11_PARSE(app, argc, argv);
  // Logs go to stderr, as a service manager or a container runtime expects.
  spdlog::set_default_logger(spdlog::stderr_color_mt("demd"));
  if (options.listen.empty()) {
    spdlog::error("--listen: an address is required (host:port)");
    return 64;
  }
  options.limits.max_result_bytes = max_result_mib << 20;
  if (!token_file.empty()) {
    std::ifstream in(token_file);
    std::getline(in, options.token);
    while (!options.token.empty() && std::isspace(static_cast<unsigned char>(options.token.back())))
      options.token.pop_back();
    if (options.token.empty()) {
      spdlog::error("--token-file {}: the first line is empty", token_file.string());
      return 64;
    }
  }

  // Signals are taken by one thread with sigwait, so that shutdown runs as normal code.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  std::unique_ptr<dem::service::Server> server;
  try {
    server = std::make_unique<dem::service::Server>(options);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 69;
  }
  spdlog::info("demd {} listening on {} (port {}), data in {}, {} slot(s)",
               dem::service::code_version(), options.listen, server->port(),
               std::filesystem::absolute(options.data_dir).string(), options.slots);
  const bool tls = !options.tls_cert.empty();
  if (tls)
    spdlog::info("TLS with {}", options.tls_cert.string());
  else if (dem::service::is_loopback_address(options.listen))
    spdlog::info("no TLS: plaintext, on a loopback address only");
  else
    spdlog::warn("no TLS on a non-loopback address: tokens and results cross the network in "
                 "the clear (--allow-plaintext-remote)");
  if (options.token.empty())
    spdlog::warn("no --token-file: anyone who can reach {} can submit and read jobs",
                 options.listen);

  std::jthread signal_thread([&] {
    int signal = 0;
    sigwait(&signals, &signal);
    spdlog::info("signal {}: stopping jobs and shutting down", signal);
    server->shutdown();
  });
  server->wait();
  spdlog::info("demd stopped");
  // The signal thread may still wait if the server stopped another way.
  signal_thread.detach();
  return 0;
}
