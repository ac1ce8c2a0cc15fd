#include "workers/detect_rois_stage.h"

#include <random>
#include <set>
#include <sstream>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "absl/strings/str_cat.h"
#include "core/eval/result_tables.h"
#include "core/mesh/ply_io.h"
#include "core/roi/roi_detection.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "tests/support/test_support.h"

namespace a3d::workers {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// A package print: blocks of random colours (many SIFT corners), seeded, lightly blurred.
cv::Mat RandomBlocks(int rows, int cols, int block, uint32_t seed, int blur) {
  std::mt19937 random(seed);
  std::uniform_int_distribution<int> level(0, 255);
  cv::Mat image(rows, cols, CV_8UC3);
  for (int y = 0; y < rows; y += block) {
    for (int x = 0; x < cols; x += block) {
      image(cv::Rect(x, y, std::min(block, cols - x), std::min(block, rows - y)))
          .setTo(cv::Scalar(level(random), level(random), level(random)));
    }
  }
  cv::GaussianBlur(image, image, cv::Size(blur, blur), 0);
  return image;
}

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

// Propagation on a rendered scan: a textured package front (0.6 x 0.45 m) on a wall at
// z = 2 m, six colour frames at 5 Hz from a camera moving along x. Detection runs on every
// other frame (frame_stride 2); with the wall mesh and the trajectory, the package's
// placement carries it to the frames in between.
class DetectRoisPropagationTest : public ::testing::Test {
 protected:
  static constexpr double kWallZ = 2.0;
  static constexpr int kFrames = 6;
  static constexpr int64_t kStartNs = 1'000'000'000;

  void SetUp() override {
    const cv::Mat reference = RandomBlocks(225, 300, 15, 7, 3);
    fs::create_directories(dir_ / "scan" / "rgb");
    fs::create_directories(dir_ / "scan" / "depth");
    ASSERT_TRUE(cv::imwrite((dir_ / "reference.png").string(), reference));
    testing::WriteTextFile(dir_ / "roi_definitions.json",
                           R"({"rois": [{"id": 4, "name": "Muesli", "parts": [{"part": 0, "image": "reference.png"}]}]})");

    RgbdScan scan;
    scan.camera = camera_;
    std::vector<TimedPose> trajectory;
    for (int i = 0; i < kFrames; ++i) {
      const int64_t t = kStartNs + i * 200'000'000;
      const Rigid3d pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.25 + 0.1 * i, 0.03, 0));
      scan.rgb.push_back({t, absl::StrCat("rgb/", i, ".png")});
      scan.depth.push_back({t, absl::StrCat("depth/", i, ".png")});
      trajectory.push_back({t, pose});
      poses_.push_back(pose);
      const cv::Mat frame = Render(reference, pose);
      ASSERT_TRUE(cv::imwrite((dir_ / "scan" / "rgb" / absl::StrCat(i, ".png")).string(), frame));
      ASSERT_TRUE(cv::imwrite((dir_ / "scan" / "depth" / absl::StrCat(i, ".png")).string(),
                              cv::Mat(camera_.height, camera_.width, CV_16U, cv::Scalar(0))));
    }
    ASSERT_TRUE(WriteTumScan(scan, dir_ / "scan").ok());
    TriangleMesh wall;
    wall.vertices = {{-3, -3, 2}, {3, -3, 2}, {3, 3, 2}, {-3, 3, 2}};
    wall.faces = {{0, 1, 2}, {0, 2, 3}};
    ASSERT_TRUE(WritePly(wall, dir_ / "wall.ply").ok());
    ASSERT_TRUE(WriteFileAtomically(dir_ / "trajectory.txt", FormatTumTrajectory(trajectory)).ok());
    fs::create_directories(dir_ / "out");
  }

  std::vector<Eigen::Vector2d> TrueOutline(const Rigid3d& world_from_camera) const {
    std::vector<Eigen::Vector2d> out;
    for (const Eigen::Vector3d& corner : corners_world_) out.push_back(*camera_.Project(world_from_camera.Inverse() * corner));
    return out;
  }

  // The reference warped onto a grey, faintly noisy frame through the wall's homography.
  cv::Mat Render(const cv::Mat& reference, const Rigid3d& pose) const {
    cv::Mat frame(camera_.height, camera_.width, CV_8UC3);
    cv::randu(frame, cv::Scalar(120, 120, 120), cv::Scalar(136, 136, 136));
    const std::vector<Eigen::Vector2d> outline = TrueOutline(pose);
    const float w = static_cast<float>(reference.cols), h = static_cast<float>(reference.rows);
    const std::vector<cv::Point2f> from = {{-0.5f, -0.5f}, {w - 0.5f, -0.5f}, {w - 0.5f, h - 0.5f}, {-0.5f, h - 0.5f}};
    std::vector<cv::Point2f> to;
    for (const Eigen::Vector2d& p : outline) to.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
    cv::warpPerspective(reference, frame, cv::getPerspectiveTransform(from, to), frame.size(), cv::INTER_LINEAR,
                        cv::BORDER_TRANSPARENT);
    return frame;
  }

  StageContext Context(nlohmann::json parameters) {
    return StageContext{dir_ / "scan", dir_ / "out", std::move(parameters), "scan", {}, {}};
  }

  testing::TempDir dir_;
  const Camera camera_ = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  const std::array<Eigen::Vector3d, 4> corners_world_ = {
      Eigen::Vector3d(-0.3, -0.225, kWallZ), Eigen::Vector3d(0.3, -0.225, kWallZ), Eigen::Vector3d(0.3, 0.225, kWallZ),
      Eigen::Vector3d(-0.3, 0.225, kWallZ)};
  std::vector<Rigid3d> poses_;
};

