#include <sys/stat.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "core/util/sha256.h"
#include "core/util/status.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "server/store/blob_store.h"
#include "server/store/database.h"
#include "server/store/upload_staging.h"
#include "tests/support/test_support.h"

namespace a3d::server {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

std::string Message(const absl::Status& status) { return std::string(status.message()); }

// ------------------------------------------------------------------ Database helpers

std::unique_ptr<Database> OpenOrDie(const fs::path& file, const std::vector<std::string>& migrations,
                                    Database::Options options = {}) {
  auto database = Database::Open(file, migrations, options);
  EXPECT_TRUE(database.ok()) << database.status();
  return database.ok() ? std::move(database).value() : nullptr;
}

int64_t QueryInt(Database& database, std::string_view sql) {
  auto statement = database.Prepare(sql);
  EXPECT_TRUE(statement.ok()) << statement.status();
  if (!statement.ok()) return -1;
  auto has_row = statement->Step();
  EXPECT_TRUE(has_row.ok() && *has_row) << sql;
  return statement->ColumnInt64(0);
}

std::string QueryText(Database& database, std::string_view sql) {
  auto statement = database.Prepare(sql);
  EXPECT_TRUE(statement.ok()) << statement.status();
  if (!statement.ok()) return "";
  auto has_row = statement->Step();
  EXPECT_TRUE(has_row.ok() && *has_row) << sql;
  return statement->ColumnText(0);
}

int64_t TableCount(Database& database, std::string_view table) {
  auto statement = database.Prepare("SELECT count(*) FROM sqlite_master WHERE name = ?");
  EXPECT_TRUE(statement.ok());
  statement->Bind(1, table);
  EXPECT_TRUE(statement->Step().value_or(false));
  return statement->ColumnInt64(0);
}

const std::vector<std::string> kParentChild = {
    "CREATE TABLE parent (id INTEGER PRIMARY KEY, name TEXT NOT NULL UNIQUE);",
    "CREATE TABLE child (id INTEGER PRIMARY KEY,"
    " parent_id INTEGER NOT NULL REFERENCES parent(id));",
};

absl::Status InsertParent(Database& database, std::string_view name) {
  A3D_ASSIGN_OR_RETURN(Statement statement, database.Prepare("INSERT INTO parent (name) VALUES (?)"));
  return statement.Bind(1, name).Run();
}

// ------------------------------------------------------------------ Database tests

TEST(DatabaseTest, MigrationsApplyInOrderAndAreIdempotentOnReopen) {
  testing::TempDir dir;
  std::vector<std::string> migrations = {
      "CREATE TABLE a (x INTEGER);",
      // Depends on migration 0: fails if the order were wrong.
      "ALTER TABLE a ADD COLUMN y TEXT; INSERT INTO a VALUES (1, 'one');",
  };
  {
    auto database = OpenOrDie(dir / "db.sqlite", migrations);
    ASSERT_NE(database, nullptr);
    EXPECT_EQ(database->schema_version(), 2);
    EXPECT_EQ(QueryInt(*database, "PRAGMA user_version"), 2);
    EXPECT_EQ(QueryText(*database, "SELECT y FROM a WHERE x = 1"), "one");
  }
  {
    auto database = OpenOrDie(dir / "db.sqlite", migrations);
    ASSERT_NE(database, nullptr);
    EXPECT_EQ(database->schema_version(), 2);
    EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM a"), 1);  // not re-run
  }
  migrations.push_back("INSERT INTO a VALUES (2, 'two');");
  auto database = OpenOrDie(dir / "db.sqlite", migrations);
  ASSERT_NE(database, nullptr);
  EXPECT_EQ(database->schema_version(), 3);
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM a"), 2);  // only the new one ran
}

TEST(DatabaseTest, ConcurrentOpenersApplyEachMigrationOnce) {
  testing::TempDir dir;
  // Not idempotent: a migration run twice would insert two rows (or fail on CREATE TABLE).
  const std::vector<std::string> migrations = {
      "CREATE TABLE a (x INTEGER); INSERT INTO a VALUES (1);",
      "INSERT INTO a VALUES (2);",
  };
  constexpr int kOpeners = 4;
  std::vector<absl::Status> results(kOpeners);
  std::vector<std::thread> threads;
  for (int i = 0; i < kOpeners; ++i) {
    threads.emplace_back([&, i] { results[i] = Database::Open(dir / "db.sqlite", migrations).status(); });
  }
  for (std::thread& thread : threads) thread.join();
  for (const absl::Status& status : results) EXPECT_TRUE(status.ok()) << status;
  auto database = OpenOrDie(dir / "db.sqlite", migrations);
  ASSERT_NE(database, nullptr);
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM a"), 2);
}

TEST(DatabaseTest, NewerSchemaVersionIsRefused) {
  testing::TempDir dir;
  ASSERT_NE(OpenOrDie(dir / "future.sqlite", kParentChild), nullptr);
  auto older = Database::Open(dir / "future.sqlite", {kParentChild[0]});
  ASSERT_FALSE(older.ok());
  EXPECT_EQ(older.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(Message(older.status()), HasSubstr("future.sqlite"));
  EXPECT_THAT(Message(older.status()), HasSubstr("schema version 2"));
  EXPECT_THAT(Message(older.status()), HasSubstr("supports (1)"));
}

TEST(DatabaseTest, FailingMigrationLeavesPreviousVersion) {
  testing::TempDir dir;
  const std::vector<std::string> broken = {
      "CREATE TABLE a (x INTEGER);",
      "CREATE TABLE b (y INTEGER); INSERT INTO no_such_table VALUES (1);",
  };
  auto database = Database::Open(dir / "db.sqlite", broken);
  ASSERT_FALSE(database.ok());
  EXPECT_THAT(Message(database.status()), HasSubstr("migration 1 (schema version 1 -> 2)"));
  EXPECT_THAT(Message(database.status()), HasSubstr("no_such_table"));

  auto reopened = OpenOrDie(dir / "db.sqlite", {broken[0]});
  ASSERT_NE(reopened, nullptr);
  EXPECT_EQ(reopened->schema_version(), 1);
  EXPECT_EQ(TableCount(*reopened, "a"), 1);
  EXPECT_EQ(TableCount(*reopened, "b"), 0);  // the half of migration 1 that ran was undone
}

TEST(DatabaseTest, WalForeignKeysSynchronousAndBusyTimeoutAreSet) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite", kParentChild, {.busy_timeout = std::chrono::milliseconds(1234)});
  ASSERT_NE(database, nullptr);
  EXPECT_EQ(QueryText(*database, "PRAGMA journal_mode"), "wal");
  EXPECT_EQ(QueryInt(*database, "PRAGMA foreign_keys"), 1);
  EXPECT_EQ(QueryInt(*database, "PRAGMA synchronous"), 1);  // NORMAL
  EXPECT_EQ(QueryInt(*database, "PRAGMA busy_timeout"), 1234);
}

TEST(DatabaseTest, ForeignKeysAreEnforced) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite", kParentChild);
  ASSERT_NE(database, nullptr);
  absl::Status orphan = database->Execute("INSERT INTO child (parent_id) VALUES (42)");
  EXPECT_EQ(orphan.code(), absl::StatusCode::kFailedPrecondition) << orphan;
  EXPECT_THAT(Message(orphan), HasSubstr("FOREIGN KEY constraint failed"));
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM child"), 0);

