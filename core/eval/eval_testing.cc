#include "core/eval/eval_testing.h"

#include "absl/strings/str_cat.h"
#include "core/eval/aoi_stats.h"
#include "core/mesh/ply_io.h"
#include "core/scan/scan_text.h"
#include "core/scan/tum_format.h"
#include "core/util/status.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::testing {
namespace fs = std::filesystem;
namespace {

constexpr int64_t kFrameNs = 33'333'333;

// Adds the quad x0..x1 by z0..z1 at depth y as two faces facing -y.
void AddWallQuad(float x0, float x1, float z0, float z1, float y, int roi, TriangleMesh* mesh) {
  const int base = static_cast<int>(mesh->vertices.size());
  mesh->vertices.insert(mesh->vertices.end(), {{x0, y, z0}, {x1, y, z0}, {x1, y, z1}, {x0, y, z1}});
  mesh->faces.insert(mesh->faces.end(), {{base, base + 1, base + 2}, {base, base + 2, base + 3}});
  mesh->face_roi.insert(mesh->face_roi.end(), {roi, roi});
  mesh->face_visible.insert(mesh->face_visible.end(), {1, 1});
}

std::string FormatPoint(const std::optional<Eigen::Vector3d>& p) {
  if (!p) return ",,";
  return absl::StrCat(FormatDoubleExact(p->x()), ",", FormatDoubleExact(p->y()), ",",
                      FormatDoubleExact(p->z()));
}

std::string GazeTruthCsv(const std::vector<GazeTruthSample>& samples) {
  std::string text =
      "timestamp_ns,event,gaze_x_px,gaze_y_px,eye_x_m,eye_y_m,eye_z_m,point_x_m,point_y_m,"
      "point_z_m,face_id,roi_id\n";
  for (const GazeTruthSample& s : samples) {
    absl::StrAppend(&text, s.timestamp_ns, ",", a3d::ToAbsl(GazeEventTypeName(s.event)), ",",
                    s.gaze_px.x(), ",", s.gaze_px.y(), ",", FormatPoint(s.p_eye_world), ",",
                    FormatPoint(s.p_hit_world), ",", s.face_id, ",", s.roi_id, "\n");
  }
  return text;
}

AoiStats TrueAoiStats(const std::vector<GazeTruthSample>& samples) {
  std::vector<AoiSample> aoi;
  for (const GazeTruthSample& s : samples) aoi.push_back({s.timestamp_ns, s.roi_id, s.event});
  AoiStats stats;
  stats.participants["p01"] = ComputeAoiStats(aoi).value();
  return stats;
}

constexpr char kRoisJson[] = R"({"rois": [
  {"id": 1, "name": "Milk_01", "product": "Milk",
   "corners_world": [[1, 1.99, 1], [1.5, 1.99, 1], [1.5, 1.99, 1.5], [1, 1.99, 1.5]]},
  {"id": 2, "name": "Tea_01", "product": "Tea",
   "corners_world": [[2.5, 1.99, 1], [3, 1.99, 1], [3, 1.99, 1.5], [2.5, 1.99, 1.5]]}
]}
)";

// Two HD frames: ROI 1 in both, ROI 2 in the second.
constexpr char kRoi2dCsv[] =
    "frame_index,timestamp_ns,roi_id,polygon_px\n"
    "0,1000000000,1,100 100 300 100 300 250 100 250\n"
    "1,1033333333,1,120 100 320 100 320 250 120 250\n"
    "1,1033333333,2,500 400 640 400 640 520 500 520\n";

}  // namespace

TriangleMesh TestScene() {
  TriangleMesh mesh;
  AddWallQuad(0, 4, 0, 2, 2.0f, -1, &mesh);
  AddWallQuad(1, 1.5f, 1, 1.5f, 1.99f, 1, &mesh);
  AddWallQuad(2.5f, 3, 1, 1.5f, 1.99f, 2, &mesh);
  const int base = static_cast<int>(mesh.vertices.size());
  mesh.vertices.insert(mesh.vertices.end(), {{0, 0, 0}, {4, 0, 0}, {4, 2, 0}, {0, 2, 0}});
  mesh.faces.insert(mesh.faces.end(), {{base, base + 2, base + 1}, {base, base + 3, base + 2}});
  mesh.face_roi.insert(mesh.face_roi.end(), {-1, -1});
  mesh.face_visible.insert(mesh.face_visible.end(), {0, 0});
  return mesh;
}

std::vector<TimedPose> StraightTrajectory(int count, double step_m, int64_t start_ns) {
  // Camera z (forward) = world +y, camera x = world +x, camera y (down) = world -z.
  Eigen::Matrix3d world_from_camera_rotation;
  world_from_camera_rotation << 1, 0, 0, 0, 0, 1, 0, -1, 0;
  std::vector<TimedPose> poses;
  for (int i = 0; i < count; ++i) {
    poses.push_back(TimedPose{start_ns + i * kFrameNs,
                              Rigid3d(Eigen::Quaterniond(world_from_camera_rotation),
                                      Eigen::Vector3d(0.5 + i * step_m, 0.5, 1.5))});
  }
  return poses;
}

std::vector<GazeTruthSample> TestGazeTruth(const std::vector<TimedPose>& camera) {
  std::vector<GazeTruthSample> samples;
  for (size_t i = 0; i < camera.size(); ++i) {
    GazeTruthSample s;
    s.timestamp_ns = camera[i].timestamp_ns;
    s.p_eye_world = camera[i].world_from_camera.translation;
    s.gaze_px = Eigen::Vector2d(600 + i, 400);
    const size_t phase = (i / 8) % 3;  // 8 samples on ROI 1, 8 on ROI 2, 8 on the wall
    s.event = i % 8 == 7 ? GazeEventType::kSaccade : GazeEventType::kFixation;
    if (i % 23 == 22) s.event = GazeEventType::kBlink;
    if (i % 10 == 9) {
      s.event = GazeEventType::kSaccade;  // looks up into the void
    } else if (phase == 0) {
      s.p_hit_world = Eigen::Vector3d(1.25, 1.99, 1.25);
      s.face_id = 2;
      s.roi_id = 1;
    } else if (phase == 1) {
      s.p_hit_world = Eigen::Vector3d(2.75, 1.99, 1.2);
      s.face_id = 4;
      s.roi_id = 2;
    } else {
      s.p_hit_world = Eigen::Vector3d(0.5, 2.0, 0.5);
      s.face_id = 0;
    }
    samples.push_back(s);
  }
  return samples;
}

void WriteTestDataSet(const fs::path& data_dir) {
  const fs::path truth = data_dir / "groundtruth";
  const fs::path recording = truth / "recordings" / "p01";
  fs::create_directories(recording);
  ASSERT_TRUE(WritePly(TestScene(), truth / "scene.ply").ok());
  WriteTextFile(truth / "rois.json", kRoisJson);
  WriteTextFile(truth / "scan_trajectory.txt", FormatTumTrajectory(StraightTrajectory(120, 0.025)));
  WriteTextFile(truth / "roi2d.csv", kRoi2dCsv);
  const std::vector<TimedPose> camera = StraightTrajectory(60, 0.02, 5'000'000'000);
  WriteTextFile(recording / "camera_trajectory.txt", FormatTumTrajectory(camera));
  const std::vector<GazeTruthSample> gaze = TestGazeTruth(camera);
  WriteTextFile(recording / "gaze_truth.csv", GazeTruthCsv(gaze));
  ASSERT_TRUE(WriteAoiStatsJson(TrueAoiStats(gaze), truth / "aoi_stats.json").ok());
}

}  // namespace a3d::testing
