// demd: the DEM server. Hosts runs as jobs on a local pool and serves DemService over gRPC.
#include <csignal>
#include <cctype>
#include <cstdlib>
#include <fstream>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include "dem/build_info.hpp"
#include "dem/service/server.hpp"
#include "dem/service/slurm_backend.hpp"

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
  // Where jobs run (docs/slurm.md).
  std::string executor = "local";
  dem::service::SlurmOptions slurm;
  double slurm_poll_s = 5;
  app.add_option("--executor", executor,
                 "where jobs run: local (in this process) or slurm (one sbatch job each; "
                 "--slots is then how many are in Slurm at once, default 100)")
      ->check(CLI::IsMember({"local", "slurm"}))
      ->capture_default_str();
  app.add_option("--slurm-partition", slurm.partition, "sbatch --partition (default: the cluster's)");
  app.add_option("--slurm-account", slurm.account, "sbatch --account");
  app.add_option("--slurm-time", slurm.time_limit,
                 "sbatch --time per attempt, e.g. 4:00:00 (a job that reaches it is requeued "
                 "from its checkpoint)");
  app.add_option("--slurm-cpus", slurm.cpus_per_job,
                 "sbatch --cpus-per-task (0: the case's run.threads)")
      ->capture_default_str();
  app.add_option("--slurm-worker", slurm.worker,
                 "dem-worker as the compute nodes see it (default: the one next to demd)");
  app.add_option("--slurm-poll", slurm_poll_s, "seconds between Slurm state queries per job")
      ->check(CLI::Range(0.05, 3600.0))
      ->capture_default_str();
  app.add_option("--slurm-max-requeues", slurm.max_requeues,
                 "requeues after a time limit, node failure or dead worker before FAILED")
      ->capture_default_str();
  app.add_option("--slurm-sbatch-arg", slurm.extra_sbatch_args,
                 "an extra sbatch argument, as --slurm-sbatch-arg=--qos=long (repeatable)");
  double slurm_grace_s = 60;
  app.add_option("--slurm-outcome-grace", slurm_grace_s,
                 "seconds a Slurm job may look ended before its outcome file shows (NFS "
                 "attribute caches); then its worker is taken for dead and the job requeued")
      ->check(CLI::Range(0.0, 3600.0))
      ->capture_default_str();
  app.add_option("--slurm-bin-dir", slurm.slurm_bin_dir,
                 "folder of sbatch, scontrol, scancel, squeue (default: PATH)");
  CLI11_PARSE(app, argc, argv);
  // Logs go to stderr, as a service manager or a container runtime expects.
  spdlog::set_default_logger(spdlog::stderr_color_mt("demd"));
  if (options.listen.empty()) {
    spdlog::error("--listen: an address is required (host:port)");
    return 64;
  }
  options.limits.max_result_bytes = max_result_mib << 20;
  if (executor == "slurm") {
    if (app.count("--slots") == 0) options.slots = 100;
    if (app.count("--slurm-worker") == 0) {
      std::error_code ec;
      const auto self = std::filesystem::read_symlink("/proc/self/exe", ec);
      if (!ec) slurm.worker = self.parent_path() / "dem-worker";
    }
    if (!slurm.worker.is_absolute())
      spdlog::warn("--slurm-worker {} is not an absolute path: the compute nodes look it up on "
                   "their PATH",
                   slurm.worker.string());
    else if (!std::filesystem::exists(slurm.worker))
      spdlog::warn("--slurm-worker {} does not exist on this machine (it must on the compute "
                   "nodes)",
                   slurm.worker.string());
    slurm.poll_interval = std::chrono::milliseconds(static_cast<long long>(slurm_poll_s * 1000));
    slurm.outcome_grace = std::chrono::milliseconds(static_cast<long long>(slurm_grace_s * 1000));
    spdlog::info("executor slurm: worker {}, partition {}, account {}, time {}, cpus {}, "
                 "poll {} s, at most {} requeue(s); the data folder must be shared with the "
                 "compute nodes",
                 slurm.worker.string(), slurm.partition.empty() ? "(default)" : slurm.partition,
                 slurm.account.empty() ? "(default)" : slurm.account,
                 slurm.time_limit.empty() ? "(partition's)" : slurm.time_limit,
                 slurm.cpus_per_job == 0 ? std::string("(run.threads)")
                                         : std::to_string(slurm.cpus_per_job),
                 slurm_poll_s, slurm.max_requeues);
    options.backend = [slurm] { return std::make_unique<dem::service::SlurmBackend>(slurm); };
  }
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
  spdlog::info("demd {} (engine {}) listening on {} (port {}), data in {}, {} slot(s)",
               dem::service::code_version(), dem::instruction_set(), options.listen, server->port(),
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