  ASSERT_TRUE(InsertParent(*database, "p").ok());
  EXPECT_TRUE(database->Execute("INSERT INTO child (parent_id) VALUES (1)").ok());
  EXPECT_EQ(database->Execute("DELETE FROM parent").code(), absl::StatusCode::kFailedPrecondition);
}

TEST(DatabaseTest, ConstraintErrorsMapToStatusCodes) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite", kParentChild);
  ASSERT_NE(database, nullptr);
  ASSERT_TRUE(InsertParent(*database, "alpha").ok());

  absl::Status duplicate = InsertParent(*database, "alpha");
  EXPECT_EQ(duplicate.code(), absl::StatusCode::kAlreadyExists) << duplicate;
  EXPECT_THAT(Message(duplicate), HasSubstr("UNIQUE constraint failed: parent.name"));
  EXPECT_THAT(Message(duplicate), HasSubstr("INSERT INTO parent"));  // the SQL

  absl::Status same_key = database->Execute("INSERT INTO parent (id, name) VALUES (1, 'beta')");
  EXPECT_EQ(same_key.code(), absl::StatusCode::kAlreadyExists) << same_key;

  absl::Status not_null = database->Execute("INSERT INTO parent (name) VALUES (NULL)");
  EXPECT_EQ(not_null.code(), absl::StatusCode::kInvalidArgument) << not_null;

  absl::Status syntax = database->Execute("INSERT INTO nowhere VALUES (1)");
  EXPECT_EQ(syntax.code(), absl::StatusCode::kInternal) << syntax;
  EXPECT_THAT(Message(syntax), HasSubstr("no such table: nowhere"));
}

