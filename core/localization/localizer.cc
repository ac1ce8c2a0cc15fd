#include "core/localization/localizer.h"

#include <algorithm>
#include <cmath>
#include <optional>
#include <unordered_set>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "absl/strings/str_cat.h"
#include "core/localization/guided_matching.h"
#include "core/slam/optimization.h"
#include "core/slam/pnp.h"

namespace a3d::localization {

std::vector<LostRun> LostRuns(const std::vector<FrameLocalization>& frames) {
  std::vector<LostRun> runs;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (frames[i].status != FrameStatus::kLost) continue;
    if (runs.empty() || runs.back().first + runs.back().count != i) runs.push_back({i, 0});
    ++runs.back().count;
  }
  return runs;
}

std::string_view FrameStatusName(FrameStatus status) {
  switch (status) {
    case FrameStatus::kTracked:
      return "tracked";
    case FrameStatus::kRelocalized:
      return "relocalized";
    case FrameStatus::kLost:
      return "lost";
  }
  return "lost";
}

namespace {

// A landmark followed from frame to frame, at its pixel in the anchor frame (the last full
// search). Flow runs from the anchor, not from the previous frame, so pixel errors do not
// accumulate from frame to frame; when the view has moved too far from the anchor for the
// flow, too few landmarks fit and a full search sets a new anchor.
struct FollowedLandmark {
  int landmark = 0;
  cv::Point2f anchor_pixel;
};

// 2D-3D matches with the landmark of each, ready for PnP and refinement.
struct Correspondences {
  std::vector<int> landmarks;
  std::vector<cv::Point2f> pixels;
  std::vector<Eigen::Vector3d> points_world;
  std::vector<slam::PointObservation> observations;
};

cv::Mat WrapGray(const features::GrayImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.pixels.data()));
}

}  // namespace

absl::StatusOr<features::FrameFeatures> ExtractSearchFeatures(const features::GrayImage& image, int search_width_px,
                                                              const features::SiftOptions& sift) {
  const int downscale = std::max(1, static_cast<int>(std::lround(static_cast<double>(image.width) / search_width_px)));
  if (downscale <= 1) return features::ExtractSift(image, nullptr, sift);
  const double factor = downscale;
  cv::Mat small;
  cv::resize(WrapGray(image), small, cv::Size(), 1.0 / factor, 1.0 / factor, cv::INTER_AREA);
  const features::GrayImage shrunk{small.cols, small.rows, std::vector<uint8_t>(small.datastart, small.dataend)};
  absl::StatusOr<features::FrameFeatures> features = features::ExtractSift(shrunk, nullptr, sift);
  if (!features.ok()) return features.status();
  // Pixel centres: (x + 0.5) * factor - 0.5 in the full frame.
  for (features::Keypoint& keypoint : features->keypoints) {
    keypoint.pixel = (keypoint.pixel.array() + 0.5f) * static_cast<float>(factor) - 0.5f;
  }
  return features;
}

struct Localizer::State {
  const slam::Model* model = nullptr;
  Camera camera;
  LocalizerOptions options;
  slam::PoseRefinementOptions refinement;

  // Tracking state.
  bool have_pose = false;
  int64_t last_timestamp_ns = 0;
  Rigid3d last_world_from_camera;
  Rigid3d velocity;  // previous_from_current of the last two localized frames
  bool velocity_known = false;
  // The last localized pose, kept across losses for the jump gate.
  bool have_last_good = false;
  int64_t last_good_timestamp_ns = 0;
  Rigid3d last_good_world_from_camera;

  // Whether the jump gate has a recent pose to bound a search's pose with.
  bool SearchIsBounded(int64_t timestamp_ns) const {
    return have_last_good &&
           1e-9 * static_cast<double>(timestamp_ns - last_good_timestamp_ns) <= options.jump_gate_horizon_s;
  }

