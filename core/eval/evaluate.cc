#include "core/eval/evaluate.h"

#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/eval/aoi_compare.h"
#include "core/eval/dataset_layout.h"
#include "core/eval/fixation_metrics.h"
#include "core/eval/gaze_metrics.h"
#include "core/eval/localization_metrics.h"
#include "core/eval/metrics_json.h"
#include "core/eval/result_tables.h"
#include "core/eval/roi3d_metrics.h"
#include "core/eval/roi_definition_ids.h"
#include "core/mesh/ply_io.h"
#include "core/scan/camera_json.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

using Json = nlohmann::json;

bool Exists(const fs::path& path) {
  std::error_code error;
  return fs::exists(path, error);
}

// The true scene, loaded once for the mesh and 3D ROI sections.
struct TrueScene {
  TriangleMesh mesh;
  std::unique_ptr<RaycastScene> raycast;
  std::vector<double> face_areas_m2;
};

// Splits the true participants into those with a result file and those without.
class ParticipantFiles {
 public:
  template <typename PathOf>
  ParticipantFiles(const std::vector<std::string>& participants, PathOf path_of) {
    for (const std::string& participant : participants) {
      (Exists(path_of(participant)) ? present_ : missing_).push_back(participant);
    }
  }
  const std::vector<std::string>& present() const { return present_; }
  const std::vector<std::string>& missing() const { return missing_; }

 private:
  std::vector<std::string> present_;
  std::vector<std::string> missing_;
};

class Evaluator {
 public:
  Evaluator(const fs::path& data_dir, const fs::path& results_dir, const EvaluationOptions& options)
      : data_dir_(data_dir), truth_(data_dir), results_(results_dir), options_(options) {}

  absl::StatusOr<Json> Run() {
    A3D_RETURN_IF_ERROR(options_.Validate());
    if (!Exists(results_.dir)) {
      return absl::NotFoundError(absl::StrCat(results_.dir.string(), ": no such folder"));
    }
    A3D_RETURN_IF_ERROR(EvaluateSlam());
    A3D_RETURN_IF_ERROR(EvaluateMesh());
    A3D_RETURN_IF_ERROR(EvaluateLocalization());
    A3D_RETURN_IF_ERROR(EvaluateGaze());
    A3D_RETURN_IF_ERROR(EvaluateFixations());
    A3D_RETURN_IF_ERROR(EvaluateRoi2d());
    A3D_RETURN_IF_ERROR(EvaluateRoi3d());
    A3D_RETURN_IF_ERROR(EvaluateAoi());
    if (output_.empty()) {
      return absl::NotFoundError(absl::StrCat(
          results_.dir.string(), ": no results to evaluate (looked for slam/trajectory.txt, "
          "mesh/mesh.ply, localization/, gaze/ (gaze_hits.csv, fixations.csv), roi2d/detections.csv, "
          "roi3d/auto.csv, roi3d/manual.csv, aoi/aoi_stats.json)"));
    }
    output_["alignment"] = {{"source", alignment_source_},
                            {"truth_from_results", ToJson(truth_from_results_)}};
    return output_;
  }

