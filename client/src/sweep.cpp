#include "sweep.hpp"

#include <H5Cpp.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <thread>

#include "dem/io/observables_file.hpp"
#include "dem/io/result_writer.hpp"
#include "dem/observables/regime.hpp"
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

// One field of a case set to one value (summarize --reanalyze --set).
struct Assignment {
  std::string path, value;
};
// How summarize --reanalyze reads results again: with each case's options, `sets` changed.
struct Reanalysis {
  bool on = false;
  std::vector<Assignment> sets;
};

// summarize's --set: one value each, observables.* only (nothing is run again, so nothing else
// can change), checked on a case of the study's scene before anything is fetched.
Reanalysis reanalysis_of(const SummarizeOptions& options) {
  Reanalysis r{options.reanalyze, {}};
  if (!options.sets.empty() && !options.reanalyze)
    throw CommandError{kExitUsage, "--set changes how results are read again: it needs --reanalyze"};
  dem::v1::Case probe = dem::service::parse_case_toml("[scene]\ninclination_deg = 30\nholdup = 4\n",
                                                      "summarize --set");
  for (const std::string& text : options.sets) {
    Axis axis = parse_set(text);
    if (!axis.path.starts_with("observables."))
      throw CommandError{kExitUsage, "--set " + text + ": summarize --reanalyze reads finished runs "
                                     "again, so only observables.* options can change"};
    if (axis.values.size() != 1)
      throw CommandError{kExitUsage, "--set " + text + ": one value (a sweep over values is demctl sweep's)"};
    apply(probe, axis.path, axis.values.front());
    r.sets.push_back({axis.path, axis.values.front()});
  }
  try {
    dem::service::scene_from_case(probe);
  } catch (const dem::service::CaseError& e) {
    throw CommandError{kExitDataError, std::string("--set: ") + e.what()};
  }
  return r;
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

// The fields of one CSV line as csv_field writes them (quotes around fields with a comma or a
// quote, "" inside them for a quote).
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t k = 0; k < line.size(); ++k) {
    const char ch = line[k];
    if (quoted) {
      if (ch == '"' && k + 1 < line.size() && line[k + 1] == '"') {
        fields.back() += '"';
        ++k;
      } else if (ch == '"') {
        quoted = false;
      } else {
        fields.back() += ch;
      }
    } else if (ch == '"') {
      quoted = true;
    } else if (ch == ',') {
      fields.emplace_back();
    } else if (ch != '\r') {
      fields.back() += ch;
    }
  }
  return fields;
}

std::string json_string(const std::string& text) {
  std::string out = "\"";
  for (char ch : text) {
    if (ch == '"' || ch == '\\') {
      out += '\\';
      out += ch;
    } else if (static_cast<unsigned char>(ch) < 0x20) {
      char escaped[8];
      std::snprintf(escaped, sizeof escaped, "\\u%04x", static_cast<unsigned char>(ch));
      out += escaped;
    } else {
      out += ch;
    }
  }
  return out + "\"";
}

// A number of a table: the precision the tables have always had.
std::string number_text(double v) {
  char number[32];
  std::snprintf(number, sizeof number, "%.10g", v);
  return number;
}

std::string attribute_text(const H5::Attribute& a) {
  if (a.getTypeClass() == H5T_STRING) {
    std::string text;
    a.read(a.getStrType(), text);
    return text;
  }
  if (a.getTypeClass() == H5T_FLOAT && a.getSpace().getSimpleExtentNpoints() == 1) {
    double v = 0;
    a.read(H5::PredType::NATIVE_DOUBLE, &v);
    return number_text(v);
  }
  if (a.getTypeClass() == H5T_INTEGER && a.getSpace().getSimpleExtentNpoints() == 1) {
    long long v = 0;
    a.read(H5::PredType::NATIVE_LLONG, &v);
    return std::to_string(v);
  }
  return {};
}

// What a result file says of its run: every attribute of /summary, and the root attribute
// `end` (how the engine's run ended), as text.
struct ResultAttributes {
  std::map<std::string, std::string> summary;
  std::string end;
};