TEST_F(DetectRoisPropagationTest, ThePlacementCarriesDetectionsToTheFramesNotSearched) {
  const absl::StatusOr<StageResult> result = RunDetectRois(Context({{"definitions", (dir_ / "roi_definitions.json").string()},
                                                                    {"mesh", (dir_ / "wall.ply").string()},
                                                                    {"trajectory", (dir_ / "trajectory.txt").string()},
                                                                    {"frame_stride", 2}}));
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& report = result->summary;
  EXPECT_EQ(report["propagation"]["ran"], true) << report.dump(2);
  EXPECT_EQ(report["propagation"]["placements"], 1) << report.dump(2);
  EXPECT_EQ(report["detections"], 3) << report.dump(2);

  absl::StatusOr<std::vector<RoiPolygon>> rows = ReadRoiPolygonsCsv(dir_ / "out" / "detections.csv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  std::set<int64_t> detected_frames, propagated_frames;
  std::istringstream csv(testing::ReadTextFile(dir_ / "out" / "detections.csv"));
  std::string line;
  std::getline(csv, line);  // header
  while (std::getline(csv, line)) {
    const int64_t frame = std::stoll(line.substr(0, line.find(',')));
    const bool propagated = line.size() > 11 && line.substr(line.size() - 11) == ",propagated";
    (propagated ? propagated_frames : detected_frames).insert(frame);
  }
  EXPECT_EQ(detected_frames, (std::set<int64_t>{0, 2, 4}));
  EXPECT_EQ(propagated_frames, (std::set<int64_t>{1, 3, 5}));
  ASSERT_EQ(rows->size(), 6u);
  for (const RoiPolygon& row : *rows) {
    EXPECT_EQ(row.roi_id, 4);
    EXPECT_GT(roi::ConvexPolygonIou(row.polygon_px, TrueOutline(poses_[row.frame_index])), 0.97)
        << "frame " << row.frame_index;
  }
  const nlohmann::json placements = nlohmann::json::parse(testing::ReadTextFile(dir_ / "out" / "placements.json"));
  ASSERT_EQ(placements["placements"].size(), 1u);
  EXPECT_EQ(placements["placements"][0]["frames"], 3);
  for (int k = 0; k < 4; ++k) {
    const auto& c = placements["placements"][0]["corners_m"][k];
    EXPECT_LT((Eigen::Vector3d(c[0], c[1], c[2]) - corners_world_[k]).norm(), 0.01) << "corner " << k;
  }
}

// Detections below min_inliers are not reported themselves; with propagation they are
// searched for (down to min_inliers_placed) and two agreeing in 3D make a placement, whose
// outlines are reported. min_inliers is set beyond any detection here (the reference has
// 237 SIFT features, a view of it matches far fewer), so all are weak.
TEST_F(DetectRoisPropagationTest, WeakDetectionsAreReportedOnlyThroughTheirPlacement) {
  nlohmann::json parameters = {{"definitions", (dir_ / "roi_definitions.json").string()},
                               {"mesh", (dir_ / "wall.ply").string()},
                               {"trajectory", (dir_ / "trajectory.txt").string()},
                               {"frame_stride", 2},
                               {"min_inliers", 230}};
  const absl::StatusOr<StageResult> result = RunDetectRois(Context(parameters));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["detections"], 0) << result->summary.dump(2);
  EXPECT_EQ(result->summary["rejected"]["weak"], 3) << result->summary.dump(2);
  EXPECT_EQ(result->summary["propagation"]["placements"], 1) << result->summary.dump(2);
  absl::StatusOr<std::vector<RoiPolygon>> rows = ReadRoiPolygonsCsv(dir_ / "out" / "detections.csv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 6u) << "the placement's outline in every frame, the searched ones too";
  for (const RoiPolygon& row : *rows) {
    EXPECT_GT(roi::ConvexPolygonIou(row.polygon_px, TrueOutline(poses_[row.frame_index])), 0.97)
        << "frame " << row.frame_index;
  }

  // Without the mesh nothing is weak: the detector keeps min_inliers, and finds nothing.
  fs::remove_all(dir_ / "out");
  fs::create_directories(dir_ / "out");
  parameters.erase("mesh");
  const absl::StatusOr<StageResult> alone = RunDetectRois(Context(parameters));
  ASSERT_TRUE(alone.ok()) << alone.status();
  EXPECT_EQ(alone->summary["detections"], 0);
  EXPECT_FALSE(alone->summary["rejected"].contains("weak")) << alone->summary.dump(2);
}

// Only frame 0 is searched: its one detection makes no placement (min_placement_frames 2),
// but the other frames show the reference where that placement puts it, so the appearance
// check confirms it and it is carried to them. Where they show another package, it is not.
TEST_F(DetectRoisPropagationTest, APlacementDetectedOnceIsConfirmedByHowTheOtherFramesLook) {
  const nlohmann::json parameters = {{"definitions", (dir_ / "roi_definitions.json").string()},
                                     {"mesh", (dir_ / "wall.ply").string()},
                                     {"trajectory", (dir_ / "trajectory.txt").string()},
                                     {"frame_stride", kFrames}};
  absl::StatusOr<StageResult> result = RunDetectRois(Context(parameters));
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& appearance = result->summary["propagation"]["appearance"];
  EXPECT_EQ(result->summary["detections"], 1) << result->summary.dump(2);
  EXPECT_EQ(appearance["candidates"], 1) << appearance.dump();
  EXPECT_EQ(appearance["views_compared"], kFrames - 1) << appearance.dump();
  EXPECT_EQ(appearance["confirmed"], 1) << appearance.dump();
  EXPECT_EQ(result->summary["propagation"]["placements"], 1);
  absl::StatusOr<std::vector<RoiPolygon>> rows = ReadRoiPolygonsCsv(dir_ / "out" / "detections.csv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), static_cast<size_t>(kFrames)) << "the detection and 5 outlines";
  const nlohmann::json placements = nlohmann::json::parse(testing::ReadTextFile(dir_ / "out" / "placements.json"));
  ASSERT_EQ(placements["placements"].size(), 1u);
  EXPECT_EQ(placements["placements"][0]["frames"], 1);
  EXPECT_EQ(placements["placements"][0]["confirmed_by_appearance"], true);
  for (const RoiPolygon& row : *rows) {
    EXPECT_GT(roi::ConvexPolygonIou(row.polygon_px, TrueOutline(poses_[row.frame_index])), 0.97)
        << "frame " << row.frame_index;
  }

  // Off: the one detection, nothing carried.
  fs::remove_all(dir_ / "out");
  fs::create_directories(dir_ / "out");
  nlohmann::json off = parameters;
  off["confirm_by_appearance"] = false;
  result = RunDetectRois(Context(off));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["propagation"]["placements"], 0);
  EXPECT_EQ(result->summary["propagated"], 0);

  // The other frames show another package there (random blocks of another seed).
  const cv::Mat other = RandomBlocks(225, 300, 15, 99, 3);
  for (int i = 1; i < kFrames; ++i) {
    ASSERT_TRUE(cv::imwrite((dir_ / "scan" / "rgb" / absl::StrCat(i, ".png")).string(), Render(other, poses_[i])));
  }
  fs::remove_all(dir_ / "out");
  fs::create_directories(dir_ / "out");
  result = RunDetectRois(Context(parameters));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["propagation"]["appearance"]["views_compared"], kFrames - 1);
  EXPECT_EQ(result->summary["propagation"]["appearance"]["confirmed"], 0);
  EXPECT_EQ(result->summary["propagated"], 0);
}

