// Validation of a Case into an engine Scene. Every number a user typed is checked here once,
// so that the engine can assume its Scene is valid.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include "case_internal.hpp"
#include "dem/service/case.hpp"

namespace dem::service {
namespace {

// physics.md's table: what a case gets for a material key it leaves out.
struct StudyMaterial {
  double e_n, e_t, mu, k_n;
  double effective_mass;  // m_eff of a contact of two unit grains (grain/grain) or of one (wall)
};
constexpr StudyMaterial kStudyGrainGrain{0.972, 0.25, 0.33, 2e5, 0.5};
constexpr StudyMaterial kStudyGrainWall{0.8, 0.35, 0.596, 2e5, 1.0};

// Bounds of the run that no server limit should have to supply: llround must not overflow on
// duration / dt, and the engine indexes grains with 32 bits.
constexpr double kMaxSteps = 1e15;
constexpr double kMaxGrains = static_cast<double>(std::numeric_limits<std::uint32_t>::max());
// Cell indices of the overlap check are clamped here: absurd heights share a cell, not overflow.
constexpr double kMaxCell = 1e12;
constexpr double kMaxPackingFraction = 0.35;

struct Bound {
  double value;
  bool inclusive;
};

std::string range_text(std::string_view name, std::optional<Bound> lo, std::optional<Bound> hi) {
  std::string s;
  // Bounds may be derived (W - r + slack): 9 digits hide the rounding, not the value.
  if (lo) s += format_number(lo->value, 9) + (lo->inclusive ? " <= " : " < ");
  s += name;
  if (hi) s += (hi->inclusive ? " <= " : " < ") + format_number(hi->value, 9);
  return s;
}

// `name` is the key as the range shows it; `note` explains a bound that is not obvious.
void check(const std::string& field, std::string_view name, double v, std::optional<Bound> lo,
           std::optional<Bound> hi, const std::string& note = {}) {
  const bool ok = std::isfinite(v) && (!lo || (lo->inclusive ? v >= lo->value : v > lo->value)) &&
                  (!hi || (hi->inclusive ? v <= hi->value : v < hi->value));
  if (ok) return;
  const std::string problem = std::isfinite(v) ? " is out of range" : " is not a finite number";
  throw CaseError(field, format_number(v) + problem + "; allowed " + range_text(name, lo, hi) +
                             (note.empty() ? "" : " (" + note + ")"));
}

double value_or(bool has, double value, double fallback) { return has ? value : fallback; }

MaterialPair material_from_case(const dem::v1::Material& m, const std::string& path,
                                const StudyMaterial& study) {
  auto key = [&](const char* k) { return path + "." + k; };

  TangentialLaw law = TangentialLaw::kHistory;
  if (m.has_tangential_law()) {
    if (m.tangential_law() == "history") {
      law = TangentialLaw::kHistory;
    } else if (m.tangential_law() == "viscous") {
      law = TangentialLaw::kViscous;
    } else {
      // A value echoed back is cut short: a message must fit in a gRPC status.
      const std::string shown = m.tangential_law().size() > 40
                                    ? m.tangential_law().substr(0, 40) + "..."
                                    : m.tangential_law();
      throw CaseError(key("tangential_law"), "\"" + shown +
                                                 "\" is not a tangential law; allowed: "
                                                 "\"history\", \"viscous\"");
    }
  }

  // k_n and mu belong to both forms; these keys tell the forms apart.
  std::vector<const char*> restitution_keys, explicit_keys;
  if (m.has_e_n()) restitution_keys.push_back("e_n");
  if (m.has_e_t()) restitution_keys.push_back("e_t");
  if (m.has_gamma_n()) explicit_keys.push_back("gamma_n");
  if (m.has_k_t()) explicit_keys.push_back("k_t");
  if (m.has_gamma_t()) explicit_keys.push_back("gamma_t");
  if (!restitution_keys.empty() && !explicit_keys.empty())
    throw CaseError(path, std::string(restitution_keys.front()) + " and " + explicit_keys.front() +
                              " belong to different forms; give either the restitution form "
                              "(e_n, e_t, mu, k_n) or the explicit form (k_n, gamma_n, k_t, "
                              "gamma_t, mu)");

  const double k_n = value_or(m.has_k_n(), m.k_n(), study.k_n);
  check(key("k_n"), "k_n", k_n, Bound{0, false}, {}, "mg/D");
  const double mu = value_or(m.has_mu(), m.mu(), study.mu);
  check(key("mu"), "mu", mu, Bound{0, true}, {});

  MaterialPair pair;
  if (explicit_keys.empty()) {
    const double e_n = value_or(m.has_e_n(), m.e_n(), study.e_n);
    check(key("e_n"), "e_n", e_n, Bound{0, false}, Bound{1, true});
    // e_t sets gamma_t under both laws (restitution_form); with "history" it also sets k_t.
    const double e_t = value_or(m.has_e_t(), m.e_t(), study.e_t);
    check(key("e_t"), "e_t", e_t, Bound{0, false}, Bound{1, true});
    pair = restitution_form(e_n, e_t, mu, k_n, law);
  } else {
    // Defaults of the explicit form: the study's material for unit grains, per unit
    // effective mass as LAMMPS takes gamma.
    const PairCoefficients s =
        restitution_form(study.e_n, study.e_t, study.mu, study.k_n).resolve(study.effective_mass);
    const double gamma_n = value_or(m.has_gamma_n(), m.gamma_n(), s.gamma_n / study.effective_mass);
    check(key("gamma_n"), "gamma_n", gamma_n, Bound{0, true}, {}, "sqrt(g/D)");
    // k_t is not used by the viscous law (as in LAMMPS' gran/hooke); accepted so that a
    // LAMMPS parameter line can be copied whole.
    const double k_t = value_or(m.has_k_t(), m.k_t(), s.k_t);
    check(key("k_t"), "k_t", k_t, Bound{0, true}, {}, "mg/D");
    const double gamma_t = value_or(m.has_gamma_t(), m.gamma_t(), s.gamma_t / study.effective_mass);
    check(key("gamma_t"), "gamma_t", gamma_t, Bound{0, true}, {}, "sqrt(g/D)");
    pair = explicit_form(k_n, gamma_n, k_t, gamma_t, mu, law);
  }
  pair.clip_attractive_normal = m.clip_attractive_normal();
  return pair;
}

std::string grain_field(int i) { return "initial.grains[" + std::to_string(i) + "]"; }

// Which line of the positions file grain i came from is not known (comments, blank lines), but
// saying the grains came from one helps the user find it.
std::string provenance(const dem::v1::Initial& initial, int i) {
  if (!initial.has_positions()) return "";
  return "; grain " + std::to_string(i + 1) + " of the positions file '" + initial.positions() +
         "'";
}

// Refuses start states whose grains overlap more than a contact of a written state would:
// the engine would stop at its first step with a deep-overlap error, far from the cause.
void check_grain_overlaps(const dem::v1::Initial& initial, const std::vector<GrainInit>& g,
                          double length, double d_max) {
  const double cell = d_max;  // two grains can overlap only if closer than d_max
  const std::int64_t nx = std::max<std::int64_t>(1, static_cast<std::int64_t>(length / cell));
  const double cx = length / static_cast<double>(nx);
  auto index = [](double v, double c) {
    return static_cast<std::int64_t>(std::clamp(std::floor(v / c), -kMaxCell, kMaxCell));
  };
  using Key = std::tuple<std::int64_t, std::int64_t, std::int64_t>;  // (iz, iy, ix)
  std::vector<std::pair<Key, std::uint32_t>> cells(g.size());
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Vec3& p = g[i].position;
    cells[i] = {Key{index(p.z(), cell), index(p.y(), cell),
                    std::min<std::int64_t>(nx - 1, index(p.x(), cx))},
                static_cast<std::uint32_t>(i)};
  }
  std::sort(cells.begin(), cells.end());
  for (std::size_t i = 0; i < g.size(); ++i) {
    const Vec3& p = g[i].position;
    const std::int64_t ix = std::min<std::int64_t>(nx - 1, index(p.x(), cx));
    const std::int64_t iy = index(p.y(), cell), iz = index(p.z(), cell);
    std::int64_t xs[3];
    int count_x = 0;
    for (int d = -1; d <= 1; ++d) {
      const std::int64_t jx = ((ix + d) % nx + nx) % nx;
      if (std::find(xs, xs + count_x, jx) == xs + count_x) xs[count_x++] = jx;
    }
    for (std::int64_t jz = iz - 1; jz <= iz + 1; ++jz)
      for (std::int64_t jy = iy - 1; jy <= iy + 1; ++jy)
        for (int b = 0; b < count_x; ++b) {
          const Key k{jz, jy, xs[b]};
          auto lo =
              std::lower_bound(cells.begin(), cells.end(), std::pair<Key, std::uint32_t>{k, 0});
          for (; lo != cells.end() && lo->first == k; ++lo) {
            const std::uint32_t j = lo->second;
            if (j <= i) continue;
            Vec3 r = p - g[j].position;
            r.x() -= length * std::round(r.x() / length);
            const double mean_d = 0.5 * (g[i].diameter + g[j].diameter);
            const double overlap = mean_d - r.norm();
            if (overlap > kInitialOverlapTolerance * mean_d)
              throw CaseError(grain_field(static_cast<int>(i)),
                              "overlaps initial.grains[" + std::to_string(j) + "] by " +
                                  format_number(overlap, 6) + " D; at most " +
                                  format_number(kInitialOverlapTolerance) +
                                  " of their mean diameter is accepted" +
                                  provenance(initial, static_cast<int>(i)));
          }
        }
  }
}

}  // namespace

