#include "workers/detect_rois_stage.h"

#include <algorithm>
#include <chrono>
#include <map>

#include <opencv2/core.hpp>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "core/eval/polygon_iou.h"
#include "core/mesh/ply_io.h"
#include "core/roi/roi_definitions.h"
#include "core/roi/placement_appearance.h"
#include "core/roi/roi_placement.h"
#include "core/scan/scan_reader.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "workers/scan_frames.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

constexpr const char* kDetectionsHeader = "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px,source\n";

std::string PolygonText(const std::vector<Eigen::Vector2d>& polygon) {
  std::string out;
  for (const Eigen::Vector2d& p : polygon) absl::StrAppend(&out, out.empty() ? "" : " ", absl::StrFormat("%.2f %.2f", p.x(), p.y()));
  return out;
}

std::string Row(const roi::FrameDetections& frame, const roi::RoiDetection& d) {
  return absl::StrFormat("%d,%d,%d,%d,%.4f,%d,\"%s\"", frame.frame_index, frame.timestamp_ns, d.roi_id, d.part,
                         d.score, d.inliers, PolygonText(d.polygon_px));
}

// A kept detection, remembered for the propagation.
struct KeptDetection {
  int64_t frame_index = 0;
  int roi_id = 0;
  int part = 0;
  double score = 0;
  std::vector<Eigen::Vector2d> polygon_px;
  std::optional<std::array<Eigen::Vector2d, 4>> corners_px;  // the reference's outer corners, unclipped
  std::string row;            // its detections.csv row, without the source column
  bool contradicted = false;  // its placement lost a look-alike conflict in 3D
};

// The reference's outer corners through the detection's homography (nullopt when one maps
// to infinity).
std::optional<std::array<Eigen::Vector2d, 4>> OuterCornersInFrame(const roi::RoiDetection& d) {
  const double w = d.reference_width, h = d.reference_height;
  const std::array<Eigen::Vector2d, 4> outer = {Eigen::Vector2d(-0.5, -0.5), Eigen::Vector2d(w - 0.5, -0.5),
                                                Eigen::Vector2d(w - 0.5, h - 0.5), Eigen::Vector2d(-0.5, h - 0.5)};
  std::array<Eigen::Vector2d, 4> corners;
  for (int k = 0; k < 4; ++k) {
    const Eigen::Vector3d p = d.frame_from_reference * outer[k].homogeneous();
    if (!(std::abs(p.z()) > 1e-12)) return std::nullopt;
    corners[k] = p.head<2>() / p.z();
    if (!corners[k].allFinite()) return std::nullopt;
  }
  return corners;
}

struct Tables {
  std::map<int64_t, std::vector<std::string>> propagated_rows;  // frame -> rows
  std::string rejected = "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px,reason\n";
  std::map<int, json> per_roi;  // roi id -> counts
  int64_t kept_count = 0;
  std::map<std::string, int64_t> rejected_by_reason;
  std::vector<KeptDetection> kept;
  std::vector<KeptDetection> weak;  // lifted for the placements, not reported

  // Kept detections with fewer inliers than this only help find placements (reason "weak").
  int min_inliers_alone = 0;

  json& Counts(int roi_id) {
    json& counts = per_roi[roi_id];
    if (counts.is_null())
      counts = {{"detections", 0}, {"polygon", 0},      {"lookalike", 0}, {"lookalike_3d", 0},
                {"temporal", 0},   {"weak", 0},         {"propagated", 0}};
    return counts;
  }

  // The kept detections marked contradicted move to the rejected ones ("lookalike_3d").
  void DropContradicted() {
    for (const KeptDetection& d : kept) {
      if (!d.contradicted) continue;
      absl::StrAppend(&rejected, d.row, ",lookalike_3d\n");
      json& counts = Counts(d.roi_id);
      counts["detections"] = counts["detections"].get<int64_t>() - 1;
      counts["lookalike_3d"] = counts["lookalike_3d"].get<int64_t>() + 1;
      ++rejected_by_reason["lookalike_3d"];
      --kept_count;
    }
  }

  void Add(const roi::FrameDetections& frame) {
    for (const roi::RoiDetection& d : frame.detections) {
      json& counts = Counts(d.roi_id);
      if (d.rejection == roi::RejectionReason::kNone && d.inliers < min_inliers_alone) {
        weak.push_back({frame.frame_index, d.roi_id, d.part, d.score, d.polygon_px, OuterCornersInFrame(d), Row(frame, d)});
        absl::StrAppend(&rejected, Row(frame, d), ",weak\n");
        counts["weak"] = counts["weak"].get<int64_t>() + 1;
        ++rejected_by_reason["weak"];
      } else if (d.rejection == roi::RejectionReason::kNone) {
        kept.push_back({frame.frame_index, d.roi_id, d.part, d.score, d.polygon_px, OuterCornersInFrame(d), Row(frame, d)});
        counts["detections"] = counts["detections"].get<int64_t>() + 1;
        ++kept_count;
      } else {
        const std::string reason = roi::RejectionReasonName(d.rejection);
        absl::StrAppend(&rejected, Row(frame, d), ",", reason, "\n");
        counts[reason] = counts[reason].get<int64_t>() + 1;
        ++rejected_by_reason[reason];
      }
    }
  }
};

// What the appearance check did (report.json "propagation" "appearance").
struct AppearanceCheck {
  int64_t candidates = 0;      // placements detected in too few frames
  int64_t views_compared = 0;  // candidate outlines in other frames where both sides had texture
  int64_t confirmed = 0;       // joined the placements
  int64_t at_a_taken_place = 0;  // confirmed, but another placement is already there
  size_t first_confirmed = 0;     // index of the first confirmed one in the placements
};

// What the front search did (report.json "propagation" "front_search").
struct FrontSearch {
  bool ran = false;
  std::string why_not;
  roi::FrontProposalStats proposal_stats;
  int64_t proposals = 0;
  int64_t at_a_taken_place = 0;  // a placement is already there
  int64_t with_views = 0;        // proposals seen in a view large enough to compare
  int64_t matched = 0;           // showing one reference clearly
  int64_t overlapping = 0;       // matched, but overlapping a better match
  int64_t found = 0;             // joined the placements
  size_t first_found = 0;        // index of the first one in the placements
  double seconds = 0;
  std::string csv;               // fronts.csv: every proposal and what became of it
};