ResultAttributes read_result(const fs::path& file) {
  ResultAttributes values;
  try {
    H5::Exception::dontPrint();
    H5::H5File h5(file.string(), H5F_ACC_RDONLY);
    if (h5.attrExists("end")) values.end = attribute_text(h5.openAttribute("end"));
    if (!h5.nameExists("summary")) return values;
    H5::Group group = h5.openGroup("summary");
    for (int k = 0; k < group.getNumAttrs(); ++k) {
      H5::Attribute a = group.openAttribute(static_cast<unsigned>(k));
      std::string text = attribute_text(a);
      if (a.getTypeClass() == H5T_STRING || !text.empty()) values.summary[a.getName()] = text;
    }
  } catch (const H5::Exception&) {
  }
  return values;
}

bool ended(dem::v1::JobState state) {
  return state == dem::v1::SUCCEEDED || state == dem::v1::FAILED || state == dem::v1::CANCELLED;
}

// The `end` column: how the run ended, in words a reader of the table can filter on. The
// job's state decides for runs that did not succeed (a FAILED job's file may predate its
// failure's cause, a lost worker); a succeeded run's file says which criterion stopped it.
std::string how_it_ended(const dem::v1::Job& job, const std::string& file_end) {
  switch (job.state()) {
    case dem::v1::QUEUED: return "queued";
    case dem::v1::RUNNING: return "running";
    case dem::v1::FAILED: return "failed";
    case dem::v1::CANCELLED: return "cancelled";
    case dem::v1::SUCCEEDED: break;
    default: return "unknown";
  }
  if (file_end == "steady_window_complete") return "steady";
  if (file_end == "max_time_before_steady") return "max_duration";
  if (file_end.empty()) return "no_result_file";
  return file_end;  // "duration": stop = "duration" ran the time it was given
}

// One case of a sweep: its name (and the result file's), its job, and the result file once
// it is here.
struct Entry {
  std::string name;
  dem::v1::Job job;
  fs::path result;
};

void refresh(Session& s, dem::v1::Job& job) {
  dem::v1::GetJobRequest request;
  request.set_name(job.name());
  grpc::ClientContext context;
  s.prepare(context);
  check(s.stub->GetJob(&context, request, &job), "get " + job.name(), s.server);
}

bool same_file(const fs::path& file, const std::string& sha256) {
  std::error_code ec;
  return !sha256.empty() && fs::is_regular_file(file, ec) &&
         dem::service::sha256_file(file) == sha256;
}

// The result of an ended job: the copy in `in` (a sweep's own folder) or `out` if it has the
// job's SHA-256, else downloaded into `out`. A failed or cancelled job's file (what it computed
// until it ended) is fetched too, but its absence is no error: it may have ended before
// writing one.
void collect(Session& s, Entry& e, const fs::path& in, const fs::path& out) {
  if (!ended(e.job.state()) || !e.result.empty()) return;
  const std::string file = e.name + ".h5";
  for (const fs::path& folder : {in, out}) {
    if (same_file(folder / file, e.job.result_sha256())) {
      e.result = folder / file;
      return;
    }
  }
  if (e.job.result_size() == 0 && e.job.state() != dem::v1::SUCCEEDED) return;
  try {
    fetch(s, e.job.name(), out / file);
    e.result = out / file;
  } catch (const CommandError& error) {
    if (e.job.state() == dem::v1::SUCCEEDED) throw;
    std::fprintf(stderr, "demctl: %s: no result file: %s\n", e.name.c_str(),
                 error.message.c_str());
  }
}

// Writes `text` to `path` through a temporary file and a rename, so that a reader of a table
// rewritten while a sweep runs never sees half of it.
void write_atomically(const fs::path& path, const std::string& text) {
  fs::path partial = path;
  partial += ".partial";
  {
    std::ofstream file(partial, std::ios::binary | std::ios::trunc);
    file << text;
    file.close();
    if (!file) throw CommandError{kExitCantCreate, "cannot write " + partial.string()};
  }
  std::error_code ec;
  fs::rename(partial, path, ec);
  if (ec) throw CommandError{kExitCantCreate, "cannot write " + path.string() + ": " + ec.message()};
}

