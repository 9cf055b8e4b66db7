// Case files: TOML and JSON onto dem.v1.Case, positions files, and the examples.
#include <google/protobuf/util/message_differencer.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <iostream>
#include <iterator>
#include <fstream>
#include <regex>
#include <sstream>

#include "case_test_util.hpp"
#include "dem/service/case.hpp"

namespace dem::service {
namespace {

using testing::expect_case_error;
using testing::TempDir;
namespace fs = std::filesystem;

const fs::path kExamples = DEM_EXAMPLES_DIR;

TEST(Examples, EveryExampleParsesAndValidates) {
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(kExamples))
    if (e.path().extension() == ".toml" || e.path().extension() == ".json")
      files.push_back(e.path());
  ASSERT_GE(files.size(), 26u) << "quick, positions_example and the 24 study cases";
  // The study's continuations (examples/study/*continued*, window300_*) start from a state
  // a sweep wrote, at an absolute path: where that file is not on this machine they are not
  // cases to validate here.
  const std::regex absent_start(R"re(\npositions\s*=\s*"(/[^"]+)")re");
  std::size_t validated = 0;
  for (const fs::path& f : files) {
    SCOPED_TRACE(f.string());
    std::ifstream in(f);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (std::smatch m; std::regex_search(text, m, absent_start) && !fs::exists(m[1].str())) {
      std::cout << "not validated: " << f.filename().string() << " continues from " << m[1]
                << ", which this machine does not hold\n";
      continue;
    }
    ++validated;
    try {
      const v1::Case c = load_case_file(f);
      const Scene s = scene_from_case(c);
      EXPECT_GT(s.grain_count, 0u);
    } catch (const std::exception& e) {
      ADD_FAILURE() << e.what();
    }
  }
  EXPECT_GE(validated, 26u) << "quick, positions_example and the 24 study cases";
}

TEST(Examples, StudyCasesAreTheStudysSweep) {
  int count = 0;
  const std::regex name(R"(w34_h(\d)_theta(\d\d)\.toml)");
  const std::map<int, std::size_t> grains = {{4, 5195}, {6, 7792}, {8, 10390}};  // physics.md
  for (const auto& e : fs::directory_iterator(kExamples / "study")) {
    std::smatch m;
    const std::string file = e.path().filename().string();
    if (!std::regex_match(file, m, name)) continue;
    SCOPED_TRACE(file);
    ++count;
    const Scene s = scene_from_case(load_case_file(e.path()));
    EXPECT_EQ(s.grain_count, grains.at(std::stoi(m[1])));
    EXPECT_NEAR(s.inclination * 180 / std::numbers::pi, std::stod(m[2]), 1e-12);
    EXPECT_EQ(s.length, 20);
    EXPECT_EQ(s.width, 34);
    EXPECT_EQ(s.dt, 1e-4);
    EXPECT_EQ(s.duration, 600);
    EXPECT_EQ(s.sample_interval, 0.1);
    // Spelled out in the file, equal to the study's materials.
    EXPECT_EQ(s.grain_grain.gamma_n_coefficient, study_grain_grain().gamma_n_coefficient);
    EXPECT_EQ(s.grain_wall.k_t, study_grain_wall().k_t);
  }
  EXPECT_EQ(count, 24);
}

TEST(Examples, QuickCaseIsSmall) {
  const Scene s = scene_from_case(load_case_file(kExamples / "quick.toml"));
  EXPECT_EQ(s.grain_count, 229u);  // round(6 * 2 * 10 * 6 / pi)
  EXPECT_EQ(std::llround(s.duration / s.dt), 50000);
}

TEST(Toml, KeysMapOntoFields) {
  const v1::Case c = parse_case_toml(R"(
name = "k"
[scene]
length = 12        # an integer for a double field
width = 7.5
holdup = 3
inclination_deg = 22.5
[run]
seed = 42
threads = 2
allow_large_dt = true
[materials.grain_wall]
tangential_law = "viscous"
)");
  EXPECT_EQ(c.name(), "k");
  EXPECT_EQ(c.scene().length(), 12.0);
  EXPECT_EQ(c.scene().width(), 7.5);
  EXPECT_EQ(c.scene().inclination_deg(), 22.5);
  EXPECT_EQ(c.run().seed(), 42u);
  EXPECT_EQ(c.run().threads(), 2u);
  EXPECT_TRUE(c.run().allow_large_dt());
  EXPECT_FALSE(c.run().has_dt());
  EXPECT_EQ(c.materials().grain_wall().tangential_law(), "viscous");
  EXPECT_FALSE(c.materials().has_grain_grain());
}

TEST(Toml, UnknownKeyNamesTheDottedPath) {
  expect_case_error([] { parse_case_toml("[run]\ndtt = 1e-4\n", "a.toml"); }, "run.dtt",
                    {"unknown key", "did you mean dt?",
                     "known keys of [run]: dt, duration, seed, sample_interval, allow_large_dt, "
                     "threads, neighbor_skin",
                     "a.toml:2:1"});
  expect_case_error([] { parse_case_toml("[materials.grain_gain]\nmu = 1\n"); },
                    "materials.grain_gain", {"known keys of [materials]: grain_grain, grain_wall"});
  expect_case_error([] { parse_case_toml("lenght = 20\n"); }, "lenght",
                    {"known keys of the top level: name, scene, run, materials, initial"});
  expect_case_error([] { parse_case_toml("[materials.grain_wall]\nzeta = 0.1\n"); },
                    "materials.grain_wall.zeta", {"known keys of [materials.grain_wall]: e_n"});
}

TEST(Toml, WrongTypeNamesFieldAndExpectedType) {
  expect_case_error([] { parse_case_toml("[scene]\nlength = \"20\"\n"); }, "scene.length",
                    {"expected a number", "found string \"20\""});
  expect_case_error([] { parse_case_toml("[run]\nthreads = 2.0\n"); }, "run.threads",
                    {"expected a non-negative integer (uint32)", "found float 2"});
  expect_case_error([] { parse_case_toml("[run]\nseed = -3\n"); }, "run.seed",
                    {"-3 is negative", "uint64"});
  expect_case_error([] { parse_case_toml("[run]\nthreads = 5000000000\n"); }, "run.threads",
                    {"does not fit", "uint32"});
  expect_case_error([] { parse_case_toml("[run]\nallow_large_dt = 1\n"); }, "run.allow_large_dt",
                    {"expected true or false"});
  expect_case_error([] { parse_case_toml("scene = 3\n"); }, "scene",
                    {"expected a table", "found integer 3"});
  expect_case_error([] { parse_case_toml("[run.dt]\nx = 1\n"); }, "run.dt",
                    {"expected a number", "found table"});
  expect_case_error([] { parse_case_toml("[initial]\ngrains = 3\n"); }, "initial.grains",
                    {"expected an array of tables"});
}

TEST(Toml, SyntaxErrorGivesSourceLineAndColumn) {
  try {
    parse_case_toml("[scene]\nlength = = 3\n", "bad.toml");
    FAIL() << "no error";
  } catch (const CaseError& e) {
    EXPECT_EQ(e.field(), "");
    EXPECT_NE(std::string(e.what()).find("bad.toml:2:"), std::string::npos) << e.what();
  }
}

TEST(Toml, GrainsAsArrayOfTables) {
  const v1::Case c = parse_case_toml(R"(
[[initial.grains]]
x = 1
y = 2
z = 0.5
[[initial.grains]]
x = 3.5
y = 2
z = 0.5
vx = -1
diameter = 0.9
)");
  ASSERT_EQ(c.initial().grains_size(), 2);
  EXPECT_EQ(c.initial().grains(0).x(), 1.0);
  EXPECT_FALSE(c.initial().grains(0).has_diameter());
  EXPECT_EQ(c.initial().grains(1).vx(), -1.0);
  EXPECT_EQ(c.initial().grains(1).diameter(), 0.9);

  const v1::Case inline_form = parse_case_toml(
      "[initial]\ngrains = [{x = 1, y = 2, z = 0.5}, {x = 3.5, y = 2, z = 0.5, "
      "vx = -1, diameter = 0.9}]\n");
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(c, inline_form));

  expect_case_error(
      [] { parse_case_toml("[[initial.grains]]\nx = 1\n[[initial.grains]]\nq = 2\n"); },
      "initial.grains[1].q", {"known keys of [[initial.grains]]: x, y, z"});
  expect_case_error([] { parse_case_toml("[initial]\ngrains = [1, 2]\n"); }, "initial.grains[0]",
                    {"expected a table"});
}

TEST(Json, EquivalentOfQuickGivesAnEqualMessage) {
  const v1::Case from_toml = load_case_file(kExamples / "quick.toml");
  const v1::Case from_json = parse_case_json(R"({
    "name": "quick",
    "scene": {"length": 10, "width": 6, "holdup": 2, "inclination_deg": 30, "polydispersity": 0},
    "run": {"dt": 1e-4, "duration": 5, "seed": "1", "sample_interval": 0.05,
            "allow_large_dt": false, "threads": 1, "neighbor_skin": 0.2},
    "initial": {"packing_fraction": 0.3},
    "materials": {
      "grain_grain": {"e_n": 0.972, "e_t": 0.25, "mu": 0.33, "k_n": 2e5,
                      "tangential_law": "history", "clip_attractive_normal": false},
      "grain_wall": {"e_n": 0.8, "e_t": 0.35, "mu": 0.596, "k_n": 200000}
    }
  })");
  std::string diff;
  google::protobuf::util::MessageDifferencer d;
  d.ReportDifferencesToString(&diff);
  EXPECT_TRUE(d.Compare(from_toml, from_json)) << diff;