  // Whether a full search's pose is within reach of the last localized one (see
  // LocalizerOptions::max_jump_m).
  bool WithinReach(const Rigid3d& world_from_camera, int64_t timestamp_ns) const {
    if (!have_last_good) return true;
    const double elapsed_s = 1e-9 * static_cast<double>(timestamp_ns - last_good_timestamp_ns);
    if (elapsed_s > options.jump_gate_horizon_s) return true;
    const double jump_m = (world_from_camera.translation - last_good_world_from_camera.translation).norm();
    return jump_m <= options.max_jump_m + options.max_speed_m_s * elapsed_s;
  }

  std::vector<cv::Mat> anchor_pyramid;
  std::vector<FollowedLandmark> followed;
  // Where the followed landmarks were in the last localized frame (tracked or searched),
  // and that frame's pyramid: the flow falls back to it when the anchor no longer matches
  // (motion blur makes consecutive frames alike and the sharp anchor unlike both).
  std::vector<cv::Point2f> tracked_pixels;
  std::vector<cv::Mat> previous_pyramid;
  int frames_since_anchor = 0;
  int frames_since_search = 0;
  int lost_frames_since_search = 0;  // frames lost since the last full search
  // False from a chained or refreshed anchor until the next full search succeeds.
  bool verified = true;

  // The current frame becomes the anchor, its tracked pixels the landmarks' anchor pixels,
  // and the landmarks of nearby keyframes that project into it join the followed ones.
  void ReanchorOnTrackedFrame(const std::vector<cv::Mat>& pyramid, const Rigid3d& world_from_camera) {
    for (size_t i = 0; i < followed.size(); ++i) followed[i].anchor_pixel = tracked_pixels[i];
    AddProjectedLandmarks(world_from_camera);
    anchor_pyramid = pyramid;
    frames_since_anchor = 0;
    verified = false;
  }

  // Whether the last two localized frames turned faster than max_search_turn_deg_s.
  bool TurningTooFastToSearch(int64_t timestamp_ns) const {
    if (options.max_search_turn_deg_s <= 0 || !velocity_known) return false;
    const double frame_s = 1e-9 * static_cast<double>(timestamp_ns - last_timestamp_ns);
    return frame_s > 0 && RotationDistanceDeg(velocity, Rigid3d()) / frame_s > options.max_search_turn_deg_s;
  }

  // Frames of flow before the next full search.
  int SearchInterval() const {
    if (verified) return options.max_frames_per_anchor;
    // Doubled after each search that failed while the flow held (search_backoff).
    const int doublings = options.search_backoff ? std::min(failed_searches, 4) : 0;
    return std::min(options.max_frames_per_anchor, options.unverified_search_interval_frames << doublings);
  }
  int failed_searches = 0;  // in a row, while the flow held

  // Up to `max_count` keyframes near `world_from_camera` that looked the same way, nearest first.
  std::vector<int> NearbyKeyframes(const Rigid3d& world_from_camera, int max_count) const {
    const Eigen::Vector3d axis = world_from_camera.rotation * Eigen::Vector3d::UnitZ();
    const double min_cos = std::cos(options.refresh_keyframe_max_angle_deg * M_PI / 180);
    std::vector<std::pair<double, int>> near;
    for (const slam::Keyframe& keyframe : model->keyframes) {
      const double distance_m = (keyframe.world_from_camera.translation - world_from_camera.translation).norm();
      if (distance_m > options.refresh_keyframe_radius_m) continue;
      if ((keyframe.world_from_camera.rotation * Eigen::Vector3d::UnitZ()).dot(axis) < min_cos) continue;
      near.emplace_back(distance_m, keyframe.id);
    }
    std::sort(near.begin(), near.end());
    if (near.size() > static_cast<size_t>(max_count)) near.resize(static_cast<size_t>(max_count));
    std::vector<int> ids;
    for (const auto& [distance_m, id] : near) ids.push_back(id);
    return ids;
  }