// The front search on a rendered shelf: three package fronts (0.3 x 0.4 m, 10 cm apart) at
// z = 2 m before a back wall at 2.3 m, facing a camera that moves along x. Two show ROI
// references, the third an unknown print. SIFT is kept from reporting anything (min_inliers
// 200: a print has about 240 features, a view of it at 75 x 100 px matches far fewer), so
// what is found, the mesh's fronts found.
class DetectRoisFrontSearchTest : public ::testing::Test {
 protected:
  static constexpr int kFrames = 4;

  // Front k's corners: top-left, top-right, bottom-right, bottom-left seen from the camera
  // (image up is -y).
  static std::array<Eigen::Vector3d, 4> Front(int k) {
    const double x0 = -0.5 + 0.4 * k, x1 = x0 + 0.3, y0 = -0.2, y1 = 0.2;
    return {Eigen::Vector3d(x0, y0, 2), Eigen::Vector3d(x1, y0, 2), Eigen::Vector3d(x1, y1, 2), Eigen::Vector3d(x0, y1, 2)};
  }

  // A rectangle facing -z (the camera), as triangles of 1 cm.
  static void AddRectangle(double x0, double x1, double y0, double y1, double z, TriangleMesh* mesh) {
    const int nx = static_cast<int>(std::lround((x1 - x0) / 0.01)), ny = static_cast<int>(std::lround((y1 - y0) / 0.01));
    const int base = static_cast<int>(mesh->vertices.size());
    for (int j = 0; j <= ny; ++j) {
      for (int i = 0; i <= nx; ++i) {
        mesh->vertices.emplace_back(static_cast<float>(x0 + (x1 - x0) * i / nx), static_cast<float>(y0 + (y1 - y0) * j / ny),
                                    static_cast<float>(z));
      }
    }
    auto at = [&](int i, int j) { return base + j * (nx + 1) + i; };
    for (int j = 0; j < ny; ++j) {
      for (int i = 0; i < nx; ++i) {
        mesh->faces.emplace_back(at(i, j), at(i + 1, j + 1), at(i + 1, j));
        mesh->faces.emplace_back(at(i, j), at(i, j + 1), at(i + 1, j + 1));
      }
    }
  }

