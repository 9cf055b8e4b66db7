// Helpers of the io tests.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <numbers>
#include <string>

#include "dem/scene.hpp"

namespace dem::io::test {

// 150 grains dropped in a narrow channel at 30 degrees, study materials: within a time unit
// they land (in about 2 time units) and flow, with contacts, springs and neighbour-list
// rebuilds. 30000 steps.
inline Scene small_flowing_scene() {
  Scene s;
  s.length = 6;
  s.width = 5;
  s.inclination = 30 * std::numbers::pi / 180;
  s.grain_count = 150;
  s.seed = 3;
  s.dt = 1e-4;
  s.duration = 3.0;
  s.sample_interval = 0.1;  // 1000 steps
  return s;
}

// A file in a folder of this test process.
inline std::filesystem::path temp_path(const std::string& name) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("dem_io_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return dir / name;
}

}  // namespace dem::io::test
