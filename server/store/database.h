#pragma once
// SQLite behind a small RAII API: one connection (Database) and its prepared statements
// (Statement). SQLite itself stays in database.cc. Errors carry sqlite's message and the SQL;
// constraint violations map to codes the service layer can pass on (see Database).

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

struct sqlite3;
struct sqlite3_stmt;

namespace a3d::server {

class Database;

// Database::Options (declared outside the class so it can be a default argument there).
struct DatabaseOptions {
  std::chrono::milliseconds busy_timeout{5000};  // how long to wait for another writer
};

// A prepared statement; move-only, finalized on destruction. Made by Database::Prepare and
// used on that database's thread of control only.
class Statement {
 public:
  ~Statement();
  Statement(Statement&& other) noexcept;
  Statement& operator=(Statement&& other) noexcept;
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  // 1-based parameter indices like sqlite3_bind_*. A failed bind (index out of range, ...)
  // is remembered and returned by the next Step()/Run(), so binds chain without checks.
  Statement& Bind(int index, int64_t value);
  Statement& Bind(int index, int value);
  Statement& Bind(int index, double value);
  Statement& Bind(int index, std::string_view text);
  Statement& Bind(int index, const char* text);  // nullptr binds NULL
  Statement& BindBlob(int index, std::string_view bytes);
  Statement& BindNull(int index);

  // true: a row is available through Column*(); false: the statement is done.
  absl::StatusOr<bool> Step();
  // Steps until done (rows, if any, are discarded).
  absl::Status Run();

  // 0-based column indices of the current row. NULL reads as 0 / "" (use ColumnIsNull).
  int64_t ColumnInt64(int col) const;
  double ColumnDouble(int col) const;
  std::string ColumnText(int col) const;
  std::string ColumnBlob(int col) const;
  bool ColumnIsNull(int col) const;

  // Resets the statement and clears its bindings (and any remembered bind error) for reuse.
  absl::Status Reset();

  // The SQL text the statement was prepared from.
  std::string sql() const;

 private:
  friend class Database;
  explicit Statement(sqlite3_stmt* statement) : statement_(statement) {}
  void NoteBindResult(int result_code, int index);

  sqlite3_stmt* statement_ = nullptr;
  absl::Status bind_status_;
};

// One SQLite connection. NOT thread-safe: the caller serializes use (one mutex per
// Database, or one Database per thread; WAL lets connections in other threads or processes
// read while one writes).
//
// Error codes: a UNIQUE / PRIMARY KEY violation is AlreadyExists, a FOREIGN KEY violation is
// FailedPrecondition, a NOT NULL / CHECK violation is InvalidArgument, SQLITE_BUSY / LOCKED
// (busy_timeout elapsed) is Unavailable, anything else Internal. Messages hold sqlite's text.
class Database {
 public:
  using Options = DatabaseOptions;

  // Opens or creates `file`; sets journal_mode=WAL, foreign_keys=ON, busy_timeout,
  // synchronous=NORMAL; then applies forward migrations: migrations[i] takes the schema from
  // version i to i+1 (version kept in PRAGMA user_version), each in its own transaction
  // together with the version bump. A file whose version is newer than migrations.size()
  // is refused (FailedPrecondition naming the file and both versions). A failing migration
  // leaves the file at the previous version and the error names the migration number.
  // Concurrent openers are safe: each migration re-reads the version inside its transaction.
  // Migrations therefore must not BEGIN/COMMIT themselves (PRAGMA foreign_keys is a no-op
  // inside them; foreign keys stay enforced while they run).
  static absl::StatusOr<std::unique_ptr<Database>> Open(const std::filesystem::path& file,
                                                        const std::vector<std::string>& migrations,
                                                        Options options = {});
  ~Database();
  Database(const Database&) = delete;
  Database& operator=(const Database&) = delete;

  // Exactly one statement (trailing whitespace / ';' allowed). Errors include the SQL and
  // sqlite's message.
  absl::StatusOr<Statement> Prepare(std::string_view sql);
  // One or more statements, no parameters.
  absl::Status Execute(std::string_view sql);

  // BEGIN IMMEDIATE ... COMMIT; ROLLBACK when body returns an error (which is returned).
  // Nested calls join the outer transaction (committed or rolled back with it); a nested
  // body that fails undoes only its own changes (a SAVEPOINT) before its error is returned.
  absl::Status Transaction(const std::function<absl::Status()>& body);
  bool in_transaction() const { return transaction_depth_ > 0; }

  int64_t LastInsertRowId() const;
  int64_t Changes() const;  // rows changed by the last INSERT / UPDATE / DELETE
  int schema_version() const { return schema_version_; }
  const std::filesystem::path& file() const { return file_; }

 private:
  Database(sqlite3* db, std::filesystem::path file) : db_(db), file_(std::move(file)) {}
  absl::Status Configure(const Options& options);
  absl::Status Migrate(const std::vector<std::string>& migrations);
  absl::StatusOr<int64_t> QueryInt64(std::string_view sql);

  sqlite3* db_;
  std::filesystem::path file_;
  int schema_version_ = 0;
  int transaction_depth_ = 0;
};

}  // namespace a3d::server
