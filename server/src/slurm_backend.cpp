#include "dem/service/slurm_backend.hpp"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <condition_variable>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <thread>

#include <google/protobuf/util/json_util.h>
#include <spdlog/spdlog.h>

#include "dem/service/case.hpp"

extern char** environ;

namespace dem::service {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

std::string errno_text() { return std::strerror(errno); }

// ---- Running the Slurm commands -----------------------------------------------------------

struct CommandResult {
  int exit_code = -1;  // 128 + signal if killed; -1 if it could not be started
  std::string output;  // stdout and stderr together
};

// Runs argv (no shell), its output captured, killed after `timeout` (a controller that does not
// answer must not hang an executor slot forever).
CommandResult run_command(const std::vector<std::string>& argv,
                          std::chrono::milliseconds timeout = 60s) {
  CommandResult result;
  int fds[2];
  if (pipe2(fds, O_CLOEXEC) != 0) {
    result.output = "pipe: " + errno_text();
    return result;
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int spawned = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  close(fds[1]);
  if (spawned != 0) {
    close(fds[0]);
    result.output = argv[0] + ": cannot run it: " + std::strerror(spawned);
    return result;
  }
  const auto deadline = Clock::now() + timeout;
  bool timed_out = false;
  char buffer[4096];
  for (;;) {
    const auto left =
        std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
    if (left <= 0) {
      timed_out = true;
      kill(pid, SIGKILL);
      break;
    }
    pollfd p{.fd = fds[0], .events = POLLIN, .revents = 0};
    const int ready = poll(&p, 1, static_cast<int>(std::min<long long>(left, 1000)));
    if (ready < 0 && errno == EINTR) continue;
    if (ready <= 0) continue;
    const ssize_t n = read(fds[0], buffer, sizeof buffer);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;
    if (result.output.size() < (1 << 20)) result.output.append(buffer, static_cast<size_t>(n));
  }
  close(fds[0]);
  int status = 0;
  while (waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (WIFEXITED(status)) result.exit_code = WEXITSTATUS(status);
  if (WIFSIGNALED(status)) result.exit_code = 128 + WTERMSIG(status);
  if (timed_out) result.output += "\n(no answer within " + std::to_string(timeout.count() / 1000) + " s)";
  while (!result.output.empty() && (result.output.back() == '\n' || result.output.back() == ' '))
    result.output.pop_back();
  return result;
}

std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

// ---- Slurm job states ---------------------------------------------------------------------

struct SlurmJob {
  bool known = false;   // false: Slurm does not know the id (never, or purged since)
  bool answered = true; // false: the controller could not be asked (keep going)
  std::string state;    // JobState, e.g. RUNNING
  std::string name;     // JobName
  std::string reason, exit_code, node, restarts;
  std::string error;    // when !answered
};

bool terminal_state(const std::string& s) {
  static const char* const kTerminal[] = {"COMPLETED", "CANCELLED", "FAILED",   "TIMEOUT",
                                          "NODE_FAIL", "PREEMPTED", "BOOT_FAIL", "DEADLINE",
                                          "OUT_OF_MEMORY"};
  for (const char* t : kTerminal)
    if (s == t) return true;
  return false;
}

// An ended Slurm job that a new attempt cannot fix: fail at once.
bool hopeless_state(const std::string& s) { return s == "OUT_OF_MEMORY" || s == "DEADLINE"; }

// States of a job that has been given its node and started the batch script (in this attempt),
// or ended after that. PENDING, CONFIGURING (nodes booting), REQUEUED*, and CANCELLED or
// BOOT_FAIL, DEADLINE (which may come before any start) are not.
bool started_state(const std::string& s) {
  static const char* const kStarted[] = {"RUNNING",   "COMPLETING", "SUSPENDED", "STOPPED",
                                         "SIGNALING", "STAGE_OUT",  "COMPLETED", "FAILED",
                                         "TIMEOUT",   "NODE_FAIL",  "PREEMPTED", "OUT_OF_MEMORY"};
  for (const char* t : kStarted)
    if (s == t) return true;
  return false;
}

std::string quote_shell(const std::string& s) {
  std::string q = "'";
  for (char c : s) {
    if (c == '\'')
      q += "'\\''";
    else
      q += c;
  }
  return q + "'";
}

dem::Sample from_proto(const dem::v1::Sample& s) {
  dem::Sample out;
  out.step = s.step();
  out.time = s.time();
  out.end_time = s.end_time();
  out.mean_velocity = dem::Vec3(s.mean_velocity().x(), s.mean_velocity().y(),
                                s.mean_velocity().z());
  out.kinetic_energy = s.kinetic_energy();
  out.steps_per_second = s.steps_per_second();
  return out;
}

std::optional<std::string> read_whole(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

void fsync_folder(const std::filesystem::path& folder) {
  const int fd = open(folder.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd >= 0) {
    fsync(fd);
    close(fd);
  }
}

// ---- One job followed by the backend -------------------------------------------------------

class SlurmRun {
 public:
  SlurmRun(const SlurmOptions& options, const JobSpec& spec, std::stop_token stop,
           const SampleSink& on_sample,
           const std::function<void(const std::string&)>& record_executor_id)
      : options_(options),
        spec_(spec),
        stop_(std::move(stop)),
        on_sample_(on_sample),
        record_(record_executor_id),
        events_(spec.folder / slurm_files::kEvents),
        slurm_name_("dem-" + spec.folder.filename().string()) {}

  JobOutcome run();

 private:
  std::string bin(const char* program) const {
    return options_.slurm_bin_dir.empty() ? program : (options_.slurm_bin_dir / program).string();
  }
  std::string submit();             // sbatch; returns the Slurm job id; throws
  std::string find_by_name();       // a job of ours that was submitted but never recorded
  SlurmJob query(const std::string& id);
  bool requeue(const std::string& id);  // scontrol requeue; false if Slurm refused
  JobOutcome cancel();
  unsigned read_requeues() const;
  void write_requeues(unsigned n) const;
  // Forwards the new samples and profiles of the events file; an event means the worker ran, so
  // the first one reports the run started (before it reaches a watcher).
  void pump() {
    const auto started = [this] {
      if (started_) return;
      // The worker runs, whatever Slurm answered at the last poll (a short job can start and
      // report between two polls): RUNNING, which Slurm's next answer refines.
      SlurmJob running;
      running.known = true;
      running.state = "RUNNING";
      report(describe(running), true);
    };
    events_.poll(
        [&](const dem::Sample& s) {
          started();
          if (on_sample_) on_sample_(s);
        },
        [&](const dem::v1::Profiles& p) {
          started();
          if (spec_.on_profiles) spec_.on_profiles(p);
        });
  }
  // Job.executor_state of what Slurm answered: "STATE (Reason)" and the requeue note.
  std::string describe(const SlurmJob& job) const;
  // Tells the job manager the executor state, when it (or `started`) changed.
  void report(const std::string& text, bool started);
  void observe(const SlurmJob& job) {
    if (job.answered) report(describe(job), job.known && started_state(job.state));
  }
  // Waits a little for Slurm to record the end of a job whose worker wrote its outcome (the
  // worker exits right after), so that executor_state ends COMPLETED or FAILED, not RUNNING.
  void observe_end();
  // Sleeps `d`, or less if `stop` is requested.
  void sleep_for(std::chrono::milliseconds d) {
    std::mutex m;
    std::unique_lock lock(m);
    std::condition_variable_any().wait_for(lock, stop_, d, [] { return false; });
  }
  std::string log_hint() const {
    const std::filesystem::path log = spec_.folder / slurm_files::kLog;
    if (std::filesystem::exists(log)) return "see " + log.string();
    return "no " + log.string() +
           " was written: is the data folder on a filesystem shared with the compute nodes, "
           "and is " + options_.worker.string() + " installed there?";
  }

  const SlurmOptions& options_;
  const JobSpec& spec_;
  std::stop_token stop_;
  const SampleSink& on_sample_;
  const std::function<void(const std::string&)>& record_;
  slurm_files::EventReader events_;
  std::string slurm_name_;
  std::string id_;
  // ", requeue N of M after STATE" once demd has requeued the job (", requeue N of M" when the
  // requeues were an earlier server's: their cause is in its log, not here).
  std::string requeue_note_;
  std::string reported_;       // the last executor state reported
  bool reported_any_ = false;
  bool started_ = false;       // reported started
};

std::string SlurmRun::describe(const SlurmJob& job) const {
  std::string text = job.known ? job.state : "unknown to Slurm";
  if (job.known && !job.reason.empty() && job.reason != "None" && job.reason != "(null)")
    text += " (" + job.reason + ")";
  if (!requeue_note_.empty())
    text += requeue_note_;
  else if (job.known && !job.restarts.empty() && job.restarts != "0")
    // Requeued by Slurm itself (a node failure or a preemption of a --requeue job).
    text += ", restarted " + job.restarts + " time(s) by Slurm";
  return text;
}

void SlurmRun::report(const std::string& text, bool started) {
  // A run that has started stays started: a requeued job pending again has computed already.
  started = started || started_;
  if (reported_any_ && text == reported_ && started == started_) return;
  reported_any_ = true;
  reported_ = text;
  started_ = started;
  if (spec_.on_executor_state) spec_.on_executor_state({.text = text, .started = started});
}

void SlurmRun::observe_end() {
  const auto deadline = Clock::now() + 5s;
  for (;;) {
    const SlurmJob job = query(id_);
    if (!job.answered) break;
    if (!job.known || terminal_state(job.state) || Clock::now() >= deadline) {
      report(describe(job), true);
      return;
    }
    std::this_thread::sleep_for(250ms);
  }
  report(reported_, true);  // the worker ran: it wrote the outcome
}

std::string SlurmRun::submit() {
  slurm_files::write_worker_input(spec_);
  const std::filesystem::path folder = std::filesystem::absolute(spec_.folder);
  const unsigned cpus =
      options_.cpus_per_job > 0
          ? options_.cpus_per_job
          : std::max(1u, spec_.case_message.run().has_threads() ? spec_.case_message.run().threads()
                                                                 : 1u);
  std::vector<std::string> argv = {bin("sbatch"),
                                   "--parsable",
                                   "--job-name=" + slurm_name_,
                                   "--chdir=" + folder.string(),
                                   "--output=" + (folder / slurm_files::kLog).string(),
                                   "--open-mode=append",
                                   "--requeue",
                                   "--ntasks=1",
                                   "--cpus-per-task=" + std::to_string(cpus)};
  if (!options_.partition.empty()) argv.push_back("--partition=" + options_.partition);
  if (!options_.account.empty()) argv.push_back("--account=" + options_.account);
  if (!options_.time_limit.empty()) argv.push_back("--time=" + options_.time_limit);
  for (const std::string& a : options_.extra_sbatch_args) argv.push_back(a);
  const std::filesystem::path script = folder / slurm_files::kScript;
  argv.push_back(script.string());

  std::string text = "#!/bin/sh\n# " + spec_.name + ", written by demd. Submitted as:\n#  ";
  for (std::size_t i = 0; i + 1 < argv.size(); ++i) text += " " + argv[i];
  text += std::string(" ") + slurm_files::kScript +
          "\n# Submitting it again the same way resumes the job from its checkpoint.\n" +
          "exec " + quote_shell(options_.worker.string()) + " --job-folder " +
          quote_shell(folder.string()) + "\n";
  slurm_files::write_file_atomically(script, text);

  // sbatch retries a busy controller itself; a controller that is down gets a few more tries.
  CommandResult r;
  for (int attempt = 0;; ++attempt) {
    r = run_command(argv);
    const bool transient = r.output.find("Unable to contact") != std::string::npos ||
                           r.output.find("timed out") != std::string::npos ||
                           r.output.find("try again") != std::string::npos;
    if (r.exit_code == 0 || !transient || attempt == 4 || stop_.stop_requested()) break;
    spdlog::warn("{}: sbatch: {}; trying again", spec_.name, first_line(r.output));
    sleep_for(5s);
  }
  if (r.exit_code != 0) throw std::runtime_error("sbatch refused the job: " + r.output);
  // --parsable prints "ID" or "ID;CLUSTER", maybe after warnings.
  std::string line = r.output.substr(r.output.rfind('\n') == std::string::npos
                                         ? 0
                                         : r.output.rfind('\n') + 1);
  line = line.substr(0, line.find(';'));
  if (line.empty() || line.find_first_not_of("0123456789") != std::string::npos)
    throw std::runtime_error("sbatch gave no job id: " + r.output);
  spdlog::info("{}: submitted to Slurm as job {} ({} CPU(s){}{})", spec_.name, line, cpus,
               options_.partition.empty() ? "" : ", partition " + options_.partition,
               options_.time_limit.empty() ? "" : ", time " + options_.time_limit);
  return line;
}

std::string SlurmRun::find_by_name() {
  const CommandResult r =
      run_command({bin("squeue"), "--noheader", "--name=" + slurm_name_, "--format=%i"});
  if (r.exit_code != 0) return {};
  std::istringstream lines(r.output);
  std::string line, last;
  while (std::getline(lines, line))
    if (!line.empty() && line.find_first_not_of("0123456789") == std::string::npos) last = line;
  return last;
}

SlurmJob SlurmRun::query(const std::string& id) {
  SlurmJob job;
  const CommandResult r = run_command({bin("scontrol"), "--oneliner", "show", "job", id}, 30s);
  if (r.exit_code != 0) {
    if (r.output.find("Invalid job id") != std::string::npos) {
      job.known = false;
      return job;
    }
    job.answered = false;
    job.error = first_line(r.output);
    return job;
  }
  job.known = true;
  std::istringstream fields(r.output);
  std::string field;
  while (fields >> field) {
    const auto eq = field.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = field.substr(0, eq), value = field.substr(eq + 1);
    if (key == "JobState") job.state = value;
    else if (key == "JobName") job.name = value;
    else if (key == "Reason") job.reason = value;
    else if (key == "ExitCode") job.exit_code = value;
    else if (key == "NodeList") job.node = value;
    else if (key == "Restarts") job.restarts = value;
  }
  if (job.state.empty()) {
    job.answered = false;
    job.error = "no JobState in: " + first_line(r.output);
  } else if (job.name != slurm_name_) {
    // Not ours: the id was given again to another job (a cluster whose job ids started over).
    spdlog::warn("{}: Slurm job {} is now '{}', not {}: taken as gone", spec_.name, id,
                 job.name, slurm_name_);
    job = SlurmJob{};
  }
  return job;
}

bool SlurmRun::requeue(const std::string& id) {
  const CommandResult r = run_command({bin("scontrol"), "requeue", id});
  if (r.exit_code != 0)
    spdlog::warn("{}: scontrol requeue {}: {}", spec_.name, id, first_line(r.output));
  return r.exit_code == 0;
}

unsigned SlurmRun::read_requeues() const {
  const auto text = read_whole(spec_.folder / slurm_files::kRequeues);
  if (!text) return 0;
  try {
    return static_cast<unsigned>(std::stoul(*text));
  } catch (const std::exception&) {
    return 0;
  }
}

void SlurmRun::write_requeues(unsigned n) const {
  slurm_files::write_file_atomically(spec_.folder / slurm_files::kRequeues,
                                     std::to_string(n) + "\n");
}

JobOutcome SlurmRun::cancel() {
  const SlurmJob before = query(id_);
  observe(before);
  if (before.answered && !before.known) {  // gone already, or not ours: nothing to scancel
    pump();
    if (auto outcome = slurm_files::read_outcome(spec_.folder)) return *outcome;
    return {JobEnd::kCancelled, ""};
  }
  spdlog::info("{}: cancelled: scancel {}", spec_.name, id_);
  const CommandResult r = run_command({bin("scancel"), id_});
  if (r.exit_code != 0) spdlog::warn("{}: scancel {}: {}", spec_.name, id_, first_line(r.output));
  // Wait for the worker to have stopped (on SIGTERM it writes a checkpoint and flushes its
  // result file), so that the result the user fetches is the final one.
  const auto deadline = Clock::now() + options_.cancel_wait;
  while (Clock::now() < deadline) {
    const SlurmJob job = query(id_);
    observe(job);
    if (job.answered && (!job.known || terminal_state(job.state))) break;
    std::this_thread::sleep_for(250ms);
  }
  pump();
  if (auto outcome = slurm_files::read_outcome(spec_.folder)) return *outcome;  // it had ended
  return {JobEnd::kCancelled, ""};
}

JobOutcome SlurmRun::run() {
  id_ = spec_.executor_id;
  if (auto outcome = slurm_files::read_outcome(spec_.folder)) {
    pump();
    if (id_.empty())
      report(reported_, true);  // the worker ran: it wrote the outcome
    else
      observe_end();
    return *outcome;
  }
  if (const unsigned requeues = read_requeues(); requeues > 0)
    requeue_note_ = ", requeue " + std::to_string(requeues) + " of " +
                    std::to_string(options_.max_requeues);
  if (id_.empty()) {
    // A server that died between sbatch and recording the id left a job of ours in Slurm.
    id_ = find_by_name();
    if (!id_.empty()) {
      spdlog::info("{}: found Slurm job {} by its name {}", spec_.name, id_, slurm_name_);
      record_(id_);
    }
  } else {
    spdlog::info("{}: re-attaching to Slurm job {}", spec_.name, id_);
  }
  if (id_.empty()) {
    id_ = submit();
    record_(id_);
  }

  const auto tick = std::min<std::chrono::milliseconds>(options_.poll_interval, 500ms);
  auto next_query = Clock::now();
  std::string last_state;
  bool ended = false;  // Slurm says the job ended, and no outcome has been seen yet
  Clock::time_point ended_since;
  bool warned_unreachable = false;
  for (;;) {
    pump();
    if (auto outcome = slurm_files::read_outcome(spec_.folder)) {
      pump();
      spdlog::info("{}: Slurm job {}: the worker wrote its outcome", spec_.name, id_);
      observe_end();
      return *outcome;
    }
    if (stop_.stop_requested()) {
      if (spec_.user_cancel == nullptr || spec_.user_cancel->load()) return cancel();
      // A server shutdown: the Slurm job goes on, and the next server re-attaches to it.
      spdlog::info("{}: left running in Slurm as job {} for the next server", spec_.name, id_);
      return {JobEnd::kCancelled, ""};
    }
    if (Clock::now() >= next_query) {
      next_query = Clock::now() + options_.poll_interval;
      const SlurmJob job = query(id_);
      if (!job.answered) {
        if (!warned_unreachable)
          spdlog::warn("{}: cannot ask Slurm about job {} ({}); still following its files",
                       spec_.name, id_, job.error);
        warned_unreachable = true;
      } else {
        if (warned_unreachable) spdlog::info("{}: Slurm answers again", spec_.name);
        warned_unreachable = false;
        observe(job);
        const std::string state = job.known ? job.state : "(unknown to Slurm)";
        if (state != last_state) {
          spdlog::info("{}: Slurm job {} is {}{}{}", spec_.name, id_, state,
                       job.reason.empty() || job.reason == "None" ? "" : " (" + job.reason + ")",
                       job.node.empty() || job.node == "(null)" ? "" : " on " + job.node);
          last_state = state;
        }
        if (job.known && !terminal_state(job.state)) {
          ended = false;
        } else {
          // Ended (or forgotten) without an outcome. The outcome of a worker that did finish may
          // take a while to show on a network filesystem: look again for outcome_grace.
          if (!ended) {
            ended = true;
            ended_since = Clock::now();
          }
          if (Clock::now() - ended_since < options_.outcome_grace) {
            // The events file and the outcome are read every tick; Slurm asked again when the
            // grace has passed.
            next_query = std::min(next_query, ended_since + options_.outcome_grace);
            sleep_for(tick);
            continue;
          }
          ended = false;
          const std::string what =
              "Slurm job " + id_ + " ended " + state +
              (job.exit_code.empty() ? "" : " (exit code " + job.exit_code + ")") +
              (job.reason.empty() || job.reason == "None" ? "" : ", reason " + job.reason) +
              " without an outcome from the worker";
          if (job.known && job.state == "CANCELLED")
            return {JobEnd::kCancelled, what + ": cancelled in Slurm, not through demd"};
          const unsigned requeues = read_requeues();
          if (job.known && hopeless_state(job.state))
            return {JobEnd::kFailed, what + "; " + log_hint()};
          if (requeues >= options_.max_requeues)
            return {JobEnd::kFailed, what + ", after " + std::to_string(requeues) +
                                         " requeue(s) (the most allowed); " + log_hint()};
          write_requeues(requeues + 1);
          spdlog::warn("{}: {}; requeueing from the last checkpoint ({} of {})", spec_.name,
                       what, requeues + 1, options_.max_requeues);
          requeue_note_ = ", requeue " + std::to_string(requeues + 1) + " of " +
                          std::to_string(options_.max_requeues) + " after " +
                          (job.known ? job.state : "Slurm forgot the job");
          if (!(job.known && requeue(id_))) {
            id_ = submit();
            record_(id_);
          }
          report("REQUEUED" + requeue_note_, true);
          last_state.clear();
        }
      }
    }
    sleep_for(tick);
  }
}

}  // namespace

// ---- The backend --------------------------------------------------------------------------

SlurmBackend::SlurmBackend(SlurmOptions options) : options_(std::move(options)) {}

JobOutcome SlurmBackend::execute(const JobSpec& spec, std::stop_token stop,
                                 const SampleSink& on_sample,
                                 const std::function<void(const std::string&)>& record_executor_id) {
  try {
    SlurmRun run(options_, spec, std::move(stop), on_sample, record_executor_id);
    return run.run();
  } catch (const std::exception& e) {
    return {JobEnd::kFailed, std::string("slurm: ") + e.what()};
  }
}

// ---- The job-folder protocol --------------------------------------------------------------

namespace slurm_files {

void write_file_atomically(const std::filesystem::path& path, const std::string& bytes) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw std::runtime_error("cannot write " + tmp.string() + ": " + errno_text());
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const std::string e = errno_text();
      close(fd);
      throw std::runtime_error("cannot write " + tmp.string() + ": " + e);
    }
    done += static_cast<std::size_t>(n);
  }
  if (fsync(fd) != 0 || close(fd) != 0)
    throw std::runtime_error("cannot write " + tmp.string() + ": " + errno_text());
  if (rename(tmp.c_str(), path.c_str()) != 0)
    throw std::runtime_error("cannot rename " + tmp.string() + ": " + errno_text());
  fsync_folder(path.parent_path());
}

void write_worker_input(const JobSpec& spec) {
  std::string bytes;
  if (!spec.case_message.SerializeToString(&bytes))
    throw std::runtime_error("cannot serialize the case of " + spec.name);
  write_file_atomically(spec.folder / kCase, bytes);
  write_file_atomically(spec.folder / kSpec,
                        "name=" + spec.name + "\ncode_version=" + spec.code_version +
                            "\ncheckpoint_every_steps=" +
                            std::to_string(spec.checkpoint_every_steps) + "\n");
}

JobSpec read_worker_input(const std::filesystem::path& folder) {
  JobSpec spec;
  spec.folder = folder;
  const auto bytes = read_whole(folder / kCase);
  if (!bytes) throw std::runtime_error("cannot read " + (folder / kCase).string());
  if (!spec.case_message.ParseFromString(*bytes))
    throw std::runtime_error((folder / kCase).string() + " is not a dem.v1.Case");
  const auto text = read_whole(folder / kSpec);
  if (!text) throw std::runtime_error("cannot read " + (folder / kSpec).string());
  std::istringstream lines(*text);
  std::string line;
  while (std::getline(lines, line)) {
    const auto eq = line.find('=');
    if (eq == std::string::npos) continue;
    const std::string key = line.substr(0, eq), value = line.substr(eq + 1);
    if (key == "name") spec.name = value;
    else if (key == "code_version") spec.code_version = value;
    else if (key == "checkpoint_every_steps") spec.checkpoint_every_steps = std::stoull(value);
  }
  spec.case_json = case_to_json(spec.case_message);
  spec.scene = scene_from_case(spec.case_message);  // CaseError
  return spec;
}

void write_outcome(const std::filesystem::path& folder, const JobOutcome& outcome) {
  const char* end = outcome.end == JobEnd::kSucceeded   ? "succeeded"
                    : outcome.end == JobEnd::kCancelled ? "cancelled"
                                                        : "failed";
  write_file_atomically(folder / kOutcome, std::string(end) + "\n" + outcome.error);
}

std::optional<JobOutcome> read_outcome(const std::filesystem::path& folder) {
  const auto text = read_whole(folder / kOutcome);
  if (!text) return std::nullopt;
  const auto nl = text->find('\n');
  const std::string end = text->substr(0, nl);
  JobOutcome outcome;
  outcome.error = nl == std::string::npos ? "" : text->substr(nl + 1);
  if (end == "succeeded") {
    outcome.end = JobEnd::kSucceeded;
  } else if (end == "cancelled") {
    outcome.end = JobEnd::kCancelled;
  } else {
    outcome.end = JobEnd::kFailed;
    if (end != "failed") outcome.error = "unreadable outcome file: " + *text;
  }
  return outcome;
}

EventWriter::EventWriter(const std::filesystem::path& path, std::chrono::milliseconds sync_every)
    : last_sync_(Clock::now()), sync_every_(sync_every) {
  fd_ = open(path.c_str(), O_RDWR | O_CREAT | O_APPEND | O_CLOEXEC, 0644);
  if (fd_ < 0) throw std::runtime_error("cannot open " + path.string() + ": " + errno_text());
  // An attempt killed mid-line leaves a partial last line: cut it, so that this attempt's
  // first line is whole. The reader never goes past a partial line, so it loses nothing.
  struct stat st {};
  if (fstat(fd_, &st) != 0) throw std::runtime_error("cannot stat " + path.string());
  off_t end = st.st_size;
  char buffer[4096];
  off_t keep = 0;
  while (end > 0) {
    const off_t begin = std::max<off_t>(0, end - static_cast<off_t>(sizeof buffer));
    const ssize_t n = pread(fd_, buffer, static_cast<size_t>(end - begin), begin);
    if (n <= 0) break;
    bool found = false;
    for (ssize_t i = n - 1; i >= 0; --i)
      if (buffer[i] == '\n') {
        keep = begin + i + 1;
        found = true;
        break;
      }
    if (found) break;
    end = begin;
  }
  if (keep != st.st_size && ftruncate(fd_, keep) != 0)
    throw std::runtime_error("cannot cut the partial line of " + path.string());
}

EventWriter::~EventWriter() {
  try {
    flush();
  } catch (...) {
  }
  if (fd_ >= 0) close(fd_);
}

void EventWriter::append(const dem::Sample& sample) {
  dem::v1::JobEvent event;
  to_proto(sample, *event.mutable_sample());
  append(event);
}

void EventWriter::append(const dem::v1::Profiles& profiles) {
  dem::v1::JobEvent event;
  *event.mutable_profiles() = profiles;
  append(event);
}

void EventWriter::append(const dem::v1::JobEvent& event) {
  std::string line;
  if (!google::protobuf::util::MessageToJsonString(event, &line).ok()) return;
  pending_ += line;
  pending_ += '\n';
  // Written at once (a reader on this host sees it), fsync'ed every sync_every_ (a reader on
  // another NFS client sees it then).
  while (!pending_.empty()) {
    const ssize_t n = write(fd_, pending_.data(), pending_.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) break;  // kept, tried again with the next sample
    pending_.erase(0, static_cast<std::size_t>(n));
  }
  if (Clock::now() - last_sync_ >= sync_every_) {
    fdatasync(fd_);
    last_sync_ = Clock::now();
  }
}

void EventWriter::flush() {
  while (!pending_.empty()) {
    const ssize_t n = write(fd_, pending_.data(), pending_.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw std::runtime_error("cannot write the events file: " + errno_text());
    pending_.erase(0, static_cast<std::size_t>(n));
  }
  fsync(fd_);
  last_sync_ = Clock::now();
}

std::size_t EventReader::poll(const SampleSink& on_sample, const ProfilesSink& on_profiles) {
  std::ifstream in(path_, std::ios::binary);
  if (!in) return 0;
  in.seekg(0, std::ios::end);
  const std::uint64_t size = static_cast<std::uint64_t>(in.tellg());
  if (size < offset_) offset_ = 0;  // replaced by hand: read it again (the steps filter repeats)
  if (size == offset_) return 0;
  const std::uint64_t want = std::min<std::uint64_t>(size - offset_, 16u << 20);
  std::string chunk(want, '\0');
  in.seekg(static_cast<std::streamoff>(offset_));
  in.read(chunk.data(), static_cast<std::streamsize>(want));
  chunk.resize(static_cast<std::size_t>(in.gcount()));
  std::size_t delivered = 0, begin = 0;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = true;
  for (;;) {
    const auto nl = chunk.find('\n', begin);
    if (nl == std::string::npos) break;  // a partial last line: the rest comes later
    const std::string_view line(chunk.data() + begin, nl - begin);
    begin = nl + 1;
    if (line.empty()) continue;
    dem::v1::JobEvent event;
    if (!google::protobuf::util::JsonStringToMessage(std::string(line), &event, options).ok()) {
      spdlog::warn("{}: skipping an unreadable line", path_.string());
      continue;
    }
    if (event.event_case() == dem::v1::JobEvent::EVENT_NOT_SET) {
      // Not a JobEvent (every field unknown to it): a bare Sample, as workers wrote them before
      // the file carried profiles; a server may re-attach to such a worker after an upgrade.
      if (!google::protobuf::util::JsonStringToMessage(std::string(line),
                                                       event.mutable_sample(), options)
               .ok()) {
        spdlog::warn("{}: skipping an unreadable line", path_.string());
        continue;
      }
    }
    if (event.has_profiles()) {
      const dem::v1::Profiles& p = event.profiles();
      if (any_profiles_ && p.time() <= last_profiles_time_) continue;
      any_profiles_ = true;
      last_profiles_time_ = p.time();
      if (on_profiles) on_profiles(p);
      ++delivered;
      continue;
    }
    const dem::v1::Sample& message = event.sample();
    if (any_ && message.step() <= last_step_) continue;
    any_ = true;
    last_step_ = message.step();
    if (on_sample) on_sample(from_proto(message));
    ++delivered;
  }
  offset_ += begin;
  return delivered;
}

}  // namespace slurm_files

}  // namespace dem::service
