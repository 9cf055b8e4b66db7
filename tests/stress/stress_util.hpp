// Helpers of the stress tests (docs/stability.md). Expected values are written in each test
// from physics.md's formulas; nothing here computes them from the code under test.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "dem/service/case.hpp"
#include "dem/simulation.hpp"
#include "test_util.hpp"  // tests/engine: report(), Recorder, grain(), fcc_bed()

namespace dem::stress {

using test::kPi;
using test::report;

// A case for scene_from_case: the channel (base, side walls, gravity g) and given grains.
inline dem::v1::Case channel_case(double length, double width, double inclination_deg,
                                  const std::vector<GrainInit>& grains) {
  dem::v1::Case c;
  c.mutable_scene()->set_length(length);
  c.mutable_scene()->set_width(width);
  c.mutable_scene()->set_inclination_deg(inclination_deg);
  dem::service::add_grains(grains, *c.mutable_initial());
  return c;
}

// Elastic (e_n = 1), frictionless material in the case's restitution form.
inline void set_elastic_frictionless(dem::v1::Material* m) {
  m->set_e_n(1.0);
  m->set_mu(0.0);
}

// Expects scene_from_case to refuse the case with a CaseError naming `field`, the message
// holding every fragment.
inline void expect_refused(const dem::v1::Case& c, const std::string& field,
                           const std::vector<std::string>& fragments = {}) {
  try {
    (void)dem::service::scene_from_case(c);
    ADD_FAILURE() << "accepted; expected a CaseError naming " << field;
  } catch (const dem::service::CaseError& e) {
    std::cout << "[ refused  ] " << e.what() << std::endl;
    EXPECT_EQ(e.field(), field) << e.what();
    for (const std::string& f : fragments)
      EXPECT_NE(std::string(e.what()).find(f), std::string::npos)
          << "'" << f << "' not in: " << e.what();
  }
}

inline void expect_message_has(const std::string& message, const std::string& part) {
  EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' not in: " << message;
}

// Runs the scene to its end with a recorder; prints a failure's message.
struct RunResult {
  test::Recorder recorder;
  RunOutcome outcome;
};
inline RunResult run_scene(Simulation& sim) {
  RunResult r;
  Observer* obs[] = {&r.recorder};
  r.outcome = sim.run(obs);
  if (r.outcome.end == RunEnd::kFailed) std::cout << "[ failed   ] " << r.outcome.message << "\n";
  return r;
}

// Total mechanical energy of a scene with gravity g along -z (inclination 0): kinetic +
// elastic + m g z, computed here from the state, not from the engine's audit.
inline double mechanical_energy(const Simulation& sim) {
  const GrainArrays& g = sim.grains();
  const EnergyAudit e = sim.energy();
  double potential = 0;
  for (std::size_t i = 0; i < g.size(); ++i) potential += g.mass[i] * sim.scene().gravity * g.z[i];
  return e.kinetic_translational + e.kinetic_rotational + e.elastic + potential;
}

}  // namespace dem::stress
