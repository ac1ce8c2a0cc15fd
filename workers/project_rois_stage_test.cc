// Stage project-rois on a hand-made scan folder: a wall at z = 2 (2 m x 2 m, 20 x 20 cells)
// passed by the colour camera along x at 30 Hz, an HD camera 6 cm to its right at 10 Hz, and
// in every HD frame the true polygons of two rectangles on the wall (ROI 1: x in
// [-0.8, -0.2], ROI 2: x in [0.2, 0.8], both y in [-0.5, 0.5]) projected with the true HD
// pose; one more HD frame lies after the trajectory (no pose), and one frame carries a wrong
// ROI 2 polygon in the middle of the wall (a single bad detection: must not make a 3D ROI).

#include "workers/project_rois_stage.h"

#include <set>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/eval/result_tables.h"
#include "core/mesh/ply_io.h"
#include "core/roi/roi_regions.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "tests/support/test_support.h"

namespace a3d::workers {
namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;
using ::testing::HasSubstr;

constexpr int64_t kStartNs = 1'000'000'000;
constexpr double kWallZ = 2.0;
const Camera kRgbCamera = Camera::Pinhole(320, 240, 200, 200, 159.5, 119.5);
const Camera kHdCamera = Camera::Pinhole(640, 480, 400, 400, 319.5, 239.5);
const Rigid3d kRgbFromHd(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.06, 0, 0));

TriangleMesh Wall() {
  TriangleMesh mesh;
  constexpr int kN = 20;
  for (int j = 0; j <= kN; ++j) {
    for (int i = 0; i <= kN; ++i) mesh.vertices.emplace_back(-1.0 + 2.0 * i / kN, -1.0 + 2.0 * j / kN, kWallZ);
  }
  for (int j = 0; j < kN; ++j) {
    for (int i = 0; i < kN; ++i) {
      const int a = j * (kN + 1) + i;
      mesh.faces.emplace_back(a, a + 1, a + kN + 2);
      mesh.faces.emplace_back(a, a + kN + 2, a + kN + 1);
    }
  }
  return mesh;
}

// The colour camera at time t: x from -0.3 to 0.3 m over the first second, looking along +z.
Rigid3d WorldFromRgb(int64_t t_ns) {
  const double s = std::clamp(1e-9 * (t_ns - kStartNs), 0.0, 1.0);
  return Rigid3d(Eigen::Quaterniond::Identity(), Eigen::Vector3d(-0.3 + 0.6 * s, 0.02, 0));
}

std::string PolygonText(const Camera& camera, const Rigid3d& world_from_camera, double x0, double x1) {
  std::string text;
  const Rigid3d camera_from_world = world_from_camera.Inverse();
  for (const Eigen::Vector3d& corner : {Eigen::Vector3d(x0, -0.5, kWallZ), Eigen::Vector3d(x1, -0.5, kWallZ),
                                        Eigen::Vector3d(x1, 0.5, kWallZ), Eigen::Vector3d(x0, 0.5, kWallZ)}) {
    const Eigen::Vector2d p = *camera.Project(camera_from_world * corner);
    absl::StrAppend(&text, text.empty() ? "" : " ", p.x(), " ", p.y());
  }
  return text;
}

