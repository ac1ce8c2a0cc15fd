#include "core/importers/importer_util.h"

#include <cmath>

#include "core/importers/json_records.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d::importer_internal {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(NormalizedToPixelTest, CornersAreImageEdgesAndPixelCentresAreIntegers) {
  // Normalised (0, 0) is the outer corner of the top-left pixel, i.e. pixel (-0.5, -0.5).
  EXPECT_TRUE(NormalizedToPixel({0, 0}, 1920, 1080, NormalizedYOrigin::kTop)
                  .isApprox(Eigen::Vector2d(-0.5, -0.5)));
  EXPECT_TRUE(NormalizedToPixel({0.5, 0.5}, 1920, 1080, NormalizedYOrigin::kTop)
                  .isApprox(Eigen::Vector2d(959.5, 539.5)));
  // Pupil's bottom-left origin: y = 0.25 from the bottom is 0.75 from the top.
  EXPECT_TRUE(NormalizedToPixel({0.5, 0.25}, 100, 100, NormalizedYOrigin::kBottom)
                  .isApprox(Eigen::Vector2d(49.5, 74.5)));
}

TEST(ToNanosecondsTest, ConvertsUnitsAndRejectsNonFinite) {
  EXPECT_EQ(ToNanoseconds(92458.2450, TimestampUnit::kMilliseconds), 92458245000);
  EXPECT_EQ(ToNanoseconds(1.5, TimestampUnit::kSeconds), 1500000000);
  EXPECT_EQ(ToNanoseconds(484678568, TimestampUnit::kMicroseconds), 484678568000);
  EXPECT_EQ(ToNanoseconds(std::nan(""), TimestampUnit::kSeconds), std::nullopt);
  EXPECT_EQ(ToNanoseconds(1e300, TimestampUnit::kSeconds), std::nullopt);
}

TEST(MonotonicCheckTest, AllowsEqualAndNamesTheBackwardStep) {
  MonotonicCheck check("gaze_timestamp");
  EXPECT_TRUE(check.Check(3.4, "f.csv:11").ok());
  EXPECT_TRUE(check.Check(3.4, "f.csv:12").ok());
  const absl::Status status = check.Check(3.2, "f.csv:13");
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(status.message(), "f.csv:13: gaze_timestamp 3.2 is earlier than the previous 3.4");
}

TEST(CheckFiniteTest, NamesTheField) {
  EXPECT_TRUE(CheckFinite({1.0, 2.0}, "w", "gp").ok());
  EXPECT_EQ(CheckFinite({1.0, std::nan("")}, "g.gz: record 5", "data.gaze2d").message(),
            "g.gz: record 5: field data.gaze2d is NaN");
  EXPECT_THAT(CheckFinite({INFINITY}, "w", "x").message(), HasSubstr("is infinite"));
}

TEST(FrameTimestampsFromReferencesTest, InterpolatesGapsAndExtrapolatesEnds) {
  // Frames 1 and 4 referenced; 0 and 5 extrapolated at 10 fps, 2 and 3 interpolated.
  auto timestamps = FrameTimestampsFromReferences({{1, 1000}, {4, 4000}}, 6, 10.0, "t");
  ASSERT_TRUE(timestamps.ok()) << timestamps.status();
  EXPECT_THAT(*timestamps, ElementsAre(1000 - 100000000, 1000, 2000, 3000, 4000, 100004000));
}

TEST(FrameTimestampsFromReferencesTest, UsesMeanSpacingWithoutFps) {
  auto timestamps = FrameTimestampsFromReferences({{1, 100}, {3, 300}}, 0, 0.0, "t");
  ASSERT_TRUE(timestamps.ok()) << timestamps.status();
  EXPECT_THAT(*timestamps, ElementsAre(0, 100, 200, 300));
}

TEST(FrameTimestampsFromReferencesTest, RejectsOutOfRangeAndNonIncreasing) {
  EXPECT_THAT(FrameTimestampsFromReferences({{7, 1}}, 5, 25, "g.tsv").status().message(),
              HasSubstr("frame index 7 is outside the scene video's 5 frames"));
  EXPECT_EQ(FrameTimestampsFromReferences({{0, 5}, {1, 5}}, 2, 25, "g.tsv").status().code(),
            absl::StatusCode::kInvalidArgument);
}

TEST(FrameTimestampsFromRateTest, StartsAtTheGivenTime) {
  EXPECT_THAT(FrameTimestampsFromRate(3, 25.0, 7), ElementsAre(7, 40000007, 80000007));
}

TEST(JsonLinesTest, ReportsTheRecordOfAGarbledLine) {
  const absl::Status status =
      ForEachJsonLine("{\"a\":1}\n\n{\"a\":2\n", "x.gz",
                      [](const std::string&, const Json&) { return absl::OkStatus(); });
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(status.message(), HasSubstr("x.gz: record 3: invalid JSON: "));
}

TEST(JsonLinesTest, ReadsPythonNaNTokensAsNaN) {
  double value = 0;
  const absl::Status status =
      ForEachJsonLine("{\"v\":[NaN, -Infinity], \"s\":\"NaN stays text\"}", "x.gz",
                      [&](const std::string& where, const Json& record) -> absl::Status {
                        EXPECT_EQ(StringMember(record, "s"), "NaN stays text");
                        auto numbers = ReadNumbersMember(record, "v", 2, where);
                        if (!numbers.ok()) return numbers.status();
                        value = (*numbers)[0];
                        return absl::OkStatus();
                      });
  EXPECT_TRUE(status.ok()) << status;
  EXPECT_TRUE(std::isnan(value));
}

TEST(JsonLinesTest, FieldErrorsNameRecordAndField) {
  const absl::Status status = ForEachJsonLine(
      "{\"data\":{\"gaze2d\":[1]}}", "g.gz", [](const std::string& where, const Json& record) {
        return ReadNumbersMember(record["data"], "gaze2d", 2, where, "data").status();
      });
  EXPECT_THAT(status.message(), HasSubstr("g.gz: record 1: field data.gaze2d: expected 2 numbers"));
}

}  // namespace
}  // namespace a3d::importer_internal
