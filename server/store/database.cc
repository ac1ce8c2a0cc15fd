#include "server/store/database.h"

#include <sqlite3.h>

#include <chrono>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::server {
namespace {

// How often a connection retries the switch to WAL while another holds the lock.
constexpr std::chrono::milliseconds kWalSwitchRetryInterval(2);

// Long SQL (a whole migration) is cut so error messages stay readable.
std::string SqlForMessage(std::string_view sql) {
  constexpr size_t kMaxChars = 300;
  while (!sql.empty() && (sql.front() == ' ' || sql.front() == '\n')) sql.remove_prefix(1);
  if (sql.size() <= kMaxChars) return std::string(sql);
  return absl::StrCat(ToAbsl(sql.substr(0, kMaxChars)), "...");
}

absl::StatusCode CodeForSqlite(int extended_code) {
  switch (extended_code) {
    case SQLITE_CONSTRAINT_UNIQUE:
    case SQLITE_CONSTRAINT_PRIMARYKEY:
    case SQLITE_CONSTRAINT_ROWID:
      return absl::StatusCode::kAlreadyExists;
    case SQLITE_CONSTRAINT_FOREIGNKEY:
      return absl::StatusCode::kFailedPrecondition;
    case SQLITE_CONSTRAINT_NOTNULL:
    case SQLITE_CONSTRAINT_CHECK:
    case SQLITE_CONSTRAINT_DATATYPE:
      return absl::StatusCode::kInvalidArgument;
    default:
      break;
  }
  switch (extended_code & 0xff) {
    case SQLITE_CONSTRAINT:
      return absl::StatusCode::kFailedPrecondition;  // triggers and other constraints
    case SQLITE_BUSY:
    case SQLITE_LOCKED:
      return absl::StatusCode::kUnavailable;  // another writer held the lock past busy_timeout
    case SQLITE_CORRUPT:
    case SQLITE_NOTADB:
      return absl::StatusCode::kDataLoss;
    case SQLITE_FULL:
      return absl::StatusCode::kResourceExhausted;
    default:
      return absl::StatusCode::kInternal;
  }
}

absl::Status SqliteError(int extended_code, std::string_view message, std::string_view sql) {
  return absl::Status(CodeForSqlite(extended_code),
                      absl::StrCat(ToAbsl(message), " (sqlite code ", extended_code,
                                   ") in SQL: ", SqlForMessage(sql)));
}

// ROLLBACK / ROLLBACK TO after a failure: its own error would hide the one that matters,
// and it fails harmlessly when SQLite has already rolled the transaction back itself.
void IgnoreRollbackStatus(const absl::Status&) {}

}  // namespace

// ------------------------------------------------------------------ Statement

Statement::~Statement() { sqlite3_finalize(statement_); }

Statement::Statement(Statement&& other) noexcept
    : statement_(std::exchange(other.statement_, nullptr)),
      bind_status_(std::move(other.bind_status_)) {}

Statement& Statement::operator=(Statement&& other) noexcept {
  if (this != &other) {
    sqlite3_finalize(statement_);
    statement_ = std::exchange(other.statement_, nullptr);
    bind_status_ = std::move(other.bind_status_);
  }
  return *this;
}

void Statement::NoteBindResult(int result_code, int index) {
  if (result_code == SQLITE_OK || !bind_status_.ok()) return;
  const absl::StatusCode code = result_code == SQLITE_TOOBIG ? absl::StatusCode::kInvalidArgument
                                                             : absl::StatusCode::kInternal;
  bind_status_ = absl::Status(code, absl::StrCat("binding parameter ", index, ": ",
                                                 sqlite3_errstr(result_code), " in SQL: ",
                                                 SqlForMessage(sqlite3_sql(statement_))));
}

Statement& Statement::Bind(int index, int64_t value) {
  NoteBindResult(sqlite3_bind_int64(statement_, index, value), index);
  return *this;
}

Statement& Statement::Bind(int index, int value) { return Bind(index, int64_t{value}); }

Statement& Statement::Bind(int index, double value) {
  NoteBindResult(sqlite3_bind_double(statement_, index, value), index);
  return *this;
}

Statement& Statement::Bind(int index, std::string_view text) {
  // A null pointer would bind NULL; an empty string_view may carry one.
  const char* data = text.data() != nullptr ? text.data() : "";
  NoteBindResult(sqlite3_bind_text64(statement_, index, data, text.size(), SQLITE_TRANSIENT,
                                     SQLITE_UTF8),
                 index);
  return *this;
}

Statement& Statement::Bind(int index, const char* text) {
  if (text == nullptr) return BindNull(index);
  return Bind(index, std::string_view(text));
}

Statement& Statement::BindBlob(int index, std::string_view bytes) {
  const char* data = bytes.data() != nullptr ? bytes.data() : "";
  NoteBindResult(sqlite3_bind_blob64(statement_, index, data, bytes.size(), SQLITE_TRANSIENT),
                 index);
  return *this;
}

