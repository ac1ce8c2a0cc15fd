#include "workers/detect_rois_stage.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace a3d::workers {
namespace {

using ::testing::HasSubstr;

TEST(DetectRoisParameters, DefaultsAreTheDetectorsAndValuesAreChecked) {
  auto defaults = DetectRoisParametersFrom(nlohmann::json::object());
  ASSERT_TRUE(defaults.ok()) << defaults.status();
  EXPECT_EQ(defaults->frame_stride, 1);
  EXPECT_EQ(defaults->detector.min_inliers, roi::RoiDetectorOptions().min_inliers);
  EXPECT_TRUE(defaults->detector.require_temporal_support);
  auto set = DetectRoisParametersFrom({{"ratio", "0.7"}, {"require_temporal_support", "false"}, {"frame_stride", 3}});
  ASSERT_TRUE(set.ok()) << set.status();
  EXPECT_DOUBLE_EQ(set->detector.ratio, 0.7);
  EXPECT_FALSE(set->detector.require_temporal_support);
  EXPECT_EQ(set->frame_stride, 3);
  EXPECT_THAT(DetectRoisParametersFrom({{"ratoi", 0.7}}).status().message(), HasSubstr("ratoi"));
  EXPECT_THAT(DetectRoisParametersFrom({{"ratio", 3}}).status().message(), HasSubstr("ratio"));
}

TEST(DetectRoisStage, WithoutDefinitionsSaysWhereToGetThem) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir / "scan");
  std::filesystem::create_directories(dir / "out");
  StageContext context;
  context.input_dir = dir / "scan";
  context.output_dir = dir / "out";
  const absl::StatusOr<StageResult> result = RunDetectRois(context);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(result.status().message(), HasSubstr("--param definitions="));
  EXPECT_TRUE(std::filesystem::is_empty(dir / "out"));
  context.parameters = {{"definitions", (dir / "missing.json").string()}};
  EXPECT_THAT(RunDetectRois(context).status().message(), HasSubstr("missing.json"));
}

}  // namespace
}  // namespace a3d::workers