class ProjectRoisStageTest : public ::testing::Test {
 protected:
  // The scan folder (with or without the HD stream), the mesh, the trajectory, polygons.csv
  // for the frames polygons refer to, roi_definitions.json.
  void WriteInputs(bool with_hd) {
    RgbdScan scan;
    scan.camera = kRgbCamera;
    std::vector<TimedPose> trajectory;
    for (int i = 0; i <= 30; ++i) {
      const int64_t t = kStartNs + i * 33'333'333;
      scan.rgb.push_back({t, absl::StrCat("rgb/", i, ".png")});
      scan.depth.push_back({t, absl::StrCat("depth/", i, ".png")});
      trajectory.push_back({t, WorldFromRgb(t)});
    }
    std::vector<TimedFile> frames = scan.rgb;
    Camera camera = kRgbCamera;
    Rigid3d rgb_from_frame = Rigid3d::Identity();
    if (with_hd) {
      HdColourStream hd;
      hd.camera = kHdCamera;
      hd.rgb_from_hd = kRgbFromHd;
      for (int i = 0; i < 10; ++i) hd.images.push_back({kStartNs + 50'000'000 + i * 100'000'000, "hd_rgb/x.jpg"});
      hd.images.push_back({kStartNs + 1'500'000'000, "hd_rgb/late.jpg"});  // after the last pose
      scan.hd = hd;
      frames = hd.images;
      camera = kHdCamera;
      rgb_from_frame = kRgbFromHd;
    }
    ASSERT_TRUE(WriteTumScan(scan, dir_ / "scan").ok());
    ASSERT_TRUE(WritePly(Wall(), dir_ / "wall.ply").ok());
    ASSERT_TRUE(WriteFileAtomically(dir_ / "trajectory.txt", FormatTumTrajectory(trajectory)).ok());
    // Polygons in every frame (the last HD frame has no pose: its polygons are never used),
    // plus one wrong ROI 2 polygon in frame 3.
    std::string csv = "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px,detector\n";
    for (size_t k = 0; k < frames.size(); k += with_hd ? 1 : 3) {
      const Rigid3d pose = WorldFromRgb(frames[k].timestamp_ns) * rgb_from_frame;
      for (const auto& [roi, x0, x1] : {std::tuple{1, -0.8, -0.2}, std::tuple{2, 0.2, 0.8}}) {
        absl::StrAppend(&csv, k, ",", frames[k].timestamp_ns, ",", roi, ",0,0.9,40,\"",
                        PolygonText(camera, pose, x0, x1), "\",test\n");
      }
      if (k == 3) {
        absl::StrAppend(&csv, k, ",", frames[k].timestamp_ns, ",2,0,0.3,12,\"", PolygonText(camera, pose, -0.1, 0.1),
                        "\",test\n");
      }
      ++polygon_frames_;
    }
    testing::WriteTextFile(dir_ / "polygons.csv", csv);
    testing::WriteTextFile(dir_ / "roi_definitions.json", R"({"rois": [
      {"id": 1, "name": "Cereal", "parts": [{"part": 0, "image": "cereal.png"}]},
      {"id": 2, "name": "Tea", "parts": [{"part": 0, "image": "tea.png"}]},
      {"id": 3, "name": "Coffee", "parts": [{"part": 0, "image": "coffee.png"}]}]})");
    fs::create_directories(dir_ / "out");
  }

  StageContext Context(json parameters) {
    return StageContext{dir_ / "scan", dir_ / "out", std::move(parameters), "scan", {}, {}};
  }
  json Inputs() {
    return {{"mesh", (dir_ / "wall.ply").string()},
            {"trajectory", (dir_ / "trajectory.txt").string()},
            {"polygons", (dir_ / "polygons.csv").string()},
            {"definitions", (dir_ / "roi_definitions.json").string()}};
  }

  // Faces of the wall whose centroid is in x in (x0, x1), |y| < 0.5.
  std::set<int> Strip(double x0, double x1) {
    std::set<int> faces;
    const TriangleMesh wall = Wall();
    for (int face = 0; face < static_cast<int>(wall.faces.size()); ++face) {
      const Eigen::Vector3d c = roi::FaceCentroid(wall, face);
      if (c.x() > x0 && c.x() < x1 && std::abs(c.y()) < 0.5) faces.insert(face);
    }
    return faces;
  }

  std::map<int, std::set<int>> FacesByRoi() {
    absl::StatusOr<std::vector<FaceRoiLabel>> labels = ReadFaceRoiCsv(dir_ / "out" / "roi_faces.csv");
    EXPECT_TRUE(labels.ok()) << labels.status();
    std::map<int, std::set<int>> faces;
    if (labels.ok()) {
      for (const FaceRoiLabel& label : *labels) faces[label.roi_id].insert(label.face_id);
    }
    return faces;
  }

  json ReadJson(const std::string& name) { return json::parse(testing::ReadTextFile(dir_ / "out" / name)); }

  testing::TempDir dir_;
  int polygon_frames_ = 0;
};

