// The contact law: linear visco-elastic normal force, tangential spring-dashpot with history
// (or viscous) capped by Coulomb friction. Pure functions over the pair coefficients; the same
// law serves grain/grain and grain/wall contacts with their own coefficients.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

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

// Contact kinematics, in components: the pair and wall loops call these inside loops
// vectorised over contacts (GCC 12 does not vectorise them when the three components travel
// as one struct or Eigen vector).

// Relative velocity of the contact points of spheres i and j, n pointing from j to i:
// v_i - v_j - (R_i w_i + R_j w_j) x n (contact arms -R_i n and +R_j n). Takes v = v_i - v_j
// (the centres' relative velocity) and subtracts s x n, s = R_i w_i + R_j w_j. Against a wall
// at rest: v = v_i, s = R_i w_i.
inline void to_contact_points(double& vx, double& vy, double& vz, double sx, double sy, double sz,
                              double nx, double ny, double nz) {
  vx -= sy * nz - sz * ny;
  vy -= sz * nx - sx * nz;
  vz -= sx * ny - sy * nx;
}

// Torque on a sphere of radius R from a tangential force F_t applied at its contact point
// -R n: (-R n) x F_t. Both grains of a pair receive -R_k n x F_t (j gets -F_t at +R_j n).
inline void contact_torque(double radius, double nx, double ny, double nz, double fx, double fy,
                           double fz, double& tx, double& ty, double& tz) {
  tx = -radius * (ny * fz - nz * fy);
  ty = -radius * (nz * fx - nx * fz);
  tz = -radius * (nx * fy - ny * fx);
}

// A batch of contacts in structure-of-arrays form: the pair and wall loops gather up to
// kCapacity contacts, evaluate the law over all of them in one loop the compiler vectorises
// (evaluate_contacts), then add the results to the grains. Arrays are indexed by contact.
template <std::size_t kCapacity>
struct ContactBatch {
  static constexpr std::size_t capacity = kCapacity;
  // Each array a line longer than the batch: eight lanes of room past a full batch (the pair
  // loop's contact test stores whole vectors into nx, ny, nz and overlap), and arrays of 256
  // doubles 2 KB apart put one contact's values in the same few sets of a 48 KB, 12-way L1
  // cache (1.014-1.018 on scene a with the next arrays a line over, docs/performance.md).
  static constexpr std::size_t kLength = kCapacity + 8;
  // In: unit normal n from j (or the wall) to i; overlap delta > 0, D; relative velocity of
  // the contact points (velocity-Verlet half-step velocity), sqrt(gD).
  alignas(64) double nx[kLength], ny[kLength], nz[kLength], overlap[kLength];
  alignas(64) double vx[kLength], vy[kLength], vz[kLength];
  // In/out: the tangential spring xi of the history law, D (untouched by the viscous law).
  alignas(64) double sx[kLength], sy[kLength], sz[kLength];
  // In, only for per-contact coefficients (grains of different masses): see evaluate_contacts.
  alignas(64) double k_n[kLength], gamma_n[kLength], k_t[kLength], gamma_t[kLength];
  // Out: signed normal force (> 0 repulsive) and its non-conservative part (the normal force
  // minus k_n delta: damping or clip), mg; the tangential force on i, mg.
  alignas(64) double normal[kLength], normal_dissipative[kLength];
  alignas(64) double tx[kLength], ty[kLength], tz[kLength];
  // Out: (1/2) k_n delta^2 + (1/2) k_t |xi|^2 after the step and its tangential part, mgD;
  // estimates of what the contact dissipated in the step (ContactDissipation), mgD.
  alignas(64) double elastic[kLength], spring_energy[kLength];
  alignas(64) double normal_damping[kLength], tangential_damping[kLength], sliding[kLength];
  // Between the history law's two loops (evaluate_contacts): the tangential relative velocity
  // of the contact points, sqrt(gD), and the Coulomb cap mu |F_n|, mg.
  alignas(64) double vtx[kLength], vty[kLength], vtz[kLength], cap[kLength];
};