  // Their landmarks where `world_from_camera` projects them, up to max_followed_landmarks.
  void AddProjectedLandmarks(const Rigid3d& world_from_camera) {
    std::unordered_set<int> known;
    for (const FollowedLandmark& f : followed) known.insert(f.landmark);
    const Rigid3d camera_from_world = world_from_camera.Inverse();
    for (int keyframe_id : NearbyKeyframes(world_from_camera, options.refresh_keyframes)) {
      for (int landmark : model->keyframes[keyframe_id].landmark_of_keypoint) {
        if (static_cast<int>(followed.size()) >= options.max_followed_landmarks) return;
        if (landmark < 0 || !known.insert(landmark).second) continue;
        const Eigen::Vector3d point_camera = camera_from_world * model->landmarks[landmark].position_world;
        if (point_camera.z() < 0.2) continue;
        const std::optional<Eigen::Vector2d> pixel = camera.Project(point_camera);
        if (!pixel || !camera.IsInImage(*pixel)) continue;
        const cv::Point2f at(static_cast<float>(pixel->x()), static_cast<float>(pixel->y()));
        followed.push_back({landmark, at});
        tracked_pixels.push_back(at);
      }
    }
  }

  // Per keyframe: the descriptor rows that carry a landmark, and those landmarks (built on
  // first use; a full search matches against a handful of keyframes).
  std::unordered_map<int, std::pair<features::Descriptors, std::vector<int>>> keyframe_landmarks;

  // Undistorted normalized coordinates (x/z, y/z) of a pixel; nullopt beyond the lens' field.
  std::optional<Eigen::Vector2d> Normalize(const Eigen::Vector2d& pixel) const {
    const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(pixel);
    if (!ray || ray->z() < 0.05) return std::nullopt;
    return Eigen::Vector2d(ray->head<2>() / ray->z());
  }

  void Add(int landmark, const Eigen::Vector2d& pixel, Correspondences* out) const {
    AddPoint(landmark, pixel, model->landmarks[landmark].position_world, out);
  }

  // `id`: the landmark, or for a triangulated corner its track (the correspondence's label).
  void AddPoint(int id, const Eigen::Vector2d& pixel, const Eigen::Vector3d& point_world, Correspondences* out) const {
    const std::optional<Eigen::Vector2d> normalized = Normalize(pixel);
    if (!normalized) return;
    slam::PointObservation observation;
    observation.normalized = *normalized;
    out->landmarks.push_back(id);
    out->pixels.emplace_back(static_cast<float>(pixel.x()), static_cast<float>(pixel.y()));
    out->points_world.push_back(point_world);
    out->observations.push_back(observation);
  }

  // The bridge (LocalizerOptions::bridge_uncharted): the pose refined on the triangulated
  // corners; the tracks it does not explain go to `outlier_tracks`. The model's landmarks of
  // this view, if any, are projected in afresh (Localize re-anchors on the frame).
  std::optional<FrameLocalization> TrackMapless(std::vector<int>* outlier_tracks) {
    Correspondences c;
    for (const MaplessPoint& point : mapless->Triangulated()) AddPoint(point.track, point.pixel, point.point_world, &c);
    if (static_cast<int>(c.landmarks.size()) < options.bridge_min_inliers) return std::nullopt;
    // RANSAC, not refinement from the prediction: the bridge starts where the flow on the
    // model's landmarks failed, mostly in a turn the constant-velocity prediction misses.
    const std::optional<slam::PnpEstimate> estimate =
        slam::PnpRansac(c.points_world, c.observations, camera.fx, options.bridge_ransac_threshold_px,
                        options.bridge_min_inliers, options.ransac_iterations);
    const std::optional<slam::PoseRefinementResult> refined =
        estimate ? Refine(c, estimate->world_from_camera, estimate->inlier, options.bridge_min_inliers,
                          options.bridge_ransac_threshold_px)
                 : std::nullopt;
    if (!refined || refined->num_inliers < options.bridge_min_inlier_share * static_cast<double>(c.landmarks.size())) {
      return std::nullopt;
    }
    for (size_t i = 0; i < c.landmarks.size(); ++i) {
      if (!refined->inlier[i]) outlier_tracks->push_back(c.landmarks[i]);
    }
    followed.clear();
    tracked_pixels.clear();
    verified = false;
    FrameLocalization bridged{0, FrameStatus::kTracked, refined->world_from_camera, refined->num_inliers,
                              static_cast<int>(c.landmarks.size()), std::nullopt};
    bridged.bridged = true;
    return bridged;
  }

