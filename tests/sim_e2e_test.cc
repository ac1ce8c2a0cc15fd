// End-to-end: a3d-sim writes a tiny capture; a3d inspect reads its scan and recording;
// a3d-eval scores the ground truth against itself with zero error. Bad configs and an
// existing output folder are refused before anything is written.

#include <cstdlib>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

using Run = testing::CommandResult;

Run Execute(const std::string& command) { return testing::RunCommand(command); }

// ctest runs every TEST in its own process, so one generated data set serves all checks
// through one TEST (SetUpTestSuite would regenerate it per check).
class SimEndToEnd {
 public:
  static void SetUp() {
    dir_ = new testing::TempDir();
    testing::WriteTextFile(*dir_ / "tiny.json", testing::kTinySimConfig);
    first_ = new Run(Execute(Sim("--seed 5 --config " + (*dir_ / "tiny.json").string() + " --out " + (*dir_ / "d").string())));
  }
  static void TearDown() {
    delete first_;
    delete dir_;
  }
  static std::string Sim(const std::string& args) { return std::string(A3D_SIM_BINARY) + " " + args; }
  static fs::path D() { return *dir_ / "d"; }
  static testing::TempDir* dir_;
  static Run* first_;
};
using S = SimEndToEnd;
testing::TempDir* SimEndToEnd::dir_ = nullptr;
Run* SimEndToEnd::first_ = nullptr;

void WritesEveryPartOfTheLayout() {
  ASSERT_EQ(S::first_->exit_code, 0) << S::first_->err;
  for (const char* path : {"config.json", "scan/rgb.txt", "scan/depth.txt", "scan/camera.json", "scan/hd_rgb.txt",
                           "recordings/P01/recording.json", "recordings/P01/scene.mp4", "recordings/P01/streams/eda.csv",
                           "references/references.json", "groundtruth/scene.ply", "groundtruth/rois.json",
                           "groundtruth/scan_trajectory.txt", "groundtruth/hd_trajectory.txt", "groundtruth/roi2d.csv",
                           "groundtruth/aoi_stats.json", "groundtruth/recordings/P01/camera_trajectory.txt",
                           "groundtruth/recordings/P01/gaze_truth.csv", "preview/floorplan.png",
                           "preview/scan_frame.png", "preview/etg_frame.png"}) {
    EXPECT_TRUE(fs::exists(S::D() / path)) << path;
  }
  int partial = 0;
  for (const auto& entry : fs::directory_iterator(S::dir_->path())) partial += entry.path().filename().string()[0] == '.';
  EXPECT_EQ(partial, 0);  // the staging folder was renamed away
}

void InspectReadsTheScanAndTheRecording() {
  ASSERT_EQ(S::first_->exit_code, 0) << S::first_->err;
  const Run scan = Execute(std::string(A3D_BINARY) + " inspect --json " + (S::D() / "scan").string());
  ASSERT_EQ(scan.exit_code, 0) << scan.err;
  const auto scan_json = nlohmann::json::parse(scan.out);
  EXPECT_EQ(scan_json["layout"], "tum");
  EXPECT_GT(scan_json["frames"]["associated"].get<int>(), 10);
  EXPECT_EQ(scan_json["colour"]["files"]["present"], scan_json["colour"]["count"]);
  const Run recording = Execute(std::string(A3D_BINARY) + " inspect --json --decode-video " + (S::D() / "recordings/P01").string());
  ASSERT_EQ(recording.exit_code, 0) << recording.err;
  const auto j = nlohmann::json::parse(recording.out);
  EXPECT_EQ(j["video"]["width"], 1280);
  EXPECT_EQ(j["video"]["frames"], j["scene_frames"]["count"]);
  EXPECT_NEAR(j["gaze"]["rate_hz"].get<double>(), 30.0, 0.01);
  EXPECT_EQ(j["scene_camera"]["model"], "opencv_fisheye");
}

