#include "dem/service/case.hpp"

#include <google/protobuf/util/json_util.h>

#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iterator>
#include <sstream>
#include <system_error>

#include "case_internal.hpp"
#include "dem/state_io.hpp"

namespace dem::service {

CaseError::CaseError(std::string field, const std::string& message)
    : std::runtime_error(field.empty() ? message : field + ": " + message),
      field_(std::move(field)) {}

std::string format_number(double x, int significant) {
  if (significant > 0 && std::isfinite(x)) {
    char rounded[64];
    std::snprintf(rounded, sizeof rounded, "%.*g", significant, x);
    x = std::strtod(rounded, nullptr);
  }
  // Fixed notation for the magnitudes of case files (0.0001, 200000), scientific beyond, each
  // the shortest that reads back as x.
  const double a = std::abs(x);
  const bool fixed = std::isfinite(x) && (a == 0 || (a >= 1e-4 && a < 1e15));
  char buffer[400];
  const auto [end, ec] =
      std::to_chars(buffer, buffer + sizeof buffer, x,
                    fixed ? std::chars_format::fixed : std::chars_format::scientific);
  if (ec != std::errc()) return std::to_string(x);
  std::string s(buffer, end);
  // 1e-05 -> 1e-5
  if (const auto e = s.find('e'); e != std::string::npos) {
    std::size_t digits = e + 1;
    if (digits < s.size() && (s[digits] == '-' || s[digits] == '+')) ++digits;
    if (s[digits - 1] == '+') s.erase(--digits, 1);
    while (digits + 1 < s.size() && s[digits] == '0') s.erase(digits, 1);
  }
  return s;
}

namespace {

// protobuf's JSON parser (3.21) names the place of an error as "(run) dtt: Cannot find field."
// or "(scene.length): invalid value ..."; the field is made of both parts. Other forms keep the
// whole message and no field.
std::pair<std::string, std::string> split_json_error(const std::string& message) {
  if (message.empty() || message.front() != '(') return {"", message};
  const auto close = message.find(')');
  if (close == std::string::npos) return {"", message};
  std::string field = message.substr(1, close - 1);
  std::string rest = message.substr(close + 1);
  if (rest.rfind(": ", 0) == 0) return {field, rest.substr(2)};
  if (rest.rfind(" ", 0) == 0) {
    const auto colon = rest.find(": ");
    if (colon != std::string::npos) {
      const std::string key = rest.substr(1, colon - 1);
      if (key.find(' ') == std::string::npos)
        return {field.empty() ? key : field + "." + key, rest.substr(colon + 2)};
    }
  }
  return {field, rest};
}

std::string read_whole_file(const std::filesystem::path& path, const std::string& what) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    throw CaseFileMissing("cannot read " + what + " '" + path.string() + "': it is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw CaseFileMissing("cannot read " + what + " '" + path.string() +
                          "': " + std::strerror(errno));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad())
    throw CaseFileMissing("cannot read " + what + " '" + path.string() + "': read error");
  return text;
}

// Strips the "line N: " that StateFileError puts before its cause: the line is in the field.
std::string cause_of(const StateFileError& e) {
  std::string s = e.what();
  const std::string prefix = "line " + std::to_string(e.line()) + ": ";
  if (s.rfind(prefix, 0) == 0) s.erase(0, prefix.size());
  return s;
}

}  // namespace

dem::v1::Case parse_case_json(std::string_view text, std::string_view source) {
  dem::v1::Case c;
  google::protobuf::util::JsonParseOptions options;
  options.ignore_unknown_fields = false;
  const auto status = google::protobuf::util::JsonStringToMessage(
      google::protobuf::StringPiece(text.data(), text.size()), &c, options);
  if (!status.ok()) {
    const auto [field, cause] =
        split_json_error(std::string(status.message().data(), status.message().size()));
    throw CaseError(field, cause + " (" + std::string(source) + ")");
  }
  return c;
}

std::string case_to_json(const dem::v1::Case& c) {
  std::string out;
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = true;
  const auto status = google::protobuf::util::MessageToJsonString(c, &out, options);
  // Only a malformed message (invalid UTF-8 in a string) can fail; say so rather than return "".
  if (!status.ok())
    throw CaseError("", "cannot write the case as JSON: " +
                            std::string(status.message().data(), status.message().size()));
  return out;
}

dem::v1::Case load_case_file(const std::filesystem::path& path) {
  const std::string text = read_whole_file(path, "case file");
  dem::v1::Case c = path.extension() == ".json" ? parse_case_json(text, path.string())
                                                : parse_case_toml(text, path.string());
  if (!c.initial().has_positions()) return c;

  if (c.initial().grains_size() > 0)
    throw CaseError("initial", "give either initial.positions or initial.grains, not both (" +
                                   path.string() + ")");
  std::filesystem::path positions = c.initial().positions();
  if (positions.is_relative()) positions = path.parent_path() / positions;
  std::error_code ec;
  if (std::filesystem::is_directory(positions, ec))
    throw CaseFileMissing("cannot read positions file '" + positions.string() +
                          "' (initial.positions of " + path.string() + "): it is a directory");
  std::ifstream in(positions);
  if (!in)
    throw CaseFileMissing("cannot read positions file '" + positions.string() +
                          "' (initial.positions of " + path.string() +
                          "): " + std::strerror(errno));
  std::vector<GrainInit> grains;
  try {
    grains = read_grain_states(in);
  } catch (const StateFileError& e) {
    throw CaseError("initial.positions:" + std::to_string(e.line()),
                    "bad grain in '" + positions.string() + "': " + cause_of(e));
  }
  if (grains.empty())
    throw CaseError("initial.positions", "'" + positions.string() + "' holds no grains");

  add_grains(grains, *c.mutable_initial());
  return c;
}

void add_grains(const std::vector<GrainInit>& grains, dem::v1::Initial& initial) {
  // Generated setters, not reflection: a positions file may hold tens of thousands of grains.
  auto* out = initial.mutable_grains();
  out->Reserve(out->size() + static_cast<int>(grains.size()));
  for (const GrainInit& g : grains) {
    dem::v1::GrainState* s = out->Add();
    s->set_x(g.position.x());
    s->set_y(g.position.y());
    s->set_z(g.position.z());
    s->set_vx(g.velocity.x());
    s->set_vy(g.velocity.y());
    s->set_vz(g.velocity.z());
    s->set_wx(g.spin.x());
    s->set_wy(g.spin.y());
    s->set_wz(g.spin.z());
    // Absent means D = 1; leaving it out keeps the JSON of a monodisperse case short.
    if (g.diameter != 1.0) s->set_diameter(g.diameter);
  }
}

}  // namespace dem::service
