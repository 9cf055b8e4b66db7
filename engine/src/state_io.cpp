#include "dem/state_io.hpp"

#include <charconv>
#include <cmath>
#include <fstream>
#include <iomanip>
#include <istream>
#include <ostream>
#include <sstream>

namespace dem {

std::vector<GrainInit> read_grain_states(std::istream& in) {
  std::vector<GrainInit> grains;
  std::string line;
  std::size_t number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::istringstream fields(line);
    std::vector<double> values;
    std::string token;
    while (fields >> token) {
      double v = 0;
      const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), v);
      if (ec != std::errc() || end != token.data() + token.size())
        throw StateFileError(number, "not a number: '" + token + "'");
      if (!std::isfinite(v)) throw StateFileError(number, "not a finite number: '" + token + "'");
      values.push_back(v);
    }
    if (values.empty()) continue;
    if (values.size() != 3 && values.size() != 6 && values.size() != 9 && values.size() != 10)
      throw StateFileError(number, "expected 3 (x y z), 6 (+ vx vy vz), 9 (+ wx wy wz) or 10 "
                                   "(+ diameter) numbers, found " +
                                       std::to_string(values.size()));
    GrainInit g;
    g.position = Vec3(values[0], values[1], values[2]);
    if (values.size() >= 6) g.velocity = Vec3(values[3], values[4], values[5]);
    if (values.size() >= 9) g.spin = Vec3(values[6], values[7], values[8]);
    if (values.size() == 10) {
      if (values[9] <= 0) throw StateFileError(number, "diameter must be > 0");
      g.diameter = values[9];
    }
    grains.push_back(g);
  }
  if (in.bad()) throw StateFileError(number, "read error");
  return grains;
}

std::vector<GrainInit> read_grain_states_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open grain state file '" + path + "'");
  return read_grain_states(in);
}

void write_grain_states(std::ostream& out, const std::vector<GrainInit>& grains) {
  out << "# x y z vx vy vz wx wy wz diameter (reduced units: D, sqrt(gD), sqrt(g/D))\n";
  out << std::setprecision(17);
  for (const GrainInit& g : grains) {
    out << g.position.x() << ' ' << g.position.y() << ' ' << g.position.z() << ' '
        << g.velocity.x() << ' ' << g.velocity.y() << ' ' << g.velocity.z() << ' ' << g.spin.x()
        << ' ' << g.spin.y() << ' ' << g.spin.z() << ' ' << g.diameter << '\n';
  }
}

}  // namespace dem
