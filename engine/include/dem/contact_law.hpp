// The contact law: linear visco-elastic normal force, tangential spring-dashpot with history
// (or viscous) capped by Coulomb friction. Pure functions over the pair coefficients; the same
// law serves grain/grain and grain/wall contacts with their own coefficients.
#pragma once

#include <algorithm>
#include <cmath>

#include "dem/materials.hpp"
#include "dem/vec.hpp"

namespace dem {

// Estimates of what one contact dissipated during one step (power at the half-step velocity
// times dt), in mgD. The simulation measures the dissipation from the work the forces do in the
// velocity-Verlet kicks (see Simulation::step); it uses these estimates only to share the
// tangential part between damping and sliding.
struct ContactDissipation {
  double normal_damping = 0;
  double tangential_damping = 0;
  double sliding = 0;
};

struct ContactForce {
  Vec3 force = Vec3::Zero();  // on grain i; grain j receives the opposite
  Vec3 tangential = Vec3::Zero();  // the tangential part of force, for torques
  double normal = 0;          // signed normal force, > 0 repulsive
  double elastic_energy = 0;  // (1/2) k_n delta^2 + (1/2) k_t |xi|^2 after the step
  double spring_energy = 0;   // its tangential part, (1/2) k_t |xi|^2
  // The non-conservative part of the normal force, for the energy audit: the normal force
  // minus the spring's k_n delta (the damping, or the clip).
  double normal_dissipative = 0;
  ContactDissipation dissipated;
};

// Relative velocity of the contact points of spheres i and j, n pointing from j to i:
// v_i - v_j - (R_i w_i + R_j w_j) x n  (contact arms -R_i n and +R_j n).
inline Vec3 contact_velocity(const Vec3& v_i, const Vec3& w_i, double radius_i, const Vec3& v_j,
                             const Vec3& w_j, double radius_j, const Vec3& n) {
  return v_i - v_j - (radius_i * w_i + radius_j * w_j).cross(n);
}

// Torque on a sphere of radius R from a tangential force F_t applied at its contact point
// -R n: (-R n) x F_t. Both grains of a pair receive -R_k n x F_t (j gets -F_t at +R_j n).
inline Vec3 contact_torque(double radius, const Vec3& n, const Vec3& tangential_force) {
  return -radius * n.cross(tangential_force);
}

// Evaluates one step of a contact with overlap > 0.
//   n        unit normal from j (or the wall) to i
//   overlap  delta, in D
//   v_rel    relative velocity of the contact points (velocity-Verlet half-step velocity)
//   spring   tangential spring xi of the history law (in/out; untouched by the viscous law)
//   dt       time step, used to advance the spring and to integrate the dissipated power
template <TangentialLaw Law>
inline ContactForce evaluate_contact(const PairCoefficients& c, bool clip_attractive,
                                     const Vec3& n, double overlap, const Vec3& v_rel,
                                     Vec3& spring, double dt) {
  ContactForce out;
  const double v_n = v_rel.dot(n);
  const Vec3 v_t = v_rel - v_n * n;

  double f_n = c.k_n * overlap - c.gamma_n * v_n;
  if (clip_attractive && f_n < 0) f_n = 0;
  out.normal = f_n;
  out.normal_dissipative = f_n - c.k_n * overlap;
  // Power of the non-elastic part of the normal force: gamma_n v_n^2, or k_n delta v_n once clipped.
  out.dissipated.normal_damping = -out.normal_dissipative * v_n * dt;
  out.elastic_energy = 0.5 * c.k_n * overlap * overlap;

  const double f_max = c.mu * std::abs(f_n);
  if constexpr (Law == TangentialLaw::kHistory) {
    if (c.mu == 0) {
      // No friction: the force is always capped at zero, and a spring would only store the
      // reset's meaningless -gamma_t v_t / k_t.
      spring.setZero();
      out.force = f_n * n;
      return out;
    }
    // Keep the spring in the current tangent plane, preserving its length (the contact frame
    // rotates), then add this step's tangential displacement of the contact points.
    const double old_length2 = spring.squaredNorm();
    spring -= spring.dot(n) * n;
    const double projected2 = spring.squaredNorm();
    if (projected2 > 0) spring *= std::sqrt(old_length2 / projected2);
    spring += v_t * dt;

    Vec3 f_t = -c.k_t * spring - c.gamma_t * v_t;
    const double f_t_norm = f_t.norm();
    if (f_t_norm > f_max) {
      // Sliding: cap at Coulomb and reset the spring to be consistent with the capped force,
      // -k_t xi - gamma_t v_t = F_t (as LAMMPS' gran/hooke/history does).
      f_t *= f_max / f_t_norm;
      if (c.k_t > 0)
        spring = -(f_t + c.gamma_t * v_t) / c.k_t;
      else
        spring.setZero();  // no spring (k_t = 0, an explicit-form choice): nothing to keep
      out.dissipated.sliding = -f_t.dot(v_t) * dt;
    } else {
      out.dissipated.tangential_damping = c.gamma_t * v_t.squaredNorm() * dt;
    }
    out.spring_energy = 0.5 * c.k_t * spring.squaredNorm();
    out.elastic_energy += out.spring_energy;
    out.tangential = f_t;
  } else {
    const double v_t_norm = v_t.norm();
    Vec3 f_t = Vec3::Zero();
    if (v_t_norm > 0) {
      const double magnitude = std::min(c.gamma_t * v_t_norm, f_max);
      f_t = -(magnitude / v_t_norm) * v_t;
      const double power = magnitude * v_t_norm * dt;
      if (c.gamma_t * v_t_norm <= f_max)
        out.dissipated.tangential_damping = power;
      else
        out.dissipated.sliding = power;
    }
    out.tangential = f_t;
  }
  out.force = f_n * n + out.tangential;
  return out;
}

// Runtime dispatch, for tests and for callers outside the pair loop.
inline ContactForce evaluate_contact(const PairCoefficients& c, TangentialLaw law,
                                     bool clip_attractive, const Vec3& n, double overlap,
                                     const Vec3& v_rel, Vec3& spring, double dt) {
  return law == TangentialLaw::kHistory
             ? evaluate_contact<TangentialLaw::kHistory>(c, clip_attractive, n, overlap, v_rel,
                                                         spring, dt)
             : evaluate_contact<TangentialLaw::kViscous>(c, clip_attractive, n, overlap, v_rel,
                                                         spring, dt);
}

}  // namespace dem