TEST(DatabaseTest, WriterHoldingTheLockMakesOthersUnavailable) {
  testing::TempDir dir;
  auto first = OpenOrDie(dir / "db.sqlite", kParentChild);
  auto second = OpenOrDie(dir / "db.sqlite", kParentChild, {.busy_timeout = std::chrono::milliseconds(1)});
  ASSERT_NE(first, nullptr);
  ASSERT_NE(second, nullptr);
  absl::Status inner;
  absl::Status outer = first->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(InsertParent(*first, "held"));
    inner = second->Transaction([&] { return InsertParent(*second, "blocked"); });
    return absl::OkStatus();
  });
  EXPECT_TRUE(outer.ok()) << outer;
  EXPECT_EQ(inner.code(), absl::StatusCode::kUnavailable) << inner;
  EXPECT_EQ(QueryInt(*second, "SELECT count(*) FROM parent"), 1);  // WAL: reads see the commit
}

TEST(DatabaseTest, TransactionCommitsOrRollsBack) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite", kParentChild);
  ASSERT_NE(database, nullptr);
  absl::Status failed = database->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(InsertParent(*database, "a"));
    EXPECT_TRUE(database->in_transaction());
    return absl::AbortedError("body gave up");
  });
  EXPECT_EQ(failed.code(), absl::StatusCode::kAborted);
  EXPECT_EQ(Message(failed), "body gave up");
  EXPECT_FALSE(database->in_transaction());
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM parent"), 0);

  EXPECT_TRUE(database->Transaction([&] { return InsertParent(*database, "b"); }).ok());
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM parent"), 1);

  // A constraint error inside the body rolls back what the body did before it.
  absl::Status duplicate = database->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(InsertParent(*database, "c"));
    return InsertParent(*database, "b");
  });
  EXPECT_EQ(duplicate.code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM parent"), 1);
}

TEST(DatabaseTest, NestedTransactionsJoinTheOuterOne) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite", kParentChild);
  ASSERT_NE(database, nullptr);
  auto count = [&] { return QueryInt(*database, "SELECT count(*) FROM parent"); };

  // Inner succeeds, outer fails: everything is rolled back with the outer transaction.
  absl::Status status = database->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(InsertParent(*database, "outer"));
    A3D_RETURN_IF_ERROR(database->Transaction([&] { return InsertParent(*database, "inner"); }));
    return absl::CancelledError("outer fails");
  });
  EXPECT_EQ(status.code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(count(), 0);

  // Both succeed: both commit.
  status = database->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(InsertParent(*database, "o1"));
    return database->Transaction([&] { return InsertParent(*database, "i1"); });
  });
  EXPECT_TRUE(status.ok()) << status;
  EXPECT_EQ(count(), 2);

  // Inner fails and the outer carries on: only the inner changes are undone.
  absl::Status inner;
  status = database->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(InsertParent(*database, "o2"));
    inner = database->Transaction([&]() -> absl::Status {
      A3D_RETURN_IF_ERROR(InsertParent(*database, "i2"));
      return absl::InternalError("inner fails");
    });
    return absl::OkStatus();
  });
  EXPECT_TRUE(status.ok()) << status;
  EXPECT_EQ(inner.code(), absl::StatusCode::kInternal);
  EXPECT_EQ(count(), 3);
  EXPECT_EQ(QueryInt(*database, "SELECT count(*) FROM parent WHERE name = 'i2'"), 0);
}

