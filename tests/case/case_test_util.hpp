// Helpers of the case tests.
#pragma once

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <random>
#include <string>

#include "dem/service/case.hpp"

namespace dem::service::testing {

// Runs f, expects a CaseError with the given field whose message holds every fragment.
inline void expect_case_error(const std::function<void()>& f, const std::string& field,
                              std::initializer_list<std::string> fragments = {}) {
  try {
    f();
  } catch (const CaseError& e) {
    EXPECT_EQ(e.field(), field) << e.what();
    for (const std::string& s : fragments)
      EXPECT_NE(std::string(e.what()).find(s), std::string::npos)
          << "missing '" << s << "' in: " << e.what();
    return;
  }
  ADD_FAILURE() << "no CaseError (expected one for " << field << ")";
}

// A fresh folder under the system's temporary folder, removed with the object.
class TempDir {
 public:
  TempDir() {
    std::random_device rd;
    path_ = std::filesystem::temp_directory_path() /
            ("dem_case_test_" + std::to_string(rd()) + std::to_string(rd()));
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path write(const std::string& name, const std::string& text) const {
    const auto p = path_ / name;
    std::ofstream(p) << text;
    return p;
  }

 private:
  std::filesystem::path path_;
};

// The smallest valid case, to which a test adds its keys.
inline const char* kMinimalToml = "[scene]\nholdup = 1\ninclination_deg = 30\n";

}  // namespace dem::service::testing
