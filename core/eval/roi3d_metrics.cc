#include "core/eval/roi3d_metrics.h"

#include <algorithm>
#include <set>

namespace a3d {
namespace {

Eigen::Vector3f Centroid(const TriangleMesh& mesh, int face) {
  const Eigen::Vector3i& f = mesh.faces[face];
  return (mesh.vertices[f[0]] + mesh.vertices[f[1]] + mesh.vertices[f[2]]) / 3.0f;
}

}  // namespace

std::optional<double> RoiSurfaceOverlap::Iou() const {
  // Capped so that a reconstruction with doubled surface cannot score above 1.
  const double intersection_m2 = std::min(intersection_area_m2, true_area_m2);
  const double union_m2 = result_area_m2 + true_area_m2 - intersection_m2;
  if (union_m2 <= 0.0) return std::nullopt;
  return intersection_m2 / union_m2;
}

FaceTransfer IdentityTransfer(const std::vector<double>& true_face_areas_m2) {
  FaceTransfer transfer;
  transfer.result_face_area_m2 = true_face_areas_m2;
  transfer.true_face.resize(true_face_areas_m2.size());
  for (size_t f = 0; f < transfer.true_face.size(); ++f) transfer.true_face[f] = static_cast<int>(f);
  return transfer;
}

FaceTransfer TransferFacesToTruth(const TriangleMesh& result, const RaycastScene& truth_scene,
                                  const std::vector<FaceRoiLabel>& labels) {
  FaceTransfer transfer;
  transfer.result_face_area_m2 = FaceAreas(result);
  transfer.true_face.assign(result.faces.size(), -1);
  for (const FaceRoiLabel& label : labels) {
    int& true_face = transfer.true_face[label.face_id];
    if (true_face < 0) true_face = truth_scene.Closest(Centroid(result, label.face_id)).face_id;
  }
  return transfer;
}

Roi3dOverlap ComputeRoi3dOverlap(const std::vector<FaceRoiLabel>& labels,
                                 const FaceTransfer& transfer,
                                 const std::vector<int>& truth_face_roi,
                                 const std::vector<double>& true_face_areas_m2,
                                 const std::vector<int>& roi_ids) {
  Roi3dOverlap overlap;
  for (int roi : roi_ids) overlap.per_roi[roi];
  for (size_t f = 0; f < truth_face_roi.size(); ++f) {
    if (truth_face_roi[f] >= 0) overlap.per_roi[truth_face_roi[f]].true_area_m2 += true_face_areas_m2[f];
  }
  std::set<std::pair<int, int>> roi_faces;  // a face listed twice for an ROI counts once
  for (const FaceRoiLabel& label : labels) {
    if (label.roi_id >= 0) roi_faces.emplace(label.roi_id, label.face_id);
  }
  for (const auto& [roi, face] : roi_faces) {
    RoiSurfaceOverlap& entry = overlap.per_roi[roi];
    const double area_m2 = transfer.result_face_area_m2[face];
    entry.result_area_m2 += area_m2;
    const int true_face = transfer.true_face[face];
    if (true_face >= 0 && truth_face_roi[true_face] == roi) entry.intersection_area_m2 += area_m2;
  }
  double iou_sum = 0.0;
  int iou_count = 0;
  for (const auto& [roi, entry] : overlap.per_roi) {
    if (const std::optional<double> iou = entry.Iou()) {
      iou_sum += *iou;
      ++iou_count;
    }
  }
  if (iou_count > 0) overlap.mean_iou = iou_sum / iou_count;
  return overlap;
}

}  // namespace a3d