Statement& Statement::BindNull(int index) {
  NoteBindResult(sqlite3_bind_null(statement_, index), index);
  return *this;
}

absl::StatusOr<bool> Statement::Step() {
  if (!bind_status_.ok()) return bind_status_;
  const int result = sqlite3_step(statement_);
  if (result == SQLITE_ROW) return true;
  if (result == SQLITE_DONE) return false;
  absl::Status status =
      SqliteError(result, sqlite3_errmsg(sqlite3_db_handle(statement_)), sqlite3_sql(statement_));
  sqlite3_reset(statement_);  // reusable afterwards, and holds no lock
  return status;
}

absl::Status Statement::Run() {
  while (true) {
    A3D_ASSIGN_OR_RETURN(const bool has_row, Step());
    if (!has_row) return absl::OkStatus();
  }
}

int64_t Statement::ColumnInt64(int col) const { return sqlite3_column_int64(statement_, col); }

double Statement::ColumnDouble(int col) const { return sqlite3_column_double(statement_, col); }

std::string Statement::ColumnText(int col) const {
  const unsigned char* text = sqlite3_column_text(statement_, col);
  if (text == nullptr) return {};
  return std::string(reinterpret_cast<const char*>(text),
                     static_cast<size_t>(sqlite3_column_bytes(statement_, col)));
}

std::string Statement::ColumnBlob(int col) const {
  const void* bytes = sqlite3_column_blob(statement_, col);
  if (bytes == nullptr) return {};
  return std::string(static_cast<const char*>(bytes),
                     static_cast<size_t>(sqlite3_column_bytes(statement_, col)));
}

bool Statement::ColumnIsNull(int col) const {
  return sqlite3_column_type(statement_, col) == SQLITE_NULL;
}

absl::Status Statement::Reset() {
  // sqlite3_reset repeats the last Step error, which Step already returned.
  sqlite3_reset(statement_);
  sqlite3_clear_bindings(statement_);
  bind_status_ = absl::OkStatus();
  return absl::OkStatus();
}

std::string Statement::sql() const {
  const char* text = statement_ != nullptr ? sqlite3_sql(statement_) : nullptr;
  return text != nullptr ? std::string(text) : std::string();
}

// ------------------------------------------------------------------ Database

absl::StatusOr<std::unique_ptr<Database>> Database::Open(
    const std::filesystem::path& file, const std::vector<std::string>& migrations,
    Options options) {
  sqlite3* db = nullptr;
  const int result = sqlite3_open_v2(
      file.c_str(), &db, SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX, nullptr);
  if (result != SQLITE_OK) {
    const std::string message = db != nullptr ? sqlite3_errmsg(db) : sqlite3_errstr(result);
    sqlite3_close_v2(db);
    return absl::Status(CodeForSqlite(result),
                        absl::StrCat(file.string(), ": cannot open database: ", message));
  }
  std::unique_ptr<Database> database(new Database(db, file));
  A3D_RETURN_IF_ERROR(Annotate(database->Configure(options), file.string()));
  A3D_RETURN_IF_ERROR(database->Migrate(migrations));
  return database;
}

Database::~Database() { sqlite3_close_v2(db_); }

absl::Status Database::Configure(const Options& options) {
  sqlite3_extended_result_codes(db_, 1);
  // Before anything that may take a lock: another process may be mid-write.
  sqlite3_busy_timeout(db_, static_cast<int>(options.busy_timeout.count()));
  // SQLite does not call the busy handler for the lock the switch to WAL takes (two
  // connections switching at once would deadlock), so a concurrent opener may get
  // SQLITE_BUSY at once: retry until busy_timeout, as the busy handler would.
  auto switch_to_wal = [&]() -> absl::StatusOr<std::string> {
    A3D_ASSIGN_OR_RETURN(Statement wal, Prepare("PRAGMA journal_mode=WAL"));
    A3D_ASSIGN_OR_RETURN(const bool has_row, wal.Step());
    return has_row ? wal.ColumnText(0) : std::string();
  };
  const auto deadline = std::chrono::steady_clock::now() + options.busy_timeout;
  absl::StatusOr<std::string> switched = switch_to_wal();
  while (!switched.ok() && switched.status().code() == absl::StatusCode::kUnavailable &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(kWalSwitchRetryInterval);
    switched = switch_to_wal();
  }
  A3D_ASSIGN_OR_RETURN(const std::string mode, std::move(switched));
  if (mode != "wal" && file_ != ":memory:") {
    return absl::FailedPreconditionError(absl::StrCat(
        "cannot switch to WAL journal mode (sqlite reports '", mode,
        "'); WAL needs a local filesystem with shared-memory support"));
  }
  // Outside any transaction: foreign_keys is a no-op inside one.
  A3D_RETURN_IF_ERROR(Execute("PRAGMA foreign_keys=ON; PRAGMA synchronous=NORMAL;"));
  A3D_ASSIGN_OR_RETURN(const int64_t foreign_keys, QueryInt64("PRAGMA foreign_keys"));
  if (foreign_keys != 1) {
    return absl::FailedPreconditionError("this SQLite build does not enforce foreign keys");
  }
  return absl::OkStatus();
}

