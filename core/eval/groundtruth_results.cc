// WriteGroundTruthResults (declared in evaluate.h): the ground truth in the results layout.

#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/eval/dataset_layout.h"
#include "core/eval/evaluate.h"
#include "core/eval/fixation_metrics.h"
#include "core/eval/result_tables.h"
#include "core/eval/roi_definition_ids.h"
#include "core/mesh/ply_io.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

absl::Status CreateParent(const fs::path& path) {
  std::error_code error;
  fs::create_directories(path.parent_path(), error);
  if (error) {
    return absl::PermissionDeniedError(absl::StrCat(path.parent_path().string(),
                                                    ": cannot create folder: ", error.message()));
  }
  return absl::OkStatus();
}

// Byte-for-byte copy (through memory, written atomically).
absl::Status CopyFile(const fs::path& from, const fs::path& to) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(from));
  A3D_RETURN_IF_ERROR(CreateParent(to));
  return WriteFileAtomically(to, content);
}

absl::Status WriteTrueGazeHits(const fs::path& gaze_truth, const RoiIdMap& definition_ids, const fs::path& gaze_hits) {
  A3D_ASSIGN_OR_RETURN(const std::vector<GazeTruthSample> truth, ReadGazeTruthCsv(gaze_truth));
  std::vector<GazeHit> hits;
  hits.reserve(truth.size());
  for (const GazeTruthSample& sample : truth) {
    hits.push_back(
        GazeHit{sample.timestamp_ns, sample.p_hit_world, sample.face_id, DefinitionIdOf(definition_ids, sample.roi_id)});
  }
  A3D_RETURN_IF_ERROR(CreateParent(gaze_hits));
  return WriteGazeHitsCsv(hits, gaze_hits);
}

absl::Status WriteTrueFixations(const fs::path& gaze_truth, const fs::path& fixations) {
  A3D_ASSIGN_OR_RETURN(const std::vector<GazeTruthSample> truth, ReadGazeTruthCsv(gaze_truth));
  A3D_RETURN_IF_ERROR(CreateParent(fixations));
  return WriteFixationsCsv(TrueFixations(truth), fixations);
}

absl::Status WriteTrueFaceRois(const fs::path& scene_ply, const std::map<int, int>& definition_ids,
                               const ResultPaths& results) {
  A3D_ASSIGN_OR_RETURN(TriangleMesh mesh, ReadPly(scene_ply));
  MapRoiIds(definition_ids, &mesh.face_roi);
  if (mesh.face_roi.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(scene_ply.string(), ": faces have no roi_id property"));
  }
  std::vector<FaceRoiLabel> labels;
  for (size_t f = 0; f < mesh.face_roi.size(); ++f) {
    if (mesh.face_roi[f] >= 0) labels.push_back(FaceRoiLabel{static_cast<int>(f), mesh.face_roi[f]});
  }
  A3D_RETURN_IF_ERROR(CreateParent(results.roi3d_auto));
  A3D_RETURN_IF_ERROR(WriteFaceRoiCsv(labels, results.roi3d_auto));
  return WriteFaceRoiCsv(labels, results.roi3d_manual);
}

}  // namespace

absl::Status WriteGroundTruthResults(const fs::path& data_dir, const fs::path& results_dir) {
  const GroundTruthPaths truth(data_dir);
  const ResultPaths results(results_dir);
  A3D_ASSIGN_OR_RETURN(const std::vector<std::string> participants, truth.Participants());
  // Results name ROIs by the definitions (docs/rois.md), so the truth's placements are
  // written as their definitions' ids.
  A3D_ASSIGN_OR_RETURN(const RoiIdMap definition_ids, DefinitionIdsOfTrueRois(data_dir));
  A3D_RETURN_IF_ERROR(CopyFile(truth.scan_trajectory, results.slam_trajectory));
  A3D_RETURN_IF_ERROR(CopyFile(truth.scene_ply, results.mesh_ply));
  for (const std::string& participant : participants) {
    A3D_RETURN_IF_ERROR(CopyFile(truth.CameraTrajectory(participant),
                                 results.CameraTrajectory(participant)));
    A3D_RETURN_IF_ERROR(WriteTrueGazeHits(truth.GazeTruth(participant), definition_ids, results.GazeHits(participant)));
    A3D_RETURN_IF_ERROR(WriteTrueFixations(truth.GazeTruth(participant), results.Fixations(participant)));
  }
  if (definition_ids.empty()) {
    A3D_RETURN_IF_ERROR(CopyFile(truth.roi2d_csv, results.roi2d_detections));
  } else {
    A3D_ASSIGN_OR_RETURN(std::vector<RoiPolygon> polygons, ReadRoiPolygonsCsv(truth.roi2d_csv));
    MapRoiIds(definition_ids, &polygons);
    A3D_RETURN_IF_ERROR(CreateParent(results.roi2d_detections));
    A3D_RETURN_IF_ERROR(WriteRoiPolygonsCsv(polygons, results.roi2d_detections));
  }
  A3D_RETURN_IF_ERROR(WriteTrueFaceRois(truth.scene_ply, definition_ids, results));
  return CopyFile(truth.aoi_stats_json, results.aoi_stats_json);
}

}  // namespace a3d
