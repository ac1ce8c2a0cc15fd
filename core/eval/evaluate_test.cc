#include "core/eval/evaluate.h"

#include "core/eval/eval_testing.h"
#include "core/eval/result_tables.h"
#include "core/scan/camera_json.h"
#include "core/scan/tum_format.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using testing::ReadTextFile;
using testing::TempDir;
using testing::WriteTextFile;
using Json = nlohmann::json;

class EvaluateTest : public ::testing::Test {
 protected:
  void SetUp() override {
    testing::WriteTestDataSet(data_dir());
    ASSERT_TRUE(WriteGroundTruthResults(data_dir(), results_dir()).ok());
  }
  fs::path data_dir() const { return dir_ / "D"; }
  fs::path results_dir() const { return dir_ / "OUT"; }

  std::string ErrorOf(const fs::path& results) const {
    const absl::StatusOr<Json> report = EvaluateResults(data_dir(), results);
    EXPECT_FALSE(report.ok());
    return std::string(report.status().message());
  }

  TempDir dir_;
};

TEST_F(EvaluateTest, CompletenessIsOnTheObservedSurfaceWhenTheScanCameraIsKnown) {
  // Without D/scan/camera.json: the faces flagged visible.
  Json report = EvaluateResults(data_dir(), results_dir()).value();
  EXPECT_EQ(report["mesh"]["reference_surface"], "visible faces");
  // With it: what the true scan poses (a camera 1.5 m from the wall) saw.
  ScanCameraConfig scan_camera;
  scan_camera.camera = Camera::Pinhole(64, 48, 52.5, 52.5, 31.5, 23.5);
  WriteTextFile(data_dir() / "scan" / "camera.json", FormatCameraJson(scan_camera));
  report = EvaluateResults(data_dir(), results_dir()).value();
  EXPECT_EQ(report["mesh"]["reference_surface"], "scan-observed");
  EXPECT_EQ(report["mesh"]["observed_surface"]["frames_cast"], 120);
  EXPECT_GT(report["mesh"]["completeness_samples"].get<int64_t>(), 1000);
  EXPECT_DOUBLE_EQ(report["mesh"]["completeness"].get<double>(), 1.0);
  // The sensor's range comes from D/config.json: a wall 1.5 m away is beyond 1 m.
  WriteTextFile(data_dir() / "config.json", R"({"depth": {"max_range_m": 1.0}})");
  report = EvaluateResults(data_dir(), results_dir()).value();
  EXPECT_EQ(report["mesh"]["observed_surface"]["depth_returns"], 0);
  EXPECT_EQ(report["mesh"]["completeness_samples"], 0);
  WriteTextFile(data_dir() / "config.json", R"({"depth": {"max_range_m": "far"}})");
  EXPECT_THAT(ErrorOf(results_dir()), HasSubstr("config.json: depth.max_range_m must be a number"));
}

