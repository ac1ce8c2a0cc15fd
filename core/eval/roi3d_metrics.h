#pragma once
// 3D ROI labelling against the true ROI faces (docs/evaluation.md, "3D ROI"). Each result
// face is transferred to the true face nearest to its centroid (identity when the results
// label the true mesh). Per ROI r: R = result faces labelled r (their area), T = true
// faces with roi r, I = the part of R transferred onto T, capped at T; overlap =
// I / (R + T - I), the area IoU (exact on the true mesh). Labels with roi_id < 0 are ignored.

#include <map>
#include <optional>
#include <vector>

#include "core/eval/result_tables.h"
#include "core/mesh/triangle_mesh.h"
#include "core/raycast/raycast_scene.h"

namespace a3d {

struct FaceTransfer {
  std::vector<double> result_face_area_m2;
  std::vector<int> true_face;  // per result face; -1 when no true face was found
};

// Result faces are the true faces.
FaceTransfer IdentityTransfer(const std::vector<double>& true_face_areas_m2);
// `result` must be in the true world frame. Only the faces named in `labels` are looked up
// (a reconstruction has millions of faces, few of them labelled); the others get -1.
FaceTransfer TransferFacesToTruth(const TriangleMesh& result, const RaycastScene& truth_scene,
                                  const std::vector<FaceRoiLabel>& labels);

struct RoiSurfaceOverlap {
  double result_area_m2 = 0.0;
  double true_area_m2 = 0.0;
  double intersection_area_m2 = 0.0;
  std::optional<double> Iou() const;  // nullopt when both areas are 0
};

struct Roi3dOverlap {
  std::map<int, RoiSurfaceOverlap> per_roi;
  std::optional<double> mean_iou;  // over ROIs with an IoU
};

// `roi_ids`: the ROIs to report (e.g. those of rois.json); ROIs found among the labels or
// the true faces are added. `truth_face_roi` / `true_face_areas_m2`: per true face.
Roi3dOverlap ComputeRoi3dOverlap(const std::vector<FaceRoiLabel>& labels,
                                 const FaceTransfer& transfer,
                                 const std::vector<int>& truth_face_roi,
                                 const std::vector<double>& true_face_areas_m2,
                                 const std::vector<int>& roi_ids);

}  // namespace a3d
