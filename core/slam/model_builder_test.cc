// The model builder on a small generated shop scan that walks the aisle there and back (a
// revisit, so the loop must close), on a blank scan, and under cancellation.

#include "core/slam/model_builder.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "core/eval/trajectory_metrics.h"
#include "core/scan/scan_reader.h"
#include "core/scan/scan_testing.h"
#include "core/scan/tum_format.h"
#include "core/sim/generator.h"
#include "core/sim/sim_config.h"
#include "core/slam/model.h"
#include "core/slam/revisit_scan_testing.h"
#include "core/util/status.h"
#include "tests/support/test_support.h"

namespace a3d::slam {
namespace {


using ::testing::HasSubstr;

TEST(ModelBuilderTest, TracksARevisitingScanClosesTheLoopAndSavesTheModel) {
  testing::TempDir temp;
  const std::filesystem::path data = temp.path() / "sim";
  absl::StatusOr<RgbdScan> scan = GenerateRevisitScan(data);
  ASSERT_TRUE(scan.ok()) << scan.status();

  ModelBuilderOptions options;
  options.vocabulary_training_keyframes = 10;
  options.loop_min_keyframe_gap = 10;
  std::vector<double> fractions;
  const Progress progress([&](double fraction, std::string_view) { fractions.push_back(fraction); }, {});
  absl::StatusOr<Model> model = BuildModel(*scan, options, progress);
  ASSERT_TRUE(model.ok()) << model.status();

  const nlohmann::json& report = model->report;
  EXPECT_EQ(report["frames"].get<int>(), static_cast<int>(scan->frames.size()));
  EXPECT_EQ(report["lost_frames"].get<int>(), 0) << report.dump(2);
  EXPECT_GE(report["loops_closed"].get<int>(), 1) << report.dump(2);
  EXPECT_GT(model->keyframes.size(), 5u);
  EXPECT_GT(model->landmarks.size(), 200u);
  EXPECT_FALSE(model->vocabulary.empty());
  EXPECT_EQ(model->database.size(), static_cast<int>(model->keyframes.size()));
  ASSERT_FALSE(fractions.empty());
  EXPECT_DOUBLE_EQ(fractions.back(), 1.0);

  absl::StatusOr<std::vector<TimedPose>> truth = ReadTumTrajectory(data / "groundtruth" / "scan_trajectory.txt");
  ASSERT_TRUE(truth.ok()) << truth.status();
  absl::StatusOr<TrajectoryErrors> errors = ComputeTrajectoryErrors(model->trajectory, *truth, {});
  ASSERT_TRUE(errors.ok()) << errors.status();
  EXPECT_EQ(errors->associated_poses, static_cast<int64_t>(scan->frames.size()));
  EXPECT_LT(errors->ate_rmse_m, 0.02) << report.dump(2);

  // Every landmark is observed by keyframes that point back at it.
  for (const Landmark& landmark : model->landmarks) {
    ASSERT_FALSE(landmark.observations.empty());
    for (const LandmarkObservation& o : landmark.observations) {
      ASSERT_EQ(model->keyframes[o.keyframe].landmark_of_keypoint[o.keypoint], landmark.id);
    }
  }
  const std::filesystem::path saved = temp.path() / "model";
  ASSERT_TRUE(WriteModel(*model, saved).ok());
  absl::StatusOr<Model> read = ReadModel(saved);
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->landmarks.size(), model->landmarks.size());
  EXPECT_EQ(read->trajectory.size(), model->trajectory.size());
}

// Landmarks observed from both passes (keyframes before and after the turn at the far end).
int LandmarksSeenFromBothPasses(const Model& model, int turn_frame) {
  int shared = 0;
  for (const Landmark& landmark : model.landmarks) {
    bool before = false, after = false;
    for (const LandmarkObservation& o : landmark.observations) {
      (model.keyframes[o.keyframe].frame_index < turn_frame ? before : after) = true;
    }
    shared += before && after;
  }
  return shared;
}

// With loop closure off, only the final association can tie the way back to the way there:
// it must find the first pass's landmarks from the keyframes of the second, and the poses
// must come out no worse for it.
TEST(ModelBuilderTest, AssociatesThePassesThroughTheSameAisle) {
  testing::TempDir temp;
  const std::filesystem::path data = temp.path() / "sim";
  absl::StatusOr<RgbdScan> scan = GenerateRevisitScan(data);
  ASSERT_TRUE(scan.ok()) << scan.status();
  absl::StatusOr<std::vector<TimedPose>> truth = ReadTumTrajectory(data / "groundtruth" / "scan_trajectory.txt");
  ASSERT_TRUE(truth.ok()) << truth.status();
  const int turn_frame = static_cast<int>(scan->frames.size()) / 2;

  ModelBuilderOptions options;
  options.loop_closure = false;
  options.associate_across_passes = false;
  absl::StatusOr<Model> separate = BuildModel(*scan, options, {});
  ASSERT_TRUE(separate.ok()) << separate.status();
  options.associate_across_passes = true;
  absl::StatusOr<Model> associated = BuildModel(*scan, options, {});
  ASSERT_TRUE(associated.ok()) << associated.status();

  EXPECT_EQ(separate->report["pass_association"]["keyframes"].get<int>(), 0);
  EXPECT_GT(associated->report["pass_association"]["keyframes"].get<int>(), 5) << associated->report.dump(2);
  const int shared_separate = LandmarksSeenFromBothPasses(*separate, turn_frame);
  const int shared_associated = LandmarksSeenFromBothPasses(*associated, turn_frame);
  // Measured: 342 landmarks seen from both passes without the association (the turn, where
  // the local map still holds the way there), 708 with it.
  EXPECT_GT(shared_associated, 1.5 * shared_separate) << shared_separate << " shared without association";

  absl::StatusOr<TrajectoryErrors> separate_errors = ComputeTrajectoryErrors(separate->trajectory, *truth, {});
  absl::StatusOr<TrajectoryErrors> associated_errors = ComputeTrajectoryErrors(associated->trajectory, *truth, {});
  ASSERT_TRUE(separate_errors.ok() && associated_errors.ok());
  EXPECT_EQ(associated_errors->associated_poses, static_cast<int64_t>(scan->frames.size()));
  EXPECT_LE(associated_errors->ate_rmse_m, separate_errors->ate_rmse_m * 1.05)
      << "separate " << separate_errors->ate_rmse_m << " m, associated " << associated_errors->ate_rmse_m << " m";
  // Every landmark is still observed by keyframes that point back at it.
  for (const Landmark& landmark : associated->landmarks) {
    for (const LandmarkObservation& o : landmark.observations) {
      ASSERT_EQ(associated->keyframes[o.keyframe].landmark_of_keypoint[o.keypoint], landmark.id);
    }
  }
}

// Frames on the way back blanked out (a hand over the lens): tracking is lost, the gap is
// reported, and when the images return the camera is relocalized in the map of the first
// pass, where it really is (the poses after the gap agree with the truth like the others).
TEST(ModelBuilderTest, RelocalizesAfterABlackout) {
  testing::TempDir temp;
  const std::filesystem::path data = temp.path() / "sim";
  absl::StatusOr<RgbdScan> scan = GenerateRevisitScan(data);
  ASSERT_TRUE(scan.ok()) << scan.status();
  const int frames = static_cast<int>(scan->frames.size());
  const int blank_first = frames * 3 / 4, blank_count = 12;
  for (int i = blank_first; i < blank_first + blank_count; ++i) {
    testing::WriteGrey8Png(scan->root / scan->frames[i].rgb_path, scan->camera.width, scan->camera.height);
    testing::WriteDepthPng(scan->root / scan->frames[i].depth_path, scan->camera.width, scan->camera.height, 0);
  }
  ModelBuilderOptions options;
  options.vocabulary_training_keyframes = 10;
  options.loop_min_keyframe_gap = 10;
  absl::StatusOr<Model> model = BuildModel(*scan, options, {});
  ASSERT_TRUE(model.ok()) << model.status();

  const nlohmann::json& report = model->report;
  ASSERT_EQ(report["gaps"].size(), 1u) << report.dump(2);
  EXPECT_EQ(report["gaps"][0]["first_frame"].get<int>(), blank_first);
  const int last_lost = report["gaps"][0]["last_frame"].get<int>();
  EXPECT_GE(last_lost, blank_first + blank_count - 1);
  // At this quarter resolution the first frames back give fewer than the 50 inliers asked
  // (measured: relocalized on the 11th); more than 20 (1.3 s) would mean it does not work.
  EXPECT_LT(last_lost, blank_first + blank_count + 20) << "relocalized too late";
  EXPECT_GE(report["relocalizations"].get<int>(), 1);

  absl::StatusOr<std::vector<TimedPose>> truth = ReadTumTrajectory(data / "groundtruth" / "scan_trajectory.txt");
  ASSERT_TRUE(truth.ok()) << truth.status();
  absl::StatusOr<TrajectoryErrors> errors = ComputeTrajectoryErrors(model->trajectory, *truth, {});
  ASSERT_TRUE(errors.ok()) << errors.status();
  EXPECT_EQ(errors->associated_poses, frames - (last_lost - blank_first + 1));
  EXPECT_LT(errors->ate_rmse_m, 0.02) << report.dump(2);
  EXPECT_LT(errors->ate_max_m, 0.05) << report.dump(2);
}

// A scan of blank images with no depth: nothing to start from, and the error says so.
TEST(ModelBuilderTest, BlankScanFailsWithAReason) {
  testing::TempDir temp;
  RgbdScan scan;
  scan.root = temp.path();
  scan.camera = Camera::Pinhole(160, 120, 130, 130, 79.5, 59.5);
  scan.depth_scale = 5000;
  for (int i = 0; i < 5; ++i) {
    const std::string rgb = "rgb_" + std::to_string(i) + ".png", depth = "depth_" + std::to_string(i) + ".png";
    testing::WriteGrey8Png(temp.path() / rgb, 160, 120);
    testing::WriteDepthPng(temp.path() / depth, 160, 120, 0);
    scan.frames.push_back({1'000'000'000LL + i * 33'000'000LL, i, i, rgb, depth, 0});
  }
  absl::StatusOr<Model> model = BuildModel(scan, {}, {});
  ASSERT_FALSE(model.ok());
  EXPECT_EQ(model.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(model.status().message()), HasSubstr("enough SIFT keypoints with valid depth"));
}

TEST(ModelBuilderTest, MissingImageIsNamed) {
  testing::TempDir temp;
  RgbdScan scan;
  scan.root = temp.path();
  scan.camera = Camera::Pinhole(160, 120, 130, 130, 79.5, 59.5);
  scan.frames.push_back({1'000'000'000LL, 0, 0, "rgb/missing.png", "depth/missing.png", 0});
  absl::StatusOr<Model> model = BuildModel(scan, {}, {});
  ASSERT_FALSE(model.ok());
  EXPECT_THAT(std::string(model.status().message()), HasSubstr("missing.png"));
}

TEST(ModelBuilderTest, CancelledBuildStops) {
  testing::TempDir temp;
  RgbdScan scan;
  scan.root = temp.path();
  scan.camera = Camera::Pinhole(160, 120, 130, 130, 79.5, 59.5);
  testing::WriteGrey8Png(temp.path() / "rgb.png", 160, 120);
  testing::WriteDepthPng(temp.path() / "depth.png", 160, 120, 5000);
  scan.frames.push_back({1'000'000'000LL, 0, 0, "rgb.png", "depth.png", 0});
  const Progress cancelled({}, [] { return true; });
  absl::StatusOr<Model> model = BuildModel(scan, {}, cancelled);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kCancelled);
}

// Look-alike shelf sections repeat along the aisle, parallel: a loop to one is a shift with
// no turn, while drift of the heading turns the camera.
TEST(ClassifyLoopCorrection, DriftIsTakenWholeALookAlikeShiftIsRefused) {
  const ModelBuilderOptions options;
  EXPECT_EQ(ClassifyLoopCorrection(0.3, 1.5, false, options), LoopCorrection::kFull);
  EXPECT_EQ(ClassifyLoopCorrection(1.0, 0.1, false, options), LoopCorrection::kRefused);  // one section away
  EXPECT_EQ(ClassifyLoopCorrection(4.0, 1.9, false, options), LoopCorrection::kRefused);
}

TEST(ClassifyLoopCorrection, ALargeCorrectionThatTurnsTheCameraCorrectsTheHeadingOnly) {
  const ModelBuilderOptions options;
  EXPECT_EQ(ClassifyLoopCorrection(1.09, 5.7, false, options), LoopCorrection::kRotationOnly);
  EXPECT_EQ(ClassifyLoopCorrection(4.78, 5.6, false, options), LoopCorrection::kRotationOnly);
  // The other side of the aisle faces the camera: a half turn is no heading drift.
  EXPECT_EQ(ClassifyLoopCorrection(17.7, 179.2, false, options), LoopCorrection::kRefused);
  ModelBuilderOptions off;
  off.loop_rotation_only_min_deg = 0;
  EXPECT_EQ(ClassifyLoopCorrection(1.09, 5.7, false, off), LoopCorrection::kRefused);
}

TEST(ClassifyLoopCorrection, AcrossAGapTheLargerBoundsApplyAndNoHeadingOnlyLoop) {
  const ModelBuilderOptions options;
  EXPECT_EQ(ClassifyLoopCorrection(1.5, 30, true, options), LoopCorrection::kFull);
  EXPECT_EQ(ClassifyLoopCorrection(2.5, 5.7, true, options), LoopCorrection::kRefused);
}

Rigid3d Shifted(double x_m, double yaw_deg = 0) {
  return Rigid3d(Eigen::Quaterniond(Eigen::AngleAxisd(yaw_deg * M_PI / 180, Eigen::Vector3d::UnitY())),
                 Eigen::Vector3d(x_m, 0, 0));
}

// On a blank shelf end the few followed points slide along the tiles' edges: weak flow that
// leaves the prediction by more than a scanner moves in a frame is replaced by it.
TEST(ShouldCoast, WeakFlowFarFromThePredictionTakesThePrediction) {
  const ModelBuilderOptions options;
  const Rigid3d predicted = Shifted(1.0);
  EXPECT_TRUE(ShouldCoast(Shifted(1.085), /*weak_flow=*/true, /*replaced_by_depth=*/false, std::nullopt, predicted, 0, options));
  EXPECT_TRUE(ShouldCoast(Shifted(1.0, 3.5), true, false, std::nullopt, predicted, 0, options));
  EXPECT_TRUE(NearPrediction(Shifted(1.03, 2), predicted, options));
  EXPECT_FALSE(ShouldCoast(Shifted(1.03, 2), true, false, std::nullopt, predicted, 0, options));  // near: the flow is kept
}

TEST(ShouldCoast, WellSpreadFlowADepthPoseOrALongCoastKeepTheMeasurement) {
  const ModelBuilderOptions options;
  const Rigid3d predicted = Shifted(1.0);
  EXPECT_FALSE(ShouldCoast(Shifted(1.2), /*weak_flow=*/false, false, std::nullopt, predicted, 0, options));
  EXPECT_FALSE(ShouldCoast(Shifted(1.2), true, /*replaced_by_depth=*/true, std::nullopt, predicted, 0, options));
  EXPECT_TRUE(ShouldCoast(Shifted(1.2), true, false, std::nullopt, predicted, options.coast_max_frames - 1, options));
  EXPECT_FALSE(ShouldCoast(Shifted(1.2), true, false, std::nullopt, predicted, options.coast_max_frames, options));
  ModelBuilderOptions off;
  off.coast_max_frames = 0;
  EXPECT_FALSE(ShouldCoast(Shifted(1.2), true, false, std::nullopt, predicted, 0, off));
}

// A quick turn at an aisle end leaves the constant-velocity prediction by more than the
// bounds; the depth alignment, refused for the same reason, lands where the flow does. The
// two sensors agree and the prediction is what is wrong (the end-to-end test's scan at 15 Hz
// coasted ten frames into a 0.25 m error before this).
TEST(ShouldCoast, DepthThatAgreesWithTheFlowKeepsTheFlowFarFromThePrediction) {
  const ModelBuilderOptions options;
  const Rigid3d predicted = Shifted(1.0);
  const Rigid3d flow = Shifted(1.0, 5.9);
  EXPECT_FALSE(ShouldCoast(flow, true, false, /*depth=*/Shifted(1.0, 4.1), predicted, 0, options));
  // Depth that slid elsewhere (or stayed on the prediction) does not vouch for the flow.
  EXPECT_TRUE(ShouldCoast(flow, true, false, /*depth=*/Shifted(1.0, -2.0), predicted, 0, options));
  EXPECT_TRUE(ShouldCoast(Shifted(1.085), true, false, /*depth=*/Shifted(1.0), predicted, 0, options));
  // A shift no handheld camera makes in one frame is a slide, even where the depth on a plane
  // slid with it (`paper` frame 6310: depth 6.3 cm / 3.7 deg from the prediction).
  EXPECT_TRUE(ShouldCoast(Shifted(1.075, 3.5), true, false, /*depth=*/Shifted(1.063, 3.7), predicted, 0, options));
}

}  // namespace
}  // namespace a3d::slam
