#include <cmath>
#include <filesystem>
#include <unordered_set>

#include "absl/status/status.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/progress.h"
#include "core/util/status.h"
#include "core/util/typed_id.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

absl::StatusOr<int> ParsePositive(int x) {
  if (x <= 0) return absl::InvalidArgumentError("not positive");
  return x;
}

absl::StatusOr<int> DoubleIt(int x) {
  A3D_ASSIGN_OR_RETURN(int value, ParsePositive(x));
  return 2 * value;
}

absl::Status CheckBoth(int a, int b) {
  A3D_RETURN_IF_ERROR(ParsePositive(a).status());
  A3D_RETURN_IF_ERROR(ParsePositive(b).status());
  return absl::OkStatus();
}

TEST(StatusMacros, PropagateErrorsAndValues) {
  EXPECT_EQ(*DoubleIt(4), 8);
  EXPECT_EQ(DoubleIt(-1).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(CheckBoth(1, 2).ok());
  EXPECT_FALSE(CheckBoth(1, 0).ok());
}

TEST(StatusMacros, AnnotateKeepsCodeAndPrefixesContext) {
  const absl::Status annotated = Annotate(absl::NotFoundError("x.csv missing"), "reading scan");
  EXPECT_EQ(annotated.code(), absl::StatusCode::kNotFound);
  EXPECT_EQ(annotated.message(), "reading scan: x.csv missing");
  EXPECT_TRUE(Annotate(absl::OkStatus(), "ignored").ok());
}

TEST(Progress, ReportsClampedFractionsAndCancels) {
  std::vector<double> fractions;
  bool cancel = false;
  Progress progress([&](double f, std::string_view) { fractions.push_back(f); },
                    [&] { return cancel; });
  progress.Report(0.5, "half");
  progress.Report(1.5, "over");
  EXPECT_THAT(fractions, ::testing::ElementsAre(0.5, 1.0));
  EXPECT_TRUE(progress.CheckCancelled("stage").ok());
  cancel = true;
  const absl::Status status = progress.CheckCancelled("fusion");
  EXPECT_EQ(status.code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(std::string(status.message()), HasSubstr("fusion"));
  Progress silent;  // no callbacks: reports are dropped, never cancelled
  silent.Report(0.1, "x");
  EXPECT_FALSE(silent.IsCancelled());
}

TEST(TypedId, DistinctTypesCompareAndHash) {
  const StudyId a(3), b(4);
  EXPECT_LT(a, b);
  EXPECT_TRUE(a.valid());
  EXPECT_FALSE(StudyId().valid());
  std::unordered_set<RecordingId> ids{RecordingId(1), RecordingId(1), RecordingId(2)};
  EXPECT_EQ(ids.size(), 2u);
  static_assert(!std::is_convertible_v<StudyId, RecordingId>);
}

TEST(FileIo, AtomicWriteReplacesContentAndLeavesNoTempFile) {
  testing::TempDir dir;
  const auto path = dir / "out.txt";
  ASSERT_TRUE(WriteFileAtomically(path, "first").ok());
  ASSERT_TRUE(WriteFileAtomically(path, "second").ok());
  EXPECT_EQ(*ReadFileToString(path), "second");
  int entries = 0;
  for (const auto& entry : std::filesystem::directory_iterator(dir.path())) {
    (void)entry;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
  EXPECT_EQ(ReadFileToString(dir / "missing").status().code(), absl::StatusCode::kNotFound);
  EXPECT_FALSE(WriteFileAtomically(dir / "no_such_dir" / "x", "y").ok());
}

TEST(FileIo, TruncatedGzipIsDataLoss) {
  testing::TempDir dir;
  const auto plain = dir / "plain.txt";
  testing::WriteTextFile(plain, "not compressed");
  EXPECT_EQ(*ReadGzipFileToString(plain), "not compressed");  // zlib passes plain files through
  // A gzip header followed by a cut deflate stream.
  const std::string gz_prefix("\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03\x4b\x4c\x4a", 13);
  testing::WriteTextFile(dir / "cut.gz", gz_prefix);
  const auto result = ReadGzipFileToString(dir / "cut.gz");
  EXPECT_EQ(result.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(result.status().message()), HasSubstr("cut.gz"));
}

TEST(DelimitedText, ParsesCsvTsvAndWhitespaceWithComments) {
  auto csv = DelimitedTable::Parse("a,b\n1,\"x,y\"\n2,z\n", "t.csv");
  ASSERT_TRUE(csv.ok());
  EXPECT_EQ(csv->rows().size(), 2u);
  EXPECT_EQ(csv->rows()[0].fields[1], "x,y");
  auto tsv = DelimitedTable::Parse("t\tv\n1.5\t2\n", "t.tsv");
  ASSERT_TRUE(tsv.ok());
  EXPECT_DOUBLE_EQ(*tsv->GetDouble(tsv->rows()[0], 0), 1.5);
  DelimitedTextOptions options;
  options.comment = '#';
  options.has_header = false;
  auto list = DelimitedTable::Parse("# c\n1.0 rgb/1.png\n2.0  rgb/2.png\n", "rgb.txt", options);
  ASSERT_TRUE(list.ok());
  ASSERT_EQ(list->rows().size(), 2u);
  EXPECT_EQ(list->rows()[1].line_number, 3);
  EXPECT_EQ(*list->GetString(list->rows()[1], 1), "rgb/2.png");
}

TEST(DelimitedText, ErrorsNameFileLineAndColumn) {
  auto table = DelimitedTable::Parse("time,x\n1,2\n3,abc\n", "gaze.csv");
  ASSERT_TRUE(table.ok());
  const auto bad = table->GetDouble(table->rows()[1], 1);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("gaze.csv:3"));
  EXPECT_THAT(std::string(bad.status().message()), HasSubstr("'x'"));
  const auto missing = table->RequireColumn("y");
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("missing column 'y'"));
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("time, x"));
  auto short_row = DelimitedTable::Parse("a,b,c\n1,2\n", "s.csv");
  EXPECT_THAT(std::string(short_row.status().message()), HasSubstr("s.csv:2"));
  EXPECT_THAT(std::string(short_row.status().message()), HasSubstr("'c'"));
  EXPECT_FALSE(DelimitedTable::Parse("", "empty.csv").ok());
}