dem::Scene scene_from_case(const dem::v1::Case& c, const CaseLimits& limits) {
  Scene s;
  const dem::v1::Scene& sc = c.scene();
  const dem::v1::Run& run = c.run();
  const dem::v1::Initial& initial = c.initial();

  // The name travels with every job listed, so a page of jobs of megabyte names would exceed
  // gRPC's message limit and break ListJobs for every client: a label, not a document.
  constexpr std::size_t kMaxNameLength = 256;
  if (c.name().size() > kMaxNameLength)
    throw CaseError("name", std::to_string(c.name().size()) + " bytes; at most " +
                                std::to_string(kMaxNameLength));

  // Geometry.
  s.length = value_or(sc.has_length(), sc.length(), 20.0);
  check("scene.length", "length", s.length, Bound{2, true}, {}, "D");
  s.width = value_or(sc.has_width(), sc.width(), 34.0);
  check("scene.width", "width", s.width, Bound{1.5, true}, {}, "D");
  if (!sc.has_inclination_deg())
    throw CaseError("scene.inclination_deg",
                    "required; allowed 0 <= inclination_deg < 90 (degrees)");
  check("scene.inclination_deg", "inclination_deg", sc.inclination_deg(), Bound{0, true},
        Bound{90, false}, "degrees");
  s.inclination = sc.inclination_deg() * std::numbers::pi / 180;
  s.polydispersity = value_or(sc.has_polydispersity(), sc.polydispersity(), 0.0);
  check("scene.polydispersity", "polydispersity", s.polydispersity, Bound{0, true},
        Bound{0.5, false});
  if (sc.has_holdup()) check("scene.holdup", "holdup", sc.holdup(), Bound{0, false}, {}, "D");

  // Time stepping.
  s.dt = value_or(run.has_dt(), run.dt(), 1e-4);
  check("run.dt", "dt", s.dt, Bound{0, false}, {}, "sqrt(D/g)");
  s.duration = value_or(run.has_duration(), run.duration(), 600.0);
  check("run.duration", "duration", s.duration, Bound{0, false}, {}, "sqrt(D/g)");
  if (limits.max_duration > 0 && s.duration > limits.max_duration)
    throw CaseError("run.duration", format_number(s.duration) + " exceeds this server's limit of " +
                                        format_number(limits.max_duration) + " (max_duration)");
  if (s.duration / s.dt > kMaxSteps)
    throw CaseError("run.duration", format_number(s.duration) +
                                        " / run.dt = " + format_number(s.duration / s.dt) +
                                        " steps; at most " + format_number(kMaxSteps));
  s.sample_interval = value_or(run.has_sample_interval(), run.sample_interval(), 0.1);
  check("run.sample_interval", "sample_interval", s.sample_interval, Bound{0, false},
        Bound{s.duration, true}, "run.duration = " + format_number(s.duration));
  // The engine samples every round(sample_interval / dt) >= 1 steps: shorter would be dt.
  check("run.sample_interval", "sample_interval", s.sample_interval, Bound{s.dt, true},
        Bound{s.duration, true}, "at least one step of run.dt = " + format_number(s.dt));
  s.seed = run.has_seed() ? run.seed() : 1;
  s.threads = run.has_threads() ? run.threads() : 1;
  check("run.threads", "threads", s.threads, Bound{1, true}, Bound{256, true});
  s.neighbor_skin = value_or(run.has_neighbor_skin(), run.neighbor_skin(), 0.2);
  check("run.neighbor_skin", "neighbor_skin", s.neighbor_skin, Bound{0, false}, Bound{1, true},
        "D");
  s.sort_interval = run.has_sort_interval() ? run.sort_interval() : 1000;
  // The default (0.05, Scene's) adapts only below a larger neighbor_skin: a case that sets a
  // smaller one keeps it fixed, and is not told about a bound it did not set.
  s.neighbor_skin_min =
      value_or(run.has_neighbor_skin_min(), run.neighbor_skin_min(), Scene{}.neighbor_skin_min);
  if (run.has_neighbor_skin_min() && s.neighbor_skin_min != 0)
    check("run.neighbor_skin_min", "neighbor_skin_min", s.neighbor_skin_min, Bound{0, false},
          Bound{s.neighbor_skin, true},
          "D; 0 for a fixed skin, else at most run.neighbor_skin = " + format_number(s.neighbor_skin));
  s.energy_audit = run.has_energy_audit() ? run.energy_audit() : true;
  if (run.thread_shares_size() > 0) {
    if (static_cast<unsigned>(run.thread_shares_size()) != s.threads)
      throw CaseError("run.thread_shares", std::to_string(run.thread_shares_size()) + " values for run.threads = " +
                                               std::to_string(s.threads) + "; give one per thread, or none");
    for (int t = 0; t < run.thread_shares_size(); ++t)
      check("run.thread_shares[" + std::to_string(t) + "]", "thread_shares", run.thread_shares(t), Bound{0, false},
            {}, "a thread's relative speed");
    s.thread_shares.assign(run.thread_shares().begin(), run.thread_shares().end());
  }

  // Run control and observables (engine/include/dem/observables/config.hpp).
  observables::ObservablesConfig& obs = s.observables;
  if (run.has_stop()) {
    if (run.stop() == "duration") {
      obs.stop = observables::StopMode::kDuration;
    } else if (run.stop() == "until_steady") {
      obs.stop = observables::StopMode::kUntilSteady;
    } else {
      const std::string shown =
          run.stop().size() > 40 ? run.stop().substr(0, 40) + "..." : run.stop();
      throw CaseError("run.stop", "\"" + shown + "\" is not a stop mode; allowed: \"duration\", "
                                  "\"until_steady\"");
    }
  }
  obs.average_window = value_or(run.has_average_window(), run.average_window(), 300.0);
  check("run.average_window", "average_window", obs.average_window, Bound{0, false}, {},
        "sqrt(D/g)");
  const dem::v1::Observables& o = c.observables();
  obs.bin_height = value_or(o.has_bin_height(), o.bin_height(), 0.5);
  check("observables.bin_height", "bin_height", obs.bin_height, Bound{0.01, true}, Bound{10, true},
        "D");
  obs.phi_max_average = value_or(o.has_phi_max_average(), o.phi_max_average(), 1.0);
  check("observables.phi_max_average", "phi_max_average", obs.phi_max_average, Bound{0, true},
        Bound{100, true}, "D; bin_height or less: the largest single bin");
  const dem::v1::RegimeThresholds& r = o.regime();
  observables::RegimeThresholds& th = obs.regime;
  th.supported_base_ratio =
      value_or(r.has_supported_base_ratio(), r.supported_base_ratio(), th.supported_base_ratio);
  check("observables.regime.supported_base_ratio", "supported_base_ratio",
        th.supported_base_ratio, Bound{0, false}, Bound{1, true}, "phi_base / phi_max");
  th.supported_peak_z = value_or(r.has_supported_peak_z(), r.supported_peak_z(), th.supported_peak_z);
  check("observables.regime.supported_peak_z", "supported_peak_z", th.supported_peak_z,
        Bound{0, true}, {}, "D");
  th.rolls_secondary_strength = value_or(r.has_rolls_secondary_strength(),
                                         r.rolls_secondary_strength(), th.rolls_secondary_strength);
  check("observables.regime.rolls_secondary_strength", "rolls_secondary_strength",
        th.rolls_secondary_strength, Bound{0, false}, {}, "rms (v_y, v_z) / mean |v_x|");
  th.base_layer = value_or(r.has_base_layer(), r.base_layer(), th.base_layer);
  check("observables.regime.base_layer", "base_layer", th.base_layer, Bound{0, false}, {}, "D");
  // 2 D, or half the width of a narrower channel (as centre_half_width).
  th.wall_layer = value_or(r.has_wall_layer(), r.wall_layer(), std::min(th.wall_layer, s.width / 2));
  check("observables.regime.wall_layer", "wall_layer", th.wall_layer, Bound{0, false},
        Bound{s.width / 2, true}, "D; at most scene.width / 2");
  th.min_phi = value_or(r.has_min_phi(), r.min_phi(), th.min_phi);
  check("observables.regime.min_phi", "min_phi", th.min_phi, Bound{0, true}, Bound{1, false}, "");
  obs.map_bin = value_or(o.has_map_bin(), o.map_bin(), 1.0);
  check("observables.map_bin", "map_bin", obs.map_bin, Bound{0.05, true}, Bound{s.width, true},
        "D; scene.width = " + format_number(s.width));
  // The study's 2 D, or half the width of a narrower channel.
  obs.centre_half_width =
      value_or(o.has_centre_half_width(), o.centre_half_width(), std::min(2.0, s.width / 2));
  check("observables.centre_half_width", "centre_half_width", obs.centre_half_width,
        Bound{0, false}, Bound{s.width / 2, true}, "D; at most scene.width / 2");
  obs.snapshot_interval = value_or(o.has_snapshot_interval(), o.snapshot_interval(), 0.0);
  if (obs.snapshot_interval != 0)
    check("observables.snapshot_interval", "snapshot_interval", obs.snapshot_interval,
          Bound{s.sample_interval, true}, {},
          "0 for none, else at least run.sample_interval = " + format_number(s.sample_interval));
  obs.profile_interval = value_or(o.has_profile_interval(), o.profile_interval(), 5.0);
  if (obs.profile_interval != 0)
    check("observables.profile_interval", "profile_interval", obs.profile_interval,
          Bound{s.sample_interval, true}, {},
          "0 for none, else at least run.sample_interval = " + format_number(s.sample_interval));
  obs.steady.window = value_or(o.has_steady_window(), o.steady_window(), 20.0);
  check("observables.steady_window", "steady_window", obs.steady.window,
        Bound{s.sample_interval, true}, {},
        "at least run.sample_interval = " + format_number(s.sample_interval));
  obs.steady.tolerance = value_or(o.has_steady_tolerance(), o.steady_tolerance(), 0.01);
  check("observables.steady_tolerance", "steady_tolerance", obs.steady.tolerance, Bound{0, false},
        Bound{1, true});
  obs.steady.windows = o.has_steady_windows() ? o.steady_windows() : 3;
  check("observables.steady_windows", "steady_windows", obs.steady.windows, Bound{1, true},
        Bound{1000, true});
  obs.block_time = value_or(o.has_block_time(), o.block_time(), 5.0);
  check("observables.block_time", "block_time", obs.block_time, Bound{s.sample_interval, true}, {},
        "at least run.sample_interval = " + format_number(s.sample_interval));

  // Materials.
  s.grain_grain =
      material_from_case(c.materials().grain_grain(), "materials.grain_grain", kStudyGrainGrain);
  s.grain_wall =
      material_from_case(c.materials().grain_wall(), "materials.grain_wall", kStudyGrainWall);

  // Grains.
  s.initial_packing_fraction =
      value_or(initial.has_packing_fraction(), initial.packing_fraction(), 0.3);
  // The engine's random sequential addition stalls near 0.37 in its layer (measured for the
  // quick case and the study's H~ = 8 case: 0.36 takes seconds, 0.37 fails), below the
  // 0.38 of bulk RSA; 0.35 leaves a margin.
  check("initial.packing_fraction", "packing_fraction", s.initial_packing_fraction, Bound{0, false},
        Bound{kMaxPackingFraction, true},
        "random sequential addition cannot fill the layer much denser");

  const int given = initial.grains_size();
  if (initial.has_positions() && given == 0)
    throw CaseError("initial.positions",
                    "is set but initial.grains is empty: the positions file '" +
                        initial.positions() +
                        "' is read where the case file is (load_case_file), and its grains sent; "
                        "a server never opens a path taken from a request");
  if (!sc.has_holdup() && given == 0)
    throw CaseError("scene.holdup",
                    "required (or give the grains in initial.grains or initial.positions); "
                    "allowed holdup > 0 (D)");

  double d_max = 1 + s.polydispersity;
  if (given > 0) {
    if (limits.max_grains > 0 && static_cast<std::size_t>(given) > limits.max_grains)
      throw CaseError("initial.grains", std::to_string(given) +
                                            " grains exceed this server's limit of " +
                                            std::to_string(limits.max_grains) + " (max_grains)");
    s.initial_grains.resize(static_cast<std::size_t>(given));
    double volume = 0;  // sum of d^3, D^3
    d_max = 0;
    for (int i = 0; i < given; ++i) {
      const dem::v1::GrainState& g = initial.grains(i);
      const double v[9] = {g.x(), g.y(), g.z(), g.vx(), g.vy(), g.vz(), g.wx(), g.wy(), g.wz()};
      static constexpr const char* kNames[9] = {"x", "y", "z", "vx", "vy", "vz", "wx", "wy", "wz"};
      for (int k = 0; k < 9; ++k)
        if (!std::isfinite(v[k]))
          throw CaseError(grain_field(i) + "." + kNames[k],
                          format_number(v[k]) + " is not a finite number" + provenance(initial, i));
      const double d = g.has_diameter() ? g.diameter() : 1.0;
      if (!(std::isfinite(d) && d > 0))
        throw CaseError(grain_field(i) + ".diameter",
                        format_number(d) + " is out of range; allowed diameter > 0 (D)" +
                            provenance(initial, i));
      // Strictly a radius from the walls would refuse the end state of a run, whose grains
      // touch the base with a small overlap; the tolerance is that of grain contacts.
      const double r = d / 2, slack = kInitialOverlapTolerance * d;
      const std::string why = "the centre at least a radius from the walls, within an overlap of " +
                              format_number(kInitialOverlapTolerance) + " of the diameter " +
                              format_number(d) + provenance(initial, i);
      if (!(g.y() >= r - slack && g.y() <= s.width - r + slack))
        throw CaseError(grain_field(i) + ".y", format_number(g.y()) + " is out of range; allowed " +
                                                   range_text("y", Bound{r - slack, true},
                                                              Bound{s.width - r + slack, true}) +
                                                   " (" + why + ")");
      if (!(g.z() >= r - slack))
        throw CaseError(grain_field(i) + ".z", format_number(g.z()) + " is out of range; allowed " +
                                                   range_text("z", Bound{r - slack, true}, {}) +
                                                   " (" + why + ")");
      GrainInit& out = s.initial_grains[static_cast<std::size_t>(i)];
      double x = g.x() - s.length * std::floor(g.x() / s.length);
      if (x >= s.length) x = 0;  // -1e-17 wraps to L in floating point
      out.position = Vec3(x, g.y(), g.z());
      out.velocity = Vec3(g.vx(), g.vy(), g.vz());
      out.spin = Vec3(g.wx(), g.wy(), g.wz());
      out.diameter = d;
      volume += d * d * d;
      d_max = std::max(d_max, d);
    }
    s.grain_count = s.initial_grains.size();
    if (sc.has_holdup()) {
      // Grains of the given mean volume that make the holdup: physics.md's N for D = 1.
      const double expected =
          6 * sc.holdup() * s.length * s.width / (std::numbers::pi * volume / given);
      const double n = std::round(expected);
      if (std::abs(static_cast<double>(given) - n) > 1)
        throw CaseError("scene.holdup",
                        format_number(sc.holdup()) + " means " + format_number(n) +
                            " grains on this channel, but initial.grains holds " +
                            std::to_string(given) +
                            "; they must agree within one grain (or leave scene.holdup out)");
    }
  } else {
    // Polydisperse grains have mean volume (pi/6)(1 + p^2) for diameters uniform in
    // [1 - p, 1 + p]: the count keeps the holdup's mass, not its monodisperse count.
    const double p = s.polydispersity;
    const double expected = 6 * sc.holdup() * s.length * s.width / (std::numbers::pi * (1 + p * p));
    if (!(expected <= kMaxGrains))
      throw CaseError("scene.holdup",
                      format_number(sc.holdup()) + " means " + format_number(std::round(expected)) +
                          " grains; the engine holds at most " + format_number(kMaxGrains));
    s.grain_count = p == 0 ? grains_for_holdup(sc.holdup(), s.length, s.width)
                           : static_cast<std::size_t>(std::llround(expected));
    if (s.grain_count == 0)
      throw CaseError("scene.holdup", format_number(sc.holdup()) +
                                          " gives no grain at all on this channel; raise it");
    if (limits.max_grains > 0 && s.grain_count > limits.max_grains)
      throw CaseError("scene.holdup", format_number(sc.holdup()) + " means " +
                                          std::to_string(s.grain_count) +
                                          " grains, more than this server's limit of " +
                                          std::to_string(limits.max_grains) + " (max_grains)");
  }

  // The neighbour list and the forces use the nearest periodic image only: a grain must not
  // reach two images of another one (engine/src/neighbor_list.cpp, simulation.cpp).
  const double shortest = 2 * (d_max + s.neighbor_skin);
  if (s.length < shortest)
    throw CaseError("scene.length",
                    format_number(s.length) + " is too short for grains of diameter up to " +
                        format_number(d_max) + " and run.neighbor_skin " +
                        format_number(s.neighbor_skin) +
                        "; the periodic images need length >= 2 (largest diameter + "
                        "neighbor_skin) = " +
                        format_number(shortest, 9));
  if (given > 0) check_grain_overlaps(initial, s.initial_grains, s.length, d_max);

  // dt against the fastest contact. Beyond the stability limit (about 0.64 t_c) a run with
  // allow_large_dt blows up, and the engine's blow-up detection stops it: that is allowed on
  // purpose, for studies of the integrator itself.
  const double t_c = shortest_collision_time(s);
  const double dt_max = kMaxDtOverCollisionTime * t_c;
  if (s.dt > dt_max && !run.allow_large_dt())
    throw CaseError("run.dt", format_number(s.dt) +
                                  " is too large for the shortest collision time of the scene, "
                                  "t_c = " +
                                  format_number(t_c, 6) + ": the limit is " +
                                  format_number(kMaxDtOverCollisionTime) +
                                  " t_c = " + format_number(dt_max, 6) +
                                  " (accuracy degrades long before the stability limit, about "
                                  "0.64 t_c); set run.allow_large_dt = true to run anyway");
  if (limits.max_result_bytes > 0 && estimated_result_bytes(s) > limits.max_result_bytes)
    throw CaseError("run.sample_interval",
                    "the result file would hold about " +
                        std::to_string(estimated_result_bytes(s) >> 20) +
                        " MiB, more than this server's limit of " +
                        std::to_string(limits.max_result_bytes >> 20) +
                        " MiB (max_result_bytes); sample less often or run shorter");
  return s;
}

std::uint64_t estimated_result_bytes(const dem::Scene& scene) {
  const double samples = std::floor(scene.duration / scene.sample_interval) + 1;
  const double grains = static_cast<double>(
      scene.initial_grains.empty() ? scene.grain_count : scene.initial_grains.size());
  const double bytes = samples * 16 * 8 + grains * 2 * 10 * 8;
  return bytes >= 1.8e19 ? UINT64_MAX : static_cast<std::uint64_t>(bytes);
}

}  // namespace dem::service