// The law over contacts [0, count) of a batch. kFriction false: no tangential force, and the
// history law's spring is zeroed (a frictionless contact's force is always capped at zero, and
// its spring would only hold the reset's meaningless -gamma_t v_t / k_t). kPerContact: k_n,
// gamma_n, k_t, gamma_t come from the batch's arrays (mu from c), else all from c.
// Branch-free: whether a contact slides is not predictable, and both outcomes are computed and
// one selected, which also lets the loop run in vector lanes. What the batch receives beyond
// the forces, the springs and the elastic energy: kAuditTerms, normal_dissipative,
// spring_energy and tangential_damping (what the energy audit reads); kOtherEstimates,
// normal_damping and sliding (what only evaluate_contact returns). A loop that reads one
// does not pay for the stores of the others. Always inlined into the pair and wall loops
// (GCC 12's heuristics left it out of line after an unrelated change to the pair loop; 1.006
// inlined, and bench/check_vector_code.py counts its lanes in the pair loop).
template <TangentialLaw Law, bool kFriction, bool kPerContact = false, bool kAuditTerms = true,
          bool kOtherEstimates = true, std::size_t N>
[[gnu::always_inline]] inline void evaluate_contacts(const PairCoefficients& c, bool clip_attractive,
                                                     double dt, std::size_t count, ContactBatch<N>& b) {
  // The history law with friction runs in two loops, the spring's rotation in the first and
  // the Coulomb cap in the second: each lane's chain of a division and a square root after
  // another division and square root is long, and two shorter loops keep more contacts in
  // flight. The same operations in the same order (no contraction into fused multiply-adds in
  // the engine's build): the same bits as one loop.
  constexpr bool kTwoLoops = kFriction && Law == TangentialLaw::kHistory;
#pragma omp simd
  for (std::size_t q = 0; q < count; ++q) {
    const double k_n = kPerContact ? b.k_n[q] : c.k_n;
    const double gamma_n = kPerContact ? b.gamma_n[q] : c.gamma_n;
    const double nx = b.nx[q], ny = b.ny[q], nz = b.nz[q], overlap = b.overlap[q];
    const double vx = b.vx[q], vy = b.vy[q], vz = b.vz[q];
    const double v_n = vx * nx + vy * ny + vz * nz;
    double f_n = k_n * overlap - gamma_n * v_n;
    f_n = clip_attractive && f_n < 0 ? 0.0 : f_n;
    const double dissipative = f_n - k_n * overlap;
    b.normal[q] = f_n;
    if constexpr (kAuditTerms) b.normal_dissipative[q] = dissipative;
    // Power of the non-elastic part of the normal force: gamma_n v_n^2, or k_n delta v_n once clipped.
    if constexpr (kOtherEstimates) b.normal_damping[q] = -dissipative * v_n * dt;
    double elastic = 0.5 * k_n * overlap * overlap;
    double tx = 0, ty = 0, tz = 0, spring_energy = 0, damping = 0, sliding_loss = 0;
    if constexpr (kFriction) {
      const double gamma_t = kPerContact ? b.gamma_t[q] : c.gamma_t;
      const double vtx = vx - v_n * nx, vty = vy - v_n * ny, vtz = vz - v_n * nz;
      const double vt2 = vtx * vtx + vty * vty + vtz * vtz;
      const double f_max = c.mu * std::abs(f_n);
      if constexpr (Law == TangentialLaw::kHistory) {
        // Keep the spring in the current tangent plane, preserving its length (the contact
        // frame rotates), then add this step's tangential displacement of the contact points.
        // A new contact's zero spring stays zero.
        double sx = b.sx[q], sy = b.sy[q], sz = b.sz[q];
        const double old2 = sx * sx + sy * sy + sz * sz;
        const double s_n = sx * nx + sy * ny + sz * nz;
        sx -= s_n * nx, sy -= s_n * ny, sz -= s_n * nz;
        const double projected2 = sx * sx + sy * sy + sz * sz;
        const double rotate = projected2 > 0 ? std::sqrt(old2 / (projected2 > 0 ? projected2 : 1.0)) : 1.0;
        sx = sx * rotate + vtx * dt, sy = sy * rotate + vty * dt, sz = sz * rotate + vtz * dt;
        // The cap is the second loop's.
        b.sx[q] = sx, b.sy[q] = sy, b.sz[q] = sz;
        b.vtx[q] = vtx, b.vty[q] = vty, b.vtz[q] = vtz, b.cap[q] = f_max;
      } else {
        // Viscous: F_t = -min(gamma_t |v_t|, mu |F_n|) v_t / |v_t|.
        const double vt = std::sqrt(vt2);
        const double viscous = gamma_t * vt;
        const bool sliding = viscous > f_max;
        const double magnitude = sliding ? f_max : viscous;
        const double factor = vt > 0 ? -magnitude / (vt > 0 ? vt : 1.0) : 0.0;
        tx = factor * vtx, ty = factor * vty, tz = factor * vtz;
        const double power = magnitude * vt * dt;
        damping = sliding ? 0.0 : power;
        sliding_loss = sliding ? power : 0.0;
      }
    } else if constexpr (Law == TangentialLaw::kHistory) {
      b.sx[q] = 0, b.sy[q] = 0, b.sz[q] = 0;
    }
    b.elastic[q] = elastic;
    if constexpr (!kTwoLoops) {
      b.tx[q] = tx, b.ty[q] = ty, b.tz[q] = tz;
      if constexpr (kAuditTerms) b.spring_energy[q] = spring_energy, b.tangential_damping[q] = damping;
      if constexpr (kOtherEstimates) b.sliding[q] = sliding_loss;
    }
  }
  if constexpr (kTwoLoops) {
#pragma omp simd
    for (std::size_t q = 0; q < count; ++q) {
      const double k_t = kPerContact ? b.k_t[q] : c.k_t;
      const double gamma_t = kPerContact ? b.gamma_t[q] : c.gamma_t;
      const double vtx = b.vtx[q], vty = b.vty[q], vtz = b.vtz[q], f_max = b.cap[q];
      const double vt2 = vtx * vtx + vty * vty + vtz * vtz;
      double sx = b.sx[q], sy = b.sy[q], sz = b.sz[q];
      double tx = -k_t * sx - gamma_t * vtx;
      double ty = -k_t * sy - gamma_t * vty;
      double tz = -k_t * sz - gamma_t * vtz;
      // Sliding: cap at Coulomb and reset the spring to be consistent with the capped force,
      // -k_t xi - gamma_t v_t = F_t (as LAMMPS' gran/hooke/history does); no spring to keep
      // when k_t = 0 (an explicit-form choice). Squares compared: no sqrt for a sticking one.
      const double ft2 = tx * tx + ty * ty + tz * tz;
      const bool sliding = ft2 > f_max * f_max;
      const double scale = sliding ? f_max / std::sqrt(ft2 > 0 ? ft2 : 1.0) : 1.0;
      tx *= scale, ty *= scale, tz *= scale;
      const double reset = k_t > 0 ? -1.0 / (k_t > 0 ? k_t : 1.0) : 0.0;
      sx = sliding ? (tx + gamma_t * vtx) * reset : sx;
      sy = sliding ? (ty + gamma_t * vty) * reset : sy;
      sz = sliding ? (tz + gamma_t * vtz) * reset : sz;
      b.sx[q] = sx, b.sy[q] = sy, b.sz[q] = sz;
      const double spring_energy = 0.5 * k_t * (sx * sx + sy * sy + sz * sz);
      b.tx[q] = tx, b.ty[q] = ty, b.tz[q] = tz;
      b.elastic[q] += spring_energy;
      if constexpr (kAuditTerms) {
        b.spring_energy[q] = spring_energy;
        b.tangential_damping[q] = sliding ? 0.0 : gamma_t * vt2 * dt;
      }
      if constexpr (kOtherEstimates) b.sliding[q] = sliding ? -(tx * vtx + ty * vty + tz * vtz) * dt : 0.0;
    }
  }
}