TEST(DatabaseTest, StatementBindsReadsAndResets) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite",
                            {"CREATE TABLE v (i INTEGER, d REAL, t TEXT, b BLOB, n TEXT);"});
  ASSERT_NE(database, nullptr);
  auto insert = database->Prepare("INSERT INTO v VALUES (?, ?, ?, ?, ?)");
  ASSERT_TRUE(insert.ok()) << insert.status();
  const std::string blob("\0\x01\xff", 3);
  ASSERT_TRUE(insert->Bind(1, int64_t{1} << 40).Bind(2, 2.5).Bind(3, "text").BindBlob(4, blob)
                  .BindNull(5).Run().ok());
  EXPECT_EQ(database->LastInsertRowId(), 1);
  EXPECT_EQ(database->Changes(), 1);
  ASSERT_TRUE(insert->Reset().ok());
  // Reset cleared the bindings: unbound parameters are NULL.
  ASSERT_TRUE(insert->Bind(1, 7).Bind(3, std::string_view()).BindBlob(4, "").Run().ok());
  EXPECT_EQ(database->LastInsertRowId(), 2);

  auto select = database->Prepare("SELECT i, d, t, b, n FROM v ORDER BY rowid");
  ASSERT_TRUE(select.ok());
  ASSERT_TRUE(select->Step().value());
  EXPECT_EQ(select->ColumnInt64(0), int64_t{1} << 40);
  EXPECT_DOUBLE_EQ(select->ColumnDouble(1), 2.5);
  EXPECT_EQ(select->ColumnText(2), "text");
  EXPECT_EQ(select->ColumnBlob(3), blob);
  EXPECT_TRUE(select->ColumnIsNull(4));
  ASSERT_TRUE(select->Step().value());
  EXPECT_EQ(select->ColumnInt64(0), 7);
  EXPECT_TRUE(select->ColumnIsNull(1));
  EXPECT_FALSE(select->ColumnIsNull(2));  // an empty string, not NULL
  EXPECT_EQ(select->ColumnText(2), "");
  EXPECT_FALSE(select->ColumnIsNull(3));
  EXPECT_FALSE(select->Step().value());

  ASSERT_TRUE(database->Execute("UPDATE v SET n = 'x'").ok());
  EXPECT_EQ(database->Changes(), 2);

  // A bad bind index surfaces at Step, naming the parameter.
  insert->Reset().IgnoreError();
  absl::Status bad = insert->Bind(9, 1).Run();
  EXPECT_FALSE(bad.ok());
  EXPECT_THAT(Message(bad), HasSubstr("parameter 9"));
}

TEST(DatabaseTest, PrepareErrorsNameTheSql) {
  testing::TempDir dir;
  auto database = OpenOrDie(dir / "db.sqlite", kParentChild);
  ASSERT_NE(database, nullptr);
  auto typo = database->Prepare("SELEKT name FROM parent");
  ASSERT_FALSE(typo.ok());
  EXPECT_THAT(Message(typo.status()), HasSubstr("SELEKT name FROM parent"));
  EXPECT_THAT(Message(typo.status()), HasSubstr("syntax error"));

  auto two = database->Prepare("SELECT 1; SELECT 2");
  EXPECT_EQ(two.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(database->Prepare("SELECT 1; -- trailing comment\n").ok());
}

TEST(DatabaseTest, OpenErrorNamesTheFile) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "garbage.sqlite", std::string(4096, 'x'));
  auto garbage = Database::Open(dir / "garbage.sqlite", kParentChild);
  ASSERT_FALSE(garbage.ok());
  EXPECT_EQ(garbage.status().code(), absl::StatusCode::kDataLoss) << garbage.status();
  EXPECT_THAT(Message(garbage.status()), HasSubstr("garbage.sqlite"));

  auto missing_dir = Database::Open(dir / "no" / "such" / "db.sqlite", kParentChild);
  ASSERT_FALSE(missing_dir.ok());
  EXPECT_THAT(Message(missing_dir.status()), HasSubstr("db.sqlite"));
}

// ------------------------------------------------------------------ Blob store

