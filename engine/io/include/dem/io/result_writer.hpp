// The HDF5 result file of a run, written incrementally by an observer so that a run that fails
// or is cancelled keeps every sample computed before it ended. Layout: docs/result-file.md.
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "dem/observer.hpp"

namespace dem::io {

// Units of every number in the file (physics.md), written as the root attribute `units`.
inline constexpr const char* kReducedUnits =
    "reduced: D=1, m=1, g=1; length D; time sqrt(D/g); velocity sqrt(gD); energy mgD";

struct ResultMetadata {
  std::string case_json;     // the case as JSON, root attribute `case`
  std::string code_version;  // root attribute `code_version`
  // Samples buffered between two flushes to disk: 1 makes every sample durable at once; a
  // larger number trades the loss of at most this many samples on a crash for fewer flushes.
  std::size_t flush_every = 1;
  // Write the start state and the last state of the grains (/grains/initial, /grains/final),
  // so that a run can be reproduced or continued from its file.
  bool write_grain_states = true;
};

class ResultFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Creates (truncates) the file at construction; throws ResultFileError if it cannot.
// Observer calls never throw into the engine: a write error is kept and reported by error(),
// and later samples are dropped.
class ResultWriter final : public Observer {
 public:
  ResultWriter(const std::string& path, ResultMetadata metadata);
  ~ResultWriter() override;
  ResultWriter(const ResultWriter&) = delete;
  ResultWriter& operator=(const ResultWriter&) = delete;

  void on_start(const Simulation& sim, const Sample& first) override;
  void on_sample(const Simulation& sim, const Sample& sample) override;
  void on_finish(const Simulation& sim, const RunOutcome& outcome) override;

  std::uint64_t samples_written() const;
  // Empty unless writing failed (disk full, file removed...): the reason.
  const std::string& error() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Name of a RunEnd as written in the root attribute `end`.
const char* run_end_name(RunEnd end);

}  // namespace dem::io