// phi_max and the regime with what it is read from, computed again from the result's stored
// window fields (/profiles, /maps) by this demctl's engine, with the observables options of
// the case as submitted (the ones it leaves out take this build's defaults): how results run
// before the analysis changed are brought to the current one without running them again.
// The row says `reanalyzed` 1; a result without its fields keeps its values and says 0.
// `sets` (field path, value; observables.* only) change the case's options first, and the row
// names them (reanalysis_set).
void reanalyze(ResultAttributes& row, const Entry& e, const std::vector<Assignment>& sets) {
  row.summary["reanalyzed"] = "0";
  try {
    dem::v1::Case c = e.job.case_();
    std::string named;
    for (const Assignment& a : sets) {
      apply(c, a.path, a.value);
      named += (named.empty() ? "" : ";") + a.path + "=" + a.value;
    }
    if (!sets.empty()) row.summary["reanalysis_set"] = named;
    const dem::Scene scene = dem::service::scene_from_case(c);
    const dem::io::WindowFields w = dem::io::read_window_fields(e.result.string());
    const dem::observables::ObservablesConfig& o = scene.observables;
    const dem::observables::RegimeQuantities q = dem::observables::regime_quantities(
        w.profiles, w.maps, scene.width, o.centre_half_width, o.phi_max_average, o.regime);
    for (const dem::observables::NamedQuantity& n : dem::observables::named_quantities(q))
      row.summary[n.name] = number_text(n.value);
    row.summary["phi_max_average"] = number_text(o.phi_max_average);
    row.summary["regime"] =
        dem::observables::regime_name(dem::observables::classify(q, o.regime));
    row.summary["reanalyzed"] = "1";
  } catch (const dem::io::ResultFileError& error) {
    std::fprintf(stderr, "demctl: %s: not reanalyzed: %s\n", e.name.c_str(), error.what());
  } catch (const dem::service::CaseError& error) {
    std::fprintf(stderr, "demctl: %s: not reanalyzed: its case: %s\n", e.name.c_str(),
                 error.what());
  }
}

// summary.csv and summary.json: one row per case, ended or not (state and end say which; the
// result's columns are empty until it has ended), the case's axes and every /summary
// attribute. Returns the number of cases that ended without succeeding.
int write_tables(const std::vector<Entry>& entries, const fs::path& out,
                 const Reanalysis& reanalysis = {}) {
  std::vector<ResultAttributes> rows;
  std::set<std::string> keys;
  for (const Entry& e : entries) {
    ResultAttributes row = e.result.empty() ? ResultAttributes{} : read_result(e.result);
    if (reanalysis.on && !e.result.empty()) reanalyze(row, e, reanalysis.sets);
    for (const auto& [key, value] : row.summary) keys.insert(key);
    rows.push_back(std::move(row));
  }
  std::ostringstream csv;
  csv << "name,job,state,end,width,length,holdup,inclination_deg";
  for (const std::string& key : keys) csv << "," << csv_field(key);
  csv << "\n";
  std::ostringstream json;
  json << "[\n";
  int failed = 0;
  for (std::size_t k = 0; k < entries.size(); ++k) {
    const dem::v1::Job& job = entries[k].job;
    const dem::v1::Scene& scene = job.case_().scene();
    const std::string state = dem::v1::JobState_Name(job.state());
    const std::string end = how_it_ended(job, rows[k].end);
    failed += ended(job.state()) && job.state() != dem::v1::SUCCEEDED;
    csv << csv_field(entries[k].name) << "," << job.name() << "," << state << "," << end << ","
        << scene.width() << "," << scene.length() << "," << scene.holdup() << ","
        << scene.inclination_deg();
    for (const std::string& key : keys) {
      const auto it = rows[k].summary.find(key);
      csv << "," << (it == rows[k].summary.end() ? "" : csv_field(it->second));
    }
    csv << "\n";
    // The same row as JSON: numbers as numbers where they parse.
    json << "  {\"name\": " << json_string(entries[k].name) << ", \"job\": "
         << json_string(job.name()) << ", \"state\": " << json_string(state)
         << ", \"end\": " << json_string(end) << ", \"width\": " << scene.width()
         << ", \"length\": " << scene.length() << ", \"holdup\": " << scene.holdup()
         << ", \"inclination_deg\": " << scene.inclination_deg();
    for (const auto& [key, value] : rows[k].summary) {
      char* stop = nullptr;
      const double number = std::strtod(value.c_str(), &stop);
      const bool numeric = !value.empty() && stop && *stop == '\0' && std::isfinite(number);
      json << ", " << json_string(key) << ": " << (numeric ? value : json_string(value));
    }
    json << "}" << (k + 1 < entries.size() ? "," : "") << "\n";
  }
  json << "]\n";
  write_atomically(out / "summary.csv", csv.str());
  write_atomically(out / "summary.json", json.str());
  return failed;
}