 private:
  absl::Status EvaluateSlam() {
    if (!Exists(results_.slam_trajectory)) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const std::vector<TimedPose> estimated,
                         ReadTumTrajectory(results_.slam_trajectory));
    A3D_ASSIGN_OR_RETURN(const std::vector<TimedPose> truth, ReadTumTrajectory(truth_.scan_trajectory));
    absl::StatusOr<TrajectoryErrors> errors =
        ComputeTrajectoryErrors(estimated, truth, options_.trajectory);
    if (!errors.ok()) return Annotate(errors.status(), results_.slam_trajectory.string());
    output_["slam"] = ToJson(*errors);
    if (options_.align_to_slam_trajectory) {
      truth_from_results_ = errors->truth_from_estimate;
      alignment_source_ = "slam/trajectory.txt";
    }
    return absl::OkStatus();
  }

  absl::StatusOr<const TrueScene*> Truth() {
    if (true_scene_) return &*true_scene_;
    TrueScene scene;
    A3D_ASSIGN_OR_RETURN(scene.mesh, ReadPly(truth_.scene_ply));
    A3D_ASSIGN_OR_RETURN(scene.raycast, RaycastScene::Create(scene.mesh));
    scene.face_areas_m2 = FaceAreas(scene.mesh);
    true_scene_ = std::move(scene);
    return &*true_scene_;
  }

  // OUT/mesh/mesh.ply in the true world frame; nullptr when OUT has no mesh.
  absl::StatusOr<const TriangleMesh*> ResultMesh() {
    if (!Exists(results_.mesh_ply)) return nullptr;
    if (!result_mesh_) {
      A3D_ASSIGN_OR_RETURN(const TriangleMesh mesh, ReadPly(results_.mesh_ply));
      result_mesh_ = TransformMesh(mesh, truth_from_results_);
    }
    return &*result_mesh_;
  }

  absl::Status EvaluateMesh() {
    A3D_ASSIGN_OR_RETURN(const TriangleMesh* mesh, ResultMesh());
    if (mesh == nullptr) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const TrueScene* truth, Truth());
    std::optional<ObservedSurface> observed;
    if (options_.completeness_on_observed_surface && Exists(truth_.scan_trajectory) &&
        Exists(truth_.scan_camera_json)) {
      A3D_ASSIGN_OR_RETURN(observed, ScanObservedSurface(data_dir_, *truth->raycast, options_.observed_surface));
    }
    MeshMetricsOptions mesh_options = options_.mesh;
    mesh_options.keep_uncovered_samples = !options_.uncovered_samples_ply.empty();
    absl::StatusOr<MeshMetrics> metrics = ComputeMeshMetrics(
        *mesh, truth->mesh, *truth->raycast, mesh_options, observed ? &*observed : nullptr);
    if (!metrics.ok()) return Annotate(metrics.status(), results_.mesh_ply.string());
    if (mesh_options.keep_uncovered_samples) {
      TriangleMesh points;
      points.vertices = std::move(metrics->uncovered_samples_world);
      A3D_RETURN_IF_ERROR(WritePly(points, options_.uncovered_samples_ply));
    }
    Json json = ToJson(*metrics);
    if (observed) {
      json["observed_surface"] = {{"frames_cast", observed->frames_cast()},
                                  {"depth_returns", observed->depth_returns()},
                                  {"marked_cells", observed->marked_cells()},
                                  {"cell_size_m", observed->cell_size_m()}};
    }
    output_["mesh"] = std::move(json);
    return absl::OkStatus();
  }

  absl::StatusOr<const std::vector<std::string>*> Participants() {
    if (!participants_) {
      A3D_ASSIGN_OR_RETURN(participants_, truth_.Participants());
    }
    return &*participants_;
  }

  absl::Status EvaluateLocalization() {
    if (!Exists(results_.localization_dir)) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const std::vector<std::string>* participants, Participants());
    const ParticipantFiles files(*participants, [&](const std::string& p) {
      return results_.CameraTrajectory(p);
    });
    LocalizationMetrics all;
    Json per_participant = Json::object();
    for (const std::string& participant : *participants) {
      A3D_ASSIGN_OR_RETURN(const std::vector<TimedPose> truth,
                           ReadTumTrajectory(truth_.CameraTrajectory(participant)));
      std::vector<TimedPose> estimated;
      if (Exists(results_.CameraTrajectory(participant))) {
        A3D_ASSIGN_OR_RETURN(estimated, ReadTumTrajectory(results_.CameraTrajectory(participant)));
      }
      const LocalizationMetrics metrics = ComputeLocalizationMetrics(
          estimated, truth, truth_from_results_, options_.trajectory.association);
      per_participant[participant] = ToJson(metrics);
      all.Add(metrics);
    }
    Json json = ToJson(all);
    json["participants"] = std::move(per_participant);
    json["participants_without_results"] = files.missing();
    output_["localization"] = std::move(json);
    return absl::OkStatus();
  }

  absl::Status EvaluateGaze() {
    if (!Exists(results_.gaze_dir)) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const std::vector<std::string>* participants, Participants());
    const ParticipantFiles files(*participants, [&](const std::string& p) {
      return results_.GazeHits(p);
    });
    GazeErrors all;
    Json per_participant = Json::object();
    // Gaze hits carry the ROI definitions' ids (the labelled mesh's); so does the truth here.
    A3D_ASSIGN_OR_RETURN(const RoiIdMap definition_ids, DefinitionIdsOfTrueRois(data_dir_));
    for (const std::string& participant : files.present()) {
      A3D_ASSIGN_OR_RETURN(std::vector<GazeTruthSample> truth, ReadGazeTruthCsv(truth_.GazeTruth(participant)));
      for (GazeTruthSample& sample : truth) sample.roi_id = DefinitionIdOf(definition_ids, sample.roi_id);
      A3D_ASSIGN_OR_RETURN(const std::vector<GazeHit> hits,
                           ReadGazeHitsCsv(results_.GazeHits(participant)));
      const GazeErrors errors = ComputeGazeErrors(truth, hits, truth_from_results_);
      per_participant[participant] = ToJson(errors);
      all.Add(errors);
    }
    Json json = ToJson(all);
    json["participants"] = std::move(per_participant);
    json["participants_without_results"] = files.missing();
    output_["gaze"] = std::move(json);
    return absl::OkStatus();
  }

  // Reported when some participant has gaze/<P>/fixations.csv; times only, so no alignment.
  absl::Status EvaluateFixations() {
    if (!Exists(results_.gaze_dir)) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const std::vector<std::string>* participants, Participants());
    const ParticipantFiles files(*participants, [&](const std::string& p) { return results_.Fixations(p); });
    if (files.present().empty()) return absl::OkStatus();
    FixationScores all;
    Json per_participant = Json::object();
    for (const std::string& participant : files.present()) {
      A3D_ASSIGN_OR_RETURN(const std::vector<GazeTruthSample> truth, ReadGazeTruthCsv(truth_.GazeTruth(participant)));
      A3D_ASSIGN_OR_RETURN(const std::vector<FixationInterval> detected,
                           ReadFixationsCsv(results_.Fixations(participant)));
      const FixationScores scores = ScoreFixations(TrueFixations(truth), detected);
      per_participant[participant] = ToJson(scores);
      all.Add(scores);
    }
    Json json = ToJson(all);
    json["min_overlap_share"] = FixationMatchOptions().min_overlap_share;
    json["participants"] = std::move(per_participant);
    json["participants_without_results"] = files.missing();
    output_["fixations"] = std::move(json);
    return absl::OkStatus();
  }

  absl::Status EvaluateRoi2d() {
    if (!Exists(results_.roi2d_detections)) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(std::vector<RoiPolygon> truth, ReadRoiPolygonsCsv(truth_.roi2d_csv));
    A3D_ASSIGN_OR_RETURN(const RoiIdMap definition_ids, DefinitionIdsOfTrueRois(data_dir_));
    MapRoiIds(definition_ids, &truth);
    A3D_ASSIGN_OR_RETURN(const std::vector<RoiPolygon> detections,
                         ReadRoiPolygonsCsv(results_.roi2d_detections));
    A3D_ASSIGN_OR_RETURN(const Roi2dMetrics metrics,
                         ComputeRoi2dMetrics(truth, detections, options_.roi2d));
    output_["roi2d"] = ToJson(metrics);
    return absl::OkStatus();
  }

  // The ROI ids of rois.json (when present) and of the true faces.
  absl::StatusOr<std::vector<int>> RoiIds(const TrueScene& truth) {
    std::set<int> ids(truth.mesh.face_roi.begin(), truth.mesh.face_roi.end());
    ids.erase(-1);
    if (Exists(truth_.rois_json)) {
      A3D_ASSIGN_OR_RETURN(const std::vector<RoiDefinition> rois, ReadRoisJson(truth_.rois_json));
      A3D_ASSIGN_OR_RETURN(const RoiIdMap definition_ids, DefinitionIdsOfTrueRois(data_dir_));
      for (const RoiDefinition& roi : rois) ids.insert(DefinitionIdOf(definition_ids, roi.id));
    }
    return std::vector<int>(ids.begin(), ids.end());
  }

  struct Labelling {
    const char* key;  // output key
    fs::path path;
    std::vector<FaceRoiLabel> labels;
  };

  // roi3d/auto.csv and roi3d/manual.csv, those that exist, unread.
  std::vector<Labelling> RoiLabellings() const {
    std::vector<Labelling> labellings;
    for (Labelling labelling : {Labelling{"overlap_auto", results_.roi3d_auto, {}},
                                Labelling{"overlap_manual", results_.roi3d_manual, {}}}) {
      if (Exists(labelling.path)) labellings.push_back(std::move(labelling));
    }
    return labellings;
  }

  absl::Status EvaluateRoi3d() {
    std::vector<Labelling> labellings = RoiLabellings();
    if (labellings.empty()) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const TrueScene* truth, Truth());
    if (truth->mesh.face_roi.empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat(truth_.scene_ply.string(), ": faces have no roi_id property"));
    }
    A3D_ASSIGN_OR_RETURN(const TriangleMesh* result_mesh, ResultMesh());
    const TriangleMesh& labelled_mesh = result_mesh == nullptr ? truth->mesh : *result_mesh;
    std::vector<FaceRoiLabel> all_labels;
    for (Labelling& labelling : labellings) {
      A3D_ASSIGN_OR_RETURN(labelling.labels,
                           ReadFaceRoiCsv(labelling.path, static_cast<int64_t>(labelled_mesh.faces.size())));
      all_labels.insert(all_labels.end(), labelling.labels.begin(), labelling.labels.end());
    }
    const FaceTransfer transfer = result_mesh == nullptr
                                      ? IdentityTransfer(truth->face_areas_m2)
                                      : TransferFacesToTruth(*result_mesh, *truth->raycast, all_labels);
    A3D_ASSIGN_OR_RETURN(const std::vector<int> roi_ids, RoiIds(*truth));
    A3D_ASSIGN_OR_RETURN(const RoiIdMap definition_ids, DefinitionIdsOfTrueRois(data_dir_));
    std::vector<int> true_face_roi = truth->mesh.face_roi;
    MapRoiIds(definition_ids, &true_face_roi);
    Json json = {{"faces_labelled", result_mesh == nullptr ? "true mesh" : "mesh/mesh.ply"},
                 {"roi_ids", definition_ids.empty() ? "as in rois.json" : "ROI definitions (references/)"}};
    for (const Labelling& labelling : labellings) {
      json[labelling.key] = ToJson(ComputeRoi3dOverlap(labelling.labels, transfer, true_face_roi,
                                                       truth->face_areas_m2, roi_ids));
    }
    output_["roi3d"] = std::move(json);
    return absl::OkStatus();
  }

  absl::Status EvaluateAoi() {
    if (!Exists(results_.aoi_stats_json)) return absl::OkStatus();
    A3D_ASSIGN_OR_RETURN(const AoiStats computed, ReadAoiStatsJson(results_.aoi_stats_json));
    A3D_ASSIGN_OR_RETURN(const AoiStats truth, ReadAoiStatsJson(truth_.aoi_stats_json));
    output_["aoi"] = ToJson(CompareAoiStats(computed, truth));
    return absl::OkStatus();
  }

  fs::path data_dir_;
  GroundTruthPaths truth_;
  ResultPaths results_;
  EvaluationOptions options_;
  SimilarityTransform truth_from_results_;
  std::string alignment_source_ = "none (results taken to be in the true world frame)";
  std::optional<std::vector<std::string>> participants_;
  std::optional<TrueScene> true_scene_;
  std::optional<TriangleMesh> result_mesh_;
  Json output_ = Json::object();
};

}  // namespace