  std::optional<MaplessTracks> mapless;
  int64_t last_map_timestamp_ns = 0;  // the last frame the model's landmarks localized

  bool MayBridge(int64_t timestamp_ns) const {
    return options.bridge_uncharted && 1e-9 * static_cast<double>(timestamp_ns - last_map_timestamp_ns) <= options.bridge_max_s;
  }

  const std::pair<features::Descriptors, std::vector<int>>& LandmarksOf(int keyframe_id) {
    auto [it, inserted] = keyframe_landmarks.try_emplace(keyframe_id);
    if (!inserted) return it->second;
    const slam::Keyframe& keyframe = model->keyframes[keyframe_id];
    std::vector<int> rows;
    for (int k = 0; k < static_cast<int>(keyframe.landmark_of_keypoint.size()); ++k) {
      if (keyframe.landmark_of_keypoint[k] >= 0) rows.push_back(k);
    }
    it->second.first.resize(static_cast<Eigen::Index>(rows.size()), 128);
    for (size_t i = 0; i < rows.size(); ++i) {
      it->second.first.row(static_cast<Eigen::Index>(i)) = keyframe.descriptors.row(rows[i]);
      it->second.second.push_back(keyframe.landmark_of_keypoint[rows[i]]);
    }
    return it->second;
  }

  // The refined pose and its inlier flags when at least `min_inliers` fit.
  std::optional<slam::PoseRefinementResult> Refine(const Correspondences& c, const Rigid3d& initial,
                                                   const std::vector<bool>& initial_inlier, int min_inliers,
                                                   double outlier_px = 0) const {
    slam::PoseRefinementOptions gate = refinement;
    if (outlier_px > 0) gate.outlier_px = outlier_px;
    absl::StatusOr<slam::PoseRefinementResult> refined =
        slam::RefinePose(c.points_world, c.observations, initial, gate, initial_inlier);
    if (!refined.ok() || refined->num_inliers < min_inliers) return std::nullopt;
    return *std::move(refined);
  }

  // The inliers of the last full search: the landmarks followed from its frame once the
  // search's pose is accepted (Localize's jump gate may still refuse it).
  std::vector<FollowedLandmark> searched_landmarks;

  void KeepSearchInliers(const Correspondences& c, const std::vector<bool>& inlier) {
    searched_landmarks.clear();
    for (size_t i = 0; i < c.landmarks.size(); ++i) {
      if (inlier[i]) searched_landmarks.push_back({c.landmarks[i], c.pixels[i]});
    }
  }

  // Follows the anchor frame's landmarks into `pyramid`, starting from their predicted pixels.
  std::optional<FrameLocalization> Track(const std::vector<cv::Mat>& pyramid, const Rigid3d& predicted) {
    if (followed.empty() || anchor_pyramid.empty()) return std::nullopt;
    std::vector<cv::Point2f> anchor_pixels;
    for (const FollowedLandmark& f : followed) anchor_pixels.push_back(f.anchor_pixel);
    return TrackFrom(anchor_pyramid, anchor_pixels, pyramid, predicted);
  }

  // Follows the landmarks from the previous localized frame instead of the anchor.
  std::optional<FrameLocalization> TrackFromPrevious(const std::vector<cv::Mat>& pyramid, const Rigid3d& predicted) {
    if (followed.empty() || previous_pyramid.empty() || tracked_pixels.size() != followed.size()) return std::nullopt;
    const std::vector<cv::Point2f> source_pixels = tracked_pixels;  // TrackFrom replaces tracked_pixels
    return TrackFrom(previous_pyramid, source_pixels, pyramid, predicted);
  }

