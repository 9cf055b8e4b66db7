// Scene fingerprints and state checksums of checkpoints (dem/checkpoint.hpp). Saving and
// restoring the state itself needs the simulation's internals: simulation.cpp.
#include "dem/checkpoint.hpp"

#include <cstring>
#include <numbers>
#include <sstream>
#include <type_traits>

namespace dem {
namespace {

// FNV-1a, 64 bits: simple, stable across platforms and versions (std::hash is neither).
class Fnv1a {
 public:
  void bytes(const void* data, std::size_t size) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (std::size_t i = 0; i < size; ++i) {
      hash_ ^= p[i];
      hash_ *= 0x100000001b3ull;
    }
  }
  // Numbers by their bit patterns: two scenes are the same case only if every double is.
  template <typename T>
  requires std::is_arithmetic_v<T>
  void add(T value) { bytes(&value, sizeof value); }
  template <typename T>
  void add(const std::vector<T>& values) {
    add(static_cast<std::uint64_t>(values.size()));
    if (!values.empty()) bytes(values.data(), values.size() * sizeof(T));
  }
  void add(const Vec3& v) {
    add(v.x());
    add(v.y());
    add(v.z());
  }
  void add(const MaterialPair& m) {
    add(m.k_n);
    add(m.k_t);
    add(m.mu);
    add(m.gamma_n_coefficient);
    add(m.gamma_t_coefficient);
    add(m.damping_mass_exponent);
    add(static_cast<int>(m.tangential));
    add(static_cast<int>(m.clip_attractive_normal));
  }
  std::uint64_t value() const { return hash_; }

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ull;
};

std::uint64_t grain_count_of(const Scene& scene) {
  return scene.initial_grains.empty() ? scene.grain_count : scene.initial_grains.size();
}

// The fingerprint's hash. Engines before run.sort_interval existed (33d8c20) hashed the same
// values without it: with_sort_interval = false gives the hash they wrote for `scene`, which
// fingerprint_mismatch recognises. A value added to the fingerprint later must stay out of that
// one too (checkpoint_test.cpp holds it to the hash such an engine computed).
std::uint64_t scene_hash(const Scene& scene, bool with_sort_interval) {
  Fnv1a h;
  h.add(std::uint32_t{SimulationState::kFormatVersion});
  h.add(scene.length);
  h.add(scene.width);
  h.add(scene.inclination);
  h.add(scene.gravity);
  h.add(static_cast<int>(scene.base));
  h.add(static_cast<int>(scene.side_walls));
  h.add(grain_count_of(scene));
  h.add(scene.polydispersity);
  h.add(scene.initial_packing_fraction);
  h.add(static_cast<std::uint64_t>(scene.initial_grains.size()));
  for (const GrainInit& g : scene.initial_grains) {
    h.add(g.position);
    h.add(g.velocity);
    h.add(g.spin);
    h.add(g.diameter);
  }
  h.add(scene.grain_grain);
  h.add(scene.grain_wall);
  h.add(scene.dt);
  h.add(scene.seed);
  h.add(scene.neighbor_skin);
  if (with_sort_interval) h.add(scene.sort_interval);
  h.add(scene.max_overlap_fraction);
  // Only when off: the hash of an audited scene is the one engines before the option wrote.
  // The loads a checkpoint holds differ with it (Simulation::checkpoint).
  if (!scene.energy_audit) h.add(std::uint32_t{0xa0d17});
  // Likewise the smallest skin, only when the skin adapts.
  if (scene.skin_adapts()) h.add(scene.neighbor_skin_min);
  return h.value();
}

}  // namespace

SceneFingerprint scene_fingerprint(const Scene& scene) {
  SceneFingerprint f;
  f.hash = scene_hash(scene, /*with_sort_interval=*/true);
  f.grain_count = grain_count_of(scene);
  f.dt = scene.dt;
  f.length = scene.length;
  f.width = scene.width;
  f.inclination = scene.inclination;
  return f;
}