constexpr const char* kFrontsHeader =
    "proposal,plane,centre_x,centre_y,centre_z,width_m,height_m,views,best_roi_id,best_part,ncc,runner_up_roi_id,"
    "runner_up_ncc,outcome\n";

void AddFrontRow(FrontSearch* out, size_t index, const roi::FrontProposal& front, const roi::FrontMatch* match,
                 const std::vector<roi::RoiReference>& references, const std::string& outcome) {
  const std::array<Eigen::Vector3d, 4> corners = front.Corners();
  const Eigen::Vector3d centre = (corners[0] + corners[2]) / 2;
  std::string best = ",,,,";
  if (match && match->best >= 0) {
    const roi::RoiReference& b = references[match->best];
    best = absl::StrFormat("%d,%d,%.4f,%s,%s", b.roi_id, b.part, match->ncc,
                           match->runner_up >= 0 ? absl::StrCat(references[match->runner_up].roi_id) : "",
                           match->runner_up >= 0 ? absl::StrFormat("%.4f", match->runner_up_ncc) : "");
  }
  absl::StrAppend(&out->csv, absl::StrFormat("%d,%d,%.4f,%.4f,%.4f,%.4f,%.4f,%d,%s,%s\n", index, front.plane, centre.x(),
                                             centre.y(), centre.z(), front.right_m - front.left_m,
                                             front.top_m - front.bottom_m, match ? match->views : 0, best, outcome));
}

// What the propagation did (report.json "propagation").
struct Propagation {
  bool ran = false;
  std::string why_not;  // when it did not run
  std::vector<roi::RoiPlacement> placements;
  roi::PlacementStats stats;
  int64_t detections_without_pose = 0;
  int64_t frames_with_pose = 0;
  int64_t outlines = 0;     // polygons added
  int64_t duplicates = 0;   // outlines left out: a detection of the ROI covers them
  AppearanceCheck appearance;
  FrontSearch front_search;
  double seconds = 0;
};

bool OverlapsDetection(const std::vector<const KeptDetection*>& frame_detections, const roi::PlacementOutline& outline,
                       double duplicate_iou) {
  return std::any_of(frame_detections.begin(), frame_detections.end(), [&](const KeptDetection* d) {
    return d->roi_id == outline.roi_id && roi::ConvexPolygonIou(d->polygon_px, outline.polygon_px) > duplicate_iou;
  });
}

// The mesh and the trajectory propagation needs, read before any frame is searched so a bad
// file fails the job at once; `why_not` says what is missing when there are none.
struct PropagationInputs {
  std::optional<TriangleMesh> mesh;
  std::vector<TimedPose> trajectory;
  std::string why_not;
};

absl::StatusOr<PropagationInputs> ReadPropagationInputs(const StageContext& context,
                                                        const DetectRoisParameters& parameters) {
  PropagationInputs in;
  const std::optional<StageInput> mesh_input = FindStageInput(context, "mesh", parameters.mesh);
  const std::optional<StageInput> trajectory_input = FindStageInput(context, "trajectory", parameters.trajectory);
  if (!parameters.propagate) {
    in.why_not = "parameter propagate=false";
    return in;
  }
  if (!mesh_input || !trajectory_input) {
    in.why_not = absl::StrCat("no ", !mesh_input ? "mesh" : "trajectory",
                              ": the detections were not carried to the frames without one (run build-model and "
                              "fuse-mesh first, or give --param mesh=MESH.ply --param trajectory=TRAJECTORY.txt)");
    return in;
  }
  A3D_ASSIGN_OR_RETURN(in.mesh, ReadPly(mesh_input->path));
  if (in.mesh->faces.empty())
    return absl::InvalidArgumentError(absl::StrCat(mesh_input->description, ": the mesh has no faces"));
  A3D_ASSIGN_OR_RETURN(in.trajectory, ReadTumTrajectory(trajectory_input->path));
  if (in.trajectory.empty())
    return absl::InvalidArgumentError(absl::StrCat(trajectory_input->description, ": the trajectory has no poses"));
  return in;
}

// The best correlation of a look-alike of reference `own` (same size, another ROI) where
// the placement puts `own`; -1 without one.
double BestLookalikeCorrelation(const std::vector<roi::RoiReference>& references,
                                const std::vector<features::GrayImage>& greys, size_t own,
                                const features::GrayImage& frame, const Eigen::Matrix3d& frame_from_reference,
                                const std::vector<Eigen::Vector2d>& outline) {
  double best = -1;
  for (size_t r = 0; r < references.size(); ++r) {
    if (r == own || references[r].roi_id == references[own].roi_id || greys[r].width != greys[own].width ||
        greys[r].height != greys[own].height) {
      continue;
    }
    const std::optional<double> ncc = roi::ReferenceCorrelation(frame, greys[r], frame_from_reference, outline);
    if (ncc) best = std::max(best, *ncc);
  }
  return best;
}

// How many views of each candidate (another frame's visible outline of at least
// appearance_min_area_px) show its reference there, clearly better than any look-alike's;
// counts the views compared in *check.
absl::StatusOr<std::vector<int>> ConfirmingViews(const StageContext& context, const DetectRoisParameters& parameters,
                                                 const fs::path& scan_root, const FrameSource& source,
                                                 const std::vector<TimedPose>& trajectory,
                                                 const roi::RoiPlacementFinder& finder,
                                                 const std::vector<roi::RoiPlacement>& candidates,
                                                 const std::vector<roi::RoiReference>& references,
                                                 AppearanceCheck* check) {
  std::vector<features::GrayImage> greys;
  std::map<std::pair<int, int>, size_t> reference_of;
  for (size_t r = 0; r < references.size(); ++r) {
    greys.push_back(roi::GreyOf(references[r].image));
    reference_of[{references[r].roi_id, references[r].part}] = r;
  }
  std::vector<int> confirming_views(candidates.size(), 0);
  for (size_t i = 0; i < source.frames.size(); ++i) {
    if (i % 50 == 0) A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
    const std::optional<Rigid3d> pose = WorldFromFrame(source, trajectory, i, parameters.max_pose_gap_ns);
    if (!pose) continue;
    std::vector<roi::PlacementOutline> outlines;
    for (roi::PlacementOutline& outline : finder.Outlines(source.camera, *pose, candidates)) {
      const std::vector<int64_t>& detected_in = candidates[outline.placement].frame_indices;
      if (std::find(detected_in.begin(), detected_in.end(), static_cast<int64_t>(i)) != detected_in.end()) continue;
      if (PolygonArea(outline.polygon_px) < parameters.appearance_min_area_px) continue;
      outlines.push_back(std::move(outline));
    }
    if (outlines.empty()) continue;
    A3D_ASSIGN_OR_RETURN(const features::GrayImage frame, features::ReadGrayImage(scan_root / source.frames[i].path));
    for (const roi::PlacementOutline& outline : outlines) {
      const roi::RoiPlacement& candidate = candidates[outline.placement];
      const auto own = reference_of.find({candidate.roi_id, candidate.part});
      if (own == reference_of.end()) continue;
      const std::optional<Eigen::Matrix3d> frame_from_reference = roi::FrameFromReference(
          source.camera, *pose, candidate.corners_world, greys[own->second].width, greys[own->second].height);
      if (!frame_from_reference) continue;
      const std::optional<double> ncc =
          roi::ReferenceCorrelation(frame, greys[own->second], *frame_from_reference, outline.polygon_px);
      if (!ncc) continue;
      ++check->views_compared;
      if (*ncc < parameters.appearance_min_ncc) continue;  // the look-alikes need not be warped
      const double lookalike =
          BestLookalikeCorrelation(references, greys, own->second, frame, *frame_from_reference, outline.polygon_px);
      if (*ncc - lookalike >= parameters.appearance_margin) ++confirming_views[outline.placement];
    }
  }
  return confirming_views;
}

