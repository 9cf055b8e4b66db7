// The simulation: owns the state of the grains, steps it with velocity-Verlet, and calls the
// observers at sampling times. Knows nothing of the service, the network or result files.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <stdexcept>
#include <stop_token>
#include <string>
#include <vector>

#include "dem/checkpoint.hpp"
#include "dem/observer.hpp"
#include "dem/page_isolated.hpp"
#include "dem/scene.hpp"

namespace dem {

// A run that cannot go on: a non-finite value, an overlap too deep, a grain through a wall.
class SimulationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Structure-of-arrays state of the grains. Positions are wrapped into [0, L) in x.
struct GrainArrays {
  PageIsolatedVector<double> x, y, z;
  PageIsolatedVector<double> vx, vy, vz;
  PageIsolatedVector<double> wx, wy, wz;  // spin, sqrt(g/D)
  PageIsolatedVector<double> radius, mass, inv_mass, inv_inertia;
  std::size_t size() const { return x.size(); }
};

// What a neighbour-list build visited: a count of its work that, unlike a clock, is the same on
// a busy machine as on an idle one. Layers: the z layers of cells it stepped through; cells: the
// slots of its per-layer grids of cells it wrote or read (set up, filled, looked up, cleared).
// Both follow the occupied cells, not the height they span.
struct NeighborBuildWork {
  std::uint64_t layers = 0;
  std::uint64_t cells = 0;
  bool operator==(const NeighborBuildWork&) const = default;
};

class Simulation {
 public:
  explicit Simulation(Scene scene);
  // Resumes a run from a checkpoint of it (checkpoint()): the state is the saved one, and
  // run() continues from state.step. Throws SimulationError if the state is not of this scene
  // (fingerprint) or is inconsistent (array sizes, a spring of a pair not in the list).
  Simulation(Scene scene, const SimulationState& resume_from);
  ~Simulation();
  Simulation(const Simulation&) = delete;
  Simulation& operator=(const Simulation&) = delete;

  // Advances n steps. Throws SimulationError on blow-up; the state is then the one in which
  // the fault was detected, for diagnosis.
  void step(std::uint64_t n = 1);

  // Runs until scene.duration (or until stopped), calling observers at t = 0 and every
  // sample_interval. Never throws SimulationError: a blow-up ends the run as kFailed, after the
  // observers have seen the samples computed so far.
  // A resumed simulation calls Observer::on_resume instead of on_start (the sample of the
  // checkpoint's step, if it is a sampling step, was already given to the observers of the
  // run that saved it), then samples at the same steps as the uninterrupted run.
  // With a sink, a checkpoint is written every checkpoint_every_steps rounded up to a multiple
  // of steps_per_sample (right after that step's sample; 0: never), and once more when the run
  // stops on a stop request; never after a failure nor at the end of the duration. Observers
  // see on_checkpoint just before each. Checkpoints do not change the trajectory.
  RunOutcome run(std::span<Observer* const> observers, std::stop_token stop = {},
                 CheckpointSink* sink = nullptr, std::uint64_t checkpoint_every_steps = 0);

  // The full state, to resume from (dem/checkpoint.hpp). O(N + pairs); changes nothing.
  SimulationState checkpoint() const;
  // True if constructed from a checkpoint.
  bool resumed() const { return resumed_; }
  // The observers' state of the checkpoint resumed from (empty if not resumed), for their
  // on_resume (Observer::save_state).
  const ObserverData& resumed_observer_data() const { return resumed_observer_data_; }

  const Scene& scene() const { return scene_; }
  // The grains in the engine's memory order, which reordering (Scene::sort_interval) changes;
  // grain_ids()[k] is the start state's index of the grain at place k. Sums over grains need
  // neither; anything that follows one grain does (grain_states() is in start order).
  const GrainArrays& grains() const { return grains_; }
  std::span<const std::uint32_t> grain_ids() const;
  // The place in grains() of the grain of start-state index `id`.
  std::size_t place_of(std::uint32_t id) const;
  std::size_t grain_count() const { return grains_.size(); }
  std::uint64_t step_count() const { return step_; }
  double time() const { return static_cast<double>(step_) * scene_.dt; }
  std::uint64_t steps_per_sample() const;
  std::uint64_t total_steps() const;