  // case_to_json keeps the case file's names and reads back to the same message.
  const std::string json = case_to_json(from_toml);
  EXPECT_NE(json.find("\"inclination_deg\""), std::string::npos) << json;
  EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equals(parse_case_json(json), from_toml));
}

TEST(Json, UnknownFieldAndWrongTypeAreCaseErrors) {
  // The field is extracted from protobuf's message, whose form is protobuf's own: the checks
  // hold for the forms of 3.21 and later.
  try {
    parse_case_json(R"({"run": {"dtt": 1}})", "r.json");
    FAIL() << "no error";
  } catch (const CaseError& e) {
    EXPECT_NE(std::string(e.what()).find("dtt"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("r.json"), std::string::npos) << e.what();
    if (!e.field().empty()) {
      EXPECT_EQ(e.field(), "run.dtt");
    }
  }
  try {
    parse_case_json(R"({"scene": {"length": "long"}})");
    FAIL() << "no error";
  } catch (const CaseError& e) {
    EXPECT_NE(std::string(e.what()).find("long"), std::string::npos) << e.what();
    if (!e.field().empty()) {
      EXPECT_EQ(e.field(), "scene.length");
    }
  }
  EXPECT_THROW(parse_case_json(R"({"run": {"threads": 2.5}})"), CaseError);
  EXPECT_THROW(parse_case_json("{not json"), CaseError);
}

TEST(Files, JsonCaseFileIsReadAsJson) {
  TempDir dir;
  const auto p = dir.write("c.json", R"({"scene": {"holdup": 1, "inclination_deg": 20}})");
  EXPECT_EQ(load_case_file(p).scene().inclination_deg(), 20);
}

TEST(Files, MissingCaseFileIsCaseFileMissing) {
  const fs::path p = "/nonexistent/dir/case.toml";
  try {
    load_case_file(p);
    FAIL() << "no error";
  } catch (const CaseFileMissing& e) {
    EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos) << e.what();
  }
  TempDir dir;
  EXPECT_THROW(load_case_file(dir.path()), CaseFileMissing);  // a folder is not a case file
}