// Placements detected in too few frames (RoiPlacementFinder::FewFramePlacements) that another
// frame shows as its reference does (DetectRoisParameters::confirm_by_appearance) are added
// to `placements`, unless a placement is already at their place.
absl::StatusOr<AppearanceCheck> ConfirmByAppearance(const StageContext& context, const DetectRoisParameters& parameters,
                                                    const fs::path& scan_root, const FrameSource& source,
                                                    const std::vector<TimedPose>& trajectory,
                                                    const roi::RoiPlacementFinder& finder,
                                                    const std::vector<roi::RoiReference>& references,
                                                    std::vector<roi::RoiPlacement>* placements) {
  AppearanceCheck out;
  const std::vector<roi::RoiPlacement>& candidates = finder.FewFramePlacements();
  out.candidates = static_cast<int64_t>(candidates.size());
  if (candidates.empty()) return out;
  A3D_ASSIGN_OR_RETURN(const std::vector<int> confirming_views,
                       ConfirmingViews(context, parameters, scan_root, source, trajectory, finder, candidates,
                                       references, &out));
  // Most confirming views first, so of two look-alikes confirmed at one place the better
  // supported is the one kept.
  std::vector<size_t> order;
  for (size_t k = 0; k < candidates.size(); ++k) {
    if (confirming_views[k] > 0) order.push_back(k);
  }
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return confirming_views[a] > confirming_views[b]; });
  out.first_confirmed = placements->size();
  for (size_t k : order) {
    const bool taken = std::any_of(placements->begin(), placements->end(),
                                   [&](const roi::RoiPlacement& p) { return roi::AtOnePlace(p, candidates[k]); });
    if (taken) {
      ++out.at_a_taken_place;
      continue;
    }
    placements->push_back(candidates[k]);
    ++out.confirmed;
  }
  return out;
}

roi::RoiPlacement PlacementOfFront(const roi::FrontProposal& front, int roi_id, int part, double score) {
  roi::RoiPlacement p;
  p.roi_id = roi_id;
  p.part = part;
  p.corners_world = front.Corners();
  p.score = score;
  return p;
}

// The share of the smaller of two fronts of one plane that they have in common.
double FrontOverlap(const roi::FrontProposal& a, const roi::FrontProposal& b) {
  if (a.plane != b.plane) return 0;
  const double w = std::min(a.right_m, b.right_m) - std::max(a.left_m, b.left_m);
  const double h = std::min(a.top_m, b.top_m) - std::max(a.bottom_m, b.bottom_m);
  if (w <= 0 || h <= 0) return 0;
  const double smaller = std::min((a.right_m - a.left_m) * (a.top_m - a.bottom_m), (b.right_m - b.left_m) * (b.top_m - b.bottom_m));
  return w * h / smaller;
}

// One proposal's view: the frame and the front's visible outline there.
struct ProposalView {
  size_t frame = 0;
  double area_px = 0;
  std::vector<Eigen::Vector2d> outline_px;
};

// Per proposal, its front_views largest visible outlines of at least appearance_min_area_px.
absl::StatusOr<std::vector<std::vector<ProposalView>>> LargestViews(
    const StageContext& context, const DetectRoisParameters& parameters, const FrameSource& source,
    const std::vector<std::optional<Rigid3d>>& poses, const roi::RoiPlacementFinder& finder,
    const std::vector<roi::RoiPlacement>& fronts) {
  std::vector<std::vector<ProposalView>> views(fronts.size());
  for (size_t i = 0; i < source.frames.size(); ++i) {
    if (i % 50 == 0) A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
    if (!poses[i]) continue;
    for (roi::PlacementOutline& outline : finder.Outlines(source.camera, *poses[i], fronts)) {
      const double area = PolygonArea(outline.polygon_px);
      if (area < parameters.appearance_min_area_px) continue;
      std::vector<ProposalView>& list = views[outline.placement];
      list.push_back({i, area, std::move(outline.polygon_px)});
      std::sort(list.begin(), list.end(), [](const ProposalView& a, const ProposalView& b) { return a.area_px > b.area_px; });
      if (static_cast<int>(list.size()) > parameters.front_views) list.pop_back();
    }
  }
  return views;
}

// One view of a proposal, cropped from its frame around the outline (so the search holds a
// few crops per proposal, not the frames).
struct FrontCrop {
  size_t frame = 0;
  features::RgbImage rgb;
  features::GrayImage grey;
  Eigen::Vector2d origin_px = Eigen::Vector2d::Zero();  // the crop's pixel (0, 0) in the frame
  std::vector<Eigen::Vector2d> outline_px;              // in the crop
};

