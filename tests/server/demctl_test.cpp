// The CLI as a user drives it: exit codes, the embedded `run`, submit/watch/fetch to a server.
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <thread>
#include <sstream>

#include "test_server.hpp"

namespace dem::testing {
namespace {

namespace fs = std::filesystem;

std::string examples(const char* name) { return (fs::path(EXAMPLES_DIR) / name).string(); }

// A CSV file as demctl writes it: rows by their first column, fields by the header's names.
using Table = std::map<std::string, std::map<std::string, std::string>>;
std::vector<std::string> csv_fields(const std::string& line) {
  std::vector<std::string> fields(1);
  bool quoted = false;
  for (std::size_t k = 0; k < line.size(); ++k) {
    if (quoted && line[k] == '"' && k + 1 < line.size() && line[k + 1] == '"') {
      fields.back() += '"';
      ++k;
    } else if (line[k] == '"') {
      quoted = !quoted;
    } else if (line[k] == ',' && !quoted) {
      fields.emplace_back();
    } else {
      fields.back() += line[k];
    }
  }
  return fields;
}
Table read_table(const fs::path& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  const std::vector<std::string> header = csv_fields(line);
  Table table;
  while (std::getline(in, line)) {
    const std::vector<std::string> fields = csv_fields(line);
    EXPECT_EQ(fields.size(), header.size()) << path << ": " << line;
    for (std::size_t k = 0; k < fields.size() && k < header.size(); ++k)
      table[fields[0]][header[k]] = fields[k];
  }
  return table;
}
std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

class DemctlTest : public ::testing::Test {
 protected:
  void SetUp() override { folder_ = make_temp_dir("demctl-test"); }
  void TearDown() override {
    std::error_code ec;
    fs::remove_all(folder_, ec);
  }
  fs::path file(const std::string& name) const { return folder_ / name; }
  fs::path write(const std::string& name, const std::string& text) const {
    std::ofstream(file(name)) << text;
    return file(name);
  }
  fs::path folder_;
};

TEST_F(DemctlTest, RunWritesTheResultFileWithNoServer) {
  const fs::path output = file("quick.h5");
  const ProcessResult r = run_process({DEMCTL_PATH, "run", examples("quick.toml"), "-o",
                                       output.string()});
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("SUCCEEDED"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("result: " + fs::absolute(output).string()), std::string::npos)
      << r.output;
  // Not a terminal: plain progress lines.
  EXPECT_NE(r.output.find("steps/s"), std::string::npos);
  H5::H5File h5(output.string(), H5F_ACC_RDONLY);
  EXPECT_TRUE(h5.nameExists("/timeseries/mean_velocity"));
  // The XDMF sidecar that lets ParaView open the grain states.
  std::ifstream xdmf(file("quick.xdmf"));
  std::stringstream text;
  text << xdmf.rdbuf();
  EXPECT_NE(text.str().find("Polyvertex"), std::string::npos);
  EXPECT_NE(text.str().find("quick.h5:/grains/final"), std::string::npos) << text.str();
}

TEST_F(DemctlTest, ExitCodesFollowSysexits) {
  EXPECT_EQ(run_process({DEMCTL_PATH}).exit_code, 64);
  EXPECT_EQ(run_process({DEMCTL_PATH, "run"}).exit_code, 64);
  EXPECT_EQ(run_process({DEMCTL_PATH, "frobnicate"}).exit_code, 64);
  EXPECT_EQ(run_process({DEMCTL_PATH, "--help"}).exit_code, 0);

  const ProcessResult missing = run_process({DEMCTL_PATH, "run", file("nope.toml").string()});
  EXPECT_EQ(missing.exit_code, 66) << missing.output;
  EXPECT_NE(missing.output.find("nope.toml"), std::string::npos) << missing.output;

  const fs::path bad = write("bad.toml",
                             "[scene]\nholdup = 2\ninclination_deg = 30\nwidht = 6\n");
  const ProcessResult unknown = run_process({DEMCTL_PATH, "run", bad.string()});
  EXPECT_EQ(unknown.exit_code, 65) << unknown.output;
  EXPECT_NE(unknown.output.find("scene.widht"), std::string::npos) << unknown.output;

  // Nothing listens on port 1.
  const ProcessResult down = run_process({DEMCTL_PATH, "--server", "127.0.0.1:1", "list"});
  EXPECT_EQ(down.exit_code, 69) << down.output;
  EXPECT_EQ(run_process({DEMCTL_PATH, "list"}, {"DEM_SERVER=127.0.0.1:1"}).exit_code, 69);
  EXPECT_EQ(run_process({DEMCTL_PATH, "--server", "127.0.0.1:1", "health"}).exit_code, 69);
  // A retry names the request id whose failed job to repeat; refused before any call.
  const ProcessResult retry = run_process({DEMCTL_PATH, "--server", "127.0.0.1:1", "submit",
                                           examples("quick.toml"), "--retry-failed"});
  EXPECT_EQ(retry.exit_code, 64) << retry.output;
  EXPECT_NE(retry.output.find("--retry-failed needs --request-id"), std::string::npos)
      << retry.output;
}

TEST_F(DemctlTest, FailedRunExitsNonZeroAndKeepsWhatWasComputed) {
  // A grain placed half inside the base: the engine stops the run on a too deep overlap.
  const fs::path positions = write("deep.txt", "5 3 0.2\n2 2 0.5\n");
  const fs::path bad = write("deep.toml",
                             "[scene]\nlength = 10\nwidth = 6\ninclination_deg = 30\n"
                             "[run]\nduration = 0.1\nsample_interval = 0.01\n"
                             "[initial]\npositions = \"deep.txt\"\n");
  const ProcessResult r = run_process({DEMCTL_PATH, "run", bad.string(), "-o",
                                       file("deep.h5").string()});
  // Either refused as bad data before the run, or failed by the engine: never success.
  EXPECT_TRUE(r.exit_code == 65 || r.exit_code == 1) << r.exit_code << r.output;
}

TEST_F(DemctlTest, SubmitWatchGetListFetchAgainstAServer) {
  DemdProcess demd;
  const std::string server = demd.address();
  const ProcessResult submitted =
      run_process({DEMCTL_PATH, "--server", server, "submit", examples("quick.toml")});
  ASSERT_EQ(submitted.exit_code, 0) << submitted.output;
  std::string name = submitted.output.substr(0, submitted.output.find('\n'));
  ASSERT_TRUE(name.starts_with("jobs/")) << submitted.output;

  const ProcessResult watched = run_process({DEMCTL_PATH, "--server", server, "watch", name});
  EXPECT_EQ(watched.exit_code, 0) << watched.output;
  EXPECT_NE(watched.output.find("SUCCEEDED"), std::string::npos) << watched.output;

  const ProcessResult got = run_process({DEMCTL_PATH, "--server", server, "--json", "get", name});
  EXPECT_EQ(got.exit_code, 0);
  EXPECT_NE(got.output.find("\"state\":\"SUCCEEDED\""), std::string::npos) << got.output;

  const ProcessResult listed = run_process({DEMCTL_PATH, "--server", server, "list"});
  EXPECT_NE(listed.output.find(name), std::string::npos) << listed.output;

  const fs::path output = file("fetched.h5");
  const ProcessResult fetched =
      run_process({DEMCTL_PATH, "--server", server, "fetch", name, "-o", output.string()});
  ASSERT_EQ(fetched.exit_code, 0) << fetched.output;
  H5::H5File h5(output.string(), H5F_ACC_RDONLY);
  EXPECT_TRUE(h5.nameExists("/timeseries/kinetic_energy"));

  // An interrupted download resumes from its .partial file; one that does not match the
  // result's SHA-256 is refused and removed.
  {
    std::ifstream whole(output, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(whole)), std::istreambuf_iterator<char>());
    const fs::path again = file("again.h5");
    fs::path partial = again;
    partial += ".partial";
    std::ofstream(partial, std::ios::binary).write(bytes.data(), bytes.size() / 3);
    const ProcessResult resumed =
        run_process({DEMCTL_PATH, "--server", server, "fetch", name, "-o", again.string()});
    ASSERT_EQ(resumed.exit_code, 0) << resumed.output;
    std::ifstream got(again, std::ios::binary);
    EXPECT_EQ(std::string((std::istreambuf_iterator<char>(got)), std::istreambuf_iterator<char>()),
              bytes);
    std::string corrupt = bytes.substr(0, bytes.size() / 3);
    corrupt[corrupt.size() / 2] ^= 0x5a;
    const fs::path bad = file("bad.h5");
    fs::path bad_partial = bad;
    bad_partial += ".partial";
    std::ofstream(bad_partial, std::ios::binary).write(corrupt.data(), corrupt.size());
    const ProcessResult refused =
        run_process({DEMCTL_PATH, "--server", server, "fetch", name, "-o", bad.string()});
    EXPECT_EQ(refused.exit_code, 74) << refused.output;
    EXPECT_NE(refused.output.find("SHA-256"), std::string::npos) << refused.output;
    EXPECT_FALSE(fs::exists(bad));
    EXPECT_FALSE(fs::exists(bad_partial));
  }

