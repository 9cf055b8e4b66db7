// Helpers of the service's unit tests that look at the job store from outside: a fresh folder
// per test, and sqlite3 itself reading or changing the store behind the server's back.
#pragma once

#include <gtest/gtest.h>
#include <sqlite3.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <string>

namespace dem::service::test {

inline std::filesystem::path temp_dir(const std::string& what) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() /
      ("dem-" + what + "-" + std::to_string(getpid()) + "-" +
       std::to_string(std::chrono::steady_clock::now().time_since_epoch().count()));
  std::filesystem::create_directories(dir);
  return dir;
}

// Runs `statement` on the database at `path`; returns the first column of the first row
// (empty if there is none or it is NULL).
inline std::string sql(const std::filesystem::path& path, const std::string& statement) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* s = nullptr;
  EXPECT_EQ(sqlite3_prepare_v2(db, statement.c_str(), -1, &s, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  std::string first;
  if (sqlite3_step(s) == SQLITE_ROW && sqlite3_column_text(s, 0))
    first = reinterpret_cast<const char*>(sqlite3_column_text(s, 0));
  sqlite3_finalize(s);
  sqlite3_close(db);
  return first;
}

}  // namespace dem::service::test
