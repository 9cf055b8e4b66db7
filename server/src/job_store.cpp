#include "dem/service/job_store.hpp"

#include <sqlite3.h>

namespace dem::service {
namespace {

// A prepared statement that finalizes itself.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql, const std::filesystem::path& path) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &statement_, nullptr) != SQLITE_OK)
      throw JobStoreError("job store " + path.string() + ": " + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(statement_); }
  sqlite3_stmt* get() { return statement_; }
  void bind(int index, const std::string& text) {
    sqlite3_bind_text(statement_, index, text.data(), static_cast<int>(text.size()),
                      SQLITE_TRANSIENT);
  }
  void bind_blob(int index, const std::string& bytes) {
    sqlite3_bind_blob(statement_, index, bytes.data(), static_cast<int>(bytes.size()),
                      SQLITE_TRANSIENT);
  }
  void bind(int index, std::int64_t value) { sqlite3_bind_int64(statement_, index, value); }
  void bind_null(int index) { sqlite3_bind_null(statement_, index); }
  // Steps a statement that returns no rows.
  void run(const std::filesystem::path& path) {
    if (sqlite3_step(statement_) != SQLITE_DONE)
      throw JobStoreError("job store " + path.string() + ": " + sqlite3_errmsg(db_));
  }

 private:
  sqlite3* db_;
  sqlite3_stmt* statement_ = nullptr;
};

std::string serialize(const dem::v1::Job& job) {
  std::string bytes;
  if (!job.SerializeToString(&bytes)) throw JobStoreError("cannot serialize " + job.name());
  return bytes;
}

}  // namespace

JobStore::JobStore(const std::filesystem::path& path) : path_(path) {
  if (sqlite3_open_v2(path.c_str(), &db_, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE,
                      nullptr) != SQLITE_OK) {
    const std::string cause = db_ ? sqlite3_errmsg(db_) : "out of memory";
    sqlite3_close(db_);
    db_ = nullptr;
    throw JobStoreError("cannot open the job store " + path.string() + ": " + cause);
  }
  sqlite3_busy_timeout(db_, 5000);
  // WAL with synchronous=FULL: a committed transaction survives a crash of the process and of
  // the machine; readers never block the writer.
  exec("PRAGMA journal_mode=WAL");
  exec("PRAGMA synchronous=FULL");
  exec(
      "CREATE TABLE IF NOT EXISTS jobs ("
      "  seq INTEGER PRIMARY KEY AUTOINCREMENT,"
      "  name TEXT NOT NULL UNIQUE,"
      "  request_id TEXT UNIQUE,"
      "  state INTEGER NOT NULL,"
      "  executor_state TEXT NOT NULL DEFAULT '',"
      "  job BLOB NOT NULL)");
  // A store made before executor_state was a column: add it. Its rows keep '' until their
  // next update, which is right: their jobs have no executor state recorded.
  if (!has_column("jobs", "executor_state"))
    exec("ALTER TABLE jobs ADD COLUMN executor_state TEXT NOT NULL DEFAULT ''");
  exec("CREATE TABLE IF NOT EXISTS server (key TEXT PRIMARY KEY, value INTEGER NOT NULL)");
  exec("BEGIN IMMEDIATE");
  exec("INSERT INTO server(key, value) VALUES('incarnation', 1) "
       "ON CONFLICT(key) DO UPDATE SET value = value + 1");
  {
    Statement s(db_, "SELECT value FROM server WHERE key = 'incarnation'", path_);
    if (sqlite3_step(s.get()) == SQLITE_ROW) incarnation_ = sqlite3_column_int64(s.get(), 0);
  }
  exec("COMMIT");
}

JobStore::~JobStore() { sqlite3_close(db_); }

void JobStore::exec(const char* sql) const {
  char* message = nullptr;
  if (sqlite3_exec(db_, sql, nullptr, nullptr, &message) != SQLITE_OK) {
    const std::string cause = message ? message : "unknown error";
    sqlite3_free(message);
    throw JobStoreError("job store " + path_.string() + ": " + cause);
  }
}

bool JobStore::has_column(const char* table, const char* column) const {
  Statement s(db_, (std::string("PRAGMA table_info(") + table + ")").c_str(), path_);
  while (sqlite3_step(s.get()) == SQLITE_ROW) {
    const unsigned char* name = sqlite3_column_text(s.get(), 1);
    if (name && std::string(reinterpret_cast<const char*>(name)) == column) return true;
  }
  return false;
}

void JobStore::insert(const dem::v1::Job& job, const std::string& request_id) {
  Statement s(db_,
              "INSERT INTO jobs(name, request_id, state, executor_state, job) "
              "VALUES(?, ?, ?, ?, ?)",
              path_);
  s.bind(1, job.name());
  if (request_id.empty())
    s.bind_null(2);
  else
    s.bind(2, request_id);
  s.bind(3, static_cast<std::int64_t>(job.state()));
  s.bind(4, job.executor_state());
  s.bind_blob(5, serialize(job));
  s.run(path_);
}

void JobStore::insert_retry(const std::string& previous, const dem::v1::Job& job,
                            const std::string& request_id) {
  exec("BEGIN IMMEDIATE");
  try {
    Statement release(db_, "UPDATE jobs SET request_id = NULL WHERE name = ? AND request_id = ?",
                      path_);
    release.bind(1, previous);
    release.bind(2, request_id);
    release.run(path_);
    if (sqlite3_changes(db_) != 1)
      throw JobStoreError("job store " + path_.string() + ": request id " + request_id +
                          " is not held by " + previous + "; not retried");
    insert(job, request_id);
    exec("COMMIT");
  } catch (...) {
    exec("ROLLBACK");
    throw;
  }
}

void JobStore::update(const dem::v1::Job& job) {
  Statement s(db_, "UPDATE jobs SET state = ?, executor_state = ?, job = ? WHERE name = ?",
              path_);
  s.bind(1, static_cast<std::int64_t>(job.state()));
  s.bind(2, job.executor_state());
  s.bind_blob(3, serialize(job));
  s.bind(4, job.name());
  s.run(path_);
}

std::vector<StoredJob> JobStore::load() const {
  Statement s(db_, "SELECT job, request_id FROM jobs ORDER BY seq", path_);
  std::vector<StoredJob> jobs;
  int rc;
  while ((rc = sqlite3_step(s.get())) == SQLITE_ROW) {
    StoredJob stored;
    const void* blob = sqlite3_column_blob(s.get(), 0);
    const int size = sqlite3_column_bytes(s.get(), 0);
    if (!stored.job.ParseFromArray(blob, size))
      throw JobStoreError("job store " + path_.string() + ": a job record does not parse");
    if (const unsigned char* id = sqlite3_column_text(s.get(), 1))
      stored.request_id = reinterpret_cast<const char*>(id);
    jobs.push_back(std::move(stored));
  }
  if (rc != SQLITE_DONE)
    throw JobStoreError("job store " + path_.string() + ": " + sqlite3_errmsg(db_));
  return jobs;
}

}  // namespace dem::service
