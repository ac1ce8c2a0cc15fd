#include "core/eval/aoi_stats.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using testing::TempDir;
using testing::WriteTextFile;

constexpr GazeEventType kFix = GazeEventType::kFixation;
constexpr GazeEventType kSac = GazeEventType::kSaccade;
constexpr GazeEventType kBlink = GazeEventType::kBlink;

// Samples every 10 ms with the given ROI ids and events.
std::vector<AoiSample> Every10Ms(const std::vector<std::pair<int, GazeEventType>>& roi_event) {
  std::vector<AoiSample> samples;
  for (size_t i = 0; i < roi_event.size(); ++i) {
    samples.push_back({static_cast<int64_t>(i) * 10'000'000, roi_event[i].first, roi_event[i].second});
  }
  return samples;
}

// Hand-computed (see the comments): bridged 1-sample gaps, a 2-sample gap ending a dwell,
// a dwell under 35 ms dropped, a blink that neither hits nor ends a dwell, the last dwell
// closed with the median interval.
TEST(ComputeAoiStatsTest, HandComputedSequence) {
  const std::vector<AoiSample> samples = Every10Ms({
      {-1, kSac},                                        // 0
      {1, kFix}, {1, kFix}, {1, kFix}, {-1, kFix},       // 1-4: gap at 4 bridged
      {1, kFix}, {1, kSac},                              // 5-6: dwell 1..6 = 10..70 ms: 60 ms
      {-1, kSac}, {-1, kSac},                            // 7-8: 2-sample gap ends it
      {1, kFix}, {1, kFix},                              // 9-10: 90..110 ms = 20 ms, dropped
      {2, kSac}, {2, kFix}, {2, kFix}, {2, kFix},        // 11-14
      {2, kBlink},                                       // 15: blink, not a hit
      {2, kFix}, {2, kFix}});                            // 16-17: ends 170 + 10 ms
  const ParticipantAoiStats stats = ComputeAoiStats(samples).value();
  ASSERT_EQ(stats.size(), 2u);
  const RoiAoiStats& roi1 = stats.at(1);
  EXPECT_EQ(roi1.hit_samples, 7);
  EXPECT_EQ(roi1.fixation_count, 2);  // runs 1-5 (majority ROI 1) and 9-10
  EXPECT_THAT(roi1.dwell_times_ms, ElementsAre(60.0));
  EXPECT_EQ(roi1.dwell_count, 1);
  EXPECT_DOUBLE_EQ(roi1.total_dwell_ms, 60.0);
  EXPECT_DOUBLE_EQ(*roi1.first_fixation_ms, 10.0);
  const RoiAoiStats& roi2 = stats.at(2);
  EXPECT_EQ(roi2.hit_samples, 6);
  EXPECT_EQ(roi2.fixation_count, 2);  // runs 12-14 and 16-17 (the blink splits them)
  EXPECT_THAT(roi2.dwell_times_ms, ElementsAre(70.0));  // 110 .. 180 ms
  EXPECT_DOUBLE_EQ(*roi2.first_fixation_ms, 120.0);
}

TEST(ComputeAoiStatsTest, DwellOfExactly35MsIsKeptAndShorterDropped) {
  // ROI 1's one sample lasts until the next, 35 ms (kept); ROI 2's lasts 34 ms (dropped).
  std::vector<AoiSample> samples = {{0, 1, kSac}, {35'000'000, -1, kSac}, {70'000'000, -1, kSac},
                                    {105'000'000, 2, kSac}, {139'000'000, -1, kSac}};
  const ParticipantAoiStats stats = ComputeAoiStats(samples).value();
  EXPECT_THAT(stats.at(1).dwell_times_ms, ElementsAre(35.0));
  EXPECT_TRUE(stats.at(2).dwell_times_ms.empty());
  EXPECT_EQ(stats.at(2).hit_samples, 1);
  EXPECT_FALSE(stats.at(1).first_fixation_ms.has_value());
}