// The views' crops, proposal by proposal; each frame is read once.
absl::StatusOr<std::vector<std::vector<FrontCrop>>> CropViews(const StageContext& context, const fs::path& scan_root,
                                                             const FrameSource& source,
                                                             const std::vector<std::vector<ProposalView>>& views) {
  std::map<size_t, std::vector<std::pair<size_t, size_t>>> uses;  // frame -> (proposal, view)
  for (size_t k = 0; k < views.size(); ++k) {
    for (size_t j = 0; j < views[k].size(); ++j) uses[views[k][j].frame].push_back({k, j});
  }
  std::vector<std::vector<FrontCrop>> crops(views.size());
  for (size_t k = 0; k < views.size(); ++k) crops[k].resize(views[k].size());
  for (const auto& [frame, list] : uses) {
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
    A3D_ASSIGN_OR_RETURN(const features::RgbImage rgb, features::ReadRgbImage(scan_root / source.frames[frame].path));
    const cv::Mat image(rgb.height, rgb.width, CV_8UC3, const_cast<uint8_t*>(rgb.rgb.data()));
    for (const auto& [k, j] : list) {
      const ProposalView& view = views[k][j];
      double min_x = 1e18, min_y = 1e18, max_x = -1e18, max_y = -1e18;
      for (const Eigen::Vector2d& p : view.outline_px) {
        min_x = std::min(min_x, p.x());
        min_y = std::min(min_y, p.y());
        max_x = std::max(max_x, p.x());
        max_y = std::max(max_y, p.y());
      }
      const int x0 = std::clamp(static_cast<int>(std::floor(min_x)) - 2, 0, rgb.width - 1);
      const int y0 = std::clamp(static_cast<int>(std::floor(min_y)) - 2, 0, rgb.height - 1);
      const int x1 = std::clamp(static_cast<int>(std::ceil(max_x)) + 2, x0, rgb.width - 1);
      const int y1 = std::clamp(static_cast<int>(std::ceil(max_y)) + 2, y0, rgb.height - 1);
      const cv::Mat window = image(cv::Rect(x0, y0, x1 - x0 + 1, y1 - y0 + 1)).clone();
      FrontCrop& crop = crops[k][j];
      crop.frame = frame;
      crop.rgb = {window.cols, window.rows, std::vector<uint8_t>(window.data, window.data + window.total() * 3)};
      crop.grey = roi::GreyOf(crop.rgb);
      crop.origin_px = Eigen::Vector2d(x0, y0);
      for (const Eigen::Vector2d& p : view.outline_px) crop.outline_px.push_back(p - crop.origin_px);
    }
  }
  return crops;
}

// The package fronts the mesh proposes, away from the placements, matched against every
// reference (DetectRoisParameters::search_fronts); those that show one clearly join the
// placements.
absl::StatusOr<FrontSearch> SearchFronts(const StageContext& context, const DetectRoisParameters& parameters,
                                         const TriangleMesh& mesh, const fs::path& scan_root, const FrameSource& source,
                                         const std::vector<TimedPose>& trajectory, const roi::RoiPlacementFinder& finder,
                                         const std::vector<roi::RoiReference>& references,
                                         std::vector<roi::RoiPlacement>* placements) {
  FrontSearch out;
  const auto start = StageClock::now();
  std::vector<std::optional<Rigid3d>> poses(source.frames.size());
  std::vector<Rigid3d> known;
  for (size_t i = 0; i < source.frames.size(); ++i) {
    poses[i] = WorldFromFrame(source, trajectory, i, parameters.max_pose_gap_ns);
    if (poses[i]) known.push_back(*poses[i]);
  }
  const Eigen::Vector3d up = roi::MeanCameraUp(known);
  if (known.empty() || up.norm() == 0) {
    out.why_not = "no frame has a pose, so the scan's up direction is unknown";
    return out;
  }
  out.ran = true;
  A3D_ASSIGN_OR_RETURN(const std::vector<roi::FrontProposal> all,
                       roi::ProposeFronts(mesh, up, parameters.front_proposals, &out.proposal_stats));
  out.proposals = static_cast<int64_t>(all.size());
  out.csv = kFrontsHeader;
  std::vector<roi::FrontProposal> proposals;
  std::vector<size_t> proposal_index;     // into `all`
  std::vector<roi::RoiPlacement> fronts;  // the proposals as placements, for their outlines
  for (size_t k = 0; k < all.size(); ++k) {
    const roi::RoiPlacement front = PlacementOfFront(all[k], 0, 0, 0);
    if (std::any_of(placements->begin(), placements->end(),
                    [&](const roi::RoiPlacement& q) { return roi::AtOnePlace(q, front); })) {
      ++out.at_a_taken_place;
      AddFrontRow(&out, k, all[k], nullptr, references, "at_a_taken_place");
      continue;
    }
    proposals.push_back(all[k]);
    proposal_index.push_back(k);
    fronts.push_back(front);
  }
  A3D_ASSIGN_OR_RETURN(const std::vector<std::vector<ProposalView>> views,
                       LargestViews(context, parameters, source, poses, finder, fronts));
  A3D_ASSIGN_OR_RETURN(const std::vector<std::vector<FrontCrop>> crops,
                       CropViews(context, scan_root, source, views));
  roi::FrontReferences front_references;
  for (const roi::RoiReference& r : references) {
    front_references.grey.push_back(roi::GreyOf(r.image));
    front_references.rgb.push_back(&r.image);
    front_references.roi_id.push_back(r.roi_id);
  }
  std::vector<std::pair<size_t, roi::FrontMatch>> matches;
  for (size_t k = 0; k < proposals.size(); ++k) {
    if (k % 20 == 0) {
      A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
      context.progress.Report(0.955 + 0.02 * static_cast<double>(k) / proposals.size(),
                              absl::StrCat("matching the mesh's package fronts: ", k + 1, " of ", proposals.size()));
    }
    if (views[k].empty()) {
      AddFrontRow(&out, proposal_index[k], proposals[k], nullptr, references, "no_view");
      continue;
    }
    ++out.with_views;
    std::vector<roi::FrontView> front_views;
    for (const FrontCrop& c : crops[k]) {
      front_views.push_back({&c.grey, &c.rgb, &source.camera, *poses[c.frame], c.outline_px, c.origin_px});
    }
    roi::FrontMatch match = roi::MatchFront(proposals[k], front_views, front_references, parameters.front_match);
    if (match.reference < 0) {
      AddFrontRow(&out, proposal_index[k], proposals[k], &match, references, "no_match");
      continue;
    }
    ++out.matched;
    matches.push_back({k, std::move(match)});
  }
  // The best match first; one overlapping it (a piece of the same package, a neighbour
  // with it) is left out.
  std::stable_sort(matches.begin(), matches.end(), [](const auto& a, const auto& b) { return a.second.ncc > b.second.ncc; });
  std::vector<const roi::FrontMatch*> kept;
  out.first_found = placements->size();
  for (const auto& [k, match] : matches) {
    const bool overlapping = std::any_of(kept.begin(), kept.end(), [&](const roi::FrontMatch* m) {
      return FrontOverlap(m->front, match.front) > 0.3;
    });
    const roi::RoiReference& reference = references[match.reference];
    const roi::RoiPlacement placement = PlacementOfFront(match.front, reference.roi_id, reference.part, match.ncc);
    const bool taken = std::any_of(placements->begin(), placements->begin() + out.first_found,
                                   [&](const roi::RoiPlacement& q) { return roi::AtOnePlace(q, placement); });
    AddFrontRow(&out, proposal_index[k], match.front, &match, references, overlapping || taken ? "overlapping" : "placed");
    if (overlapping || taken) {
      ++out.overlapping;
      continue;
    }
    kept.push_back(&match);
    placements->push_back(placement);
    ++out.found;
  }
  out.seconds = SecondsSince(start);
  return out;
}

