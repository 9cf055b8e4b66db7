// The HDF5 result file of a run, written incrementally by an observer so that a run that fails
// or is cancelled keeps every sample computed before it ended. Layout: docs/result-file.md.
#pragma once

#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>

#include "dem/observer.hpp"

namespace dem::observables {
class FlowObserver;
}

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
  // The run's observables (attached to the same run): /profiles, /maps and /summary are
  // written from its summary at the end. Not owned; may be null (no such groups).
  const observables::FlowObserver* observables = nullptr;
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

  // Reopens the result file of a run being resumed from a checkpoint saved at checkpoint_step:
  // drops the samples and the /snapshots after that step (written after the checkpoint, before
  // the crash), removes /grains/final and the /profiles, /maps and /summary of a run that
  // stopped (written at on_finish only, from the whole run's observables), and sets `end` back
  // to "running"; the resumed run's samples are appended (Simulation::run calls on_resume, not
  // on_start, so /scene and /grains/initial stay). The finished file has the same datasets and
  // values as an uninterrupted run's, but for the wall-clock steps_per_second. The attributes
  // case and code_version stay those of the first run (metadata gives flush_every and
  // write_grain_states only). Throws ResultFileError if
  // the file cannot be opened read-write or does not hold every sample up to checkpoint_step
  // (the run checkpoints after on_checkpoint, which flushes, so a file it wrote always does).
  struct ResumeAt {
    std::uint64_t checkpoint_step = 0;
  };
  ResultWriter(const std::string& path, ResultMetadata metadata, ResumeAt resume);
  static std::unique_ptr<ResultWriter> resume(const std::string& path, ResultMetadata metadata,
                                              std::uint64_t checkpoint_step) {
    return std::make_unique<ResultWriter>(path, std::move(metadata), ResumeAt{checkpoint_step});
  }
  ~ResultWriter() override;
  ResultWriter(const ResultWriter&) = delete;
  ResultWriter& operator=(const ResultWriter&) = delete;

  void on_start(const Simulation& sim, const Sample& first) override;
  // Resumed: the grain-snapshot schedule continues as in the uninterrupted run.
  void on_resume(const Simulation& sim, const Sample& first) override;
  void on_sample(const Simulation& sim, const Sample& sample) override;
  void on_checkpoint(const Simulation& sim) override;  // flushes the buffered samples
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