  void SetUp() override {
    prints_ = {RandomBlocks(320, 240, 16, 11, 5), RandomBlocks(320, 240, 16, 12, 5), RandomBlocks(320, 240, 16, 13, 5)};
    fs::create_directories(dir_ / "scan" / "rgb");
    fs::create_directories(dir_ / "scan" / "depth");
    ASSERT_TRUE(cv::imwrite((dir_ / "a.png").string(), prints_[0]));
    ASSERT_TRUE(cv::imwrite((dir_ / "b.png").string(), prints_[1]));
    testing::WriteTextFile(dir_ / "roi_definitions.json",
                           R"({"rois": [{"id": 7, "name": "Tea", "parts": [{"part": 0, "image": "a.png"}]},
                                        {"id": 9, "name": "Coffee", "parts": [{"part": 0, "image": "b.png"}]}]})");
    RgbdScan scan;
    scan.camera = camera_;
    std::vector<TimedPose> trajectory;
    for (int i = 0; i < kFrames; ++i) {
      const int64_t t = 1'000'000'000 + i * 200'000'000;
      const Rigid3d pose(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.15 + 0.1 * i, 0.02, 0));
      scan.rgb.push_back({t, absl::StrCat("rgb/", i, ".png")});
      scan.depth.push_back({t, absl::StrCat("depth/", i, ".png")});
      trajectory.push_back({t, pose});
      poses_.push_back(pose);
      cv::Mat frame(camera_.height, camera_.width, CV_8UC3);
      cv::randu(frame, cv::Scalar(60, 60, 60), cv::Scalar(76, 76, 76));  // the back wall
      for (int k = 0; k < 3; ++k) {
        const std::vector<Eigen::Vector2d> outline = Outline(pose, k);
        const float w = static_cast<float>(prints_[k].cols), h = static_cast<float>(prints_[k].rows);
        const std::vector<cv::Point2f> from = {{-0.5f, -0.5f}, {w - 0.5f, -0.5f}, {w - 0.5f, h - 0.5f}, {-0.5f, h - 0.5f}};
        std::vector<cv::Point2f> to;
        for (const Eigen::Vector2d& p : outline) to.emplace_back(static_cast<float>(p.x()), static_cast<float>(p.y()));
        cv::warpPerspective(prints_[k], frame, cv::getPerspectiveTransform(from, to), frame.size(), cv::INTER_LINEAR,
                            cv::BORDER_TRANSPARENT);
      }
      ASSERT_TRUE(cv::imwrite((dir_ / "scan" / "rgb" / absl::StrCat(i, ".png")).string(), frame));
      ASSERT_TRUE(cv::imwrite((dir_ / "scan" / "depth" / absl::StrCat(i, ".png")).string(),
                              cv::Mat(camera_.height, camera_.width, CV_16U, cv::Scalar(0))));
    }
    ASSERT_TRUE(WriteTumScan(scan, dir_ / "scan").ok());
    TriangleMesh shelf;
    for (int k = 0; k < 3; ++k) AddRectangle(-0.5 + 0.4 * k, -0.2 + 0.4 * k, -0.2, 0.2, 2.0, &shelf);
    AddRectangle(-1.5, 1.5, -0.6, 0.6, 2.3, &shelf);
    ASSERT_TRUE(WritePly(shelf, dir_ / "shelf.ply").ok());
    ASSERT_TRUE(WriteFileAtomically(dir_ / "trajectory.txt", FormatTumTrajectory(trajectory)).ok());
    fs::create_directories(dir_ / "out");
  }

  std::vector<Eigen::Vector2d> Outline(const Rigid3d& world_from_camera, int k) const {
    std::vector<Eigen::Vector2d> out;
    for (const Eigen::Vector3d& corner : Front(k)) out.push_back(*camera_.Project(world_from_camera.Inverse() * corner));
    return out;
  }

  nlohmann::json Parameters() const {
    return {{"definitions", (dir_ / "roi_definitions.json").string()},
            {"mesh", (dir_ / "shelf.ply").string()},
            {"trajectory", (dir_ / "trajectory.txt").string()},
            {"min_inliers", 200},
            {"min_inliers_placed", 200}};
  }

  testing::TempDir dir_;
  const Camera camera_ = Camera::Pinhole(640, 480, 500, 500, 319.5, 239.5);
  std::vector<cv::Mat> prints_;
  std::vector<Rigid3d> poses_;
};