  // Observables of the current state (O(N)).
  Sample sample() const;
  EnergyAudit energy() const;
  // Number of neighbour-list rebuilds so far, and current contacts (pairs in contact).
  std::uint64_t neighbor_rebuilds() const;
  // The skin of the current neighbour list, D (Scene::neighbor_skin_min: it may adapt).
  double neighbor_skin() const;
  std::size_t contact_count() const;
  // The deepest overlap of the last force evaluation, as a fraction of the pair's reach (the
  // sum of the radii; a wall contact's: the grain's diameter): what Scene::max_overlap_fraction
  // bounds.
  double deepest_overlap() const;
  // The work of the last neighbour-list build (for a given thread count, a function of the
  // positions it was built from).
  NeighborBuildWork neighbor_build_work() const;
  // Bytes held by the state of the grains, the neighbour list and the contact history
  // (capacities, scratch included): the memory a run needs per grain, whatever grains do.
  std::size_t state_bytes() const;
  // Seconds each thread of the force evaluations has spent in each phase since construction
  // (steady clock), for benchmarks (bench/dem-bench): where several threads wait on each other.
  // Not part of the results. One thread: zeros (not timed; it never waits).
  struct ThreadPhaseTimes {
    double rows = 0;        // its force rows (contact test, law, sums into the grains)
    double wait_rows = 0;   // waiting for every thread's rows (their spills)
    double walls = 0;       // the spills onto its grains, then its grains' wall contacts
    double wait_walls = 0;  // waiting for every thread's walls (the forces final)
    double kicks = 0;       // the kicks and drift of its grains
    double wait_end = 0;    // waiting for the sums the thread before carries, then for the last kicks
  };
  std::vector<ThreadPhaseTimes> thread_phase_times() const;
  // The fraction of the neighbour list's pairs each thread's force rows hold now (Scene::
  // thread_shares: the split follows the threads' measured speeds unless fixed there), for
  // benchmarks; the results do not depend on it. One thread: {1}.
  std::vector<double> thread_pair_shares() const;

  // The current state as a start state (positions, velocities, spins, diameters), in the
  // start state's order.
  std::vector<GrainInit> grain_states() const;

 private:
  struct Impl;
  void compute_forces(bool advance);
  template <typename AfterForces, typename Next>
  void compute_forces(bool advance, AfterForces&& after_forces, bool after_every_thread, Next&& next);
  // after_forces(t) runs on each thread t inside the same parallel region (step() kicks there):
  // once every force of the evaluation is final (all threads' rows, spills and walls), or, if
  // not after_every_thread, as soon as thread t's own grains' forces are (its rows and walls,
  // and the spills of the threads whose rows reach its grains): then after_forces(t) must read
  // nothing of the evaluation but thread t's grains.
  // Not after_every_thread and on several threads, next() runs on thread 0 in the region once
  // every thread's after_forces is done and the evaluation's totals are (contacts, deepest
  // overlap, energies): true runs another evaluation (with after_forces) in the same region,
  // with what next() changed, so next() must leave the list and the grains' order as they are.
  // What it throws is thrown once the region is over. Otherwise it is not called.
  template <TangentialLaw GrainLaw, bool kGrainFriction, TangentialLaw WallLaw, bool kWallFriction,
            bool kAudit, typename AfterForces, typename Next>
  void compute_forces_impl(bool advance, AfterForces&& after_forces, bool after_every_thread, Next&& next);
  void carry_contact_history();
  void carry_springs(std::span<const std::uint32_t> old_offsets,
                     std::span<const std::uint32_t> old_partners, std::span<const double> old_x,
                     std::span<const double> old_y, std::span<const double> old_z);
  struct PairSprings {  // the non-zero springs of listed pairs, rows i < j
    std::vector<std::uint32_t> offsets, partners;
    std::vector<double> x, y, z;
  };
  PairSprings reorder_grains();
  [[noreturn]] void report_deep_overlap() const;
  std::string energy_balance_fault(const Sample& s) const;
  [[noreturn]] void report_escape() const;  // throws SimulationError naming the grain and the cause
  void restore(const SimulationState& state);  // checkpoint.cpp's inverse, for the constructor

  Scene scene_;
  GrainArrays grains_;
  std::uint64_t step_ = 0;
  bool resumed_ = false;
  ObserverData resumed_observer_data_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dem