TEST(ComputeAoiStatsTest, FixationGoesToTheMajorityRoiTiesToTheFirstHit) {
  // Run 0-3: ROI 2 twice, ROI 1 twice, ROI 2 hit first -> ROI 2. Run 5-7: mostly nothing.
  const std::vector<AoiSample> samples = Every10Ms({{2, kFix}, {1, kFix}, {1, kFix}, {2, kFix},
                                                    {-1, kSac},
                                                    {-1, kFix}, {-1, kFix}, {1, kFix}});
  const ParticipantAoiStats stats = ComputeAoiStats(samples).value();
  EXPECT_EQ(stats.at(2).fixation_count, 1);
  EXPECT_DOUBLE_EQ(*stats.at(2).first_fixation_ms, 0.0);
  EXPECT_EQ(stats.at(1).fixation_count, 0);
  EXPECT_FALSE(stats.at(1).first_fixation_ms.has_value());
}

TEST(ComputeAoiStatsTest, LargerBridgedGapOption) {
  const std::vector<AoiSample> samples =
      Every10Ms({{1, kSac}, {1, kSac}, {-1, kSac}, {-1, kSac}, {1, kSac}, {1, kSac}, {-1, kSac}});
  EXPECT_THAT(ComputeAoiStats(samples).value().at(1).dwell_times_ms, ElementsAre());  // 20+20 ms
  AoiStatsOptions options;
  options.max_bridged_gap_samples = 2;
  EXPECT_THAT(ComputeAoiStats(samples, options).value().at(1).dwell_times_ms, ElementsAre(60.0));
}

TEST(ComputeAoiStatsTest, EmptyInputAndBadInput) {
  EXPECT_TRUE(ComputeAoiStats({}).value().empty());
  const absl::StatusOr<ParticipantAoiStats> backwards =
      ComputeAoiStats({{20, 1, kFix}, {10, 1, kFix}});
  ASSERT_FALSE(backwards.ok());
  EXPECT_THAT(std::string(backwards.status().message()), HasSubstr("AOI sample 1"));
  AoiStatsOptions options;
  options.min_dwell_ms = -1;
  EXPECT_FALSE(ComputeAoiStats({}, options).ok());
}

TEST(GazeEventTypeTest, NamesRoundTrip) {
  for (GazeEventType type : {kFix, kSac, GazeEventType::kPursuit, kBlink}) {
    EXPECT_EQ(ParseGazeEventType(GazeEventTypeName(type)), type);
  }
  EXPECT_FALSE(ParseGazeEventType("nap").has_value());
}

TEST(AoiStatsJsonTest, RoundTripsThroughAFile) {
  AoiStats stats;
  stats.participants["p01"] = ComputeAoiStats(Every10Ms({{1, kFix}, {1, kFix}, {1, kFix},
                                                         {1, kFix}, {3, kSac}})).value();
  const nlohmann::json json = AoiStatsToJson(stats);
  EXPECT_EQ(json["participants"]["p01"]["rois"]["1"]["dwell_count"], 1);
  EXPECT_TRUE(json["participants"]["p01"]["rois"]["3"]["first_fixation_ms"].is_null());
  TempDir dir;
  ASSERT_TRUE(WriteAoiStatsJson(stats, dir / "aoi_stats.json").ok());
  const AoiStats read = ReadAoiStatsJson(dir / "aoi_stats.json").value();
  EXPECT_EQ(AoiStatsToJson(read), json);
}

TEST(AoiStatsJsonTest, ErrorsNameFileLineAndKey) {
  const std::string text = R"({"participants": {
  "p01": {"rois": {
    "1": {"hit_samples": 3, "fixation_count": 1, "dwell_count": "2",
          "total_dwell_ms": 1, "dwell_times_ms": [1], "first_fixation_ms": null}}}}}
)";
  const absl::StatusOr<AoiStats> bad_type = ParseAoiStatsJson(text, "aoi_stats.json");
  ASSERT_FALSE(bad_type.ok());
  EXPECT_THAT(std::string(bad_type.status().message()),
              HasSubstr("aoi_stats.json:3: 'participants.p01.rois.1.dwell_count': expected a "
                        "non-negative integer, found string \"2\""));
  const absl::StatusOr<AoiStats> syntax = ParseAoiStatsJson("{\n\"participants\": {,}}", "a.json");
  ASSERT_FALSE(syntax.ok());
  EXPECT_THAT(std::string(syntax.status().message()), HasSubstr("a.json:2: not valid JSON"));
  const absl::StatusOr<AoiStats> missing = ParseAoiStatsJson("{}", "a.json");
  EXPECT_THAT(std::string(missing.status().message()), HasSubstr("missing key 'participants'"));
  EXPECT_EQ(ReadAoiStatsJson("/nonexistent/aoi_stats.json").status().code(),
            absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace a3d
