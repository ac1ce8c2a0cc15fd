#pragma once
// Localization of scene-camera frames (eye-tracking glasses) in a built model: the core of
// the localize-recording stage (issue 7; sequence_localizer.h runs it over a recording).
// Frames come in time order; each is
//   - tracked: the followed landmarks are found by Lucas-Kanade flow from the anchor frame
//     (the last full search), starting where the constant-velocity prediction projects
//     them, and the pose is refined on them. No feature extraction, which makes it fast.
//     When the anchor no longer matches (blur), the flow runs from the previous frame. When a
//     turn carries the landmarks out of view (fewer than refresh_below_landmarks), the frame
//     becomes the anchor and the landmarks of nearby keyframes are projected into it and
//     followed too, so a turn needs no full search (a smeared frame defeats SIFT);
//   - relocalized (a full search) every max_frames_per_anchor frames, every
//     unverified_search_interval_frames while the flow runs on projected or chained
//     landmarks, or when tracking degraded: SIFT on the frame at about search_width_px, the
//     landmarks near the tracked or predicted pose matched around where it projects them
//     (guided_search), and when that fails (or there is no such pose) a few candidate
//     keyframes from the model's retrieval index, 2D-3D matches to their landmarks; PnP
//     RANSAC and refinement. A search that fails while the flow holds keeps the tracked pose
//     and chains the flow from this frame;
//   - tracked on the bridge (FrameLocalization::bridged) when the model's landmarks no
//     longer track, in a place the scan never looked at: the pose is refined on corners
//     the frames before followed and triangulated (mapless_tracks.h), for up to
//     bridge_max_s, until the model's landmarks come back into view;
//   - lost, when none of these finds enough inliers (the pose is then not invented), and also
//     when a search's pose is farther from the last one than a person could have moved.
// Pixels are turned into rays through the scene camera's own model (Camera::PixelToRay),
// so the wide-angle fisheye of the glasses needs no undistorted copy of the image.
// Written here, on OpenCV's SIFT and flow and our PnP and refinement, because no library at
// hand localizes a camera of another model in a prebuilt SLAM map.

#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "core/camera/camera.h"
#include "core/features/features.h"
#include "core/geometry/rigid3.h"
#include "core/localization/mapless_tracks.h"
#include "core/slam/model.h"