TEST_F(ProjectRoisStageTest, LabelsTheTwoRectanglesFromTheHdFramesAndWritesEveryFile) {
  WriteInputs(/*with_hd=*/true);
  const absl::StatusOr<StageResult> result = RunProjectRois(Context(Inputs()));
  ASSERT_TRUE(result.ok()) << result.status();

  const std::set<int> roi1 = Strip(-0.8, -0.2), roi2 = Strip(0.2, 0.8);
  ASSERT_EQ(roi1.size(), 120u);  // 6 columns x 10 rows x 2 faces
  const std::map<int, std::set<int>> faces = FacesByRoi();
  ASSERT_EQ(faces.size(), 2u);  // the single wrong polygon of ROI 2 labelled nothing of its own
  EXPECT_EQ(faces.at(1), roi1);
  EXPECT_EQ(faces.at(2), roi2);

  const json rois = ReadJson("rois.json");
  ASSERT_EQ(rois["rois"].size(), 2u);
  EXPECT_EQ(rois["rois"][0]["id"], 1);
  EXPECT_EQ(rois["rois"][0]["name"], "Cereal");
  EXPECT_EQ(rois["rois"][0]["faces"], 120);
  EXPECT_NEAR(rois["rois"][0]["area_m2"].get<double>(), 0.6, 1e-6);
  EXPECT_NEAR(rois["rois"][0]["centroid_m"][0].get<double>(), -0.5, 1e-6);
  EXPECT_NEAR(rois["rois"][0]["centroid_m"][2].get<double>(), kWallZ, 1e-6);
  ASSERT_EQ(rois["rois"][0]["components"].size(), 1u);
  EXPECT_NEAR(rois["rois"][0]["components"][0]["area_m2"].get<double>(), 0.6, 1e-6);
  EXPECT_EQ(rois["rois"][1]["name"], "Tea");
  EXPECT_NEAR(rois["rois"][1]["centroid_m"][0].get<double>(), 0.5, 1e-6);

  absl::StatusOr<TriangleMesh> labelled = ReadPly(dir_ / "out" / "mesh_rois.ply");
  ASSERT_TRUE(labelled.ok()) << labelled.status();
  ASSERT_EQ(labelled->face_roi.size(), Wall().faces.size());
  for (int face = 0; face < static_cast<int>(labelled->face_roi.size()); ++face) {
    const int expected = roi1.count(face) ? 1 : roi2.count(face) ? 2 : -1;
    EXPECT_EQ(labelled->face_roi[face], expected) << "face " << face;
  }

  const json report = ReadJson("report.json");
  EXPECT_EQ(report["source"], "hd_rgb");
  EXPECT_EQ(report["views"], 10);
  EXPECT_EQ(report["frames_without_pose"], 1);
  EXPECT_EQ(report["first_frames_without_pose"], json::array({10}));
  EXPECT_EQ(report["polygons"], 2 * 11 + 1);
  EXPECT_EQ(report["polygons_used"], 2 * 10 + 1);
  EXPECT_EQ(report["faces_labelled"], 240);
  ASSERT_EQ(report["rois"].size(), 3u);
  EXPECT_EQ(report["rois"][2]["name"], "Coffee");  // defined, never seen: listed with a warning
  EXPECT_EQ(report["rois"][2]["faces"], 0);
  EXPECT_THAT(report["warnings"].dump(), HasSubstr("ROI 3 (Coffee) has no face: no view had a polygon of it"));
  EXPECT_EQ(report["options"]["min_in_votes"], 2);
  EXPECT_EQ(result->summary, report);
  EXPECT_EQ(result->outputs.size(), 4u);
}

TEST_F(ProjectRoisStageTest, WithoutAnHdStreamThePolygonsAreOnTheColourFrames) {
  WriteInputs(/*with_hd=*/false);
  const absl::StatusOr<StageResult> result = RunProjectRois(Context(Inputs()));
  ASSERT_TRUE(result.ok()) << result.status();
  const std::map<int, std::set<int>> faces = FacesByRoi();
  ASSERT_EQ(faces.size(), 2u);
  EXPECT_EQ(faces.at(1), Strip(-0.8, -0.2));
  EXPECT_EQ(faces.at(2), Strip(0.2, 0.8));
  const json report = ReadJson("report.json");
  EXPECT_EQ(report["source"], "rgb");
  EXPECT_EQ(report["views"], polygon_frames_);
  EXPECT_EQ(report["frames_without_pose"], 0);
}

TEST_F(ProjectRoisStageTest, ManualRoisOverrideAndJobInputsWinOverParameters) {
  WriteInputs(/*with_hd=*/true);
  testing::WriteTextFile(dir_ / "rois3d.json", R"({"rois": [
    {"id": 3, "box": {"min_m": [-0.8, -0.5, 1.9], "max_m": [-0.5, 0.5, 2.1]}},
    {"id": 3, "faces": [0, 1]}]})");
  json parameters = Inputs();
  parameters["mesh"] = "nowhere.ply";  // the job input wins
  parameters["rois3d"] = "rois3d.json";
  parameters["vote_threshold"] = "0.6";
  StageContext context = Context(parameters);
  context.input_files["mesh"] = dir_ / "wall.ply";
  fs::copy_file(dir_ / "rois3d.json", dir_ / "scan" / "rois3d.json");  // relative to the input folder
  const absl::StatusOr<StageResult> result = RunProjectRois(context);
  ASSERT_TRUE(result.ok()) << result.status();
  const std::map<int, std::set<int>> faces = FacesByRoi();
  std::set<int> manual = Strip(-0.8, -0.5);
  manual.insert({0, 1});
  EXPECT_EQ(faces.at(3), manual);
  EXPECT_EQ(faces.at(1), Strip(-0.5, -0.2));
  const json report = ReadJson("report.json");
  EXPECT_EQ(report["mesh"]["source"], "job input 'mesh'");
  EXPECT_EQ(report["manual_rois"], 2);
  EXPECT_EQ(report["options"]["vote_threshold"], 0.6);
}