// Lifts the kept detections onto the mesh, makes the placements and adds their outlines to
// every frame with a pose (docs/rois.md, "Propagation").
absl::StatusOr<Propagation> Propagate(const StageContext& context, const DetectRoisParameters& parameters,
                                      const PropagationInputs& in, const fs::path& scan_root, const FrameSource& source,
                                      const std::vector<roi::RoiReference>& references, Tables* tables) {
  Propagation out;
  const auto start = StageClock::now();
  if (!in.mesh) {
    out.why_not = in.why_not;
    return out;
  }
  const TriangleMesh& mesh = *in.mesh;
  const std::vector<TimedPose>& trajectory = in.trajectory;
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<roi::RoiPlacementFinder> finder,
                       roi::RoiPlacementFinder::Create(mesh, parameters.placement));
  out.ran = true;
  std::vector<KeptDetection*> numbered;  // every one given to the finder, by its detection number
  std::vector<KeptDetection*> to_lift;
  for (KeptDetection& d : tables->kept) to_lift.push_back(&d);
  for (KeptDetection& d : tables->weak) to_lift.push_back(&d);
  for (KeptDetection* d : to_lift) {
    const std::optional<Rigid3d> pose =
        WorldFromFrame(source, trajectory, static_cast<size_t>(d->frame_index), parameters.max_pose_gap_ns);
    if (!pose || !d->corners_px) {
      ++out.detections_without_pose;
      continue;
    }
    A3D_RETURN_IF_ERROR(
        finder->AddDetection(source.camera, *pose, {d->roi_id, d->part, d->frame_index, d->score, *d->corners_px})
            .status());
    numbered.push_back(d);
  }
  out.placements = finder->Placements();
  for (const int64_t id : finder->ContradictedDetections()) numbered[id]->contradicted = true;
  tables->DropContradicted();
  if (parameters.confirm_by_appearance) {
    context.progress.Report(0.95, "checking the placements detected in one frame in the others");
    A3D_ASSIGN_OR_RETURN(out.appearance, ConfirmByAppearance(context, parameters, scan_root, source, trajectory, *finder,
                                                             references, &out.placements));
  }
  if (parameters.search_fronts) {
    context.progress.Report(0.955, "searching the mesh's package fronts for the references not yet placed");
    A3D_ASSIGN_OR_RETURN(out.front_search, SearchFronts(context, parameters, mesh, scan_root, source, trajectory,
                                                        *finder, references, &out.placements));
  }

  std::map<int64_t, std::vector<const KeptDetection*>> detections_by_frame;
  for (const KeptDetection& d : tables->kept) {
    if (!d.contradicted) detections_by_frame[d.frame_index].push_back(&d);
  }
  for (size_t i = 0; i < source.frames.size() && !out.placements.empty(); ++i) {
    if (i % 50 == 0) {
      A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
      context.progress.Report(0.95 + 0.03 * static_cast<double>(i) / source.frames.size(),
                              absl::StrCat("propagating ", out.placements.size(), " placements: frame ", i + 1, " of ",
                                           source.frames.size()));
    }
    const std::optional<Rigid3d> pose = WorldFromFrame(source, trajectory, i, parameters.max_pose_gap_ns);
    if (!pose) continue;
    ++out.frames_with_pose;
    const int64_t frame_index = static_cast<int64_t>(i);
    const std::vector<const KeptDetection*>& detected = detections_by_frame[frame_index];
    for (const roi::PlacementOutline& outline : finder->Outlines(source.camera, *pose, out.placements)) {
      if (OverlapsDetection(detected, outline, parameters.duplicate_iou)) {
        ++out.duplicates;
        continue;
      }
      const roi::RoiPlacement& placement = out.placements[outline.placement];
      tables->propagated_rows[frame_index].push_back(absl::StrFormat(
          "%d,%d,%d,%d,%.4f,%d,\"%s\",propagated", frame_index, source.frames[i].timestamp_ns, outline.roi_id,
          outline.part, placement.score * outline.visible_share, 0, PolygonText(outline.polygon_px)));
      json& counts = tables->Counts(outline.roi_id);
      counts["propagated"] = counts["propagated"].get<int64_t>() + 1;
      ++out.outlines;
    }
  }
  out.stats = finder->stats();
  out.seconds = SecondsSince(start);
  return out;
}

json PlacementsJson(const Propagation& propagation) {
  const std::vector<roi::RoiPlacement>& placements = propagation.placements;
  json list = json::array();
  for (size_t i = 0; i < placements.size(); ++i) {
    const roi::RoiPlacement& p = placements[i];
    json corners = json::array();
    for (const Eigen::Vector3d& c : p.corners_world) corners.push_back({c.x(), c.y(), c.z()});
    const bool by_front_search = propagation.front_search.found > 0 && i >= propagation.front_search.first_found;
    const bool by_appearance =
        !by_front_search && propagation.appearance.confirmed > 0 && i >= propagation.appearance.first_confirmed;
    list.push_back({{"placement", i}, {"roi_id", p.roi_id}, {"part", p.part}, {"corners_m", corners},
                    {"frames", p.frames}, {"detections", p.detections}, {"score", p.score},
                    {"confirmed_by_appearance", by_appearance}, {"found_by_front_search", by_front_search}});
  }
  return {{"placements", list}};
}

