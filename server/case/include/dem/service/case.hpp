// Case files and their validation: the edge where what a user typed becomes an engine Scene.
// A case is a dem.v1.Case message; a TOML file, a JSON file and a SubmitJob request are three
// spellings of it. Everything a user can get wrong is refused here, with the field named.
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "dem/scene.hpp"
#include "dem/v1/dem.pb.h"

namespace dem::service {

// Bad case data (sysexits 65, gRPC INVALID_ARGUMENT). field() is the dotted path of the
// offending key ("run.dt", "materials.grain_wall.e_n", "initial.positions:12" for a line of a
// positions file), empty when the cause is not one field (a TOML syntax error names its line
// in what()). what() is the full message, field first, then the cause and the allowed range.
class CaseError : public std::runtime_error {
 public:
  CaseError(std::string field, const std::string& message);
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

// A file that cannot be read at all (sysexits 66): the case file or its positions file.
class CaseFileMissing : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Parses TOML text onto Case: tables and keys map one to one onto message fields (proto
// names); unknown keys and wrong types are CaseError naming the key. `source` names the text
// in messages (a path, or "<request>").
dem::v1::Case parse_case_toml(std::string_view text, std::string_view source = "<case>");
// The same for the protobuf JSON mapping of Case (unknown fields refused).
dem::v1::Case parse_case_json(std::string_view text, std::string_view source = "<case>");

// Reads a case file (.json as JSON, anything else as TOML). When initial.positions is set, the
// positions file (relative paths are relative to the case file's folder) is read into
// initial.grains, so that the case travels whole to a server that never opens client paths.
dem::v1::Case load_case_file(const std::filesystem::path& path);

// Appends grains to a case's start state (initial.grains), diameter left out when it is D.
void add_grains(const std::vector<dem::GrainInit>& grains, dem::v1::Initial& initial);

// The case as protobuf JSON (field names as in the case file), for the result file's `case`
// attribute and for `--json` output.
std::string case_to_json(const dem::v1::Case& c);

// Limits a server can put on what it accepts; 0 means no limit.
struct CaseLimits {
  std::size_t max_grains = 0;
  double max_duration = 0;  // sqrt(D/g)
  std::uint64_t max_result_bytes = 0;  // estimated size of the result file
};

// What the result file of a scene will hold, about: the time series (a row of 16 doubles per
// sample) and the start and end states of the grains (10 doubles each), bytes.
std::uint64_t estimated_result_bytes(const dem::Scene& scene);

// A start state may have its grains overlap each other, the base or a side wall by up to this
// fraction of their (mean) diameter, as the contacts of the end state of a run do; deeper
// overlaps are refused.
inline constexpr double kInitialOverlapTolerance = 0.05;

// Validates every field (ranges named in the message), fills the defaults of physics.md, and
// builds the engine's Scene. Throws CaseError. The number of grains comes from
// scene.holdup, or from initial.grains when given (then holdup may be left out; if both are
// given they must agree within one grain).
//
// Required: scene.inclination_deg, and scene.holdup or initial.grains. Defaults: length 20,
// width 34, polydispersity 0, dt 1e-4, duration 600, seed 1, sample_interval 0.1, threads 1,
// neighbor_skin 0.2, neighbor_skin_min 0.05 (the skin adapts; 0: fixed), sort_interval 1000 (steps), energy_audit true, packing_fraction 0.3 (at most 0.35), tangential_law "history", and the study's
// materials (physics.md's table).
//
// Materials: a material is in the explicit form when it sets any of gamma_n, k_t, gamma_t, and
// in the restitution form otherwise; e_n or e_t together with an explicit key is refused. Keys
// left out keep the study's value of that pair in the same form: restitution keys keep
// physics.md's e_n, e_t, mu, k_n; explicit keys keep the study's material converted for
// unit grains (gamma per unit effective mass, m_eff = 1/2 grain/grain, 1 grain/wall), which
// keep their meaning only with the study's k_n. Under the viscous law e_t sets gamma_t and
// an explicit k_t is accepted but unused (as LAMMPS' gran/hooke does).
//
// Holdup: with polydispersity p the count is round(6 H~ L W / (pi (1 + p^2))), the mean grain
// volume of diameters uniform in [1 - p, 1 + p], so that the mass is the holdup's.
//
// Time step: dt above kMaxDtOverCollisionTime * shortest_collision_time is refused unless
// run.allow_large_dt; with it, any dt is accepted, even past the stability limit (about
// 0.64 t_c), where the engine's blow-up detection stops the run.
dem::Scene scene_from_case(const dem::v1::Case& c, const CaseLimits& limits = {});

}  // namespace dem::service