std::unique_ptr<BlobStore> OpenStore(const fs::path& root) {
  auto store = OpenFileBlobStore(root);
  EXPECT_TRUE(store.ok()) << store.status();
  return store.ok() ? std::move(store).value() : nullptr;
}

// Deterministic bytes (a seeded LCG), large enough to need several reads.
std::string PatternBytes(size_t size, uint32_t seed) {
  std::string bytes(size, '\0');
  for (char& c : bytes) {
    seed = seed * 1664525u + 1013904223u;
    c = static_cast<char>(seed >> 24);
  }
  return bytes;
}

void FlipByte(const fs::path& file, int64_t offset) {
  fs::permissions(file, fs::perms::owner_write, fs::perm_options::add);
  std::fstream stream(file, std::ios::in | std::ios::out | std::ios::binary);
  stream.seekg(offset);
  char c = 0;
  stream.get(c);
  stream.seekp(offset);
  stream.put(static_cast<char>(c ^ 0x20));
  ASSERT_TRUE(stream.good()) << file;
}

TEST(BlobStoreTest, PutBytesAndReadBackVerified) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  auto sha = store->PutBytes("hello blob");
  ASSERT_TRUE(sha.ok()) << sha.status();
  EXPECT_EQ(*sha, Sha256Hex("hello blob"));
  EXPECT_TRUE(fs::is_regular_file(dir / "blobs" / sha->substr(0, 2) / sha->substr(2, 2) / *sha));
  EXPECT_EQ(store->Size(*sha).value(), std::optional<int64_t>(10));
  EXPECT_EQ(store->ReadAll(*sha).value(), "hello blob");
  EXPECT_EQ(store->Size(Sha256Hex("other")).value(), std::nullopt);
  EXPECT_EQ(store->Open(Sha256Hex("other"), 0).status().code(), absl::StatusCode::kNotFound);

  auto empty = store->PutBytes("");
  ASSERT_TRUE(empty.ok());
  EXPECT_EQ(store->ReadAll(*empty).value(), "");
  const BlobStore::Totals totals = store->ComputeTotals().value();
  EXPECT_EQ(totals.blobs, 2);
  EXPECT_EQ(totals.bytes, 10);
}

TEST(BlobStoreTest, PutFileMovesAVerifiedFileIn) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  const std::string content = PatternBytes(300000, 7);
  const fs::path staged = store->staging_dir() / "upload.bin";
  testing::WriteTextFile(staged, content);
  ASSERT_TRUE(store->PutFile(staged, Sha256Hex(content)).ok());
  EXPECT_FALSE(fs::exists(staged));
  EXPECT_EQ(store->ReadAll(Sha256Hex(content)).value(), content);
}

TEST(BlobStoreTest, MismatchedPutFileLeavesNothing) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  const fs::path staged = store->staging_dir() / "upload.bin";
  testing::WriteTextFile(staged, "actual content");
  const std::string expected = Sha256Hex("expected content");
  absl::Status status = store->PutFile(staged, expected);
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(Message(status), HasSubstr(expected));
  EXPECT_THAT(Message(status), HasSubstr(Sha256Hex("actual content")));
  EXPECT_FALSE(fs::exists(staged));
  EXPECT_EQ(store->Size(expected).value(), std::nullopt);
  EXPECT_EQ(store->Size(Sha256Hex("actual content")).value(), std::nullopt);
  EXPECT_EQ(store->ComputeTotals().value().blobs, 0);
  EXPECT_TRUE(fs::is_empty(store->staging_dir()));
}

TEST(BlobStoreTest, DuplicatePutIsOkAndStoresOnce) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  const std::string sha = store->PutBytes("same").value();
  EXPECT_EQ(store->PutBytes("same").value(), sha);
  const fs::path staged = store->staging_dir() / "again.bin";
  testing::WriteTextFile(staged, "same");
  EXPECT_TRUE(store->PutFile(staged, sha).ok());
  EXPECT_FALSE(fs::exists(staged));
  EXPECT_EQ(store->ComputeTotals().value().blobs, 1);
  EXPECT_EQ(store->ReadAll(sha).value(), "same");
}