json FrontSearchJson(const FrontSearch& f) {
  if (!f.ran) return {{"ran", false}, {"why_not", f.why_not.empty() ? "parameter search_fronts=false" : f.why_not}};
  return {{"ran", true},
          {"planes", f.proposal_stats.planes},
          {"regions", f.proposal_stats.regions},
          {"pieces", f.proposal_stats.pieces},
          {"proposals", f.proposals},
          {"at_a_taken_place", f.at_a_taken_place},
          {"with_views", f.with_views},
          {"matched", f.matched},
          {"overlapping", f.overlapping},
          {"found", f.found},
          {"seconds", f.seconds}};
}

json PropagationJson(const Propagation& p) {
  if (!p.ran) return {{"ran", false}, {"why_not", p.why_not}};
  const roi::PlacementStats& s = p.stats;
  return {{"ran", true},
          {"placements", p.placements.size()},
          {"detections_lifted", s.lifted},
          {"detections_not_lifted",
           {{"no_pose", p.detections_without_pose}, {"too_few_hits", s.too_few_hits}, {"not_planar", s.not_planar},
            {"corner_failed", s.corner_failed}}},
          {"clusters", s.clusters},
          {"dropped_few_frames", s.dropped_few_frames},
          {"dropped_conflict", s.dropped_conflict},
          {"detections_contradicted", s.contradicted_detections},
          {"frames_with_pose", p.frames_with_pose},
          {"outlines_added", p.outlines},
          {"outlines_covered_by_a_detection", p.duplicates},
          {"appearance",
           {{"candidates", p.appearance.candidates},
            {"views_compared", p.appearance.views_compared},
            {"confirmed", p.appearance.confirmed},
            {"at_a_taken_place", p.appearance.at_a_taken_place}}},
          {"front_search", FrontSearchJson(p.front_search)},
          {"seconds", p.seconds}};
}

// Per frame, its detections, then its placements' outlines.
std::string DetectionsCsv(const Tables& tables) {
  std::map<int64_t, std::vector<std::string>> rows_by_frame;
  for (const KeptDetection& d : tables.kept) {
    if (!d.contradicted) rows_by_frame[d.frame_index].push_back(absl::StrCat(d.row, ",detected"));
  }
  for (const auto& [frame, rows] : tables.propagated_rows) {
    std::vector<std::string>& out = rows_by_frame[frame];
    out.insert(out.end(), rows.begin(), rows.end());
  }
  std::string csv = kDetectionsHeader;
  for (const auto& [frame, rows] : rows_by_frame) {
    for (const std::string& row : rows) absl::StrAppend(&csv, row, "\n");
  }
  return csv;
}

}  // namespace