std::string fingerprint_mismatch(const SceneFingerprint& saved, const Scene& scene) {
  const SceneFingerprint now = scene_fingerprint(scene);
  if (saved.hash == now.hash) return {};
  // Everything but the sort interval matches: the checkpoint is this case's, from an engine
  // whose fingerprint did not have it yet (the file does not record the interval itself).
  // Those engines' skin was fixed, so is the scene's with a fixed one too.
  Scene with_fixed_skin = scene;
  with_fixed_skin.neighbor_skin_min = 0;
  if (saved.hash == scene_hash(scene, /*with_sort_interval=*/false) ||
      saved.hash == scene_hash(with_fixed_skin, /*with_sort_interval=*/false))
    return "run.sort_interval: the checkpoint is of this case but was written before "
           "run.sort_interval existed (its scene fingerprint leaves the sort interval out; "
           "everything else matches); finish the run with the engine that started it";
  Scene flipped = scene;
  flipped.energy_audit = !scene.energy_audit;
  if (saved.hash == scene_hash(flipped, /*with_sort_interval=*/true))
    return std::string("run.energy_audit: the checkpoint is of this case but was written with "
                       "the energy audit ") +
           (flipped.energy_audit ? "on" : "off") + ", and this scene has it " +
           (scene.energy_audit ? "on" : "off") + "; resume with the setting it was written with";
  // A fixed skin where this scene's adapts: engines before the adaptive skin was the default
  // (2026-12-21) wrote their checkpoints so, for cases that did not set neighbor_skin_min.
  if (scene.skin_adapts() && saved.hash == scene_hash(with_fixed_skin, /*with_sort_interval=*/true)) {
    std::ostringstream why;
    why << "run.neighbor_skin_min: the checkpoint is of this case but was written with a fixed "
           "neighbour skin (the default before 2026-12-21), and this scene's adapts from "
        << scene.neighbor_skin_min << " D; resume with run.neighbor_skin_min = 0";
    return why.str();
  }
  std::ostringstream why;
  why.precision(12);  // enough to tell them apart, short enough to read
  const auto field = [&](const char* name, auto a, auto b) {
    if (a != b) why << name << " " << a << " in the checkpoint, " << b << " in this scene; ";
  };
  field("grain count", saved.grain_count, now.grain_count);
  field("dt", saved.dt, now.dt);
  field("length", saved.length, now.length);
  field("width", saved.width, now.width);
  field("inclination (deg)", saved.inclination * 180 / std::numbers::pi,
        now.inclination * 180 / std::numbers::pi);
  why << "the checkpoint is of another case (scene fingerprint " << std::hex << saved.hash
      << ", this scene's " << now.hash << std::dec
      << ": geometry, gravity, walls, grains, start state, materials, dt, seed, skin, sort "
         "interval, overlap limit, energy audit or smallest skin differ)";
  return why.str();
}

std::uint64_t state_checksum(const SimulationState& s) {
  Fnv1a h;
  h.add(s.format_version);
  h.add(s.scene.hash);
  h.add(s.scene.grain_count);
  h.add(s.scene.dt);
  h.add(s.scene.length);
  h.add(s.scene.width);
  h.add(s.scene.inclination);
  h.add(s.step);
  h.add(s.threads);
  for (const auto* v : {&s.x,
                        &s.y,
                        &s.z,
                        &s.vx,
                        &s.vy,
                        &s.vz,
                        &s.wx,
                        &s.wy,
                        &s.wz,
                        &s.diameter,
                        &s.fx,
                        &s.fy,
                        &s.fz,
                        &s.tx,
                        &s.ty,
                        &s.tz,
                        &s.dissipative_normal_x,
                        &s.dissipative_normal_y,
                        &s.dissipative_normal_z,
                        &s.tangential_x,
                        &s.tangential_y,
                        &s.tangential_z,
                        &s.x_at_build,
                        &s.y_at_build,
                        &s.z_at_build,
                        &s.spring_x,
                        &s.spring_y,
                        &s.spring_z,
                        &s.wall_spring_x,
                        &s.wall_spring_y,
                        &s.wall_spring_z})
    h.add(*v);
  h.add(s.neighbor_builds);
  h.add(s.neighbor_pairs);
  h.add(s.spring_i);
  h.add(s.spring_j);
  // Only a reordered state adds its ids, so checksums of files without them stay valid.
  bool identity = true;
  for (std::size_t k = 0; k < s.grain_id.size(); ++k) identity = identity && s.grain_id[k] == k;
  if (!identity) h.add(s.grain_id);
  for (double v : {s.gravity_work, s.elastic, s.spring_energy, s.tangential_losses,
                   s.dissipated_normal_damping, s.dissipated_tangential_damping,
                   s.dissipated_sliding, s.initial_mechanical})
    h.add(v);
  h.add(s.contacts);
  h.add(static_cast<std::uint64_t>(s.observers.size()));
  for (const auto& [name, values] : s.observers) {
    h.bytes(name.data(), name.size());
    h.add(values);
  }
  return h.value();
}

}  // namespace dem