void GroundTruthScoredAgainstItselfHasZeroError() {
  ASSERT_EQ(S::first_->exit_code, 0) << S::first_->err;
  const fs::path results = S::dir_->path() / "gt-results";
  ASSERT_EQ(Execute(std::string(A3D_EVAL_BINARY) + " --data " + S::D().string() + " --write-groundtruth-results " + results.string()).exit_code, 0);
  const Run eval = Execute(std::string(A3D_EVAL_BINARY) + " --data " + S::D().string() + " --results " + results.string());
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const auto j = nlohmann::json::parse(eval.out);
  EXPECT_LT(j["slam"]["ate_rmse_m"].get<double>(), 1e-9);
  EXPECT_LT(j["gaze"]["angular_error_deg_mean"].get<double>(), 1e-9);
  EXPECT_LT(j["gaze"]["euclidean_error_m_mean"].get<double>(), 1e-9);
  EXPECT_DOUBLE_EQ(j["roi2d"]["precision"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["roi2d"]["recall"].get<double>(), 1.0);
  EXPECT_DOUBLE_EQ(j["localization"]["rate"].get<double>(), 1.0);
  EXPECT_LT(j["mesh"]["accuracy_m"].get<double>(), 1e-6);
  EXPECT_DOUBLE_EQ(j["mesh"]["completeness"].get<double>(), 1.0);
}

void SameSeedSameData() {
  ASSERT_EQ(S::first_->exit_code, 0) << S::first_->err;
  const fs::path again = S::dir_->path() / "again";
  const Run run = Execute(S::Sim("--seed 5 --config " + (S::dir_->path() / "tiny.json").string() + " --out " + again.string()));
  ASSERT_EQ(run.exit_code, 0) << run.err;
  for (const char* path : {"recordings/P01/gaze.csv", "groundtruth/recordings/P01/gaze_truth.csv",
                           "groundtruth/scan_trajectory.txt", "groundtruth/roi2d.csv", "scan/rgb.txt"}) {
    EXPECT_EQ(testing::ReadTextFile(S::D() / path), testing::ReadTextFile(again / path)) << path;
  }
}

void ExistingFolderAndBadConfigAreRefused() {
  ASSERT_EQ(S::first_->exit_code, 0) << S::first_->err;
  const Run existing = Execute(S::Sim("--out " + S::D().string()));
  EXPECT_EQ(existing.exit_code, 1);
  EXPECT_THAT(existing.err, HasSubstr("already exists"));
  testing::WriteTextFile(S::dir_->path() / "bad.json", R"({"etg": {"fsp": 30}})");
  const fs::path never = S::dir_->path() / "never";
  const Run bad = Execute(S::Sim("--config " + (S::dir_->path() / "bad.json").string() + " --out " + never.string()));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.err, HasSubstr("unknown key 'etg.fsp'"));
  testing::WriteTextFile(S::dir_->path() / "negative.json", R"({"shop": {"room_width_m": -1}})");
  const Run negative = Execute(S::Sim("--config " + (S::dir_->path() / "negative.json").string() + " --out " + never.string()));
  EXPECT_EQ(negative.exit_code, 1);
  EXPECT_THAT(negative.err, HasSubstr("room_width_m"));
  EXPECT_FALSE(fs::exists(never));
}

TEST(SimEndToEnd, GenerateInspectEvaluate) {
  S::SetUp();
  {
    SCOPED_TRACE("layout");
    WritesEveryPartOfTheLayout();
  }
  {
    SCOPED_TRACE("inspect");
    InspectReadsTheScanAndTheRecording();
  }
  {
    SCOPED_TRACE("self-check");
    GroundTruthScoredAgainstItselfHasZeroError();
  }
  {
    SCOPED_TRACE("determinism");
    SameSeedSameData();
  }
  {
    SCOPED_TRACE("refusals");
    ExistingFolderAndBadConfigAreRefused();
  }
  S::TearDown();
}

}  // namespace
}  // namespace a3d