absl::StatusOr<DetectRoisParameters> DetectRoisParametersFrom(const json& p) {
  A3D_RETURN_IF_ERROR(CheckParameterKeys(
      p, {"definitions", "frame_stride", "ratio", "min_inliers", "ransac_threshold_px", "max_instances_per_reference",
          "min_area_px", "lookalike_iou", "temporal_window_s", "temporal_support_window_s", "temporal_max_corner_error", "require_temporal_support",
          "frame_max_features", "mesh", "trajectory", "propagate", "max_pose_gap_ms", "min_placement_frames",
          "plane_inlier_m", "merge_fraction", "conflict_support_ratio", "occlusion_tolerance_m", "min_outline_area_px",
          "min_visible_share", "duplicate_iou", "min_inliers_placed", "confirm_by_appearance", "appearance_min_ncc",
          "appearance_margin", "appearance_min_area_px", "scan_id", "contrast_threshold", "reference_size_px",
          "search_fronts", "front_views", "front_min_ncc", "front_margin", "front_top_step_m", "front_max_pieces_joined",
          "front_max_edge_shift_m", "front_refine_references", "front_lookalike_margin"}));
  DetectRoisParameters out;
  roi::RoiDetectorOptions& o = out.detector;
  A3D_ASSIGN_OR_RETURN(out.definitions, StringParameter(p, "definitions", ""));
  A3D_ASSIGN_OR_RETURN(out.frame_stride, IntParameterIn(p, "frame_stride", 1, 1, 10000));
  A3D_ASSIGN_OR_RETURN(o.ratio, DoubleParameterIn(p, "ratio", o.ratio, 0.1, 1));
  A3D_ASSIGN_OR_RETURN(o.min_inliers, IntParameterIn(p, "min_inliers", o.min_inliers, 4, 10000));
  A3D_ASSIGN_OR_RETURN(o.ransac_threshold_px, DoubleParameterIn(p, "ransac_threshold_px", o.ransac_threshold_px, 0.1, 100));
  A3D_ASSIGN_OR_RETURN(o.max_instances_per_reference,
                       IntParameterIn(p, "max_instances_per_reference", o.max_instances_per_reference, 1, 100));
  A3D_ASSIGN_OR_RETURN(o.min_area_px, DoubleParameterIn(p, "min_area_px", o.min_area_px, 0, 1e8));
  A3D_ASSIGN_OR_RETURN(o.lookalike_iou, DoubleParameterIn(p, "lookalike_iou", o.lookalike_iou, 0.01, 0.99));
  A3D_ASSIGN_OR_RETURN(o.temporal_window_s, DoubleParameterIn(p, "temporal_window_s", o.temporal_window_s, 0, 60));
  A3D_ASSIGN_OR_RETURN(o.temporal_support_window_s,
                       DoubleParameterIn(p, "temporal_support_window_s", o.temporal_support_window_s, 0, 60));
  A3D_ASSIGN_OR_RETURN(o.temporal_max_corner_error,
                       DoubleParameterIn(p, "temporal_max_corner_error", o.temporal_max_corner_error, 0.001, 10));
  A3D_ASSIGN_OR_RETURN(o.require_temporal_support,
                       BoolParameter(p, "require_temporal_support", o.require_temporal_support));
  A3D_ASSIGN_OR_RETURN(o.frame_max_features, IntParameterIn(p, "frame_max_features", o.frame_max_features, 10, 100000));
  A3D_ASSIGN_OR_RETURN(o.contrast_threshold, DoubleParameterIn(p, "contrast_threshold", o.contrast_threshold, 0.001, 0.5));
  A3D_ASSIGN_OR_RETURN(o.reference_size_px, IntParameterIn(p, "reference_size_px", o.reference_size_px, 64, 4096));
  A3D_RETURN_IF_ERROR(o.Validate());
  A3D_ASSIGN_OR_RETURN(out.mesh, StringParameter(p, "mesh", ""));
  A3D_ASSIGN_OR_RETURN(out.trajectory, StringParameter(p, "trajectory", ""));
  A3D_ASSIGN_OR_RETURN(out.propagate, BoolParameter(p, "propagate", out.propagate));
  A3D_ASSIGN_OR_RETURN(const double max_pose_gap_ms, DoubleParameterIn(p, "max_pose_gap_ms", 70, 0, 10000));
  out.max_pose_gap_ns = static_cast<int64_t>(std::llround(max_pose_gap_ms * 1e6));
  roi::RoiPlacementOptions& q = out.placement;
  A3D_ASSIGN_OR_RETURN(q.min_frames, IntParameterIn(p, "min_placement_frames", q.min_frames, 1, 1000000));
  A3D_ASSIGN_OR_RETURN(q.plane_inlier_m, DoubleParameterIn(p, "plane_inlier_m", q.plane_inlier_m, 1e-5, 1));
  A3D_ASSIGN_OR_RETURN(q.merge_fraction, DoubleParameterIn(p, "merge_fraction", q.merge_fraction, 0.001, 2));
  A3D_ASSIGN_OR_RETURN(q.conflict_support_ratio,
                       DoubleParameterIn(p, "conflict_support_ratio", q.conflict_support_ratio, 1, 1e6));
  A3D_ASSIGN_OR_RETURN(q.occlusion_tolerance_m,
                       DoubleParameterIn(p, "occlusion_tolerance_m", q.occlusion_tolerance_m, 0, 10));
  A3D_ASSIGN_OR_RETURN(q.min_outline_area_px, DoubleParameterIn(p, "min_outline_area_px", q.min_outline_area_px, 0, 1e9));
  A3D_ASSIGN_OR_RETURN(q.min_visible_share, DoubleParameterIn(p, "min_visible_share", q.min_visible_share, 0, 1));
  A3D_RETURN_IF_ERROR(q.Validate());
  A3D_ASSIGN_OR_RETURN(out.duplicate_iou, DoubleParameterIn(p, "duplicate_iou", out.duplicate_iou, 0, 1));
  A3D_ASSIGN_OR_RETURN(out.min_inliers_placed,
                       IntParameterIn(p, "min_inliers_placed", out.min_inliers_placed, 4, 10000));
  A3D_ASSIGN_OR_RETURN(out.confirm_by_appearance, BoolParameter(p, "confirm_by_appearance", out.confirm_by_appearance));
  A3D_ASSIGN_OR_RETURN(out.appearance_min_ncc, DoubleParameterIn(p, "appearance_min_ncc", out.appearance_min_ncc, -1, 1));
  A3D_ASSIGN_OR_RETURN(out.appearance_margin, DoubleParameterIn(p, "appearance_margin", out.appearance_margin, 0, 2));
  A3D_ASSIGN_OR_RETURN(out.appearance_min_area_px,
                       DoubleParameterIn(p, "appearance_min_area_px", out.appearance_min_area_px, 0, 1e9));
  A3D_ASSIGN_OR_RETURN(out.search_fronts, BoolParameter(p, "search_fronts", out.search_fronts));
  A3D_ASSIGN_OR_RETURN(out.front_views, IntParameterIn(p, "front_views", out.front_views, 1, 1000));
  A3D_ASSIGN_OR_RETURN(out.front_match.min_ncc, DoubleParameterIn(p, "front_min_ncc", out.front_match.min_ncc, -1, 1));
  A3D_ASSIGN_OR_RETURN(out.front_match.margin, DoubleParameterIn(p, "front_margin", out.front_match.margin, 0, 2));
  A3D_ASSIGN_OR_RETURN(out.front_match.refine_max_shift_m,
                       DoubleParameterIn(p, "front_max_edge_shift_m", out.front_match.refine_max_shift_m, 0, 0.5));
  A3D_ASSIGN_OR_RETURN(out.front_match.lookalike_min_relative_margin,
                       DoubleParameterIn(p, "front_lookalike_margin", out.front_match.lookalike_min_relative_margin, 0, 0.99));
  A3D_ASSIGN_OR_RETURN(out.front_match.refine_references,
                       IntParameterIn(p, "front_refine_references", out.front_match.refine_references, 0, 1000));
  A3D_ASSIGN_OR_RETURN(out.front_proposals.top_step_m,
                       DoubleParameterIn(p, "front_top_step_m", out.front_proposals.top_step_m, 0.001, 1));
  A3D_ASSIGN_OR_RETURN(out.front_proposals.max_pieces_joined,
                       IntParameterIn(p, "front_max_pieces_joined", out.front_proposals.max_pieces_joined, 1, 20));
  A3D_RETURN_IF_ERROR(out.front_proposals.Validate());
  return out;
}