TEST_F(DetectRoisFrontSearchTest, TheFrontsThatShowAReferenceBecomePlacementsTheOtherDoesNot) {
  absl::StatusOr<StageResult> result = RunDetectRois(
      StageContext{dir_ / "scan", dir_ / "out", Parameters(), "scan", {}, {}});
  ASSERT_TRUE(result.ok()) << result.status();
  const nlohmann::json& search = result->summary["propagation"]["front_search"];
  EXPECT_EQ(result->summary["detections"], 0) << result->summary.dump(2);
  EXPECT_EQ(search["ran"], true) << search.dump();
  EXPECT_EQ(search["found"], 2) << search.dump();
  const nlohmann::json placements = nlohmann::json::parse(testing::ReadTextFile(dir_ / "out" / "placements.json"));
  ASSERT_EQ(placements["placements"].size(), 2u);
  std::map<int, int> front_of_roi = {{7, 0}, {9, 1}};
  for (const nlohmann::json& p : placements["placements"]) {
    EXPECT_EQ(p["found_by_front_search"], true);
    const int k = front_of_roi.at(p["roi_id"].get<int>());
    for (int c = 0; c < 4; ++c) {
      const auto& corner = p["corners_m"][c];
      EXPECT_LT((Eigen::Vector3d(corner[0], corner[1], corner[2]) - Front(k)[c]).norm(), 0.012)
          << "ROI " << p["roi_id"] << " corner " << c;
    }
  }
  absl::StatusOr<std::vector<RoiPolygon>> rows = ReadRoiPolygonsCsv(dir_ / "out" / "detections.csv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  ASSERT_EQ(rows->size(), 2u * kFrames) << "both fronts in every frame";
  for (const RoiPolygon& row : *rows) {
    EXPECT_GT(roi::ConvexPolygonIou(row.polygon_px, Outline(poses_[row.frame_index], front_of_roi.at(row.roi_id))), 0.93)
        << "ROI " << row.roi_id << " frame " << row.frame_index;
  }
  const std::string fronts = testing::ReadTextFile(dir_ / "out" / "fronts.csv");
  EXPECT_THAT(fronts, HasSubstr(",placed\n"));
  EXPECT_THAT(fronts, HasSubstr(",no_match\n")) << "the unknown print";

  // Off: nothing.
  fs::remove_all(dir_ / "out");
  fs::create_directories(dir_ / "out");
  nlohmann::json off = Parameters();
  off["search_fronts"] = false;
  result = RunDetectRois(StageContext{dir_ / "scan", dir_ / "out", off, "scan", {}, {}});
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["propagation"]["placements"], 0);
  EXPECT_EQ(result->summary["propagation"]["front_search"]["ran"], false);
  EXPECT_FALSE(fs::exists(dir_ / "out" / "fronts.csv"));
}