  // Flow of the followed landmarks from `source_pixels` in `source` into `pyramid`, starting
  // from where `predicted` projects them, then pose refinement on them.
  std::optional<FrameLocalization> TrackFrom(const std::vector<cv::Mat>& source, const std::vector<cv::Point2f>& source_pixels,
                                             const std::vector<cv::Mat>& pyramid, const Rigid3d& predicted) {
    const Rigid3d camera_from_world = predicted.Inverse();
    std::vector<cv::Point2f> anchor_pixels = source_pixels, next_pixels;
    for (size_t i = 0; i < followed.size(); ++i) {
      const FollowedLandmark& f = followed[i];
      const std::optional<Eigen::Vector2d> guess = camera.Project(camera_from_world * model->landmarks[f.landmark].position_world);
      next_pixels.push_back(guess ? cv::Point2f(static_cast<float>(guess->x()), static_cast<float>(guess->y())) : source_pixels[i]);
    }
    std::vector<uchar> status;
    std::vector<float> error;
    const cv::Size window(options.klt_window_px, options.klt_window_px);
    cv::calcOpticalFlowPyrLK(source, pyramid, anchor_pixels, next_pixels, status, error, window,
                             options.klt_pyramid_levels,
                             cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03),
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    Correspondences c;
    std::vector<FollowedLandmark> candidates;
    std::vector<cv::Point2f> candidate_pixels;
    for (size_t i = 0; i < followed.size(); ++i) {
      const Eigen::Vector2d pixel(next_pixels[i].x, next_pixels[i].y);
      if (!status[i] || !camera.IsInImage(pixel)) continue;
      const size_t before = c.landmarks.size();
      Add(followed[i].landmark, pixel, &c);
      if (c.landmarks.size() > before) {
        candidates.push_back(followed[i]);
        candidate_pixels.push_back(next_pixels[i]);
      }
    }
    if (static_cast<int>(c.landmarks.size()) < options.tracking_min_inliers) return std::nullopt;
    const std::optional<slam::PoseRefinementResult> refined = Refine(c, predicted, {}, options.tracking_min_inliers);
    if (!refined || refined->num_inliers < options.tracking_min_inlier_share * static_cast<double>(c.landmarks.size())) {
      return std::nullopt;
    }
    followed.clear();
    tracked_pixels.clear();
    for (size_t i = 0; i < candidates.size(); ++i) {
      if (!refined->inlier[i]) continue;
      followed.push_back(candidates[i]);
      tracked_pixels.push_back(candidate_pixels[i]);
    }
    return FrameLocalization{0, FrameStatus::kTracked, refined->world_from_camera, refined->num_inliers,
                             static_cast<int>(c.landmarks.size()), std::nullopt};
  }

  // The landmarks of `keyframe_ids`, each once (a landmark seen by two keyframes would
  // otherwise be its own second-nearest neighbour and fail the ratio test), with a
  // descriptor row each, so they are matched in one pass.
  struct KeyframeLandmarks {
    std::vector<int> landmarks;
    features::Descriptors descriptors;
  };
  KeyframeLandmarks LandmarksOfKeyframes(const std::vector<int>& keyframe_ids) {
    KeyframeLandmarks out;
    std::vector<const uint8_t*> rows;
    std::unordered_set<int> seen;
    for (int keyframe_id : keyframe_ids) {
      const auto& [descriptors, landmarks] = LandmarksOf(keyframe_id);
      for (size_t i = 0; i < landmarks.size(); ++i) {
        if (!seen.insert(landmarks[i]).second) continue;
        out.landmarks.push_back(landmarks[i]);
        rows.push_back(&descriptors(static_cast<Eigen::Index>(i), 0));
      }
    }
    out.descriptors.resize(static_cast<Eigen::Index>(rows.size()), 128);
    for (size_t i = 0; i < rows.size(); ++i) {
      std::copy(rows[i], rows[i] + 128, &out.descriptors(static_cast<Eigen::Index>(i), 0));
    }
    return out;
  }

  // The landmarks of the keyframes near `prior`, each matched to the keypoints around where
  // `prior` projects it (LocalizerOptions::guided_search, guided_matching.h).
  Correspondences GuidedMatches(const features::FrameFeatures& features, const Rigid3d& prior) {
    const KeyframeLandmarks near = LandmarksOfKeyframes(NearbyKeyframes(prior, options.guided_keyframes));
    std::vector<Eigen::Vector3d> points_world;
    for (int landmark : near.landmarks) points_world.push_back(model->landmarks[landmark].position_world);
    GuidedMatchOptions guided;
    guided.radius_px = options.guided_radius_px;
    guided.ratio = options.match_ratio;
    guided.max_distance = options.guided_max_distance;
    Correspondences c;
    for (const GuidedMatch& match : MatchAroundPose(features, camera, prior, points_world, near.descriptors, guided)) {
      Add(near.landmarks[match.point], features.keypoints[match.keypoint].pixel.cast<double>(), &c);
    }
    return c;
  }