TEST(Files, PositionsFileFillsGrainsAndKeepsItsName) {
  const v1::Case c = load_case_file(kExamples / "positions_example.toml");
  EXPECT_EQ(c.initial().positions(), "positions_example.txt");
  ASSERT_EQ(c.initial().grains_size(), 4);
  EXPECT_EQ(c.initial().grains(1).x(), 1.5);
  EXPECT_EQ(c.initial().grains(1).vx(), 0.2);
  EXPECT_EQ(c.initial().grains(2).wy(), 3.0);
  EXPECT_FALSE(c.initial().grains(2).has_diameter());
  EXPECT_EQ(c.initial().grains(3).diameter(), 0.9);
  const Scene s = scene_from_case(c);
  EXPECT_EQ(s.grain_count, 4u);
  EXPECT_EQ(s.initial_grains[3].diameter, 0.9);
  EXPECT_EQ(s.initial_grains[3].velocity.z(), -0.5);
}

TEST(Files, BadLineOfPositionsFileNamesTheLine) {
  TempDir dir;
  dir.write("p.txt", "# header\n0.5 0.5 0.5\n1.5 0.5 oops\n");
  const auto c =
      dir.write("c.toml", "[scene]\ninclination_deg = 30\n[initial]\npositions = \"p.txt\"\n");
  expect_case_error([&] { load_case_file(c); }, "initial.positions:3", {"oops", "p.txt"});

  dir.write("q.txt", "0.5 0.5 0.5\n1 2\n");
  const auto c2 =
      dir.write("c2.toml", "[scene]\ninclination_deg = 30\n[initial]\npositions = \"q.txt\"\n");
  expect_case_error([&] { load_case_file(c2); }, "initial.positions:2", {"found 2"});
}

TEST(Files, MissingPositionsFileIsCaseFileMissing) {
  TempDir dir;
  const auto c =
      dir.write("c.toml", "[scene]\ninclination_deg = 30\n[initial]\npositions = \"none.txt\"\n");
  try {
    load_case_file(c);
    FAIL() << "no error";
  } catch (const CaseFileMissing& e) {
    EXPECT_NE(std::string(e.what()).find((dir.path() / "none.txt").string()), std::string::npos)
        << e.what();
  }
}

TEST(Files, PositionsAndGrainsTogetherAreRefused) {
  TempDir dir;
  dir.write("p.txt", "0.5 0.5 0.5\n");
  const auto c =
      dir.write("c.toml", "[initial]\npositions = \"p.txt\"\n[[initial.grains]]\nx = 1\n");
  expect_case_error([&] { load_case_file(c); }, "initial", {"not both"});
}

}  // namespace
}  // namespace dem::service