TEST(DelimitedText, StrictNumberParsing) {
  EXPECT_EQ(ParseDouble("1.25"), 1.25);
  EXPECT_FALSE(ParseDouble("1.25x").has_value());
  EXPECT_FALSE(ParseDouble("").has_value());
  EXPECT_TRUE(std::isnan(*ParseDouble("nan")));
  EXPECT_EQ(ParseInt("-42"), -42);
  EXPECT_FALSE(ParseInt("4.2").has_value());
}

}  // namespace
}  // namespace a3d

#include "core/util/timing_stats.h"

namespace a3d {
namespace {

TEST(TimingStats, RateDurationAndGaps) {
  // 10 Hz with one dropped stretch of 3 samples (a 0.4 s interval) and a duplicate.
  std::vector<int64_t> t;
  for (int i = 0; i < 20; ++i) {
    if (i >= 5 && i <= 7) continue;
    t.push_back(int64_t{100'000'000} * i);
  }
  t.push_back(t.back());
  const TimingStats stats = ComputeTimingStats(t);
  EXPECT_EQ(stats.count, 18);
  EXPECT_NEAR(stats.rate_hz, 10.0, 1e-9);
  EXPECT_NEAR(stats.duration_s, 1.9, 1e-9);
  EXPECT_EQ(stats.gaps, 1);
  EXPECT_NEAR(stats.longest_gap_s, 0.4, 1e-9);
  EXPECT_EQ(stats.non_increasing, 1);
  EXPECT_EQ(ComputeTimingStats({}).count, 0);
  EXPECT_EQ(ComputeTimingStats({5}).rate_hz, 0.0);
}

}  // namespace
}  // namespace a3d

#include "core/util/text_position.h"

namespace a3d {
namespace {

TEST(TextPosition, LinesOfOffsetsAndJsonKeys) {
  const std::string text = "{\n  \"a\": {\n    \"fx\": 1\n  },\n  \"list\": [{\"fx\": 2},\n    {\"fx\": 3}]\n}\n";
  EXPECT_EQ(LineOfOffset(text, 0), 1);
  EXPECT_EQ(LineOfOffset(text, 1000), 8);
  EXPECT_EQ(LineOfJsonKey(text, {"a", "fx"}), 3);
  EXPECT_EQ(LineOfJsonKey(text, {"list", "[1]", "fx"}), 6);
  EXPECT_EQ(LineOfJsonKey(text, {"missing"}), 0);
}

}  // namespace
}  // namespace a3d