  // PnP RANSAC and refinement on a search's matches, with the search's gates.
  std::optional<FrameLocalization> PoseFromSearchMatches(const Correspondences& c) {
    const std::optional<slam::PnpEstimate> estimate =
        slam::PnpRansac(c.points_world, c.observations, camera.fx, options.ransac_threshold_px, options.min_inliers,
                        options.ransac_iterations);
    if (!estimate) return std::nullopt;
    const std::optional<slam::PoseRefinementResult> refined =
        Refine(c, estimate->world_from_camera, estimate->inlier, options.min_inliers);
    if (!refined || refined->num_inliers < options.min_inlier_share * static_cast<double>(c.landmarks.size())) {
      return std::nullopt;
    }
    KeepSearchInliers(c, refined->inlier);
    return FrameLocalization{0, FrameStatus::kRelocalized, refined->world_from_camera, refined->num_inliers,
                             static_cast<int>(c.landmarks.size()), std::nullopt};
  }

  // Whether a search's pose may be taken: within reach of the last localized pose, and when
  // nothing recent bounds it, surer (LocalizerOptions::unbounded_min_inliers).
  bool Believable(const FrameLocalization& found, int64_t timestamp_ns) const {
    if (!WithinReach(found.world_from_camera, timestamp_ns)) return false;  // a look-alike place
    if (SearchIsBounded(timestamp_ns)) return true;
    return found.inliers >= options.unbounded_min_inliers &&
           found.inliers >= options.unbounded_min_inlier_share * found.matches;
  }

  // SIFT, then with a `prior` the matches around it (guided_search; guided_search_first), and
  // retrieval's: descriptor matches to the candidates' landmarks; PnP RANSAC and refinement
  // on each, the first believable pose taken.
  absl::StatusOr<std::optional<FrameLocalization>> Search(const features::GrayImage& image, const Rigid3d* prior,
                                                          int64_t timestamp_ns) {
    const bool guided = prior != nullptr && options.guided_search;
    const bool coarse_guided = guided && options.guided_search_first && options.guided_search_width_px > 0 &&
                               options.guided_search_width_px != options.search_width_px;
    if (coarse_guided) {
      absl::StatusOr<features::FrameFeatures> coarse =
          ExtractSearchFeatures(image, options.guided_search_width_px, options.sift);
      if (!coarse.ok()) return coarse.status();
      if (std::optional<FrameLocalization> found = SearchAround(*coarse, *prior, timestamp_ns)) return found;
    }
    absl::StatusOr<features::FrameFeatures> features = ExtractSearchFeatures(image, options.search_width_px, options.sift);
    if (!features.ok()) return features.status();
    if (features->keypoints.empty()) return std::optional<FrameLocalization>();
    if (guided && options.guided_search_first && !coarse_guided) {
      if (std::optional<FrameLocalization> found = SearchAround(*features, *prior, timestamp_ns)) return found;
    }
    std::optional<FrameLocalization> found = SearchByRetrieval(*features);
    if (found && Believable(*found, timestamp_ns)) return found;
    if (!guided || options.guided_search_first) return std::optional<FrameLocalization>();
    return SearchAround(*features, *prior, timestamp_ns);
  }

  std::optional<FrameLocalization> SearchAround(const features::FrameFeatures& frame, const Rigid3d& prior,
                                                int64_t timestamp_ns) {
    std::optional<FrameLocalization> found = PoseFromSearchMatches(GuidedMatches(frame, prior));
    if (found && !WithinReach(found->world_from_camera, timestamp_ns)) found.reset();
    if (found) found->guided = true;
    return found;
  }