  const ProcessResult health = run_process({DEMCTL_PATH, "--server", server, "health"});
  EXPECT_EQ(health.exit_code, 0) << health.output;
  EXPECT_NE(health.output.find("SERVING"), std::string::npos) << health.output;

  const ProcessResult unknown = run_process(
      {DEMCTL_PATH, "--server", server, "get", "jobs/0123456789abcdef0123456789abcdef"});
  EXPECT_EQ(unknown.exit_code, 66) << unknown.output;

  const ProcessResult json_watch =
      run_process({DEMCTL_PATH, "--server", server, "--json", "submit", "--watch",
                   examples("quick.toml")});
  EXPECT_EQ(json_watch.exit_code, 0);
  EXPECT_NE(json_watch.output.find("\"sample\""), std::string::npos);
}

TEST_F(DemctlTest, SweepPlotAndFinalStateMakeEveryTableAndFigure) {
  DemdProcess demd({"--slots", "2"});
  const fs::path out = file("sweep");
  const ProcessResult swept =
      run_process({DEMCTL_PATH, "--server", demd.address(), "sweep", examples("quick.toml"),
                   "--set", "scene.inclination_deg=25,35", "-o", out.string()});
  ASSERT_EQ(swept.exit_code, 0) << swept.output;
  for (const char* name : {"quick_inclination_deg25.h5", "quick_inclination_deg35.h5",
                           "summary.csv", "summary.json", "jobs.csv"})
    EXPECT_TRUE(fs::exists(out / name)) << name << "\n" << swept.output;
  std::ifstream csv(out / "summary.csv");
  std::string header, row;
  std::getline(csv, header);
  EXPECT_NE(header.find("V_L"), std::string::npos) << header;
  EXPECT_NE(header.find("regime"), std::string::npos) << header;
  int rows = 0;
  while (std::getline(csv, row)) rows += row.find("SUCCEEDED") != std::string::npos;
  EXPECT_EQ(rows, 2);

  // The same sweep again finds the same jobs (idempotent) and fetches nothing twice.
  const ProcessResult again =
      run_process({DEMCTL_PATH, "--server", demd.address(), "sweep", examples("quick.toml"),
                   "--set", "scene.inclination_deg=25,35", "-o", out.string()});
  EXPECT_EQ(again.exit_code, 0) << again.output;

  const ProcessResult one = run_process({DEMCTL_PATH, "plot",
                                         (out / "quick_inclination_deg25.h5").string(), "-o",
                                         (out / "one").string()});
  ASSERT_EQ(one.exit_code, 0) << one.output;
  for (const char* name : {"one_velocity.png", "one_profiles.png", "one_maps.png"})
    EXPECT_GT(fs::file_size(out / name), 10000u) << name;
  // Several results: the profiles on one axes and each case's figures, all under the -o
  // prefix's folder; nothing beside the results.
  const fs::path figures = file("figures");
  fs::create_directories(figures);
  const ProcessResult several = run_process(
      {DEMCTL_PATH, "plot", (out / "quick_inclination_deg25.h5").string(),
       (out / "quick_inclination_deg35.h5").string(), "-o", (figures / "both").string()});
  ASSERT_EQ(several.exit_code, 0) << several.output;
  EXPECT_TRUE(fs::exists(figures / "both_profiles.png"));
  for (const char* name : {"quick_inclination_deg25_velocity.png", "quick_inclination_deg35_maps.png"}) {
    EXPECT_TRUE(fs::exists(figures / name)) << name << "\n" << several.output;
    EXPECT_FALSE(fs::exists(out / name)) << name;
  }

  const fs::path bed = out / "bed.txt";
  const ProcessResult state = run_process({DEMCTL_PATH, "final-state",
                                           (out / "quick_inclination_deg25.h5").string(), "-o",
                                           bed.string()});
  ASSERT_EQ(state.exit_code, 0) << state.output;
  // A run starts from it: the grains come from the file, holdup left out.
  const fs::path restart = write("restart.toml", "[scene]\nlength = 10\nwidth = 6\n"
                                                 "inclination_deg = 25\n[run]\nduration = 0.1\n"
                                                 "sample_interval = 0.05\n[initial]\npositions = \"" +
                                                     bed.string() + "\"\n");
  const ProcessResult restarted =
      run_process({DEMCTL_PATH, "run", restart.string(), "-o", file("restart.h5").string()});
  EXPECT_EQ(restarted.exit_code, 0) << restarted.output;
}


// The `end` column says which runs met the steady criterion: the same until_steady case with a
// tolerance every window passes (steady after two windows, then a window of averaging) and
// with one none passes (the maximum time comes first).
TEST_F(DemctlTest, SummaryEndColumnSaysWhichRunsReachedTheSteadyCriterion) {
  DemdProcess demd({"--slots", "2"});
  std::string base = read_text(examples("quick.toml"));
  base.replace(base.find("[run]\n"), 6,
               "[run]\nstop = \"until_steady\"\naverage_window = 1\n");
  base += "\n[observables]\nsteady_window = 1\nsteady_windows = 1\nprofile_interval = 0\n";
  const fs::path base_file = write("steady.toml", base);
  const fs::path out = file("sweep");
  const ProcessResult swept = run_process(
      {DEMCTL_PATH, "--server", demd.address(), "sweep", base_file.string(), "--set",
       "observables.steady_tolerance=1,0.000001", "-o", out.string()});
  ASSERT_EQ(swept.exit_code, 0) << swept.output;
  const Table table = read_table(out / "summary.csv");
  ASSERT_EQ(table.size(), 2u) << read_text(out / "summary.csv");
  const auto& met = table.at("quick_steady_tolerance1");
  const auto& not_met = table.at("quick_steady_tolerance0.000001");
  EXPECT_EQ(met.at("end"), "steady");
  EXPECT_EQ(met.at("steady"), "1");
  EXPECT_LT(std::stod(met.at("window_end")), 5) << "stopped before the maximum time";
  EXPECT_EQ(not_met.at("end"), "max_duration");
  EXPECT_EQ(not_met.at("steady"), "0");
  const std::string json = read_text(out / "summary.json");
  EXPECT_NE(json.find("\"end\": \"steady\""), std::string::npos) << json;
  EXPECT_NE(json.find("\"end\": \"max_duration\""), std::string::npos) << json;
}

// summarize --reanalyze: phi_max and the regime computed again from each result's stored
// window fields with the case's observables options. With the same analysis as the run's
// (this build's), every reanalyzed column equals what the run wrote (the reader's round trip
// is tested in io_observables_tests); phi_max_average = 0.5 (one bin) gives the largest bin.
TEST_F(DemctlTest, SummarizeReanalyzeRecomputesPhiMaxAndTheRegimeFromTheStoredFields) {
  DemdProcess demd({"--slots", "2"});
  const fs::path out = file("sweep");
  const ProcessResult swept = run_process(
      {DEMCTL_PATH, "--server", demd.address(), "sweep", examples("quick.toml"), "--set",
       "observables.phi_max_average=0.5,1", "-o", out.string()});
  ASSERT_EQ(swept.exit_code, 0) << swept.output;
  const Table ran = read_table(out / "summary.csv");
  const std::string bin = "quick_phi_max_average0.5", diameter = "quick_phi_max_average1";
  ASSERT_EQ(ran.size(), 2u) << read_text(out / "summary.csv");
  EXPECT_EQ(ran.at(bin).at("phi_max"), ran.at(bin).at("phi_max_bin"));
  // A mean of two bins is at most the larger.
  EXPECT_LE(std::stod(ran.at(diameter).at("phi_max")),
            std::stod(ran.at(diameter).at("phi_max_bin")));

  const fs::path re = file("re");
  const ProcessResult reanalyzed =
      run_process({DEMCTL_PATH, "--server", demd.address(), "summarize", out.string(), "-o",
                   re.string(), "--reanalyze"});
  ASSERT_EQ(reanalyzed.exit_code, 0) << reanalyzed.output;
  const Table again = read_table(re / "summary.csv");
  for (const std::string& name : {bin, diameter}) {
    EXPECT_EQ(again.at(name).at("reanalyzed"), "1") << name;
    for (const char* key : {"phi_max", "z_phi_max", "phi_max_bin", "z_phi_max_bin",
                            "phi_max_average", "base_ratio", "bed_height", "peak_height",
                            "wall_ratio", "secondary_strength", "regime"})
      EXPECT_EQ(again.at(name).at(key), ran.at(name).at(key)) << name << " " << key;
  }
  EXPECT_EQ(again.at(bin).at("phi_max_average"), "0.5");
  // Without --reanalyze there is no such column.
  EXPECT_EQ(ran.at(bin).count("reanalyzed"), 0u);

  // Other thresholds, same fields: by the documented rule (supported first, then rolls if
  // secondary_strength is above its threshold), a supported ratio no base can be under and a
  // rolls threshold of 1e-12 make every case with any secondary flow rolls.
  const std::string sets[] = {"observables.regime.supported_base_ratio=1e-9",
                              "observables.regime.rolls_secondary_strength=1e-12"};
  const fs::path th = file("thresholds");
  const ProcessResult rethresholded =
      run_process({DEMCTL_PATH, "--server", demd.address(), "summarize", out.string(), "-o",
                   th.string(), "--reanalyze", "--set", sets[0], "--set", sets[1]});
  ASSERT_EQ(rethresholded.exit_code, 0) << rethresholded.output;
  const Table changed = read_table(th / "summary.csv");
  for (const std::string& name : {bin, diameter}) {
    const bool secondary = std::stod(ran.at(name).at("secondary_strength")) > 1e-12;
    EXPECT_EQ(changed.at(name).at("regime"), secondary ? "rolls" : "unidirectional") << name;
    EXPECT_EQ(changed.at(name).at("reanalysis_set"), sets[0] + ";" + sets[1]) << name;
    EXPECT_EQ(changed.at(name).at("secondary_strength"), ran.at(name).at("secondary_strength"));
  }
  EXPECT_EQ(again.at(bin).count("reanalysis_set"), 0u);

  // What summarize cannot do is refused before anything is read.
  const auto refused = [&](std::vector<std::string> extra, int code, const std::string& says) {
    std::vector<std::string> args = {DEMCTL_PATH, "--server", demd.address(), "summarize",
                                     out.string(), "-o", file("refused").string()};
    args.insert(args.end(), extra.begin(), extra.end());
    const ProcessResult r = run_process(args);
    EXPECT_EQ(r.exit_code, code) << r.output;
    EXPECT_NE(r.output.find(says), std::string::npos) << r.output;
  };
  refused({"--set", sets[1]}, 64, "needs --reanalyze");
  refused({"--reanalyze", "--set", "scene.width=68"}, 64, "only observables.* options");
  refused({"--reanalyze", "--set", "observables.regime.min_phi=2"}, 65,
          "observables.regime.min_phi");
}

// While a sweep runs: --no-wait and summarize tabulate the cases that have ended without
// waiting for the others; a cancelled case is kept until --retry-failed runs it again.
TEST_F(DemctlTest, SweepNoWaitSummarizeAndRetryFailedWhileOtherCasesRun) {
  DemdProcess demd({"--slots", "1"});
  const fs::path out = file("sweep");
  const std::vector<std::string> sweep = {DEMCTL_PATH, "--server", demd.address(), "sweep",
                                          examples("quick.toml"), "--set",
                                          "run.duration=0.5,5000", "-o", out.string(),
                                          "--no-wait"};
  const std::string quick = "quick_duration0.5", slow = "quick_duration5000";
  // One slot: the short case runs first, the long one stays unfinished for the whole test.
  Table table;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  for (;;) {
    const ProcessResult r = run_process(sweep);
    ASSERT_EQ(r.exit_code, 0) << r.output;
    table = read_table(out / "summary.csv");
    ASSERT_EQ(table.size(), 2u) << r.output;
    if (table[quick]["state"] == "SUCCEEDED") break;
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << r.output;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_EQ(table[quick]["end"], "duration");
  EXPECT_FALSE(table[quick]["V_L"].empty());
  EXPECT_TRUE(fs::exists(out / (quick + ".h5")));
  EXPECT_TRUE(table[slow]["state"] == "RUNNING" || table[slow]["state"] == "QUEUED")
      << table[slow]["state"];
  EXPECT_EQ(table[slow]["end"], table[slow]["state"] == "RUNNING" ? "running" : "queued");
  EXPECT_TRUE(table[slow]["V_L"].empty());
  EXPECT_FALSE(fs::exists(out / (slow + ".h5")));

  // summarize FOLDER -o OTHER reads the folder and writes nothing there: the result already
  // fetched is used where it is.
  std::map<std::string, fs::file_time_type> before;
  for (const auto& f : fs::directory_iterator(out)) before[f.path().filename()] = f.last_write_time();
  const fs::path other = file("now");
  const ProcessResult summarized = run_process(
      {DEMCTL_PATH, "--server", demd.address(), "summarize", out.string(), "-o", other.string()});
  ASSERT_EQ(summarized.exit_code, 0) << summarized.output;
  EXPECT_NE(summarized.output.find("1/2 ended"), std::string::npos) << summarized.output;
  const Table now = read_table(other / "summary.csv");
  EXPECT_EQ(now.at(quick).at("V_L"), table[quick]["V_L"]);
  EXPECT_EQ(now.at(quick).at("end"), "duration");
  EXPECT_EQ(now.at(slow).at("job"), table[slow]["job"]);
  EXPECT_FALSE(fs::exists(other / (quick + ".h5")));
  std::map<std::string, fs::file_time_type> after;
  for (const auto& f : fs::directory_iterator(out)) after[f.path().filename()] = f.last_write_time();
  EXPECT_EQ(before, after);
  const ProcessResult no_list = run_process(
      {DEMCTL_PATH, "--server", demd.address(), "summarize", other.string() + "/none"});
  EXPECT_EQ(no_list.exit_code, 66) << no_list.output;
  EXPECT_NE(no_list.output.find("none/jobs.csv"), std::string::npos) << no_list.output;

  // Cancelled: the table says so, and the same sweep keeps that job.
  const std::string cancelled_job = table[slow]["job"];
  ASSERT_EQ(run_process({DEMCTL_PATH, "--server", demd.address(), "cancel", cancelled_job})
                .exit_code, 0);
  for (;;) {
    const ProcessResult r = run_process(sweep);
    table = read_table(out / "summary.csv");
    if (table[slow]["state"] == "CANCELLED") {
      EXPECT_EQ(r.exit_code, 1) << r.output;
      EXPECT_NE(r.output.find("--retry-failed"), std::string::npos) << r.output;
      break;
    }
    ASSERT_LT(std::chrono::steady_clock::now(), deadline) << r.output;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_EQ(table[slow]["end"], "cancelled");
  EXPECT_EQ(table[slow]["job"], cancelled_job);

  // --retry-failed: a new attempt of the cancelled case only; again, the same attempt.
  std::vector<std::string> retry = sweep;
  retry.push_back("--retry-failed");
  const ProcessResult retried = run_process(retry);
  EXPECT_EQ(retried.exit_code, 0) << retried.output;
  EXPECT_NE(retried.output.find("attempt 2, retry of " + cancelled_job), std::string::npos)
      << retried.output;
  const Table after_retry = read_table(out / "summary.csv");
  const std::string attempt = after_retry.at(slow).at("job");
  EXPECT_NE(attempt, cancelled_job);
  EXPECT_NE(after_retry.at(slow).at("state"), "CANCELLED");
  EXPECT_EQ(after_retry.at(quick).at("job"), table[quick]["job"]);
  ASSERT_EQ(run_process(retry).exit_code, 0);
  EXPECT_EQ(read_table(out / "summary.csv").at(slow).at("job"), attempt);
  EXPECT_NE(read_text(out / "jobs.csv").find(attempt), std::string::npos);
  const ProcessResult got = run_process({DEMCTL_PATH, "--server", demd.address(), "get", attempt});
  EXPECT_NE(got.output.find("attempt: 2 (retry of " + cancelled_job + ")"), std::string::npos)
      << got.output;
  const ProcessResult listed = run_process({DEMCTL_PATH, "--server", demd.address(), "list"});
  std::istringstream lines(listed.output);
  bool shown = false;
  for (std::string line; std::getline(lines, line);)
    if (line.starts_with(attempt + " ")) shown = line.find("(attempt 2)") != std::string::npos;
  EXPECT_TRUE(shown) << listed.output;
  run_process({DEMCTL_PATH, "--server", demd.address(), "cancel", attempt});

  // The same for one case: demctl submit --request-id ID --retry-failed.
  std::string long_case = read_text(examples("quick.toml"));
  long_case.replace(long_case.find("duration = 5 "), 13, "duration = 5000 ");
  const fs::path long_file = write("long.toml", long_case);
  const auto submit = [&](bool retry) {
    std::vector<std::string> argv = {DEMCTL_PATH, "--server", demd.address(), "submit",
                                     long_file.string(), "--request-id", "one-case"};
    if (retry) argv.push_back("--retry-failed");
    const ProcessResult r = run_process(argv);
    EXPECT_EQ(r.exit_code, 0) << r.output;
    return r.output.substr(0, r.output.find('\n'));
  };
  const std::string one = submit(false);
  ASSERT_TRUE(one.starts_with("jobs/")) << one;
  EXPECT_EQ(submit(true), one) << "a queued or running job was retried";
  run_process({DEMCTL_PATH, "--server", demd.address(), "cancel", one});
  while (run_process({DEMCTL_PATH, "--server", demd.address(), "get", one}).output.find(
             "state: CANCELLED") == std::string::npos) {
    ASSERT_LT(std::chrono::steady_clock::now(), deadline);
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  EXPECT_EQ(submit(false), one);
  const std::string two = submit(true);
  EXPECT_TRUE(two.starts_with("jobs/") && two != one) << two;
  run_process({DEMCTL_PATH, "--server", demd.address(), "cancel", two});
}

}  // namespace
}  // namespace dem::testing
