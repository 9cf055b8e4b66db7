// [run] stop / average_window and [observables] of a case file, into Scene::observables.
#include <gtest/gtest.h>

#include <string>

#include "case_test_util.hpp"
#include "dem/service/case.hpp"

namespace dem::service {
namespace {

using testing::expect_case_error;

constexpr const char* kBase = "[scene]\nholdup = 4\ninclination_deg = 30\n";

Scene scene_of(const std::string& extra) {
  return scene_from_case(parse_case_toml(std::string(kBase) + extra), {});
}

TEST(Observables, DefaultsAreTheDocumentedOnes) {
  const observables::ObservablesConfig o = scene_of("").observables;
  EXPECT_EQ(o.stop, observables::StopMode::kDuration);
  EXPECT_EQ(o.average_window, 300);
  EXPECT_EQ(o.bin_height, 0.5);
  EXPECT_EQ(o.map_bin, 1);
  EXPECT_EQ(o.centre_half_width, 2);
  EXPECT_EQ(o.snapshot_interval, 0);
  EXPECT_EQ(o.profile_interval, 5);
  EXPECT_EQ(o.steady.window, 20);
  EXPECT_EQ(o.steady.tolerance, 0.01);
  EXPECT_EQ(o.steady.windows, 3u);
  EXPECT_EQ(o.block_time, 5);
  EXPECT_EQ(o.phi_max_average, 1);
}

TEST(Observables, ValuesAreMapped) {
  const observables::ObservablesConfig o = scene_of(
      "[run]\nstop = \"until_steady\"\naverage_window = 150\n"
      "[observables]\nbin_height = 0.25\nmap_bin = 2\ncentre_half_width = 3\n"
      "snapshot_interval = 10\nprofile_interval = 1\nsteady_window = 30\n"
      "steady_tolerance = 0.02\nsteady_windows = 4\nblock_time = 2\nphi_max_average = 2\n")
                                                .observables;
  EXPECT_EQ(o.stop, observables::StopMode::kUntilSteady);
  EXPECT_EQ(o.average_window, 150);
  EXPECT_EQ(o.bin_height, 0.25);
  EXPECT_EQ(o.map_bin, 2);
  EXPECT_EQ(o.centre_half_width, 3);
  EXPECT_EQ(o.snapshot_interval, 10);
  EXPECT_EQ(o.profile_interval, 1);
  EXPECT_EQ(o.steady.window, 30);
  EXPECT_EQ(o.steady.tolerance, 0.02);
  EXPECT_EQ(o.steady.windows, 4u);
  EXPECT_EQ(o.block_time, 2);
  EXPECT_EQ(o.phi_max_average, 2);
}

TEST(Observables, ErrorsNameTheFieldAndTheRange) {
  expect_case_error([] { scene_of("[run]\nstop = \"forever\"\n"); }, "run.stop",
                    {"\"forever\" is not a stop mode", "\"until_steady\""});
  expect_case_error([] { scene_of("[run]\naverage_window = 0\n"); }, "run.average_window",
                    {"allowed 0 < average_window"});
  expect_case_error([] { scene_of("[observables]\nbin_height = 0\n"); },
                    "observables.bin_height", {"allowed 0.01 <= bin_height <= 10"});
  expect_case_error([] { scene_of("[observables]\nmap_bin = 40\n"); }, "observables.map_bin",
                    {"map_bin <= 34"});
  expect_case_error([] { scene_of("[observables]\ncentre_half_width = 18\n"); },
                    "observables.centre_half_width", {"centre_half_width <= 17"});
  expect_case_error([] { scene_of("[observables]\nsnapshot_interval = 0.01\n"); },
                    "observables.snapshot_interval", {"0.1 <= snapshot_interval"});
  expect_case_error([] { scene_of("[observables]\nprofile_interval = -1\n"); },
                    "observables.profile_interval", {"0.1 <= profile_interval"});
  expect_case_error([] { scene_of("[observables]\nsteady_tolerance = 2\n"); },
                    "observables.steady_tolerance", {"steady_tolerance <= 1"});
  expect_case_error([] { scene_of("[observables]\nsteady_windows = 0\n"); },
                    "observables.steady_windows", {"1 <= steady_windows"});
  expect_case_error([] { scene_of("[observables]\nsteady_window = 0.01\n"); },
                    "observables.steady_window", {"0.1 <= steady_window"});
  expect_case_error([] { scene_of("[observables]\nblock_time = 0\n"); },
                    "observables.block_time", {"0.1 <= block_time"});
  expect_case_error([] { scene_of("[observables]\nphi_max_average = -1\n"); },
                    "observables.phi_max_average", {"0 <= phi_max_average <= 100"});
  expect_case_error([] { scene_of("[observables]\nbin = 1\n"); }, "observables.bin");
}

}  // namespace
}  // namespace dem::service