// One contact, with Vec3s: for tests and for callers outside the pair loop. The same law as
// evaluate_contacts (it is a batch of one).
template <TangentialLaw Law>
inline ContactForce evaluate_contact(const PairCoefficients& c, bool clip_attractive,
                                     const Vec3& n, double overlap, const Vec3& v_rel,
                                     Vec3& spring, double dt) {
  ContactBatch<1> b;
  b.nx[0] = n.x(), b.ny[0] = n.y(), b.nz[0] = n.z(), b.overlap[0] = overlap;
  b.vx[0] = v_rel.x(), b.vy[0] = v_rel.y(), b.vz[0] = v_rel.z();
  b.sx[0] = spring.x(), b.sy[0] = spring.y(), b.sz[0] = spring.z();
  if (c.mu > 0)
    evaluate_contacts<Law, true>(c, clip_attractive, dt, 1, b);
  else
    evaluate_contacts<Law, false>(c, clip_attractive, dt, 1, b);
  if constexpr (Law == TangentialLaw::kHistory) spring = Vec3(b.sx[0], b.sy[0], b.sz[0]);
  ContactForce out;
  out.normal = b.normal[0];
  out.normal_dissipative = b.normal_dissipative[0];
  out.tangential = Vec3(b.tx[0], b.ty[0], b.tz[0]);
  out.force = out.normal * n + out.tangential;
  out.elastic_energy = b.elastic[0];
  out.spring_energy = b.spring_energy[0];
  out.dissipated.normal_damping = b.normal_damping[0];
  out.dissipated.tangential_damping = b.tangential_damping[0];
  out.dissipated.sliding = b.sliding[0];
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