TEST(BlobStoreTest, CorruptedStoreFileIsDataLossAtTheEnd) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  const std::string content = PatternBytes(3000, 11);
  const std::string sha = store->PutBytes(content).value();
  FlipByte(FileBlobPath(dir / "blobs", sha), 1234);

  auto stream = store->Open(sha, 0);
  ASSERT_TRUE(stream.ok());
  EXPECT_EQ((*stream)->Read(1000).value().size(), 1000u);
  EXPECT_EQ((*stream)->Read(1000).value().size(), 1000u);
  auto last = (*stream)->Read(1000);  // reaches the end: the hash is checked
  ASSERT_FALSE(last.ok());
  EXPECT_EQ(last.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(Message(last.status()), HasSubstr(sha));
  EXPECT_EQ((*stream)->Read(1000).status().code(), absl::StatusCode::kDataLoss);  // stays failed
  EXPECT_EQ(store->ReadAll(sha).status().code(), absl::StatusCode::kDataLoss);
}

TEST(BlobStoreTest, TruncatedStoreFileIsDataLoss) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  const std::string sha = store->PutBytes(PatternBytes(2000, 3)).value();
  auto stream = store->Open(sha, 0);
  ASSERT_TRUE(stream.ok());
  fs::resize_file(FileBlobPath(dir / "blobs", sha), 1500);  // truncated after open
  auto read = (*stream)->Read(4096);
  EXPECT_EQ(read.status().code(), absl::StatusCode::kDataLoss) << read.status();
}

TEST(BlobStoreTest, RangedReadFromOffset) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  const std::string content = PatternBytes(5000, 5);
  const std::string sha = store->PutBytes(content).value();
  auto stream = store->Open(sha, 1200);
  ASSERT_TRUE(stream.ok()) << stream.status();
  EXPECT_EQ((*stream)->size_bytes(), 5000);
  std::string read;
  while (true) {
    auto chunk = (*stream)->Read(700);
    ASSERT_TRUE(chunk.ok()) << chunk.status();
    if (chunk->empty()) break;
    EXPECT_LE(chunk->size(), 700u);
    read += *chunk;
  }
  EXPECT_EQ(read, content.substr(1200));

  auto at_end = store->Open(sha, 5000);
  ASSERT_TRUE(at_end.ok());
  EXPECT_EQ((*at_end)->Read(10).value(), "");
  EXPECT_EQ(store->Open(sha, 5001).status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_EQ(store->Open(sha, -1).status().code(), absl::StatusCode::kOutOfRange);
}

