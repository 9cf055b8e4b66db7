// The engine-side description of a run: plain structs, produced by validation at the edge
// (server/case) and assumed valid here. Reduced units: D = 1, m = 1, g = 1.
#pragma once

#include <cstdint>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "dem/materials.hpp"
#include "dem/observables/config.hpp"
#include "dem/vec.hpp"

namespace dem {

// Density of the grain material: m / (pi D^3 / 6) with D = m = 1.
inline constexpr double kGrainDensity = 6.0 / std::numbers::pi;

// One grain of a given start state.
struct GrainInit {
  Vec3 position = Vec3::Zero();
  Vec3 velocity = Vec3::Zero();
  Vec3 spin = Vec3::Zero();  // angular velocity, sqrt(g/D)
  double diameter = 1.0;     // D
};

struct Scene {
  // Geometry, in the frame of the channel (x flow, y across, z normal to the base).
  double length = 20;                   // L, periodic period in x, D
  double width = 34;                    // W, side walls at y = 0 and y = W, D
  double inclination = 30 * std::numbers::pi / 180;  // theta, radians
  double gravity = 1;                   // |g|, g
  bool base = true;                     // flat base at z = 0
  bool side_walls = true;               // walls at y = 0 and y = W

  // Grains. With initial_grains empty, grain_count grains are placed at random, non-overlapping
  // positions in a loose layer of solid fraction initial_packing_fraction above the base.
  std::size_t grain_count = 0;
  double polydispersity = 0;  // diameters uniform in [1 - p, 1 + p] D (choice: default 0)
  double initial_packing_fraction = 0.3;  // choice
  std::vector<GrainInit> initial_grains;

  MaterialPair grain_grain = study_grain_grain();
  MaterialPair grain_wall = study_grain_wall();

  // Time stepping.
  double dt = 1e-4;               // sqrt(D/g)
  double duration = 1;            // sqrt(D/g)
  double sample_interval = 0.1;   // sqrt(D/g)
  std::uint64_t seed = 1;
  double neighbor_skin = 0.2;     // Verlet skin, D (the largest, when it adapts)
  // The skin adapts between this and neighbor_skin (D) when it is smaller (0, or at least
  // neighbor_skin: fixed). At each rebuild the next list gets the skin that its grains, moving
  // as fast as they did over the last list's life, would use up in half the steps to the next
  // reordering (sort_interval; 1000 steps without one): a bed that barely moves lists fewer
  // pairs, a fast flow keeps neighbor_skin. The list holds every pair in contact whatever its
  // skin, in the same order, so with one thread the trajectory is the same bit for bit; with
  // several the force rows' split between threads follows the list's pairs, and sums change at
  // rounding level (reproducible for a given thread count and skins). On by default: a dense
  // bed runs 1.05x faster, a fast flow the same (docs/performance.md, twentieth session).
  double neighbor_skin_min = 0.05;
  bool skin_adapts() const { return neighbor_skin_min > 0 && neighbor_skin_min < neighbor_skin; }
  // Steps between reorderings of the grains in memory by cell (0: never; then the start
  // state's order is kept). Grains mix as they flow, and in no spatial order the force loop
  // reads its partners from all over memory and the threads' grain ranges overlap everywhere:
  // a fixed cadence keeps them local. Reordering changes the order of the force sums (the
  // trajectory at rounding level), so results are bitwise reproducible for a given interval
  // and thread count, not across intervals; it never depends on when the list is rebuilt.
  // Outputs (grain_states) keep the start state's order.
  std::uint64_t sort_interval = 1000;
  unsigned threads = 1;
  // Several threads: how the force rows are shared between them. Empty (the default): in
  // proportion to each thread's measured speed (the host may run one CPU slower than the
  // other for minutes), re-measured every 100 steps; else each thread's relative speed, fixed
  // (one value per thread, > 0). The rows are cut into parts whose sums are made alike
  // whichever thread does them, so the results do not depend on the split: the same bits for
  // a given thread count, whatever these are.
  std::vector<double> thread_shares;

  // What a run measures beyond the samples, and how it ends (stop = duration or until_steady):
  // observables::FlowObserver reads it.
  observables::ObservablesConfig observables;

  // The energy audit (EnergyAudit): the losses measured every step as the works of the
  // dissipative normal and the tangential forces in the kicks, which costs the force loop and
  // the kicks six more sums per grain (scene a of docs/performance.md: about 0.85 of the
  // throughput without, eleventh session). Off, the trajectory is the same bit for bit; the
  // samples' kinetic and elastic energies and gravity work are still measured, the losses and
  // the residual are NaN, and the energy-balance check below is off.
  bool energy_audit = true;

  // Blow-up detection: an overlap deeper than this fraction of the pair's mean diameter stops
  // the run (the linear law means nothing there, and centres can pass through each other).
  double max_overlap_fraction = 0.3;
  // An energy balance whose residual exceeds this fraction of the energy that moved (gravity
  // work, dissipation, kinetic and elastic energy; at least 1e-3 mgD a grain) stops the run at
  // a sample: a time step too large for the packing (a bed is stiffer than a pair) gives
  // finite but wrong results long before anything overflows. A sound run stays near 1e-4;
  // a bed at 0.5 of a pair's stability limit near 0.07. 0 turns the check off (as does
  // energy_audit = false).
  double max_energy_residual_fraction = 0.25;

  // Gravity vector in the channel frame: g (sin theta, 0, -cos theta).
  Vec3 gravity_vector() const;
};

// Number of monodisperse grains for a holdup H~ (physics.md): round(6 H~ L W / (pi D^2)).
std::size_t grains_for_holdup(double holdup, double length, double width);

// Safe fraction of the collision time for dt (physics.md: accuracy degrades long before the
// stability limit 0.64 t_c). Validation refuses dt above it unless asked not to. 0.15: every
// accepted dt then lies where docs/accuracy.md measured every metric within the noise (t_c/7 of
// the normal contact passes, t_c/5 does not: phi_max of a dense flow +0.044), and the grain/wall
// restitution of docs/stability.md lies between its 2 % error at 0.1 t_c and 8 % at 0.2 t_c.
inline constexpr double kMaxDtOverCollisionTime = 0.15;

// The smallest collision time of the scene's material pairs for the smallest grain, sqrt(D/g).
double shortest_collision_time(const Scene& scene);

}  // namespace dem