TEST_F(DetectRoisPropagationTest, AMeshThatCannotBeReadFailsTheJobBeforeAnyFrameIsSearched) {
  testing::WriteTextFile(dir_ / "broken.ply", "ply\nformat nonsense\n");
  StageContext context = Context({{"definitions", (dir_ / "roi_definitions.json").string()},
                                  {"mesh", (dir_ / "broken.ply").string()},
                                  {"trajectory", (dir_ / "trajectory.txt").string()}});
  int frames_reported = 0;
  context.progress = Progress(
      [&](double, std::string_view message) {
        if (message.substr(0, 6) == "frame ") ++frames_reported;
      },
      [] { return false; });
  const absl::StatusOr<StageResult> result = RunDetectRois(context);
  ASSERT_FALSE(result.ok());
  EXPECT_THAT(result.status().message(), HasSubstr("broken.ply"));
  EXPECT_EQ(frames_reported, 0);
  EXPECT_TRUE(fs::is_empty(dir_ / "out"));
}

TEST_F(DetectRoisPropagationTest, WithoutAMeshItDetectsOnlyAndSaysWhatPropagationNeeds) {
  const absl::StatusOr<StageResult> result =
      RunDetectRois(Context({{"definitions", (dir_ / "roi_definitions.json").string()}, {"frame_stride", 2}}));
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(result->summary["propagation"]["ran"], false);
  EXPECT_THAT(result->summary["warnings"].dump(), HasSubstr("--param mesh="));
  EXPECT_EQ(result->summary["propagated"], 0);
  EXPECT_FALSE(fs::exists(dir_ / "out" / "placements.json"));
  absl::StatusOr<std::vector<RoiPolygon>> rows = ReadRoiPolygonsCsv(dir_ / "out" / "detections.csv");
  ASSERT_TRUE(rows.ok()) << rows.status();
  EXPECT_EQ(rows->size(), 3u);
}

}  // namespace
}  // namespace a3d::workers