absl::StatusOr<StageResult> RunDetectRois(const StageContext& context) {
  A3D_ASSIGN_OR_RETURN(const DetectRoisParameters parameters, DetectRoisParametersFrom(context.parameters));
  if (!context.subject_kind.empty() && context.subject_kind != "scan")
    return absl::InvalidArgumentError(absl::StrCat("detect-rois works on a scan, not a ", context.subject_kind));
  const auto start = StageClock::now();
  context.progress.Report(0.0, "reading the scan and the ROI definitions");
  std::optional<StageInput> definitions_input = FindStageInput(context, "definitions", parameters.definitions);
  // The server passes the study's definitions as a folder (the JSON with its images).
  if (definitions_input && std::filesystem::is_directory(definitions_input->path))
    definitions_input->path /= "roi_definitions.json";
  if (!definitions_input)
    return absl::FailedPreconditionError(
        "detect-rois needs the ROI definitions: upload them to the study (the server then passes them) or give "
        "--param definitions=roi_definitions.json (docs/rois.md)");
  A3D_ASSIGN_OR_RETURN(const std::vector<roi::RoiDefinition> definitions,
                       roi::ReadRoiDefinitionsJson(definitions_input->path));
  A3D_ASSIGN_OR_RETURN(std::vector<roi::RoiReference> references, roi::LoadRoiReferences(definitions));
  A3D_ASSIGN_OR_RETURN(const RgbdScan scan, ReadScan(context.input_dir));
  const FrameSource video = FrameSourceOf(scan);
  if (video.frames.empty()) return absl::InvalidArgumentError(absl::StrCat(context.input_dir.string(), ": the scan has no frames"));
  A3D_ASSIGN_OR_RETURN(const PropagationInputs propagation_inputs, ReadPropagationInputs(context, parameters));
  // With propagation ahead, candidates with fewer inliers are searched too: they are not
  // reported, but two of them agreeing in 3D make a placement (docs/rois.md).
  roi::RoiDetectorOptions detector_options = parameters.detector;
  Tables tables;
  if (propagation_inputs.mesh && parameters.min_inliers_placed < detector_options.min_inliers) {
    tables.min_inliers_alone = detector_options.min_inliers;
    detector_options.min_inliers = parameters.min_inliers_placed;
  }
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<roi::RoiDetector> detector,
                       roi::RoiDetector::Create(std::move(references), detector_options));
  const double setup_s = SecondsSince(start);

  // Frames are detected in order and decided by the temporal filter as soon as every frame
  // within its window has been seen; older frames (and their features) are then let go.
  const auto detect_start = StageClock::now();
  const int64_t window_ns = static_cast<int64_t>(std::llround(parameters.detector.temporal_window_s * 1e9));
  std::vector<roi::FrameDetections> buffer;
  size_t decided = 0;  // buffer[0, decided) are decided
  int64_t frames_done = 0;
  auto decide_and_release = [&](int64_t newest_ns, bool flush) {
    size_t end = decided;
    while (end < buffer.size() && (flush || buffer[end].timestamp_ns + window_ns < newest_ns)) ++end;
    roi::FilterTemporally(parameters.detector, &buffer, decided, end);
    for (size_t i = decided; i < end; ++i) tables.Add(buffer[i]);
    decided = end;
    // A decided frame stays while it is within the window of a frame still to be decided
    // (or, when all are decided, of the newest, which the next frames follow).
    if (buffer.empty()) return;
    const int64_t oldest_needed_ns =
        (decided < buffer.size() ? buffer[decided].timestamp_ns : buffer.back().timestamp_ns) - window_ns;
    size_t drop = 0;
    while (drop < decided && buffer[drop].timestamp_ns < oldest_needed_ns) ++drop;
    buffer.erase(buffer.begin(), buffer.begin() + drop);
    decided -= drop;
  };
  for (size_t i = 0; i < video.frames.size(); i += parameters.frame_stride) {
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("detect-rois"));
    const TimedFile& file = video.frames[i];
    A3D_ASSIGN_OR_RETURN(const features::RgbImage image, features::ReadRgbImage(scan.root / file.path));
    A3D_ASSIGN_OR_RETURN(roi::FrameDetections frame, detector->Detect(image, static_cast<int64_t>(i), file.timestamp_ns));
    buffer.push_back(std::move(frame));
    decide_and_release(file.timestamp_ns, false);
    ++frames_done;
    context.progress.Report(0.95 * static_cast<double>(i + 1) / video.frames.size(),
                            absl::StrCat("frame ", i + 1, " of ", video.frames.size(), ": ", tables.kept_count,
                                         " detections so far"));
  }
  decide_and_release(0, true);
  const double detect_s = SecondsSince(detect_start);

  context.progress.Report(0.95, "propagating the detections to every frame");
  A3D_ASSIGN_OR_RETURN(const Propagation propagation, Propagate(context, parameters, propagation_inputs, scan.root,
                                                                 video, detector->references(), &tables));

  context.progress.Report(0.98, "writing the detections");
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "detections.csv", DetectionsCsv(tables)));
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "rejected.csv", tables.rejected));
  if (propagation.ran) {
    A3D_RETURN_IF_ERROR(
        WriteFileAtomically(context.output_dir / "placements.json", PlacementsJson(propagation).dump(2) + "\n"));
  }
  if (propagation.front_search.ran)
    A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "fronts.csv", propagation.front_search.csv));
  json per_roi = json::object();
  for (const auto& [id, counts] : tables.per_roi) per_roi[std::to_string(id)] = counts;
  json warnings = json::array();
  for (const std::string& skipped : detector->skipped_references()) warnings.push_back(absl::StrCat("left out: ", skipped));
  if (tables.kept_count == 0)
    warnings.push_back("no ROI was detected in any frame: is this the scan of the place the definitions show?");
  if (!propagation.ran && parameters.propagate) warnings.push_back(propagation.why_not);
  const json report = {
      {"source", video.name},
      {"frames", frames_done},
      {"frames_in_video", video.frames.size()},
      {"frame_stride", parameters.frame_stride},
      {"rois_defined", definitions.size()},
      {"references", detector->references().size()},
      {"references_left_out", detector->skipped_references().size()},
      {"detections", tables.kept_count},
      {"propagated", propagation.outlines},
      {"propagation", PropagationJson(propagation)},
      {"rejected", tables.rejected_by_reason},
      {"per_roi", per_roi},
      {"definitions", definitions_input->description},
      {"warnings", warnings},
      {"fps", detect_s > 0 ? frames_done / detect_s : 0.0},
      {"timings_s",
       {{"setup", setup_s}, {"detect", detect_s}, {"propagate", propagation.seconds}, {"total", SecondsSince(start)}}}};
  A3D_RETURN_IF_ERROR(WriteFileAtomically(context.output_dir / "report.json", report.dump(2) + "\n"));
  StageResult result;
  result.summary = report;
  result.headline = absl::StrFormat("%d detections of %d ROIs in %d frames (%.2f fps), %d more from %d placements%s",
                                    tables.kept_count,
                                    std::count_if(tables.per_roi.begin(), tables.per_roi.end(),
                                                  [](const auto& e) { return e.second["detections"].template get<int64_t>() > 0; }),
                                    frames_done, detect_s > 0 ? frames_done / detect_s : 0.0, propagation.outlines,
                                    propagation.placements.size(), warnings.empty() ? "" : absl::StrCat("; ", warnings.size(), " warning(s), see report.json"));
  result.outputs = {{"detections", "detections.csv"}, {"rejected", "rejected.csv"}, {"summary", "report.json"}};
  if (propagation.ran) result.outputs.push_back({"placements", "placements.json"});
  if (propagation.front_search.ran) result.outputs.push_back({"fronts", "fronts.csv"});
  return result;
}

}  // namespace a3d::workers
