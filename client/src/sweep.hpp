// demctl sweep: a set of cases (files, times the values given to --set) submitted, followed
// to their end, fetched, and summarised in one CSV (rewritten as cases end, so it covers
// every case ended so far; --no-wait writes it once and returns). Submitting is idempotent (each case's
// request id is a hash of the case), so running the same sweep again picks it up where it was.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "client.hpp"

namespace demctl {

struct SweepOptions {
  std::vector<std::string> case_files;
  // "scene.inclination_deg=20,25,30": a case per value, for every combination of the --set's.
  std::vector<std::string> sets;
  std::filesystem::path out;  // results, jobs.csv and summary.csv go here
  bool dry_run = false;       // print the cases, submit nothing
  // Submit, fetch what has ended, write the tables of every case so far, and return at once.
  bool no_wait = false;
  // A case whose job ended FAILED or CANCELLED is submitted again as a new attempt under the
  // same request id (queued, running and succeeded jobs are kept).
  bool retry_failed = false;
};

// demctl summarize: the tables of a sweep's folder (its jobs.csv) as the cases are now.
struct SummarizeOptions {
  std::filesystem::path folder;  // has jobs.csv (and results already fetched); only read
  std::filesystem::path out;     // tables and fetched results; empty: `folder`
  // phi_max and the regime columns computed again from each result's window fields.
  bool reanalyze = false;
  // "observables.regime.rolls_secondary_strength=0.02": reanalyze with that option changed.
  std::vector<std::string> sets;
};

// The cases of a sweep, named after their base and the values set.
std::vector<dem::v1::Case> expand_sweep(const SweepOptions& options);

int run_sweep(Session& s, const SweepOptions& options);
int run_summarize(Session& s, const SummarizeOptions& options);

}  // namespace demctl
