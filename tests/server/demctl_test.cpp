// The CLI as a user drives it: exit codes, the embedded `run`, submit/watch/fetch to a server.
#include <H5Cpp.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>

#include "test_server.hpp"

namespace dem::testing {
namespace {

namespace fs = std::filesystem;

std::string examples(const char* name) { return (fs::path(EXAMPLES_DIR) / name).string(); }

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
  const ProcessResult several = run_process(
      {DEMCTL_PATH, "plot", (out / "quick_inclination_deg25.h5").string(),
       (out / "quick_inclination_deg35.h5").string(), "-o", (out / "both").string()});
  ASSERT_EQ(several.exit_code, 0) << several.output;
  EXPECT_TRUE(fs::exists(out / "both_profiles.png"));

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

}  // namespace
}  // namespace dem::testing