TEST_F(EvaluateTest, GroundTruthScoresPerfectly) {
  const Json report = EvaluateResults(data_dir(), results_dir()).value();
  for (const char* section : {"slam", "mesh", "localization", "gaze", "fixations", "roi2d", "roi3d", "aoi"}) {
    EXPECT_TRUE(report.contains(section)) << section;
  }
  EXPECT_GT(report["fixations"]["true_fixations"].get<int>(), 1);
  EXPECT_EQ(report["fixations"]["detected_fixations"], report["fixations"]["true_fixations"]);
  EXPECT_DOUBLE_EQ(report["fixations"]["found_share"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(report["fixations"]["onset_error_ms_mean"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(report["fixations"]["participants"]["p01"]["found_share"].get<double>(), 1.0);
  EXPECT_LT(report["slam"]["ate_rmse_m"].get<double>(), 1e-9);
  EXPECT_LT(report["slam"]["rpe_trans_m_per_m"].get<double>(), 1e-9);
  EXPECT_LT(report["slam"]["rpe_rot_deg_per_m"].get<double>(), 1e-6);
  EXPECT_LT(report["mesh"]["accuracy_m"].get<double>(), 1e-6);
  EXPECT_DOUBLE_EQ(report["mesh"]["completeness"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(report["localization"]["rate"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(report["localization"]["participants"]["p01"]["rate"].get<double>(), 1.0);
  EXPECT_LT(report["localization"]["position_error_m_max"].get<double>(), 1e-9);
  EXPECT_LT(report["gaze"]["angular_error_deg_mean"].get<double>(), 1e-6);
  EXPECT_LT(report["gaze"]["angular_error_deg_median"].get<double>(), 1e-6);
  EXPECT_LT(report["gaze"]["euclidean_error_m_mean"].get<double>(), 1e-9);
  EXPECT_DOUBLE_EQ(report["gaze"]["mapped_rate"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(report["gaze"]["roi_agreement"].get<double>(), 1.0);
  for (const char* key : {"precision", "recall", "overlap"}) {
    EXPECT_DOUBLE_EQ(report["roi2d"][key].get<double>(), 1.0) << key;
  }
  for (const char* key : {"overlap_auto", "overlap_manual"}) {
    EXPECT_DOUBLE_EQ(report["roi3d"][key]["mean"].get<double>(), 1.0) << key;
    EXPECT_DOUBLE_EQ(report["roi3d"][key]["per_roi"]["2"]["overlap"].get<double>(), 1.0) << key;
  }
  const Json& aoi = report["aoi"];
  EXPECT_GT(aoi["entries"].get<int>(), 0);
  for (const char* key : {"hit_samples_mad", "dwell_count_mad", "total_dwell_ms_mad",
                          "first_fixation_ms_mad"}) {
    EXPECT_DOUBLE_EQ(aoi[key].get<double>(), 0.0) << key;
  }
  EXPECT_DOUBLE_EQ(aoi["dwell_count_agreement"].get<double>(), 1.0);
}

TEST_F(EvaluateTest, ResultsInTheSlamFrameAreAlignedFirst) {
  // Move every 3D result by one rigid transform (a SLAM map frame): nothing gets worse.
  const Rigid3d map_from_world(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())),
                               Eigen::Vector3d(1, -2, 0.5));
  std::vector<TimedPose> poses = ReadTumTrajectory(results_dir() / "slam/trajectory.txt").value();
  for (TimedPose& pose : poses) pose.world_from_camera = map_from_world * pose.world_from_camera;
  WriteTextFile(results_dir() / "slam/trajectory.txt", FormatTumTrajectory(poses));
  std::vector<GazeHit> hits = ReadGazeHitsCsv(results_dir() / "gaze/p01/gaze_hits.csv").value();
  for (GazeHit& hit : hits) {
    if (hit.p_hit_world) hit.p_hit_world = map_from_world * *hit.p_hit_world;
  }
  ASSERT_TRUE(WriteGazeHitsCsv(hits, results_dir() / "gaze/p01/gaze_hits.csv").ok());
  fs::remove(results_dir() / "mesh/mesh.ply");
  fs::remove_all(results_dir() / "localization");

  const Json report = EvaluateResults(data_dir(), results_dir()).value();
  EXPECT_NEAR(report["alignment"]["truth_from_results"]["rotation_deg"].get<double>(),
              0.3 * 180 / M_PI, 1e-6);
  EXPECT_LT(report["slam"]["ate_rmse_m"].get<double>(), 1e-9);
  EXPECT_LT(report["gaze"]["euclidean_error_m_max"].get<double>(), 1e-9);
  EXPECT_FALSE(report.contains("mesh"));
  EXPECT_EQ(report["roi3d"]["faces_labelled"], "true mesh");

  EvaluationOptions no_align;
  no_align.align_to_slam_trajectory = false;
  const Json unaligned = EvaluateResults(data_dir(), results_dir(), no_align).value();
  EXPECT_GT(unaligned["gaze"]["euclidean_error_m_mean"].get<double>(), 0.5);
}

TEST_F(EvaluateTest, OnlyStagesWithOutputAreReported) {
  TempDir only_roi2d;
  fs::create_directories(only_roi2d / "roi2d");
  fs::copy_file(results_dir() / "roi2d/detections.csv", only_roi2d / "roi2d/detections.csv");
  const Json report = EvaluateResults(data_dir(), only_roi2d.path()).value();
  EXPECT_TRUE(report.contains("roi2d"));
  EXPECT_FALSE(report.contains("slam"));
  EXPECT_FALSE(report.contains("gaze"));
  TempDir empty;
  EXPECT_THAT(ErrorOf(empty.path()), HasSubstr("no results to evaluate"));
  EXPECT_THAT(ErrorOf(dir_ / "nowhere"), HasSubstr("no such folder"));
}

TEST_F(EvaluateTest, MalformedResultNamesFileAndLine) {
  const fs::path hits = results_dir() / "gaze/p01/gaze_hits.csv";
  std::string text = ReadTextFile(hits);
  const size_t third_line = text.find('\n', text.find('\n') + 1) + 1;
  text.insert(third_line, "123,1.0,abc,2.0,0,-1\n");
  WriteTextFile(hits, text);
  EXPECT_THAT(ErrorOf(results_dir()),
              HasSubstr("gaze_hits.csv:3: column 'point_y_m': 'abc' is not a number"));
  WriteTextFile(hits, "timestamp_ns,point_x_m,point_y_m,point_z_m,face_id,roi_id\n5,1,,2,0,1\n");
  EXPECT_THAT(ErrorOf(results_dir()), HasSubstr("gaze_hits.csv:2: columns 'point_x_m'"));
  WriteTextFile(hits, "timestamp_ns,x,y\n");
  EXPECT_THAT(ErrorOf(results_dir()), HasSubstr("gaze_hits.csv: missing column 'point_x_m'"));
}

TEST_F(EvaluateTest, MalformedOrMissingTruthNamesTheFile) {
  WriteTextFile(data_dir() / "groundtruth/roi2d.csv",
                "frame_index,timestamp_ns,roi_id,polygon_px\n0,0,1,1 2 3\n");
  EXPECT_THAT(ErrorOf(results_dir()),
              HasSubstr("roi2d.csv:2: column 'polygon_px': expected 'x1 y1 x2 y2 ...'"));
  fs::remove(data_dir() / "groundtruth/scan_trajectory.txt");
  EXPECT_THAT(ErrorOf(results_dir()), HasSubstr("scan_trajectory.txt: no such file"));
}

TEST_F(EvaluateTest, FaceIdsMustBeFacesOfTheMesh) {
  WriteTextFile(results_dir() / "roi3d/manual.csv", "face_id,roi_id\n0,1\n8,2\n");
  EXPECT_THAT(ErrorOf(results_dir()),
              HasSubstr("manual.csv:3: column 'face_id': 8 is not a face of the mesh (8 faces)"));
}

TEST_F(EvaluateTest, WritingTheTruthNeedsTheTruth) {
  TempDir empty;
  const absl::Status status = WriteGroundTruthResults(empty.path(), dir_ / "OUT2");
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(status.message()), HasSubstr("groundtruth/recordings"));
}

}  // namespace
}  // namespace a3d
