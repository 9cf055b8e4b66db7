// dem-worker: runs one job of a cluster backend on a compute node. `demd --executor slurm`
// submits a batch script that execs `dem-worker --job-folder DIR`; DIR is the job's folder on
// a filesystem shared with the server (the protocol: dem/service/slurm_backend.hpp).
//
// Reads the case and the spec, validates the case, runs the engine with the result file and
// checkpoints (resuming from DIR/checkpoint.h5 when there is one), appends each sample to
// DIR/events.jsonl with the live profiles (the server forwards both to WatchJob) and writes
// DIR/outcome at the end. On SIGTERM or SIGINT (scancel, the time
// limit, preemption) it stops at the next check, writes a checkpoint and exits without an
// outcome, so that the server requeues or cancels it.
//
// Exit codes (Slurm records them as the job's ExitCode):
//   0  the run ended as it should (outcome: succeeded)
//   1  the run failed (outcome: failed, with the reason)
//   64 usage, 65 the case was refused (outcome: failed), 66 a file of the job folder is
//   missing or unreadable (is the folder shared with this node?), 74 cannot write the outcome,
//   75 stopped by a signal with a checkpoint: run it again to resume (EX_TEMPFAIL; a cluster
//   may set RequeueExit=75 to have Slurm requeue such jobs itself).
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <csignal>
#include <cstdlib>
#include <thread>

#include <CLI/CLI.hpp>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>

#include "dem/service/case.hpp"
#include "dem/service/server.hpp"
#include "dem/service/slurm_backend.hpp"

namespace files = dem::service::slurm_files;

namespace {

std::string env(const char* name) {
  const char* v = std::getenv(name);
  return v ? v : "";
}

int finish(const std::filesystem::path& folder, const dem::service::JobOutcome& outcome,
           int code) {
  try {
    files::write_outcome(folder, outcome);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 74;
  }
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  std::filesystem::path folder;
  int sync_ms = 500;
  CLI::App app{"dem-worker: runs one DEM job in its job folder (started by Slurm for demd)"};
  app.set_version_flag("--version", dem::service::code_version());
  app.add_option("--job-folder", folder, "the job's folder (case.binpb, worker.spec)")
      ->required();
  app.add_option("--sync-ms", sync_ms, "fsync the events file at most this often, ms")
      ->capture_default_str();
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 64;
  }
  spdlog::set_default_logger(spdlog::stderr_logger_mt("dem-worker"));
  spdlog::set_pattern("[%Y-%m-%d %H:%M:%S.%e] [dem-worker] [%l] %v");

  // Signals are taken by one thread (sigwait) that asks the run to stop; blocked before any
  // other thread exists, so the engine's threads never see them.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGTERM);
  sigaddset(&signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::stop_source stop;
  std::thread([&signals, stop]() mutable {
    int signal = 0;
    sigwait(&signals, &signal);
    spdlog::info("signal {}: stopping at the next check, with a checkpoint", signal);
    stop.request_stop();
  }).detach();

  char host[256] = {};
  gethostname(host, sizeof host - 1);
  const std::string slurm_job = env("SLURM_JOB_ID"), restarts = env("SLURM_RESTART_COUNT");
  spdlog::info("{} on {} (pid {}), Slurm job {}{}, folder {}", dem::service::code_version(), host,
               getpid(), slurm_job.empty() ? "-" : slurm_job,
               restarts.empty() ? "" : ", restart " + restarts, folder.string());

  if (!std::filesystem::is_directory(folder)) {
    spdlog::error("{} is not a folder this node can see: the job folders must be on a "
                  "filesystem shared with the server",
                  folder.string());
    return 66;
  }
  // One worker per job folder at a time, even if the server requeued a job it believed dead.
  const int lock = open((folder / "worker.lock").c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock < 0 || flock(lock, LOCK_EX | LOCK_NB) != 0) {
    spdlog::error("another worker runs this job (worker.lock is held); stopping");
    return 75;
  }
  if (std::filesystem::exists(folder / files::kOutcome)) {
    spdlog::info("the job has ended already ({} exists); nothing to do",
                 (folder / files::kOutcome).string());
    return 0;
  }

  dem::service::JobSpec spec;
  try {
    spec = files::read_worker_input(folder);
  } catch (const dem::service::CaseError& e) {
    spdlog::error("the case is refused: {}", e.what());
    return finish(folder, {dem::service::JobEnd::kFailed, std::string("case: ") + e.what()}, 65);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 66;
  }
  try {
    files::write_file_atomically(folder / files::kHost,
                                 std::string(host) + " " + std::to_string(getpid()) + " " +
                                     (slurm_job.empty() ? "-" : slurm_job) + "\n");
  } catch (const std::exception& e) {
    spdlog::warn("{}", e.what());
  }

  dem::service::JobOutcome outcome;
  {
    std::unique_ptr<files::EventWriter> events;
    try {
      events = std::make_unique<files::EventWriter>(folder / files::kEvents,
                                                    std::chrono::milliseconds(sync_ms));
    } catch (const std::exception& e) {
      spdlog::error("{}", e.what());
      return 66;
    }
    std::uint64_t samples = 0;
    outcome = dem::service::run_job(
        spec, stop.get_token(),
        [&](const dem::Sample& s) {
          events->append(s);
          ++samples;
        },
        [&](const dem::v1::Profiles& p) { events->append(p); });
    try {
      events->flush();
    } catch (const std::exception& e) {
      spdlog::warn("{}", e.what());
    }
    spdlog::info("{} sample(s) written", samples);
  }
  switch (outcome.end) {
    case dem::service::JobEnd::kSucceeded:
      spdlog::info("the run ended: succeeded");
      return finish(folder, outcome, 0);
    case dem::service::JobEnd::kFailed:
      spdlog::error("the run failed: {}", outcome.error);
      return finish(folder, outcome, 1);
    case dem::service::JobEnd::kCancelled:
      break;
  }
  spdlog::info("stopped with a checkpoint; running this job again resumes it (exit 75)");
  return 75;
}