TEST(BlobStoreTest, InvalidAddressesAreRejected) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  std::string upper = Sha256Hex("x");
  for (char& c : upper) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  for (const std::string& bad : {std::string("abc"), std::string("../../etc/passwd"), upper}) {
    EXPECT_EQ(store->Size(bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(store->Open(bad, 0).status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(store->ReadAll(bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  testing::WriteTextFile(store->staging_dir() / "f", "x");
  EXPECT_EQ(store->PutFile(store->staging_dir() / "f", "abc").code(),
            absl::StatusCode::kInvalidArgument);
}

// ------------------------------------------------------------------ Upload staging

TEST(UploadStagingTest, AppendsGrowTheCommittedSize) {
  testing::TempDir dir;
  UploadStaging staging(dir / "uploads");
  ASSERT_TRUE(staging.Create("up-1").ok());
  EXPECT_EQ(staging.CommittedBytes("up-1").value(), 0);
  EXPECT_EQ(staging.Append("up-1", 0, "abc").value(), 3);
  EXPECT_EQ(staging.Append("up-1", 3, "de").value(), 5);
  EXPECT_EQ(staging.Append("up-1", 5, "").value(), 5);
  EXPECT_EQ(staging.CommittedBytes("up-1").value(), 5);
  EXPECT_EQ(testing::ReadTextFile(staging.PathOf("up-1")), "abcde");
  EXPECT_EQ(staging.Create("up-1").code(), absl::StatusCode::kAlreadyExists);
  EXPECT_EQ(staging.CommittedBytes("up-1").value(), 5);  // not truncated by the second Create
}

TEST(UploadStagingTest, ChunkAtWrongOffsetIsRefused) {
  testing::TempDir dir;
  UploadStaging staging(dir / "uploads");
  ASSERT_TRUE(staging.Create("u").ok());
  ASSERT_TRUE(staging.Append("u", 0, "12345").ok());
  for (int64_t offset : {int64_t{2}, int64_t{9}}) {
    auto result = staging.Append("u", offset, "xx");
    ASSERT_FALSE(result.ok());
    EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_EQ(Message(result.status()),
              absl::StrCat("upload u: chunk at offset ", offset, ", expected 5"));
  }
  EXPECT_EQ(testing::ReadTextFile(staging.PathOf("u")), "12345");
}

TEST(UploadStagingTest, ResumesFromANewInstanceOnTheSameRoot) {
  testing::TempDir dir;
  {
    UploadStaging staging(dir / "uploads");
    ASSERT_TRUE(staging.Create("resume_me").ok());
    ASSERT_TRUE(staging.Append("resume_me", 0, "first half,").ok());
  }
  UploadStaging restarted(dir / "uploads");
  const int64_t committed = restarted.CommittedBytes("resume_me").value();
  EXPECT_EQ(committed, 11);
  EXPECT_EQ(restarted.Append("resume_me", committed, " second half").value(), 23);
  EXPECT_EQ(testing::ReadTextFile(restarted.PathOf("resume_me")), "first half, second half");
}

TEST(UploadStagingTest, IdsAreValidatedAndUnknownUploadsNotFound) {
  testing::TempDir dir;
  UploadStaging staging(dir / "uploads");
  for (std::string_view bad : {"", "../escape", "a b", "x/y", "dot.dot"}) {
    EXPECT_EQ(staging.Create(bad).code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_EQ(staging.Append(bad, 0, "x").status().code(), absl::StatusCode::kInvalidArgument);
  }
  EXPECT_EQ(staging.Create(std::string(129, 'a')).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(staging.CommittedBytes("unknown").status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(Message(staging.CommittedBytes("unknown").status()), HasSubstr("unknown"));
  EXPECT_EQ(staging.Append("unknown", 0, "x").status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(staging.Discard("unknown").ok());

  ASSERT_TRUE(staging.Create("gone").ok());
  ASSERT_TRUE(staging.Discard("gone").ok());
  EXPECT_FALSE(fs::exists(staging.PathOf("gone")));
  EXPECT_EQ(staging.CommittedBytes("gone").status().code(), absl::StatusCode::kNotFound);
}

TEST(UploadStagingTest, RacingAppendsAtOneOffsetStoreOnlyOne) {
  testing::TempDir dir;
  UploadStaging staging(dir / "uploads");
  ASSERT_TRUE(staging.Create("race").ok());
  constexpr int kThreads = 4;
  std::atomic<int> succeeded{0};
  std::vector<std::thread> threads;
  for (int i = 0; i < kThreads; ++i) {
    threads.emplace_back([&, i] {
      if (staging.Append("race", 0, std::string(1000, static_cast<char>('a' + i))).ok()) {
        ++succeeded;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(succeeded.load(), 1);
  EXPECT_EQ(staging.CommittedBytes("race").value(), 1000);
}

TEST(UploadStagingTest, CompletedUploadMovesIntoTheBlobStore) {
  testing::TempDir dir;
  auto store = OpenStore(dir / "blobs");
  ASSERT_NE(store, nullptr);
  UploadStaging staging(store->staging_dir() / "uploads");
  const std::string content = PatternBytes(10000, 9);
  ASSERT_TRUE(staging.Create("whole").ok());
  for (size_t offset = 0; offset < content.size(); offset += 4096) {
    ASSERT_TRUE(staging.Append("whole", static_cast<int64_t>(offset),
                               std::string_view(content).substr(offset, 4096)).ok());
  }
  ASSERT_TRUE(store->PutFile(staging.PathOf("whole"), Sha256Hex(content)).ok());
  EXPECT_EQ(staging.CommittedBytes("whole").status().code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(store->ReadAll(Sha256Hex(content)).value(), content);
  // The staging subtree is not counted as blobs.
  EXPECT_EQ(store->ComputeTotals().value().blobs, 1);
}

}  // namespace
}  // namespace a3d::server
