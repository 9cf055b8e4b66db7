// The full state of a running simulation, enough to continue it bit for bit: a resumed run
// (Simulation(scene, state)) with the same thread count computes exactly the doubles the
// uninterrupted run computes. Plain data: the engine knows no files; engine/io writes it to
// HDF5 (dem/io/checkpoint_file.hpp).
//
// Why each part is here (velocity-Verlet: half kick, drift, rebuild?, forces, half kick):
// - positions, velocities, spins, diameters: the state proper;
// - forces and torques: the first half kick of the next step uses the forces of the last one,
//   computed with half-step velocities, so they cannot be recomputed from the saved state;
// - the per-grain dissipative normal forces and tangential forces: the energy audit measures
//   the work they do in that same half kick;
// - the energy-audit accumulators (gravity work, losses, the springs' energy, the start
//   state's mechanical energy): they are sums over the whole run;
// - the neighbour list's reference positions and build count: whether a step rebuilds the
//   list depends on the displacements since the last build. The list itself is rebuilt from
//   those reference positions on resume, which gives the same pairs in the same order (the
//   list is a function of the positions it was built from), hence the same force summation
//   order. The pair count is saved to check that;
// - the tangential springs: grain/grain for the listed pairs whose spring is not +0 (every
//   other pair's is +0, which the resumed list starts with), grain/wall for every grain.
// There is no random state to save: the engine draws random numbers only to place the grains
// of a start state (initial_packing.cpp), never while stepping.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "dem/scene.hpp"

namespace dem {

// What observers keep across a checkpoint (their running averages: time-averaged profiles,
// steady-state windows...), as named arrays of numbers; names are the observers' to choose
// (no '/', unique across the observers of a run). See Observer::save_state.
using ObserverData = std::map<std::string, std::vector<double>>;

// What identifies the case a checkpoint belongs to. `hash` covers everything that changes the
// trajectory (geometry, gravity, walls, grains and start state, materials, dt, seed, skin, the
// overlap limit, the sort interval); duration, sample_interval and threads are left out, so that a run can be
// resumed to go further. The other fields are there for readable refusals.
struct SceneFingerprint {
  std::uint64_t hash = 0;
  std::uint64_t grain_count = 0;
  double dt = 0;           // sqrt(D/g)
  double length = 0;       // D
  double width = 0;        // D
  double inclination = 0;  // radians
};

SceneFingerprint scene_fingerprint(const Scene& scene);

// Empty if `saved` is the fingerprint of `scene`, else what differs, in words.
std::string fingerprint_mismatch(const SceneFingerprint& saved, const Scene& scene);

struct SimulationState {
  // Version of this layout; a file of another version is refused (io/checkpoint_file.cpp).
  static constexpr std::uint32_t kFormatVersion = 1;
  std::uint32_t format_version = kFormatVersion;
  SceneFingerprint scene;
  std::uint64_t step = 0;
  // Threads of the run that saved it. Not checked on resume, but a resumed run is bitwise
  // identical to the uninterrupted one only with the same count (the summation order of a
  // parallel force loop may depend on it).
  std::uint32_t threads = 1;

  // Per grain (N each), in the engine's grain order. Positions are wrapped into [0, L) in x.
  std::vector<double> x, y, z;     // D
  std::vector<double> vx, vy, vz;  // sqrt(gD)
  std::vector<double> wx, wy, wz;  // sqrt(g/D)
  std::vector<double> diameter;    // D
  std::vector<double> fx, fy, fz;  // force of the last evaluation, mg
  std::vector<double> tx, ty, tz;  // torque of the last evaluation, mgD
  // Dissipative part of the normal contact forces, and tangential contact forces, of the last
  // evaluation (mg), whose work in the kicks the energy audit measures.
  std::vector<double> dissipative_normal_x, dissipative_normal_y, dissipative_normal_z;
  std::vector<double> tangential_x, tangential_y, tangential_z;

  // Neighbour list: positions at its last build (D), number of builds so far, listed pairs.
  std::vector<double> x_at_build, y_at_build, z_at_build;
  std::uint64_t neighbor_builds = 0;
  std::uint64_t neighbor_pairs = 0;
  // The list's skin (D; 0: the scene's neighbor_skin, as files from before the skin adapted
  // hold) and the step it was built at (Scene::neighbor_skin_min).
  double neighbor_skin = 0;
  std::uint64_t neighbor_built_at = 0;

  // The start state's index of the grain at each place (Scene::sort_interval); empty means
  // the identity (files of engines that never reordered).
  std::vector<std::uint32_t> grain_id;

  // Grain/grain tangential springs (D) of the listed pairs i < j whose spring is not +0.
  std::vector<std::uint32_t> spring_i, spring_j;
  std::vector<double> spring_x, spring_y, spring_z;
  // Grain/wall tangential springs (D), 3 per grain: base, wall y = 0, wall y = W.
  std::vector<double> wall_spring_x, wall_spring_y, wall_spring_z;

  // Energy audit accumulators and the last evaluation's sums (mgD), contacts then open.
  double gravity_work = 0;
  double elastic = 0;
  double spring_energy = 0;
  double tangential_losses = 0;
  double dissipated_normal_damping = 0;
  double dissipated_tangential_damping = 0;
  double dissipated_sliding = 0;
  double initial_mechanical = 0;
  std::uint64_t contacts = 0;

  // The observers' running state at the checkpoint (Observer::save_state); given back to the
  // observers of the resumed run by Simulation::resumed_observer_data().
  ObserverData observers;

  std::size_t grain_count() const { return x.size(); }
};

// A checksum of every number of the state (FNV-1a over their bytes), stored with a checkpoint
// file to detect corruption that HDF5 itself would not (HDF5 does not checksum raw data).
std::uint64_t state_checksum(const SimulationState& state);

// Where Simulation::run() sends checkpoints. write() must not throw: a sink keeps its own
// errors (the engine ignores any that escape, so that a full disk does not end a run).
class CheckpointSink {
 public:
  virtual ~CheckpointSink() = default;
  virtual void write(const SimulationState& state) = 0;
};

}  // namespace dem