absl::Status EvaluationOptions::Validate() const {
  A3D_RETURN_IF_ERROR(trajectory.Validate());
  A3D_RETURN_IF_ERROR(mesh.Validate());
  A3D_RETURN_IF_ERROR(observed_surface.Validate());
  return roi2d.Validate();
}

namespace {

// The sensor keys of config.json's "depth" section that exist, into `options`.
absl::Status ReadSensorRange(const fs::path& config_json, ObservedSurfaceOptions* options) {
  A3D_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(config_json));
  const Json config = Json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (config.is_discarded() || !config.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(config_json.string(), ": not a JSON object"));
  }
  const auto depth = config.find("depth");
  if (depth == config.end()) return absl::OkStatus();
  for (auto [key, value] : {std::pair<const char*, double*>{"min_range_m", &options->min_range_m},
                            {"max_range_m", &options->max_range_m},
                            {"grazing_cos_min", &options->grazing_cos_min}}) {
    const auto item = depth->find(key);
    if (item == depth->end()) continue;
    if (!item->is_number()) {
      return absl::InvalidArgumentError(
          absl::StrCat(config_json.string(), ": depth.", key, " must be a number, found ", item->dump()));
    }
    *value = item->get<double>();
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ObservedSurface> ScanObservedSurface(const fs::path& data_dir, const RaycastScene& truth_scene,
                                                    ObservedSurfaceOptions options) {
  const GroundTruthPaths truth(data_dir);
  if (Exists(truth.sim_config_json)) A3D_RETURN_IF_ERROR(ReadSensorRange(truth.sim_config_json, &options));
  A3D_ASSIGN_OR_RETURN(const ScanCameraConfig camera, ReadCameraJson(truth.scan_camera_json));
  A3D_ASSIGN_OR_RETURN(const std::vector<TimedPose> trajectory, ReadTumTrajectory(truth.scan_trajectory));
  std::vector<Rigid3d> world_from_camera;
  world_from_camera.reserve(trajectory.size());
  for (const TimedPose& pose : trajectory) world_from_camera.push_back(pose.world_from_camera);
  absl::StatusOr<ObservedSurface> observed =
      ObservedSurface::FromScan(truth_scene, camera.camera, world_from_camera, options);
  if (!observed.ok()) return Annotate(observed.status(), truth.scan_trajectory.string());
  return observed;
}

absl::StatusOr<nlohmann::json> EvaluateResults(const fs::path& data_dir, const fs::path& results_dir,
                                               const EvaluationOptions& options) {
  return Evaluator(data_dir, results_dir, options).Run();
}

}  // namespace a3d
