// Observers are attached to a run and called at sampling times; they read, never write, the
// state. Sinks (the HDF5 result writer, the live stream) are fed by observers.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "dem/checkpoint.hpp"
#include "dem/vec.hpp"

namespace dem {

class Simulation;

// Energy audit since the start of the run, in mgD. The balance
//   gravity_work = (kinetic + elastic) - (kinetic + elastic at t = 0) + dissipated
// holds up to integration error; residual is its left side minus its right side. The losses
// are measured as the work the dissipative forces do in the velocity-Verlet kicks (normal
// damping exactly; the tangential losses as the tangential forces' work minus what the springs
// keep, split into damping, from the contacts' gamma_t v_t^2 estimate, and sliding, the rest).
// The residual is then velocity-Verlet's bounded, O(dt^2) error on the normal springs
// (docs/validation.md: 4e-5 of the gravity work at dt = 1e-4 in a dense flow).
struct EnergyAudit {
  double kinetic_translational = 0;
  double kinetic_rotational = 0;
  double elastic = 0;  // springs of the contacts open now
  double gravity_work = 0;
  double dissipated_normal_damping = 0;
  double dissipated_tangential_damping = 0;
  double dissipated_sliding = 0;
  double residual = 0;
};

struct Sample {
  std::uint64_t step = 0;
  double time = 0;                     // sqrt(D/g)
  double end_time = 0;                 // sqrt(D/g)
  Vec3 mean_velocity = Vec3::Zero();   // (1/N) sum_i v_i, sqrt(gD)
  double kinetic_energy = 0;           // translational + rotational, mgD
  double steps_per_second = 0;         // wall-clock, since the previous sample
  EnergyAudit energy;
};

// kSteadyWindowComplete and kMaxTimeBeforeSteady end runs with stop = until_steady
// (observables::FlowObserver): the stationary window was averaged in full, or the maximum time
// (duration) came first.
enum class RunEnd { kDuration, kCancelled, kFailed, kSteadyWindowComplete, kMaxTimeBeforeSteady };

struct RunOutcome {
  RunEnd end = RunEnd::kDuration;
  std::string message;  // for kFailed: step, time, grain and cause
};

class Observer {
 public:
  virtual ~Observer() = default;
  // Called once before the first step, with the sample of the start state.
  virtual void on_start(const Simulation& sim, const Sample& first) { on_sample(sim, first); }
  // Called instead of on_start when the simulation was resumed from a checkpoint, with the
  // sample of the resumed state. Not a sample of the series: the run that saved the checkpoint
  // already gave the observers every sample up to its step, and the next on_sample is at the
  // next sampling step, as in the uninterrupted run.
  virtual void on_resume(const Simulation&, const Sample&) {}
  // Called just before the run writes a checkpoint at the current step: an observer that
  // buffers makes durable what it holds, so that whatever resumes from the checkpoint finds
  // every sample up to its step (the result writer flushes).
  virtual void on_checkpoint(const Simulation&) {}
  // Called right after on_checkpoint: an observer with running state (time averages, a
  // steady-state detector) adds it to the checkpoint under names of its own, and on resume
  // reads it back in on_resume from sim.resumed_observer_data(), so that the resumed run's
  // averages are those of the uninterrupted run.
  virtual void save_state(ObserverData&) const {}
  virtual void on_sample(const Simulation& sim, const Sample& sample) = 0;
  // Run control: asked after every sample, once all observers have had on_sample. An outcome
  // ends the run there with it (the first observer that returns one wins), then on_finish.
  virtual std::optional<RunOutcome> requested_end() const { return std::nullopt; }
  // Called once at the end, whatever ended the run; the state is the last one computed.
  virtual void on_finish(const Simulation&, const RunOutcome&) {}
};

}  // namespace dem
