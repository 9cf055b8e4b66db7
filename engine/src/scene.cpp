#include "dem/scene.hpp"

#include <algorithm>
#include <cmath>

namespace dem {

Vec3 Scene::gravity_vector() const {
  return gravity * Vec3(std::sin(inclination), 0.0, -std::cos(inclination));
}

std::size_t grains_for_holdup(double holdup, double length, double width) {
  return static_cast<std::size_t>(std::llround(6.0 * holdup * length * width / std::numbers::pi));
}

namespace {
// Half period of the damped normal oscillation, and of the undamped tangential one of a
// sticking contact (tangential effective mass (2/7) m_eff): the shorter bounds the time step.
double contact_time(const MaterialPair& pair, double effective_mass) {
  const PairCoefficients c = pair.resolve(effective_mass);
  const double w0_2 = c.k_n / effective_mass;
  const double damping = c.gamma_n / (2 * effective_mass);
  const double w2 = w0_2 - damping * damping;
  const double t_normal = std::numbers::pi / std::sqrt(w2 > 0 ? w2 : w0_2);
  double t = t_normal;
  if (c.k_t > 0 && c.mu > 0 && pair.tangential == TangentialLaw::kHistory) {
    t = std::min(t, std::numbers::pi / std::sqrt(c.k_t / ((2.0 / 7.0) * effective_mass)));
  }
  return t;
}
}  // namespace

double shortest_collision_time(const Scene& scene) {
  double smallest = 1.0 - scene.polydispersity;
  if (!scene.initial_grains.empty()) {
    smallest = scene.initial_grains.front().diameter;
    for (const GrainInit& g : scene.initial_grains) smallest = std::min(smallest, g.diameter);
  }
  const double mass = smallest * smallest * smallest;  // rho pi d^3 / 6 with rho = 6/pi
  double t = contact_time(scene.grain_grain, mass / 2);
  if (scene.base || scene.side_walls) t = std::min(t, contact_time(scene.grain_wall, mass));
  return t;
}

}  // namespace dem