TEST_F(ProjectRoisStageTest, WithoutMeshTrajectoryOrPolygonsItSaysWhatToRun) {
  WriteInputs(/*with_hd=*/true);
  auto error = [&](json parameters) {
    const absl::StatusOr<StageResult> result = RunProjectRois(Context(std::move(parameters)));
    return result.ok() ? std::string("ok") : std::string(result.status().message());
  };
  json no_mesh = Inputs();
  no_mesh.erase("mesh");
  EXPECT_THAT(error(no_mesh), HasSubstr("run fuse-mesh first"));
  json no_trajectory = Inputs();
  no_trajectory.erase("trajectory");
  EXPECT_THAT(error(no_trajectory), HasSubstr("run build-model first"));
  json nothing = Inputs();
  nothing.erase("polygons");
  EXPECT_THAT(error(nothing), HasSubstr("run detect-rois first"));
  json missing = Inputs();
  missing["mesh"] = "nowhere.ply";
  EXPECT_THAT(error(missing), HasSubstr("nowhere.ply"));
  json bad = Inputs();
  bad["vote_threshold"] = 2;
  EXPECT_THAT(error(bad), HasSubstr("'vote_threshold' must be in [0, 1]"));
  bad = Inputs();
  bad["min_in_vote"] = 1;
  EXPECT_THAT(error(bad), HasSubstr("unknown parameter 'min_in_vote'"));
  bad = Inputs();
  bad["source"] = "depth";
  EXPECT_THAT(error(bad), HasSubstr("must be auto, hd_rgb or rgb"));
}

TEST_F(ProjectRoisStageTest, PolygonsThatDoNotFitTheScanOrTheDefinitionsAreRejectedByRow) {
  WriteInputs(/*with_hd=*/true);
  auto error = [&](const std::string& csv_rows, const std::string& definitions = "") {
    testing::WriteTextFile(dir_ / "bad.csv", "frame_index,timestamp_ns,roi_id,polygon_px\n" + csv_rows);
    json parameters = Inputs();
    parameters["polygons"] = (dir_ / "bad.csv").string();
    if (!definitions.empty()) {
      testing::WriteTextFile(dir_ / "defs.json", definitions);
      parameters["definitions"] = (dir_ / "defs.json").string();
    }
    const absl::StatusOr<StageResult> result = RunProjectRois(Context(parameters));
    return result.ok() ? std::string("ok") : std::string(result.status().message());
  };
  const std::string square = "\"10 10 50 10 50 50 10 50\"";
  EXPECT_THAT(error("11,1000000,1," + square + "\n"), HasSubstr("frame_index 11 is not a row of hd_rgb.txt (11 frames)"));
  EXPECT_THAT(error("0,1000000,1," + square + "\n"), HasSubstr("is not frame 0's time in hd_rgb.txt (1050000000)"));
  EXPECT_THAT(error("0,1050000000,7," + square + "\n"), HasSubstr("roi_id 7 is not in"));
  EXPECT_THAT(error("0,1050000000,1,\"10 10 50 10\"\n"), HasSubstr("at least 3 vertices"));
  EXPECT_THAT(error("0,1050000000,1," + square + "\n", R"({"rois": [{"id": 1, "name": ""}]})"),
              HasSubstr("'name' must be a non-empty string"));
  testing::WriteTextFile(dir_ / "scan" / "rois3d.json", R"({"rois": [{"id": 1, "faces": [0], "box": {}}]})");
  json parameters = Inputs();
  parameters["rois3d"] = "rois3d.json";
  const absl::StatusOr<StageResult> both = RunProjectRois(Context(parameters));
  ASSERT_FALSE(both.ok());
  EXPECT_THAT(std::string(both.status().message()), HasSubstr("exactly one of 'faces', 'box' and 'polygon'"));
  testing::WriteTextFile(dir_ / "scan" / "rois3d.json", R"({"rois": [{"id": 1, "faces": [0, 800]}]})");
  const absl::StatusOr<StageResult> out_of_range = RunProjectRois(Context(parameters));
  ASSERT_FALSE(out_of_range.ok());
  EXPECT_THAT(std::string(out_of_range.status().message()), HasSubstr("face 800 is not a face of the mesh (800 faces)"));
}

TEST_F(ProjectRoisStageTest, ACancelledJobStopsWithCancelled) {
  WriteInputs(/*with_hd=*/true);
  StageContext context = Context(Inputs());
  context.progress = Progress([](double, std::string_view) {}, [] { return true; });
  const absl::StatusOr<StageResult> result = RunProjectRois(context);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace a3d::workers