  std::optional<FrameLocalization> SearchByRetrieval(const features::FrameFeatures& frame) {
    const features::BowVector bow = model->vocabulary.Transform(frame.descriptors);
    // The candidates' landmarks matched in one pass: half the descriptor distances of
    // matching keyframe by keyframe.
    std::vector<int> candidates;
    for (const features::ImageQueryResult& candidate : model->database.Query(bow, options.retrieval_candidates)) {
      candidates.push_back(candidate.image_id);
    }
    const KeyframeLandmarks train = LandmarksOfKeyframes(candidates);
    Correspondences c;
    for (const features::DescriptorMatch& match :
         features::MatchDescriptors(frame.descriptors, train.descriptors, options.match_ratio)) {
      Add(train.landmarks[match.train], frame.keypoints[match.query].pixel.cast<double>(), &c);
    }
    return PoseFromSearchMatches(c);
  }
};

Localizer::Localizer(const slam::Model* model, const Camera& scene_camera, const LocalizerOptions& options)
    : state_(std::make_unique<State>()) {
  state_->model = model;
  state_->camera = scene_camera;
  state_->options = options;
  state_->refinement.residuals.focal_px = std::abs(scene_camera.fx);
  state_->refinement.residuals.use_depth = false;
  state_->refinement.outlier_px = options.outlier_px;
  MaplessTrackOptions mapless = options.mapless;
  mapless.klt_window_px = options.klt_window_px;  // the pyramids are built for the localizer's window
  mapless.klt_pyramid_levels = options.klt_pyramid_levels;
  state_->mapless.emplace(scene_camera, mapless);
}

Localizer::~Localizer() = default;

absl::StatusOr<std::unique_ptr<Localizer>> Localizer::Create(const slam::Model* model, const Camera& scene_camera,
                                                             const LocalizerOptions& options) {
  if (model == nullptr) return absl::InvalidArgumentError("localizer: no model");
  if (absl::Status valid = scene_camera.Validate(); !valid.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("localizer: scene camera: ", valid.message()));
  }
  if (model->keyframes.empty() || model->landmarks.empty()) {
    return absl::InvalidArgumentError("localizer: the model has no keyframes or landmarks to localize against");
  }
  if (model->vocabulary.empty() || model->database.size() == 0) {
    return absl::InvalidArgumentError("localizer: the model has no retrieval index (vocabulary and image database)");
  }
  if (options.search_width_px < 64) {
    return absl::InvalidArgumentError(absl::StrCat("localizer: search_width_px must be at least 64, got ", options.search_width_px));
  }
  if (options.lost_search_interval_frames < 1 || options.max_frames_per_anchor < 1) {
    return absl::InvalidArgumentError("localizer: lost_search_interval_frames and max_frames_per_anchor must be at least 1");
  }
  if (options.min_inliers < 4 || options.tracking_min_inliers < 4) {
    return absl::InvalidArgumentError("localizer: min_inliers and tracking_min_inliers must be at least 4");
  }
  return std::unique_ptr<Localizer>(new Localizer(model, scene_camera, options));
}

