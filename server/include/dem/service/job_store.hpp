// The durable record of a server's jobs: an SQLite database in the data folder, written in
// transactions, so that after a crash (kill -9 included) every job is known with its last
// recorded state. Samples are not stored here (they are in the result file); the job message
// is, with its latest progress at each state change and checkpoint. The job message is the
// record; `state` and `executor_state` are copies of two of its fields in columns of their
// own, for people who look at the store with sqlite3 (which jobs are pending in Slurm?).
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/v1/dem.pb.h"

struct sqlite3;

namespace dem::service {

class JobStoreError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct StoredJob {
  dem::v1::Job job;
  std::string request_id;  // empty if none
};

class JobStore {
 public:
  // Opens (creating if needed) the database; throws JobStoreError naming the path and cause.
  explicit JobStore(const std::filesystem::path& path);
  ~JobStore();
  JobStore(const JobStore&) = delete;
  JobStore& operator=(const JobStore&) = delete;

  // Counts server starts on this database (1 for the first); it makes event sequence numbers
  // of a restarted server larger than those of the run before it.
  std::uint64_t incarnation() const { return incarnation_; }

  void insert(const dem::v1::Job& job, const std::string& request_id);
  // A new attempt of the request id that `previous` (an ended job) holds: in one transaction
  // the id moves from `previous` to `job`, so that after a crash the id names exactly one of
  // them (the column is UNIQUE).
  void insert_retry(const std::string& previous, const dem::v1::Job& job,
                    const std::string& request_id);
  void update(const dem::v1::Job& job);
  // Every job, in order of submission.
  std::vector<StoredJob> load() const;

 private:
  void exec(const char* sql) const;
  bool has_column(const char* table, const char* column) const;
  sqlite3* db_ = nullptr;
  std::filesystem::path path_;
  std::uint64_t incarnation_ = 0;
};

}  // namespace dem::service
