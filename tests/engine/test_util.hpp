// Helpers shared by the engine tests. Expected values never come from here: they are written
// in each test from the formulas of /work/shared/physics.md or rigid-body impact theory.
#pragma once

#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <cstdint>
#include <iomanip>
#include <iostream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "dem/observer.hpp"
#include "dem/scene.hpp"
#include "dem/simulation.hpp"

namespace dem::test {

inline constexpr double kPi = std::numbers::pi;

// Prints a measured value and records it in the test's XML/JSON report.
inline void report(const std::string& key, double value) {
  std::ostringstream s;
  s << std::setprecision(8) << value;
  ::testing::Test::RecordProperty(key, s.str());
  std::cout << "[ measured ] " << key << " = " << s.str() << std::endl;
}

// Every double of two sets of grain states (positions, velocities, spins) by its bits: == would
// call +0 and -0 equal and NaN unequal to itself.
inline bool bitwise_equal(const std::vector<GrainInit>& a, const std::vector<GrainInit>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    for (int k = 0; k < 3; ++k)
      if (std::bit_cast<std::uint64_t>(a[i].position[k]) != std::bit_cast<std::uint64_t>(b[i].position[k]) ||
          std::bit_cast<std::uint64_t>(a[i].velocity[k]) != std::bit_cast<std::uint64_t>(b[i].velocity[k]) ||
          std::bit_cast<std::uint64_t>(a[i].spin[k]) != std::bit_cast<std::uint64_t>(b[i].spin[k]))
        return false;
  return true;
}

// A scene with nothing in it: no gravity, no walls, periodic x only.
inline Scene empty_scene(double length = 20, double width = 20) {
  Scene s;
  s.length = length;
  s.width = width;
  s.gravity = 0;
  s.base = false;
  s.side_walls = false;
  s.duration = 1;
  s.sample_interval = 0.1;
  return s;
}

inline GrainInit grain(const Vec3& position, const Vec3& velocity = Vec3::Zero(),
                       const Vec3& spin = Vec3::Zero()) {
  GrainInit g;
  g.position = position;
  g.velocity = velocity;
  g.spin = spin;
  return g;
}

// Theory, written out here rather than taken from materials.hpp (the code under test):
// t_c = sqrt(m_eff (pi^2 + ln^2 e) / k_n).
inline double theory_collision_time(double k_n, double m_eff, double e) {
  return std::sqrt(m_eff * (kPi * kPi + std::log(e) * std::log(e)) / k_n);
}

// Restitution of the linear spring-dashpot when the normal force is clipped at zero. With
// delta(t) = A exp(-beta t) sin(omega t), the force k delta + gamma delta' vanishes first at
// omega t* = pi - 2 phi, phi = atan(beta/omega), where delta'(t*) = -A omega exp(-beta t*); the
// grain then leaves at constant speed. So e_clip = exp(-beta t*) = e exp(2 (beta/omega) phi),
// beta/omega = -ln(e)/pi. (e = 0.8 -> 0.8081, physics.md's "about 0.81".)
inline double theory_clipped_restitution(double e) {
  const double r = -std::log(e) / kPi;
  return e * std::exp(2 * r * std::atan(r));
}

// Records every sample and the outcome.
struct Recorder : Observer {
  std::vector<Sample> samples;
  int starts = 0, finishes = 0;
  RunOutcome outcome;
  void on_start(const Simulation& sim, const Sample& first) override {
    ++starts;
    on_sample(sim, first);
  }
  void on_sample(const Simulation&, const Sample& s) override { samples.push_back(s); }
  void on_finish(const Simulation&, const RunOutcome& o) override {
    ++finishes;
    outcome = o;
  }
};

// A dense bed: grains on a face-centred cubic lattice (nearest neighbours 1.0005 D apart, so
// no overlap at t = 0) filling nx x ny x nz cubic cells above the base, with small random
// velocities so that the bed does not move as a block. Between side walls (W = ny a + 0.6 D)
// and periodic in x with L = nx a (the lattice is periodic across the seam).
struct Bed {
  double length = 0, width = 0;
  std::vector<GrainInit> grains;
};

inline Bed fcc_bed(int nx, int ny, int nz, double agitation, std::uint64_t seed) {
  const double a = std::sqrt(2.0) * 1.0005;
  Bed bed;
  bed.length = nx * a;
  bed.width = ny * a + 0.6;  // top row at ny a + 0.043, plus a radius and a margin
  std::mt19937_64 rng(seed);
  auto u = [&] { return static_cast<double>(rng() >> 11) * 0x1.0p-53 * 2 - 1; };
  const double basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        for (const auto& b : basis) {
          const Vec3 p((i + b[0]) * a + 0.25, (j + b[1]) * a + 0.75, (k + b[2]) * a + 0.5005);
          bed.grains.push_back(grain(p, agitation * Vec3(u(), u(), u())));
        }
  return bed;
}

// The dense flowing case of the integration tests: the bed at theta = 30 degrees, study
// materials, dt = 1e-4.
inline Scene bed_scene(const Bed& bed) {
  Scene s;
  s.length = bed.length;
  s.width = bed.width;
  s.inclination = 30 * kPi / 180;
  s.initial_grains = bed.grains;
  s.dt = 1e-4;
  s.duration = 1;
  s.sample_interval = 0.1;
  return s;
}

}  // namespace dem::test
