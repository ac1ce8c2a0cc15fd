// Fixation scoring on hand-made sequences: true fixations are the runs of "fixation"
// samples; a detection finds one when it covers at least half of it; the onset error is
// taken from the detection overlapping most.
#include "core/eval/fixation_metrics.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace a3d {
namespace {

using ::testing::ElementsAre;
using ::testing::DoubleEq;

constexpr int64_t kMs = 1'000'000;

// Samples every 10 ms with the given events ('f' fixation, 's' saccade, 'b' blink).
std::vector<GazeTruthSample> Samples(const std::string& events) {
  std::vector<GazeTruthSample> samples;
  for (size_t i = 0; i < events.size(); ++i) {
    GazeTruthSample sample;
    sample.timestamp_ns = static_cast<int64_t>(i) * 10 * kMs;
    sample.event = events[i] == 'f' ? GazeEventType::kFixation
                   : events[i] == 'b' ? GazeEventType::kBlink
                                      : GazeEventType::kSaccade;
    samples.push_back(sample);
  }
  return samples;
}

TEST(TrueFixationsTest, RunsOfFixationSamplesFromFirstToLast) {
  const std::vector<FixationInterval> runs = TrueFixations(Samples("sffffsbfffff" "f"));
  ASSERT_EQ(runs.size(), 2u);
  EXPECT_EQ(runs[0].start_ns, 10 * kMs);
  EXPECT_EQ(runs[0].end_ns, 40 * kMs);
  EXPECT_EQ(runs[1].start_ns, 70 * kMs);
  EXPECT_EQ(runs[1].end_ns, 120 * kMs);  // ends with the recording
  EXPECT_TRUE(TrueFixations(Samples("ssbss")).empty());
  EXPECT_EQ(TrueFixations(Samples("f")).size(), 1u);
}

TEST(ScoreFixationsTest, HalfTheTrueDurationMustBeCovered) {
  const std::vector<FixationInterval> truth = {{0, 200 * kMs}, {400 * kMs, 600 * kMs}, {800 * kMs, 1000 * kMs}};
  const std::vector<FixationInterval> detected = {
      {20 * kMs, 180 * kMs},    // covers 160 of 200 ms: found, 20 ms late
      {450 * kMs, 540 * kMs},   // covers 90 of 200 ms: not enough
      {790 * kMs, 900 * kMs},   // covers 100 of 200 ms: exactly half, found, 10 ms early
  };
  const FixationScores scores = ScoreFixations(truth, detected);
  EXPECT_EQ(scores.true_fixations, 3);
  EXPECT_EQ(scores.detected_fixations, 3);
  EXPECT_EQ(scores.found, 2);
  EXPECT_THAT(scores.onset_error_ms, ElementsAre(DoubleEq(20), DoubleEq(10)));
}

TEST(ScoreFixationsTest, TheOnsetComesFromTheDetectionOverlappingMost) {
  // A true fixation detected as two pieces: the larger, later piece gives the onset.
  const std::vector<FixationInterval> truth = {{0, 300 * kMs}};
  const FixationScores split = ScoreFixations(truth, {{0, 60 * kMs}, {90 * kMs, 300 * kMs}});
  EXPECT_EQ(split.found, 1);
  EXPECT_THAT(split.onset_error_ms, ElementsAre(DoubleEq(90)));
  // One long detection spanning two true fixations finds only one: the one it overlaps most.
  const FixationScores merged = ScoreFixations({{0, 80 * kMs}, {150 * kMs, 250 * kMs}}, {{0, 250 * kMs}});
  EXPECT_EQ(merged.found, 1);
  EXPECT_THAT(merged.onset_error_ms, ElementsAre(DoubleEq(150)));
}

TEST(ScoreFixationsTest, NothingDetectedOrNothingTrue) {
  const FixationScores none = ScoreFixations({{0, 100 * kMs}}, {});
  EXPECT_EQ(none.found, 0);
  EXPECT_TRUE(none.onset_error_ms.empty());
  const FixationScores no_truth = ScoreFixations({}, {{0, 100 * kMs}});
  EXPECT_EQ(no_truth.true_fixations, 0);
  EXPECT_EQ(no_truth.detected_fixations, 1);
}

// A one-sample true fixation has no duration: found only by a detection containing it, and
// a detection that merely ends before it does not count.
TEST(ScoreFixationsTest, AOneSampleFixationNeedsADetectionAtItsTime) {
  EXPECT_EQ(ScoreFixations({{100 * kMs, 100 * kMs}}, {{50 * kMs, 150 * kMs}}).found, 1);
  EXPECT_EQ(ScoreFixations({{100 * kMs, 100 * kMs}}, {{0, 90 * kMs}}).found, 0);
}

TEST(ScoreFixationsTest, AddPoolsParticipants) {
  FixationScores all = ScoreFixations({{0, 100 * kMs}}, {{10 * kMs, 100 * kMs}});
  all.Add(ScoreFixations({{0, 100 * kMs}, {200 * kMs, 300 * kMs}}, {{200 * kMs, 300 * kMs}}));
  EXPECT_EQ(all.true_fixations, 3);
  EXPECT_EQ(all.detected_fixations, 2);
  EXPECT_EQ(all.found, 2);
  EXPECT_THAT(all.onset_error_ms, ElementsAre(DoubleEq(10), DoubleEq(0)));
}

}  // namespace
}  // namespace a3d
