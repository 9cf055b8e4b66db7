// Grain state files: one grain a line, "x y z [vx vy vz [wx wy wz]]", whitespace-separated,
// '#' starts a comment. The format a run starts from and the format it writes at its end.
#pragma once

#include <iosfwd>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/scene.hpp"

namespace dem {

class StateFileError : public std::runtime_error {
 public:
  StateFileError(std::size_t line, const std::string& what)
      : std::runtime_error("line " + std::to_string(line) + ": " + what), line_(line) {}
  std::size_t line() const { return line_; }

 private:
  std::size_t line_;
};

// Reads grains; throws StateFileError naming the first bad line.
std::vector<GrainInit> read_grain_states(std::istream& in);
std::vector<GrainInit> read_grain_states_file(const std::string& path);

// Writes positions, velocities and spins (full precision, so a run restarts exactly).
void write_grain_states(std::ostream& out, const std::vector<GrainInit>& grains);

}  // namespace dem