struct Counts {
  std::size_t ended = 0, succeeded = 0, running = 0, queued = 0;
};

Counts count(const std::vector<Entry>& entries) {
  Counts c;
  for (const Entry& e : entries) {
    c.ended += ended(e.job.state());
    c.succeeded += e.job.state() == dem::v1::SUCCEEDED;
    c.running += e.job.state() == dem::v1::RUNNING;
    c.queued += e.job.state() == dem::v1::QUEUED;
  }
  return c;
}

void print_case(const Entry& e) {
  const dem::v1::Job& j = e.job;
  std::string attempt;
  if (j.attempt() > 1) attempt = "  (attempt " + std::to_string(j.attempt()) + ")";
  std::printf("%-40s %s%s%s%s\n", e.name.c_str(), dem::v1::JobState_Name(j.state()).c_str(),
              j.error().empty() ? "" : ": ", j.error().c_str(), attempt.c_str());
}

// The tables of the cases as they are now, without waiting: every ended case fetched (or found
// in `in`), the others listed with their state. Returns kExitFailed if some case ended
// without succeeding, else 0.
int tabulate_now(Session& s, std::vector<Entry>& entries, const fs::path& in,
                 const fs::path& out, const char* what, const Reanalysis& reanalysis = {}) {
  for (Entry& e : entries) {
    refresh(s, e.job);
    collect(s, e, in, out);
    print_case(e);
  }
  const int failed = write_tables(entries, out, reanalysis);
  const Counts c = count(entries);
  std::printf("%s: %zu/%zu ended (%zu SUCCEEDED, %d not), %zu running, %zu queued; tables of "
              "every case so far in %s and summary.json%s\n",
              what, c.ended, entries.size(), c.succeeded, failed, c.running, c.queued,
              (out / "summary.csv").c_str(),
              c.ended < entries.size() ? " (run it again for the rest)" : "");
  if (failed)
    std::printf("%s: a case that ended FAILED or CANCELLED runs again with "
                "demctl sweep ... --retry-failed\n", what);
  return failed ? kExitFailed : 0;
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

  std::vector<Entry> entries;
  for (const dem::v1::Case& c : cases) {
    Entry e{c.name(), submit(s, c, "sweep-" + case_digest(c), options.retry_failed), {}};
    if (options.retry_failed &&
        (e.job.state() == dem::v1::FAILED || e.job.state() == dem::v1::CANCELLED))
      // A server from before retries ignores the request's retry_failed field.
      std::fprintf(stderr,
                   "demctl: %s: the server returned %s %s again instead of a new attempt; "
                   "does it predate retries (SubmitJobRequest.retry_failed)?\n",
                   e.name.c_str(), dem::v1::JobState_Name(e.job.state()).c_str(),
                   e.job.name().c_str());
    else if (e.job.attempt() > 1 && !ended(e.job.state()))
      std::printf("%-40s attempt %u, retry of %s, %s\n", e.name.c_str(), e.job.attempt(),
                  e.job.retry_of().c_str(), dem::v1::JobState_Name(e.job.state()).c_str());
    entries.push_back(std::move(e));
  }
  {
    std::ostringstream list;
    list << "name,job\n";
    for (const Entry& e : entries) list << csv_field(e.name) << "," << e.job.name() << "\n";
    write_atomically(options.out / "jobs.csv", list.str());
  }
  std::printf("sweep: %zu cases submitted to %s (list in %s)\n", entries.size(),
              s.server.c_str(), (options.out / "jobs.csv").c_str());
  std::fflush(stdout);
  if (options.no_wait) return tabulate_now(s, entries, options.out, options.out, "sweep");

  // Follow them all by polling: a sweep is hours long, a few seconds of latency are nothing,
  // and no stream stays open per job. The tables are rewritten each time a case ends, so they
  // always cover every case ended so far.
  std::set<std::size_t> open;
  for (std::size_t k = 0; k < entries.size(); ++k) open.insert(k);
  std::string last_line;
  bool first = true;
  while (!open.empty()) {
    bool changed = first;
    first = false;
    for (auto it = open.begin(); it != open.end();) {
      Entry& e = entries[*it];
      refresh(s, e.job);
      if (!ended(e.job.state())) {
        ++it;
        continue;
      }
      print_case(e);
      collect(s, e, options.out, options.out);
      changed = true;
      it = open.erase(it);
    }
    if (changed) write_tables(entries, options.out);
    const Counts c = count(entries);
    const std::string line = std::to_string(c.ended) + "/" + std::to_string(entries.size()) +
                             " ended, " + std::to_string(c.running) + " running, " +
                             std::to_string(c.queued) + " queued";
    if (line != last_line && !open.empty()) {
      std::printf("sweep: %s\n", line.c_str());
      last_line = line;
    }
    std::fflush(stdout);
    if (!open.empty()) std::this_thread::sleep_for(std::chrono::seconds(2));
  }
  const int failed = write_tables(entries, options.out);
  std::printf("sweep: %zu cases, %d not SUCCEEDED; summary in %s and summary.json\n",
              entries.size(), failed, (options.out / "summary.csv").c_str());
  return failed ? kExitFailed : 0;
}