namespace a3d::localization {

enum class FrameStatus { kTracked, kRelocalized, kLost };

// "tracked", "relocalized", "lost".
std::string_view FrameStatusName(FrameStatus status);

struct LocalizerOptions {
  features::SiftOptions sift;
  int retrieval_candidates = 5;     // keyframes whose landmarks a full search matches
  double match_ratio = 0.8;
  int min_inliers = 25;             // a full search needs this many PnP inliers
  // ... and this share of its descriptor matches among them. The shops' products repeat:
  // a frame of another place matched look-alike packages with 26-47 inliers at a 10-20 %
  // share, true places 57-259 at 31-55 % (the sim's small recording against paper's model).
  double min_inlier_share = 0.25;
  // Without a recent pose to bound it (the start, or a loss longer than jump_gate_horizon_s)
  // a search must be surer: on the sim's paper shop one found a look-alike aisle 6.5 m off
  // with 60 inliers at a 25 % share after a 2 s loss, and the flow then held on to it.
  int unbounded_min_inliers = 60;
  double unbounded_min_inlier_share = 0.35;
  double ransac_threshold_px = 4;   // at the image centre (normalized threshold x focal)
  int ransac_iterations = 300;
  bool tracking = true;             // false: a full search on every frame (the paper's method)
  int tracking_min_inliers = 30;    // fewer: tracking degraded, search afresh
  // Also degraded when fewer than this share of the followed landmarks fit the pose: flow
  // into a smeared frame lands many of them on the wrong texture.
  double tracking_min_inlier_share = 0.5;
  // A full search at least every this many frames: the flow from the anchor frame loses
  // accuracy as the view moves away from it.
  // When that search fails but tracking holds, the tracked frame becomes the new anchor (the
  // flow is chained at that interval) rather than the frame being reported lost.
  int max_frames_per_anchor = 10;
  // A full search runs SIFT on the frame shrunk by the whole factor that brings its width
  // nearest this (a 1280x960 frame is halved; 640x480 and smaller are kept). OpenCV's SIFT
  // doubles its input first, so the halved frame is still seen at its own pixels in the
  // finest octave, at a quarter of the cost; on the sim's glasses video, half size found as
  // many frames as full size (0.90 against 0.88) at 2x the speed.
  int search_width_px = 640;
  // While lost, a full search on every this many frames only (the others are lost without
  // one): a loss is mostly a smeared turn, where searching every frame costs 100-300 ms each
  // and rarely finds anything, and the backward fill (sequence_localizer.h) reaches the
  // skipped frames from the frame that is found. 1: search every frame. Tracking off: 1.
  int lost_search_interval_frames = 2;
  // When the flow follows fewer than this many landmarks (a turn carries them out of view),
  // the tracked frame becomes the anchor and the landmarks of the keyframes that saw this
  // place from a similar viewpoint are projected into it and followed from there on, so
  // tracking survives a turn without a full search (which a smeared frame defeats).
  int refresh_below_landmarks = 100;
  int refresh_keyframes = 5;             // nearest keyframes whose landmarks are projected
  double refresh_keyframe_radius_m = 2.0;
  double refresh_keyframe_max_angle_deg = 50;
  int max_followed_landmarks = 400;
  // Chained or refreshed flow drifts (the projected landmarks inherit the pose's error):
  // until a full search confirms the place again, one runs every this many frames.
  int unverified_search_interval_frames = 3;
  // ... doubled (up to max_frames_per_anchor) after each search in a row that failed while the
  // flow held: on the sim's paper P02 runs of 12-17 searches failed every 3 frames through
  // views the keyframes lack, at 200 ms each (SIFT), while the flow tracked 300-390 landmarks.
  bool search_backoff = true;
  // A due search (not one forced by a tracking failure) waits while the camera turns faster
  // than this: the frame is smeared and SIFT finds nothing (on the sim's glasses video most
  // searches during turns above 45 deg/s failed, at 100-300 ms each). 0: never wait.
  double max_search_turn_deg_s = 45;
  // ... but at most this many frames past due, counted from the last search (a turn
  // re-anchors the flow every few frames): the flow on projected landmarks drifts through a
  // long turn (on the sim's paper shop a 1.5 s turn at the start drifted 19 cm and 4.5 deg
  // before the first search after it). 12 kept small's accuracy (2.7 mm mean, 6 frames:
  // 3.3 mm) and took paper's worst pose from 19 to 14 cm.
  int max_search_wait_frames = 12;
  // When the flow still tracks the frame (else the motion so far predicts it), a full search
  // first matches around that pose (else only when retrieval finds no believable pose)
  // (guided_matching.h): the landmarks of the guided_keyframes keyframes near it
  // (refresh_keyframe_radius_m, _max_angle_deg) are projected into the frame and each is
  // matched to the keypoints within guided_radius_px of where it lands, then PnP RANSAC and
  // refinement with the search's gates. On the sim's paper shop the flow drifted up to
  // 1.3 deg through 9 s of oblique shelf views whose searches all failed: matched against
  // every landmark of the view, 14-23 of 220 matches were true.
  bool guided_search = true;
  // Matches around the tracked pose before retrieval, which then runs only when those fail:
  // a guided search needs no descriptor matching against the candidates' few thousand
  // landmarks. On the sim's paper recordings it was faster (P01 25-27 against 18-22 fps) and
  // more accurate (gaze 0.19 / 0.14 deg against 0.26 / 0.16); on small 0.13 against 0.10.
  bool guided_search_first = true;
  // A guided search before retrieval runs SIFT at about this width (0: search_width_px); when
  // it fails, retrieval's SIFT runs at search_width_px.
  int guided_search_width_px = 0;
  int guided_keyframes = 10;
  double guided_radius_px = 24;     // full-frame pixels around the landmark's projection
  // A landmark with one keypoint in reach is matched only this close (8-bit SIFT rows, whose
  // norm is about 512); with two or more, the ratio test decides.
  double guided_max_distance = 250;
  int klt_window_px = 21;
  int klt_pyramid_levels = 3;
  double outlier_px = 4;            // refinement's outlier gate
  // A full search may not move the camera farther from the last localized pose than a
  // person can have carried it: max_jump_m + max_speed_m_s * time since then. Look-alike
  // packages elsewhere in the shop can give a consistent PnP pose metres away. After
  // jump_gate_horizon_s without a pose, any place is allowed again.
  double max_jump_m = 0.5;
  double max_speed_m_s = 1.5;
  double jump_gate_horizon_s = 2.0;
  // The bridge through places the scan never looked at (mapless_tracks.h): when the model's
  // landmarks no longer track, the pose is refined on corners triangulated from the frames
  // before, for up to bridge_max_s since the last frame the model's landmarks localized
  // (the drift grows with it; the next full search takes it out again). Such frames are
  // tracked and unconfirmed, so searches run every unverified_search_interval_frames.
  bool bridge_uncharted = true;
  double bridge_max_s = 8.0;
  int bridge_min_inliers = 30;
  double bridge_min_inlier_share = 0.5;
  // Wider than a search's: the corners' points are triangulated from a short baseline, and
  // the bridge mostly runs through turns, where the flow is less exact.
  double bridge_ransac_threshold_px = 8;
  MaplessTrackOptions mapless;
};

struct FrameLocalization {
  int64_t timestamp_ns = 0;
  FrameStatus status = FrameStatus::kLost;
  Rigid3d world_from_camera;        // identity when lost
  int inliers = 0;                  // of the refined pose
  int matches = 0;                  // 2D-3D matches tried (followed landmarks or descriptor matches)
  // On a relocalized frame that the (chained, unconfirmed) flow also tracked: the flow's
  // pose, so the difference to the search's pose, the drift since the last search, can be
  // taken back out of the frames in between (SequenceLocalizer does).
  std::optional<Rigid3d> flow_world_from_camera;
  bool bridged = false;             // tracked on triangulated corners, not the model's landmarks
  bool guided = false;              // relocalized by matching around the tracked pose (guided_search)
  bool searched = false;            // a full search ran on this frame (found the place or not)
  bool inertial = false;            // filled from the IMU between localized frames (inertial_fill.h)
};

// The runs of consecutive lost frames in `frames` (in time order): first index and length.
struct LostRun {
  size_t first = 0;
  size_t count = 0;
};
std::vector<LostRun> LostRuns(const std::vector<FrameLocalization>& frames);

// The features a full search extracts: SIFT on the frame shrunk by the whole factor that
// brings its width nearest `search_width_px` (LocalizerOptions::search_width_px), keypoints
// in full-frame pixels. Public so diagnostics (bench/localization_diagnose) see what the
// search sees.
absl::StatusOr<features::FrameFeatures> ExtractSearchFeatures(const features::GrayImage& image, int search_width_px,
                                                              const features::SiftOptions& sift);

class Localizer {
 public:
  // `model` must outlive the localizer. InvalidArgument when the scene camera does not
  // validate, or the model has no keyframes or no retrieval index (vocabulary, database).
  static absl::StatusOr<std::unique_ptr<Localizer>> Create(const slam::Model* model, const Camera& scene_camera,
                                                           const LocalizerOptions& options);

  // Localizes the next frame (timestamps must increase). InvalidArgument when the image size
  // differs from the scene camera's or the timestamp goes backwards.
  absl::StatusOr<FrameLocalization> Localize(const features::GrayImage& image, int64_t timestamp_ns);

  ~Localizer();

 private:
  struct State;
  Localizer(const slam::Model* model, const Camera& scene_camera, const LocalizerOptions& options);
  std::unique_ptr<State> state_;
};

}  // namespace a3d::localization
