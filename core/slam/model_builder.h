#pragma once
// The model builder: feature-based RGB-D SLAM over a scan (paper section 3, "Visual Map
// Building and Camera Pose Estimation").
//
//  - Tracking, every frame: the pose is predicted by a constant-velocity motion model, the
//    landmarks tracked in the previous frame are followed by pyramidal Lucas-Kanade optical
//    flow (seeded with their predicted projections), and the pose is refined by minimizing
//    reprojection and depth residuals (Ceres, Huber loss; RefinePose). SIFT runs only on
//    keyframes and when tracking is lost, which is what makes the builder faster than the
//    sensor's frame rate.
//  - Keyframes: when the tracked landmarks thin out, the camera has moved or turned enough,
//    or a maximum interval has passed. A keyframe gets SIFT keypoints with depth, is matched
//    against the local map by projection and descriptor, re-refined, and creates landmarks
//    from its unmatched keypoints with valid depth. Landmarks seen too rarely are culled;
//    a sliding-window bundle adjustment (BundleAdjust) refines the recent keyframes and
//    their landmarks with older keyframes fixed.
//  - Loop closure: a vocabulary tree is trained on the first keyframes' descriptors; every
//    keyframe queries the bag-of-words database for old keyframes that look alike,
//    candidates are verified geometrically (descriptor matches to the candidate's landmarks,
//    PnP RANSAC, pose refinement, inlier count and image coverage), and an accepted loop
//    corrects all keyframes by pose-graph optimization (OptimizePoseGraph) and their
//    landmarks with them; the matched landmarks are fused. A global bundle adjustment ends
//    the build.
//  - Tracking loss: the frame is relocalized against candidate keyframes (retrieval, and the
//    recent keyframes). Every candidate is tried (PnP RANSAC, then refinement from RANSAC's
//    inliers); the one with the most inliers wins unless another places the camera elsewhere
//    with nearly as many (look-alike places; a candidate refused for its jump or coverage
//    still counts as such a rival), and the jump from the last pose must be possible for a
//    walking person. The new keyframe matches and bundle-adjusts with the map
//    around the keyframe it was found against. Optionally (reinitialize_after_lost_frames)
//    a new map segment starts at the motion model's pose when that fails for a few frames,
//    weakly linked in the pose graph so a later loop can correct it. Frames that cannot be
//    localized are left out of the trajectory and reported as gaps; when more than
//    `max_lost_fraction` of the frames are lost the build fails naming the first gap,
//    rather than returning a trajectory that silently drifted.

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "core/features/features.h"
#include "core/features/vocabulary_tree.h"
#include "core/scan/scan.h"
#include "core/slam/model.h"
#include "core/slam/optimization.h"
#include "core/util/progress.h"