absl::StatusOr<FrameLocalization> Localizer::Localize(const features::GrayImage& image, int64_t timestamp_ns) {
  State& s = *state_;
  if (image.width != s.camera.width || image.height != s.camera.height ||
      image.pixels.size() != static_cast<size_t>(image.width) * image.height) {
    return absl::InvalidArgumentError(absl::StrCat("localizer: frame at ", timestamp_ns, " ns is ", image.width, "x",
                                                   image.height, ", the scene camera ", s.camera.width, "x",
                                                   s.camera.height));
  }
  if (s.have_pose && timestamp_ns <= s.last_timestamp_ns) {
    return absl::InvalidArgumentError(absl::StrCat("localizer: frame timestamps must increase (", timestamp_ns,
                                                   " ns after ", s.last_timestamp_ns, " ns)"));
  }
  std::vector<cv::Mat> pyramid;
  if (s.options.tracking) {
    cv::buildOpticalFlowPyramid(WrapGray(image), pyramid, cv::Size(s.options.klt_window_px, s.options.klt_window_px),
                                s.options.klt_pyramid_levels);
  }
  std::optional<FrameLocalization> tracked;
  std::vector<int> mapless_outliers;
  std::optional<Rigid3d> predicted;
  if (s.options.tracking && s.have_pose) {
    predicted = s.velocity_known ? s.last_world_from_camera * s.velocity : s.last_world_from_camera;
    if (s.options.bridge_uncharted) s.mapless->Flow(s.previous_pyramid, pyramid, *predicted);
    tracked = s.Track(pyramid, *predicted);
    if (!tracked) tracked = s.TrackFromPrevious(pyramid, *predicted);
    if (!tracked && s.MayBridge(timestamp_ns)) tracked = s.TrackMapless(&mapless_outliers);
  }
  std::optional<FrameLocalization> result;
  bool ran_search = false;
  const bool skip_search = s.options.tracking && !s.have_pose && s.have_last_good &&
                           ++s.lost_frames_since_search < s.options.lost_search_interval_frames;
  // Counted from the last search, not the anchor: a turn re-anchors the flow every few frames.
  const bool search_may_wait = s.frames_since_search < s.SearchInterval() + s.options.max_search_wait_frames &&
                               s.TurningTooFastToSearch(timestamp_ns);
  if (tracked && (s.frames_since_anchor < s.SearchInterval() || search_may_wait)) {
    result = tracked;
    if (static_cast<int>(s.followed.size()) < s.options.refresh_below_landmarks) {
      s.ReanchorOnTrackedFrame(pyramid, tracked->world_from_camera);
    }
  } else if (!skip_search) {
    ran_search = true;
    s.lost_frames_since_search = 0;
    s.frames_since_search = 0;
    // Where the flow puts the frame, else where the motion so far predicts it.
    const Rigid3d* prior = tracked ? &tracked->world_from_camera : (predicted ? &*predicted : nullptr);
    absl::StatusOr<std::optional<FrameLocalization>> searched = s.Search(image, prior, timestamp_ns);
    if (!searched.ok()) return searched.status();
    result = *searched;  // lost rather than placed where it cannot be
    if (result) {
      if (tracked && !s.verified) result->flow_world_from_camera = tracked->world_from_camera;
      s.verified = true;
      s.failed_searches = 0;
      s.followed = std::move(s.searched_landmarks);
      s.tracked_pixels.clear();  // the search frame is the anchor: its pixels are the anchor pixels
      for (const FollowedLandmark& f : s.followed) s.tracked_pixels.push_back(f.anchor_pixel);
      s.anchor_pyramid = pyramid;
      s.frames_since_anchor = 0;
    } else if (tracked) {
      // The search found nothing (blur, a view the keyframes lack) but the flow holds:
      // keep the tracked pose and chain the flow from this frame.
      result = tracked;
      s.ReanchorOnTrackedFrame(pyramid, tracked->world_from_camera);
      ++s.failed_searches;
    } else {
      s.followed.clear();
    }
  }
  ++s.frames_since_anchor;
  ++s.frames_since_search;
  if (s.options.tracking) s.previous_pyramid = std::move(pyramid);
  if (!result) {
    s.have_pose = false;
    s.velocity_known = false;
    s.failed_searches = 0;
    s.followed.clear();
    s.mapless->Clear();
    FrameLocalization lost;
    lost.timestamp_ns = timestamp_ns;
    lost.searched = ran_search;
    return lost;
  }
  result->timestamp_ns = timestamp_ns;
  result->searched = ran_search;
  if (!result->bridged) s.last_map_timestamp_ns = timestamp_ns;
  if (s.options.tracking && s.options.bridge_uncharted) {
    s.mapless->Update(WrapGray(image), result->world_from_camera,
                      result->bridged ? mapless_outliers : std::vector<int>());
  }
  s.velocity_known = s.have_pose;
  if (s.have_pose) s.velocity = s.last_world_from_camera.Inverse() * result->world_from_camera;
  s.have_pose = true;
  s.last_timestamp_ns = timestamp_ns;
  s.last_world_from_camera = result->world_from_camera;
  s.have_last_good = true;
  s.last_good_timestamp_ns = timestamp_ns;
  s.last_good_world_from_camera = result->world_from_camera;
  return *result;
}

}  // namespace a3d::localization
