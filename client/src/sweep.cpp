#include "sweep.hpp"

#include <H5Cpp.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <thread>

#include "dem/service/case.hpp"
#include "dem/service/sha256.hpp"

namespace demctl {
namespace {

namespace fs = std::filesystem;

struct Axis {
  std::string path;  // dotted field path, "scene.inclination_deg"
  std::vector<std::string> values;
};

Axis parse_set(const std::string& text) {
  const auto eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw CommandError{kExitUsage, "--set " + text + ": expected FIELD=V1,V2,... "
                                   "(e.g. scene.inclination_deg=20,25,30)"};
  Axis axis{text.substr(0, eq), {}};
  std::string rest = text.substr(eq + 1);
  std::size_t start = 0;
  while (start <= rest.size()) {
    const auto comma = rest.find(',', start);
    const std::string value = rest.substr(start, comma == std::string::npos ? std::string::npos
                                                                            : comma - start);
    if (value.empty()) throw CommandError{kExitUsage, "--set " + text + ": an empty value"};
    axis.values.push_back(value);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return axis;
}

// Sets one field through the case-file parser, so that a --set value is checked exactly as
// the same key in a case file would be.
void apply(dem::v1::Case& c, const std::string& path, const std::string& value) {
  const auto dot = path.rfind('.');
  const std::string toml = dot == std::string::npos
                               ? path + " = " + value + "\n"
                               : "[" + path.substr(0, dot) + "]\n" + path.substr(dot + 1) +
                                     " = " + value + "\n";
  try {
    c.MergeFrom(dem::service::parse_case_toml(toml, "--set " + path));
  } catch (const dem::service::CaseError& e) {
    throw CommandError{kExitDataError, e.what()};
  }
}

std::string short_name(const std::string& path) {
  const auto dot = path.rfind('.');
  return dot == std::string::npos ? path : path.substr(dot + 1);
}

// A deterministic digest of the case: the same case gives the same request id, whoever
// submits it and however often.
std::string case_digest(const dem::v1::Case& c) {
  std::string bytes;
  {
    google::protobuf::io::StringOutputStream stream(&bytes);
    google::protobuf::io::CodedOutputStream coded(&stream);
    coded.SetSerializationDeterministic(true);
    c.SerializeToCodedStream(&coded);
  }
  std::uint64_t h = 1469598103934665603ull;  // FNV-1a
  for (unsigned char b : bytes) h = (h ^ b) * 1099511628211ull;
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

std::string csv_field(std::string text) {
  if (text.find_first_of(",\"\n") == std::string::npos) return text;
  std::string quoted = "\"";
  for (char ch : text) quoted += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return quoted + "\"";
}

// Every attribute of /summary, as text.
std::map<std::string, std::string> read_summary(const fs::path& file) {
  std::map<std::string, std::string> values;
  try {
    H5::Exception::dontPrint();
    H5::H5File h5(file.string(), H5F_ACC_RDONLY);
    if (!h5.nameExists("summary")) return values;
    H5::Group group = h5.openGroup("summary");
    for (int k = 0; k < group.getNumAttrs(); ++k) {
      H5::Attribute a = group.openAttribute(static_cast<unsigned>(k));
      std::string text;
      if (a.getTypeClass() == H5T_STRING) {
        a.read(a.getStrType(), text);
      } else if (a.getTypeClass() == H5T_FLOAT && a.getSpace().getSimpleExtentNpoints() == 1) {
        double v = 0;
        a.read(H5::PredType::NATIVE_DOUBLE, &v);
        char number[32];
        std::snprintf(number, sizeof number, "%.10g", v);
        text = number;
      } else if (a.getTypeClass() == H5T_INTEGER && a.getSpace().getSimpleExtentNpoints() == 1) {
        long long v = 0;
        a.read(H5::PredType::NATIVE_LLONG, &v);
        text = std::to_string(v);
      } else {
        continue;
      }
      values[a.getName()] = text;
    }
  } catch (const H5::Exception&) {
  }
  return values;
}

}  // namespace

std::vector<dem::v1::Case> expand_sweep(const SweepOptions& options) {
  std::vector<Axis> axes;
  for (const std::string& set : options.sets) axes.push_back(parse_set(set));
  std::vector<dem::v1::Case> cases;
  for (const std::string& file : options.case_files) {
    const dem::v1::Case base = load_case(file);
    const std::string base_name =
        base.has_name() && !base.name().empty() ? base.name() : fs::path(file).stem().string();
    std::vector<std::size_t> index(axes.size(), 0);
    for (;;) {
      dem::v1::Case c = base;
      std::string name = base_name;
      for (std::size_t a = 0; a < axes.size(); ++a) {
        apply(c, axes[a].path, axes[a].values[index[a]]);
        name += "_" + short_name(axes[a].path) + axes[a].values[index[a]];
      }
      c.set_name(name);
      cases.push_back(std::move(c));
      std::size_t a = 0;
      while (a < axes.size() && ++index[a] == axes[a].values.size()) index[a++] = 0;
      if (a == axes.size()) break;
    }
  }
  // Validate every case here, before anything is submitted: one bad value stops the sweep.
  for (const dem::v1::Case& c : cases) {
    try {
      dem::service::scene_from_case(c);
    } catch (const dem::service::CaseError& e) {
      throw CommandError{kExitDataError, c.name() + ": " + e.what()};
    }
  }
  return cases;
}

int run_sweep(Session& s, const SweepOptions& options) {
  const std::vector<dem::v1::Case> cases = expand_sweep(options);
  if (options.dry_run) {
    for (const dem::v1::Case& c : cases) std::printf("%s\n", c.name().c_str());
    return 0;
  }
  std::error_code ec;
  fs::create_directories(options.out, ec);
  if (ec) throw CommandError{kExitCantCreate, "cannot create " + options.out.string()};

  std::vector<dem::v1::Job> jobs;
  for (const dem::v1::Case& c : cases) jobs.push_back(submit(s, c, "sweep-" + case_digest(c)));
  {
    std::ofstream list(options.out / "jobs.csv");
    list << "name,job\n";
    for (std::size_t k = 0; k < jobs.size(); ++k)
      list << csv_field(cases[k].name()) << "," << jobs[k].name() << "\n";
  }
  std::printf("sweep: %zu cases submitted to %s (list in %s)\n", jobs.size(), s.server.c_str(),
              (options.out / "jobs.csv").c_str());
  std::fflush(stdout);

  // Follow them all by polling: a sweep is hours long, a few seconds of latency are nothing,
  // and no stream stays open per job.
  std::set<std::size_t> open;
  for (std::size_t k = 0; k < jobs.size(); ++k) open.insert(k);
  std::string last_line;
  while (!open.empty()) {
    std::size_t running = 0, queued = 0;
    for (auto it = open.begin(); it != open.end();) {
      dem::v1::GetJobRequest request;
      request.set_name(jobs[*it].name());
      grpc::ClientContext context;
      s.prepare(context);
      check(s.stub->GetJob(&context, request, &jobs[*it]), "get " + jobs[*it].name(), s.server);
      const dem::v1::Job& j = jobs[*it];
      const bool ended = j.state() == dem::v1::SUCCEEDED || j.state() == dem::v1::FAILED ||
                         j.state() == dem::v1::CANCELLED;
      if (!ended) {
        running += j.state() == dem::v1::RUNNING;
        queued += j.state() == dem::v1::QUEUED;
        ++it;
        continue;
      }
      std::printf("%-40s %s%s%s\n", cases[*it].name().c_str(),
                  dem::v1::JobState_Name(j.state()).c_str(), j.error().empty() ? "" : ": ",
                  j.error().c_str());
      if (j.state() == dem::v1::SUCCEEDED) {
        const fs::path file = options.out / (cases[*it].name() + ".h5");
        // A file fetched by an earlier run of the sweep is kept if it is the same bytes.
        const bool have = fs::exists(file) && !j.result_sha256().empty() &&
                          dem::service::sha256_file(file) == j.result_sha256();
        if (!have) fetch(s, j.name(), file);
      }
      it = open.erase(it);
    }
    const std::string line = std::to_string(jobs.size() - open.size()) + "/" +
                             std::to_string(jobs.size()) + " ended, " + std::to_string(running) +
                             " running, " + std::to_string(queued) + " queued";
    if (line != last_line && !open.empty()) {
      std::printf("sweep: %s\n", line.c_str());
      last_line = line;
    }
    std::fflush(stdout);
    if (!open.empty()) std::this_thread::sleep_for(std::chrono::seconds(2));
  }

  // The summary: one row per case, the case's axes and every /summary attribute.
  std::vector<std::map<std::string, std::string>> rows;
  std::set<std::string> keys;
  for (std::size_t k = 0; k < jobs.size(); ++k) {
    std::map<std::string, std::string> row = read_summary(options.out / (cases[k].name() + ".h5"));
    for (const auto& [key, value] : row) keys.insert(key);
    rows.push_back(std::move(row));
  }
  std::ofstream summary(options.out / "summary.csv");
  summary << "name,job,state,width,length,holdup,inclination_deg";
  for (const std::string& key : keys) summary << "," << csv_field(key);
  summary << "\n";
  int failed = 0;
  for (std::size_t k = 0; k < jobs.size(); ++k) {
    const dem::v1::Case& c = cases[k];
    failed += jobs[k].state() != dem::v1::SUCCEEDED;
    summary << csv_field(c.name()) << "," << jobs[k].name() << ","
            << dem::v1::JobState_Name(jobs[k].state()) << "," << c.scene().width() << ","
            << c.scene().length() << "," << c.scene().holdup() << ","
            << c.scene().inclination_deg();
    for (const std::string& key : keys) {
      const auto it = rows[k].find(key);
      summary << "," << (it == rows[k].end() ? "" : csv_field(it->second));
    }
    summary << "\n";
  }
  // The same table as JSON: a list of objects, numbers as numbers where they parse.
  std::ofstream json(options.out / "summary.json");
  json << "[\n";
  for (std::size_t k = 0; k < jobs.size(); ++k) {
    const dem::v1::Case& c = cases[k];
    json << "  {\"name\": \"" << c.name() << "\", \"job\": \"" << jobs[k].name()
         << "\", \"state\": \"" << dem::v1::JobState_Name(jobs[k].state())
         << "\", \"width\": " << c.scene().width() << ", \"length\": " << c.scene().length()
         << ", \"holdup\": " << c.scene().holdup()
         << ", \"inclination_deg\": " << c.scene().inclination_deg();
    for (const auto& [key, value] : rows[k]) {
      char* end = nullptr;
      const double number = std::strtod(value.c_str(), &end);
      const bool numeric = !value.empty() && end && *end == '\0' && std::isfinite(number);
      json << ", \"" << key << "\": ";
      if (numeric)
        json << value;
      else
        json << "\"" << value << "\"";
    }
    json << "}" << (k + 1 < jobs.size() ? "," : "") << "\n";
  }
  json << "]\n";
  std::printf("sweep: %zu cases, %d not SUCCEEDED; summary in %s and summary.json\n",
              jobs.size(), failed, (options.out / "summary.csv").c_str());
  return failed ? kExitFailed : 0;
}

}  // namespace demctl