namespace a3d::slam {

struct ModelBuilderOptions {
  // Half of OpenCV's default contrast threshold: shop walls and floors have weak texture,
  // and more keypoints there keep tracking alive through turns.
  features::SiftOptions sift{.contrast_threshold = 0.02};
  // Tracking.
  int klt_window_px = 15;
  int klt_pyramid_levels = 3;
  // A followed point whose patch's smaller structure-tensor eigenvalue (per pixel, OpenCV's
  // minEigThreshold; its default is 1e-4) is below this is dropped: on an edge (a bare
  // shelf's boards) the flow slides along it, and the pose with it. 1e-3 takes the eye-height
  // scan from 0.20 m to 9.6 mm. It once broke the end-to-end test's 15 Hz scan, where the
  // thinner flow coasted through a quick turn; coasting now defers to depth that agrees with a
  // flow pose that only turned (ShouldCoast). The value is a narrow optimum on the eye-height scan's third
  // aisle (docs/benchmarks.md, issue 5).
  double klt_min_eigenvalue = 1e-3;
  int min_tracked_inliers = 15;   // fewer: tracking is lost (with depth residuals 15 fix a pose)
  PoseRefinementOptions tracking_refinement;
  // Frame-to-frame depth ICP where the flow fails or is weak (depth_odometry.h): the blank
  // shelf ends and end walls where a scan turns around. It was off by default while it could
  // track a turn in front of a bare wall corner with a plausible residual but a wrong
  // heading; an alignment must now stay near the motion model's prediction, and a weakly
  // anchored keyframe cannot drift in bundle adjustment (HoldUnanchoredGroups). On `paper`
  // it poses the 8.4 % of frames that were lost (docs/benchmarks.md).
  bool depth_odometry = true;
  // With depth odometry on, it also replaces a tracked pose from fewer followed landmarks
  // than this, or whose landmarks cover less than this share of the image (bounding box),
  // when the depth aligns; otherwise that pose is kept.
  int depth_odometry_below_inliers = 40;
  double depth_odometry_below_coverage = 0.15;
  // A depth alignment further than this from the motion model's prediction is refused.
  double depth_odometry_max_deviation_m = 0.05;
  double depth_odometry_max_deviation_deg = 3;
  // A depth-tracked frame becomes a keyframe only with this many SIFT keypoints with depth.
  int depth_odometry_keyframe_min_keypoints = 50;
  // Weak flow (see above) more than depth_odometry_max_deviation_m / _deg from the motion
  // model's prediction, with no depth alignment near it, is replaced by the prediction for at
  // most this many frames in a row (no keyframe is made on such a pose). 0: never.
  int coast_max_frames = 10;
  // Relocalization after a loss: stricter than tracking, because repeated packages make
  // look-alike places; the pose may not jump further than the camera can have moved.
  int relocalization_min_inliers = 50;
  double relocalization_min_coverage = 0.1;  // inliers' bounding box / image area
  double relocalization_max_jump_m = 0.5;
  double relocalization_max_speed_m_s = 1.0;  // allowed jump grows by this per second lost
  // A relocalization is refused as ambiguous when another keyframe gives a pose this far
  // from the best one with at least this fraction of its inliers (look-alike places).
  double relocalization_ambiguity_m = 0.3;
  double relocalization_ambiguity_deg = 10;
  double relocalization_ambiguity_ratio = 0.6;
  // PnP RANSAC iterations per candidate. On the eye-height scan 2000 ended a loss 7 frames
  // sooner at 3.5x the relocalization time (docs/benchmarks.md): the near misses there lack
  // inliers (44-46 of 50), not iterations.
  int relocalization_ransac_iterations = 200;
  // Old keyframes the retrieval offers when tracking is lost (the recent ones are tried too).
  // The loop detector's 3 were too few: walking back along an aisle, 10 ended the eye-height
  // scan's first loss 184 frames sooner, at the right place (docs/benchmarks.md).
  int relocalization_candidates = 10;
  // After this many frames lost without relocalization, start a new map segment at the
  // motion model's pose (0: never; wait for relocalization). Off by default: on `paper` it
  // cut the lost frames from 9.7 % to 0.9 % but dead reckoning through the gaps put the
  // segments metres off and the loops could not pull them back (ATE 5.8 m against 0.13 m;
  // docs/benchmarks.md).
  int reinitialize_after_lost_frames = 0;
  // Keyframe selection.
  double keyframe_min_tracked_ratio = 0.6;  // of the inliers at the last keyframe
  int keyframe_min_tracked = 150;
  double keyframe_max_translation_m = 0.15;
  double keyframe_max_rotation_deg = 10;
  int keyframe_max_interval_frames = 20;
  // Local map matching on keyframes.
  int local_map_keyframes = 8;
  double projection_search_radius_px = 10;
  double match_ratio = 0.8;
  int max_descriptor_distance = 300;  // L2 of 8-bit SIFT descriptors
  // Local bundle adjustment.
  bool local_bundle_adjustment = true;
  int local_ba_keyframes = 8;
  BundleAdjustmentOptions bundle_adjustment;
  double outlier_reprojection_px = 4;
  // Loop closure.
  bool loop_closure = true;
  int vocabulary_training_keyframes = 30;
  features::VocabularyOptions loop_vocabulary{.branching = 8, .depth = 4};
  int loop_min_keyframe_gap = 30;        // candidates at least this many keyframes older
  int loop_candidates = 3;
  int loop_cooldown_keyframes = 5;       // no detection this soon after a closed loop
  int loop_min_inliers = 60;
  double loop_min_coverage = 0.15;       // inliers' bounding box / image area
  // Larger jumps are taken for look-alike places: shelf sections repeat every metre, and on
  // the eye-height scan loops 0.94-0.96 m off were closed under the old 1.0 m (the drift
  // without loop closure on `paper` is under 0.09 m).
  double loop_max_correction_m = 0.5;
  double loop_max_correction_deg = 20;
  double loop_max_correction_after_gap_m = 2.0;   // when a new segment lies inside the loop
  double loop_max_correction_after_gap_deg = 45;
  // Look-alike sections are parallel: a match to one is off by a shift, not a turn. A loop
  // whose correction is too large to be drift but turns the camera by at least this much
  // (and at most loop_max_correction_deg), with a second candidate agreeing on the turn
  // within loop_rotation_only_agreement_deg, corrects the heading only: its pose-graph edge
  // holds the relative rotation and leaves the translation free. 0 switches this off.
  double loop_rotation_only_min_deg = 2.0;
  double loop_rotation_only_agreement_deg = 1.0;
  // The stored retrieval index (for localization): trained again on all keyframes.
  features::VocabularyOptions model_vocabulary{.branching = 10, .depth = 4};
  // Finishing. Before the global bundle adjustment every keyframe is matched by projection
  // against the landmarks of keyframes near it in space but not in time: the other passes
  // through the same aisle made their own landmarks for the same points, and without shared
  // landmarks the bundle adjustment cannot bring the passes into agreement (on `paper` they
  // disagreed by 2-5 cm, which doubled surfaces in the fused mesh; docs/benchmarks.md).
  bool associate_across_passes = true;
  double pass_association_radius_m = 2.0;         // camera centres at most this far apart
  double pass_association_max_angle_deg = 60;     // optical axes at most this far apart
  double pass_association_search_radius_px = 20;  // passes disagree by more than tracking drifts
  int pass_association_min_inliers = 30;
  double pass_association_max_correction_m = 0.2;  // a look-alike place would need a larger jump
  double pass_association_max_correction_deg = 5;
  bool global_bundle_adjustment = true;
  int global_ba_iterations = 10;
  double max_lost_fraction = 0.2;
  int threads = 2;
};

// What a verified loop candidate's correction (from the tracked pose to the one the old
// keyframe's landmarks give) may be: drift (the whole pose), drift of the heading behind a
// look-alike shift (the rotation only), or no drift at all. `across_gap`: a new map segment
// lies inside the loop, placed by dead reckoning, so the larger bounds apply.
enum class LoopCorrection { kFull, kRotationOnly, kRefused };
LoopCorrection ClassifyLoopCorrection(double translation_m, double rotation_deg, bool across_gap,
                                      const ModelBuilderOptions& options);

// Whether a pose is within depth_odometry_max_deviation_m / _deg of the motion model's
// prediction: as far as a handheld scanner can leave it within one frame interval.
bool NearPrediction(const Rigid3d& world_from_camera, const Rigid3d& predicted_world_from_camera,
                    const ModelBuilderOptions& options);

// Whether a frame takes the prediction instead of its flow pose: the flow was weak, left the
// prediction (NearPrediction), no depth alignment replaced it, and fewer than coast_max_frames
// frames in a row coasted already; except where the flow only turned away from the prediction
// (its position within depth_odometry_max_deviation_m) and the depth alignment (refused for
// being far from the prediction too) lands near the flow's pose: a quick turn.
bool ShouldCoast(const Rigid3d& flow_world_from_camera, bool weak_flow, bool replaced_by_depth,
                 const std::optional<Rigid3d>& depth_world_from_camera, const Rigid3d& predicted_world_from_camera,
                 int coasted_in_a_row, const ModelBuilderOptions& options);

// Builds the model of `scan` (frames in order; the scan's own trajectory, if any, is not
// used). FailedPrecondition naming the frame when the scan cannot be tracked (no frame with
// enough keypoints with depth to start, or too many frames lost); Cancelled when the
// progress's cancel check fires; NotFound/DataLoss for unreadable images.
absl::StatusOr<Model> BuildModel(const RgbdScan& scan, const ModelBuilderOptions& options,
                                 const Progress& progress = {});

}  // namespace a3d::slam