absl::Status Database::Migrate(const std::vector<std::string>& migrations) {
  const int64_t latest = static_cast<int64_t>(migrations.size());
  while (true) {
    // The version is read inside the write transaction, so two processes opening the same
    // file at once apply each migration exactly once.
    A3D_RETURN_IF_ERROR(Annotate(Execute("BEGIN IMMEDIATE"), file_.string()));
    absl::StatusOr<int64_t> version = QueryInt64("PRAGMA user_version");
    absl::Status status = version.status();
    if (status.ok() && *version > latest) {
      status = absl::FailedPreconditionError(absl::StrCat(
          file_.string(), ": schema version ", *version,
          " is newer than this program supports (", latest, "); upgrade a3d-server"));
    }
    if (status.ok() && *version == latest) {
      schema_version_ = static_cast<int>(latest);
      return Annotate(Execute("COMMIT"), file_.string());
    }
    if (status.ok()) {
      status = Execute(migrations[static_cast<size_t>(*version)]);
      if (status.ok()) status = Execute(absl::StrCat("PRAGMA user_version = ", *version + 1));
      if (status.ok()) status = Execute("COMMIT");
      if (!status.ok()) {
        status = Annotate(status, absl::StrCat(file_.string(), ": migration ", *version,
                                               " (schema version ", *version, " -> ",
                                               *version + 1, ") failed"));
      }
    }
    if (!status.ok()) {
      IgnoreRollbackStatus(Execute("ROLLBACK"));
      return status;
    }
  }
}

absl::StatusOr<int64_t> Database::QueryInt64(std::string_view sql) {
  A3D_ASSIGN_OR_RETURN(Statement statement, Prepare(sql));
  A3D_ASSIGN_OR_RETURN(const bool has_row, statement.Step());
  if (!has_row) return absl::InternalError(absl::StrCat("no row from SQL: ", ToAbsl(sql)));
  return statement.ColumnInt64(0);
}

absl::StatusOr<Statement> Database::Prepare(std::string_view sql) {
  sqlite3_stmt* raw = nullptr;
  const char* tail = nullptr;
  const int result =
      sqlite3_prepare_v2(db_, sql.data(), static_cast<int>(sql.size()), &raw, &tail);
  if (result != SQLITE_OK) return SqliteError(result, sqlite3_errmsg(db_), sql);
  Statement statement(raw);
  if (raw == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat("no SQL statement in: '", ToAbsl(sql), "'"));
  }
  // Whatever follows must be whitespace or comments: it would otherwise be silently ignored.
  const std::string_view rest(tail, static_cast<size_t>(sql.data() + sql.size() - tail));
  sqlite3_stmt* extra = nullptr;
  sqlite3_prepare_v2(db_, rest.data(), static_cast<int>(rest.size()), &extra, nullptr);
  if (extra != nullptr) {
    sqlite3_finalize(extra);
    return absl::InvalidArgumentError(absl::StrCat(
        "Prepare takes one statement; use Execute for several: ", SqlForMessage(sql)));
  }
  return statement;
}

absl::Status Database::Execute(std::string_view sql) {
  const std::string terminated(sql);  // sqlite3_exec needs a NUL-terminated string
  char* message = nullptr;
  const int result = sqlite3_exec(db_, terminated.c_str(), nullptr, nullptr, &message);
  if (result == SQLITE_OK) return absl::OkStatus();
  absl::Status status =
      SqliteError(result, message != nullptr ? message : sqlite3_errstr(result), sql);
  sqlite3_free(message);
  return status;
}

absl::Status Database::Transaction(const std::function<absl::Status()>& body) {
  const bool nested = transaction_depth_ > 0;
  const std::string savepoint = absl::StrCat("a3d_nested_", transaction_depth_);
  A3D_RETURN_IF_ERROR(Execute(nested ? absl::StrCat("SAVEPOINT ", savepoint) : "BEGIN IMMEDIATE"));
  ++transaction_depth_;
  absl::Status status = body();
  --transaction_depth_;
  if (nested) {
    if (!status.ok()) IgnoreRollbackStatus(Execute(absl::StrCat("ROLLBACK TO ", savepoint)));
    absl::Status release = Execute(absl::StrCat("RELEASE ", savepoint));
    return status.ok() ? release : status;
  }
  if (status.ok()) status = Execute("COMMIT");
  if (!status.ok() && sqlite3_get_autocommit(db_) == 0) IgnoreRollbackStatus(Execute("ROLLBACK"));
  return status;
}

int64_t Database::LastInsertRowId() const { return sqlite3_last_insert_rowid(db_); }

int64_t Database::Changes() const { return sqlite3_changes64(db_); }

}  // namespace a3d::server
