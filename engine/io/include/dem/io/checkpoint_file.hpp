// Checkpoint files: a SimulationState (dem/checkpoint.hpp) in HDF5, replaced atomically so that
// a crash at any moment leaves either the previous checkpoint or the new one, never a torn one.
// Layout (every number at full precision, reduced units as in the result file):
//   /            attributes: format = "dem checkpoint", format_version, checksum, step, threads,
//                scene_hash, grain_count, dt, length, width, inclination (rad), neighbor_builds,
//                neighbor_pairs, contacts, the energy-audit accumulators (mgD), units
//   /grains      x y z vx vy vz wx wy wz diameter fx fy fz tx ty tz dissipative_normal_{x,y,z}
//                tangential_{x,y,z}: N doubles each
//   /neighbors   x_at_build y_at_build z_at_build: N doubles each
//   /springs     pair_i pair_j (uint32), pair_x pair_y pair_z: one per saved grain/grain spring;
//                wall_x wall_y wall_z: 3 N doubles (base, wall y = 0, wall y = W per grain)
//   /observers   one 1-D array of doubles per entry of SimulationState::observers
#pragma once

#include <cstdint>
#include <filesystem>
#include <mutex>
#include <stdexcept>
#include <string>

#include "dem/checkpoint.hpp"

namespace dem::io {

class CheckpointFileError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Writes `path` + ".tmp", closes it, fsyncs it, renames it over `path` and fsyncs the folder.
// A leftover ".tmp" of a crashed write is overwritten. Throws CheckpointFileError (the old
// checkpoint, if any, is then untouched).
void write_checkpoint_file(const std::filesystem::path& path, const SimulationState& state);

// Reads a checkpoint file; throws CheckpointFileError naming the file and what is wrong (not
// HDF5, truncated, not a checkpoint, another format version, a missing or mis-sized dataset,
// a checksum that does not match). Whether it fits a scene is checked by the Simulation
// constructor that resumes from it.
SimulationState read_checkpoint_file(const std::filesystem::path& path);

// Writes every checkpoint it is given to one path (the latest replaces the previous one).
// write() never throws: a failure is kept in error() (cleared by the next success), so that a
// full disk does not end a run. The accessors may be called from any thread.
class CheckpointFileSink final : public CheckpointSink {
 public:
  explicit CheckpointFileSink(std::filesystem::path path) : path_(std::move(path)) {}
  void write(const SimulationState& state) override;

  const std::filesystem::path& path() const { return path_; }
  std::uint64_t written() const;    // checkpoints written so far
  std::uint64_t last_step() const;  // step of the last one written (0 if none)
  std::string error() const;        // empty unless the last write failed

 private:
  std::filesystem::path path_;
  mutable std::mutex mutex_;
  std::uint64_t written_ = 0;
  std::uint64_t last_step_ = 0;
  std::string error_;
};

}  // namespace dem::io