int run_summarize(Session& s, const SummarizeOptions& options) {
  const Reanalysis reanalysis = reanalysis_of(options);
  const fs::path list_path = options.folder / "jobs.csv";
  std::ifstream list(list_path);
  if (!list)
    throw CommandError{kExitNoInput, "cannot read " + list_path.string() +
                                         " (the list of cases demctl sweep writes in its -o "
                                         "folder)"};
  std::vector<Entry> entries;
  std::string line;
  std::getline(list, line);
  const std::vector<std::string> header = csv_fields(line);
  if (header.size() < 2 || header[0] != "name" || header[1] != "job")
    throw CommandError{kExitDataError, list_path.string() + ": line 1 is '" + line +
                                           "', expected the header 'name,job'"};
  for (int number = 2; std::getline(list, line); ++number) {
    if (line.empty() || line == "\r") continue;
    const std::vector<std::string> fields = csv_fields(line);
    if (fields.size() < 2 || fields[0].empty() || !fields[1].starts_with("jobs/"))
      throw CommandError{kExitDataError, list_path.string() + ": line " +
                                             std::to_string(number) + " is '" + line +
                                             "', expected NAME,jobs/ID"};
    // The name becomes a file name in the output folder: refuse one that would leave it.
    if (fields[0].find('/') != std::string::npos || fields[0] == "." || fields[0] == "..")
      throw CommandError{kExitDataError, list_path.string() + ": line " +
                                             std::to_string(number) + ": case name '" +
                                             fields[0] + "' is not a file name"};
    dem::v1::Job job;
    job.set_name(fields[1]);
    entries.push_back({fields[0], std::move(job), {}});
  }
  if (entries.empty())
    throw CommandError{kExitDataError, list_path.string() + " lists no cases"};
  const fs::path out = options.out.empty() ? options.folder : options.out;
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw CommandError{kExitCantCreate, "cannot create " + out.string()};
  return tabulate_now(s, entries, options.folder, out, "summarize", reanalysis);
}

}  // namespace demctl
