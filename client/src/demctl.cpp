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
#include "client.hpp"
#include "progress.hpp"
#include "plot.hpp"
#include "sweep.hpp"

namespace {

namespace fs = std::filesystem;
using namespace demctl;
using dem::v1::DemService;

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
  bool retry_failed = false;
  submit_cmd->add_flag("--retry-failed", retry_failed,
                       "with --request-id: if its job ended FAILED or CANCELLED, run the case "
                       "again as a new attempt under the same id (a queued, running or "
                       "succeeded job is returned as it is)");

  CLI::App* watch_cmd = app.add_subcommand("watch", "follow a job until it ends");
  watch_cmd->add_option("JOB", job, "job name (jobs/ID or ID)")->required();
  watch_cmd->add_option("--after", after, "resume after this event sequence number");

  CLI::App* get_cmd = app.add_subcommand("get", "show a job");
  get_cmd->add_option("JOB", job, "job name")->required();
  CLI::App* list_cmd = app.add_subcommand("list", "list the server's jobs");
  CLI::App* cancel_cmd = app.add_subcommand("cancel", "cancel a queued or running job");
  cancel_cmd->add_option("JOB", job, "job name")->required();
  SweepOptions sweep_options;
  CLI::App* sweep_cmd = app.add_subcommand(
      "sweep", "submit a set of cases to the server, follow them, fetch them, summarise them");
  sweep_cmd->add_option("CASES", sweep_options.case_files, "base case files")->required();
  sweep_cmd->add_option("--set", sweep_options.sets,
                        "FIELD=V1,V2,...: a case per value (combinations of several --set), "
                        "e.g. --set scene.inclination_deg=20,25,30 --set scene.holdup=4,6,8");
  sweep_cmd->add_option("-o,--out", sweep_options.out, "folder for results and summary.csv")
      ->required();
  sweep_cmd->add_flag("--dry-run", sweep_options.dry_run, "list the cases, submit nothing");
  sweep_cmd->add_flag("--no-wait", sweep_options.no_wait,
                      "submit (again: the same jobs), fetch the cases that have ended, write "
                      "summary.csv of every case so far (state and end say which ended) and "
                      "return without waiting for the others");
  sweep_cmd->add_flag("--retry-failed", sweep_options.retry_failed,
                      "run the cases whose jobs ended FAILED or CANCELLED again, as new "
                      "attempts under the same request ids (others are kept)");
  sweep_cmd->footer(
      "Each case's request id is a digest of the case, so running the same sweep again finds "
      "the same jobs and fetches nothing twice. summary.csv (and summary.json) has a row per "
      "case, rewritten each time a case ends: name, job, state, end (steady: the steady "
      "criterion was met and the averaging window completed; max_duration: run.duration came "
      "first; duration: stop = \"duration\"; failed, cancelled; queued, running: not ended), "
      "the case's width, length, holdup, inclination_deg, and every /summary attribute of its "
      "result. Exit: 0 every case (ended so far, with --no-wait) SUCCEEDED, 1 some ended "
      "FAILED or CANCELLED.");
  SummarizeOptions summarize_options;
  CLI::App* summarize_cmd = app.add_subcommand(
      "summarize", "write summary.csv of a sweep's folder as it is now: fetch the cases that "
                   "have ended, list the others; waits for nothing");
  summarize_cmd->add_option("FOLDER", summarize_options.folder,
                            "a demctl sweep -o folder (its jobs.csv names the cases' jobs; "
                            "results already there are used, not fetched again)")
      ->required();
  summarize_cmd->add_option("-o,--out", summarize_options.out,
                            "write summary.csv, summary.json and fetched results here instead "
                            "(FOLDER is then only read)");
  summarize_cmd->add_flag("--reanalyze", summarize_options.reanalyze,
                          "compute phi_max, z_phi_max (and _bin), the regime and the quantities "
                          "it is read from again from each result's /profiles and /maps with "
                          "this demctl's analysis and the case's observables options; the "
                          "result files are not changed (column reanalyzed: 1 done, 0 the file "
                          "has no fields)");
  summarize_cmd->add_option("--set", summarize_options.sets,
                            "FIELD=VALUE with --reanalyze: read the results again with this "
                            "observables option changed (observables.* only, one value; column "
                            "reanalysis_set), e.g. --set "
                            "observables.regime.rolls_secondary_strength=0.02");
  summarize_cmd->footer("The columns are those of demctl sweep (see demctl sweep --help). "
                        "Exit: 0 every ended case SUCCEEDED, 1 some ended FAILED or CANCELLED, "
                        "66 no FOLDER/jobs.csv, 65 a malformed jobs.csv line.");
  PlotOptions plot_options;
  CLI::App* plot_cmd = app.add_subcommand(
      "plot", "PNG figures of result files (V(t) with its fit, profiles, maps) or of a sweep "
              "(phi_max, regimes, V_L / H~^(1/4) against sin theta with its fit)");
  plot_cmd->add_option("RESULTS", plot_options.results, "result files (.h5)");
  plot_cmd->add_option("--sweep", plot_options.sweep, "a sweep's summary.csv");
  plot_cmd->add_option("-o,--output", plot_options.output, "prefix of the figures");
  plot_cmd->add_option("--width", plot_options.width, "sweep: only the cases of this gap W");
  plot_cmd->add_option("--velocity", plot_options.velocity,
                       "sweep: V_L of the rescaled line from the window mean (window, the "
                       "default: V_L, V_L_stderr) or from the fit of V(t) (fit: fit_V_L, "
                       "fit_V_L_error)")
      ->check(CLI::IsMember({"window", "fit"}));
  std::string state_source;
  bool state_initial = false;
  CLI::App* state_cmd = app.add_subcommand(
      "final-state", "write the last state of a run (its result file) as a positions file");
  state_cmd->add_option("RESULT", state_source, "result file (.h5)")->required();
  state_cmd->add_option("-o,--output", output, "positions file to write")->required();
  state_cmd->add_flag("--initial", state_initial, "the start state instead of the last one");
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
    if (*plot_cmd) return run_plot(plot_options);
    if (*state_cmd) return write_final_state(state_source, output, state_initial);
    Session s = connect(connection, json);
    if (*submit_cmd) {
      if (retry_failed && request_id.empty())
        throw CommandError{kExitUsage, "--retry-failed needs --request-id (the id whose "
                                       "failed job to run again)"};
      const dem::v1::Job j = submit(s, load_case(case_path), request_id, retry_failed);
      if (retry_failed && (j.state() == dem::v1::FAILED || j.state() == dem::v1::CANCELLED))
        throw CommandError{kExitSoftware,
                           "the server returned " + dem::v1::JobState_Name(j.state()) + " " +
                               j.name() + " again instead of a new attempt; does it predate "
                               "retries (SubmitJobRequest.retry_failed)?"};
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
    if (*sweep_cmd) return run_sweep(s, sweep_options);
    if (*summarize_cmd) return run_summarize(s, summarize_options);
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
          // The executor's state last: it is absent for local jobs and of any length.
          const std::string executor_state =
              j.executor_state().empty() ? "" : "  " + j.executor() + ": " + j.executor_state();
          const std::string attempt =
              j.attempt() > 1 ? "  (attempt " + std::to_string(j.attempt()) + ")" : "";
          if (s.mode == demctl::OutputMode::kJson)
            std::printf("%s\n", demctl::to_json(j).c_str());
          else
            std::printf("%-40s %-10s t %9.3f / %-9.3f %7llu grains  %s%s%s\n", j.name().c_str(),
                        dem::v1::JobState_Name(j.state()).c_str(), j.progress().time(),
                        j.progress().end_time(),
                        static_cast<unsigned long long>(j.grain_count()),
                        j.case_().name().c_str(), attempt.c_str(), executor_state.c_str());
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
