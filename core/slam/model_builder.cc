#include "core/slam/model_builder.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <set>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/eigen.hpp>
#include <opencv2/video/tracking.hpp>

#include "absl/strings/str_cat.h"
#include "core/slam/depth_odometry.h"
#include "core/slam/frame_source.h"
#include "core/slam/pnp.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d::slam {

LoopCorrection ClassifyLoopCorrection(double translation_m, double rotation_deg, bool across_gap,
                                      const ModelBuilderOptions& options) {
  const double max_m = across_gap ? options.loop_max_correction_after_gap_m : options.loop_max_correction_m;
  const double max_deg = across_gap ? options.loop_max_correction_after_gap_deg : options.loop_max_correction_deg;
  if (translation_m <= max_m && rotation_deg <= max_deg) return LoopCorrection::kFull;
  const bool turned = options.loop_rotation_only_min_deg > 0 && rotation_deg >= options.loop_rotation_only_min_deg &&
                      rotation_deg <= options.loop_max_correction_deg;
  return turned && !across_gap ? LoopCorrection::kRotationOnly : LoopCorrection::kRefused;
}

bool NearPrediction(const Rigid3d& world_from_camera, const Rigid3d& predicted_world_from_camera,
                    const ModelBuilderOptions& options) {
  return TranslationDistance(world_from_camera, predicted_world_from_camera) <= options.depth_odometry_max_deviation_m &&
         RotationDistanceDeg(world_from_camera, predicted_world_from_camera) <= options.depth_odometry_max_deviation_deg;
}

bool ShouldCoast(const Rigid3d& flow_world_from_camera, bool weak_flow, bool replaced_by_depth,
                 const std::optional<Rigid3d>& depth_world_from_camera, const Rigid3d& predicted_world_from_camera,
                 int coasted_in_a_row, const ModelBuilderOptions& options) {
  // Only for a turn: the camera's inertia bounds how far its position can leave the
  // prediction within a frame interval (5 cm in 33 ms would take 90 m/s^2), but a wrist or head
  // turns faster than that. A shift that large is a slide, and depth on a plane slides with the
  // flow (a blank shelf end, `paper` frame 6310).
  const bool turned_only =
      TranslationDistance(flow_world_from_camera, predicted_world_from_camera) <= options.depth_odometry_max_deviation_m;
  const bool depth_agrees = turned_only && depth_world_from_camera &&
                            NearPrediction(flow_world_from_camera, *depth_world_from_camera, options);
  return weak_flow && !replaced_by_depth && !depth_agrees && coasted_in_a_row < options.coast_max_frames &&
         !NearPrediction(flow_world_from_camera, predicted_world_from_camera, options);
}

namespace {

using Clock = std::chrono::steady_clock;

// Landmarks nearer than this to the camera plane are not projected (behind or too close).
constexpr double kMinProjectionDepthM = 0.05;

int KeypointsWithDepth(const std::vector<features::Keypoint>& keypoints) {
  return static_cast<int>(
      std::count_if(keypoints.begin(), keypoints.end(), [](const features::Keypoint& k) { return k.depth_m > 0; }));
}

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Accumulated wall time per phase, for the report and the benchmark.
struct PhaseTimes {
  std::map<std::string, double> seconds;
  struct Scope {
    PhaseTimes* times;
    std::string phase;
    Clock::time_point start = Clock::now();
    ~Scope() { times->seconds[phase] += SecondsSince(start); }
  };
  Scope Measure(std::string phase) { return Scope{this, std::move(phase)}; }
};

cv::Mat WrapGray(const features::GrayImage& image) {
  return cv::Mat(image.height, image.width, CV_8UC1, const_cast<uint8_t*>(image.pixels.data()));
}

// A landmark followed by optical flow from frame to frame.
struct TrackedPoint {
  int landmark = 0;
  cv::Point2f pixel;
};

// Where every scan frame ended up: relative to a keyframe, so keyframe corrections (bundle
// adjustment, loop closure) carry over to the frames between keyframes.
struct FrameRecord {
  int frame_index = 0;
  int64_t timestamp_ns = 0;
  bool tracked = false;
  int reference_keyframe = -1;
  Rigid3d keyframe_from_camera;
};

struct LandmarkState {
  bool bad = false;
  int created_keyframe = 0;
  int visible = 0;  // predicted in view on a keyframe
  int found = 0;    // matched there
};

struct LoopConstraint {
  int old_keyframe = 0;
  int new_keyframe = 0;
  Rigid3d old_from_new;
  int inliers = 0;
  bool rotation_only = false;  // the heading behind a look-alike shift: the translation is free
};

struct VerifiedLoop {
  Rigid3d corrected_world_from_new;
  std::vector<std::pair<int, int>> keypoint_landmark_matches;
  LoopCorrection kind = LoopCorrection::kFull;
};

struct Gap {
  int first_frame = 0;
  int last_frame = 0;
};

// Keypoints binned in square cells for radius searches around projected landmarks.
class KeypointGrid {
 public:
  KeypointGrid(const std::vector<features::Keypoint>& keypoints, int width, int height, int cell_px)
      : cell_px_(cell_px), columns_((width + cell_px - 1) / cell_px), rows_((height + cell_px - 1) / cell_px),
        cells_(static_cast<size_t>(columns_) * rows_) {
    for (int i = 0; i < static_cast<int>(keypoints.size()); ++i) {
      const int cx = std::clamp(static_cast<int>(keypoints[i].pixel.x()) / cell_px_, 0, columns_ - 1);
      const int cy = std::clamp(static_cast<int>(keypoints[i].pixel.y()) / cell_px_, 0, rows_ - 1);
      cells_[static_cast<size_t>(cy) * columns_ + cx].push_back(i);
    }
  }
  template <typename Fn>
  void ForEachNear(const Eigen::Vector2d& pixel, double radius, Fn&& fn) const {
    const int x0 = std::max(0, static_cast<int>((pixel.x() - radius) / cell_px_));
    const int x1 = std::min(columns_ - 1, static_cast<int>((pixel.x() + radius) / cell_px_));
    const int y0 = std::max(0, static_cast<int>((pixel.y() - radius) / cell_px_));
    const int y1 = std::min(rows_ - 1, static_cast<int>((pixel.y() + radius) / cell_px_));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        for (int index : cells_[static_cast<size_t>(y) * columns_ + x]) fn(index);
      }
    }
  }

 private:
  int cell_px_, columns_, rows_;
  std::vector<std::vector<int>> cells_;
};

// The descriptors of a keyframe's keypoints that carry a live landmark, with the landmark
// of each row: what relocalization and loop verification match against (half the rows of
// the whole keyframe, and only the ones that can give 2D-3D matches).
struct MapDescriptors {
  features::Descriptors descriptors;
  std::vector<int> landmarks;
};

// A pose found from descriptor matches to a keyframe's landmarks (MatchToKeyframe).
struct KeyframeMatchPose {
  Rigid3d world_from_camera;
  int inliers = 0;
  std::vector<std::pair<int, int>> inlier_matches;  // (query keypoint, landmark)
  double coverage = 0;  // inliers' bounding box / image area
};

struct Relocalization {
  int keyframe = 0;  // the keyframe matched against
  KeyframeMatchPose match;
};

class Builder {
 public:
  Builder(const RgbdScan& scan, const ModelBuilderOptions& options, const Progress& progress)
      : scan_(scan), options_(options), progress_(progress) {
    model_.camera = scan.camera;
    focal_px_ = std::abs(scan.camera.fx);
    refinement_ = options.tracking_refinement;
    refinement_.residuals.focal_px = focal_px_;
  }

  absl::StatusOr<Model> Run();

 private:
  // Per frame.
  absl::Status ProcessFrame(const DecodedFrame& frame);
  bool Initialize(const DecodedFrame& frame);
  std::optional<Rigid3d> TrackByFlow(const DecodedFrame& frame, const Rigid3d& predicted);
  bool NeedKeyframe(int frame_index, const Rigid3d& world_from_camera) const;
  std::optional<Relocalization> Relocalize(const DecodedFrame& frame, const features::FrameFeatures& features);
  bool ReinitializeSegment(const DecodedFrame& frame, features::FrameFeatures* features);
  // Keeps the frame's depth for depth odometry (a 1.2 MB copy, so only when it is on).
  void RememberDepth(const DecodedFrame& frame) {
    if (options_.depth_odometry) previous_depth_ = frame.depth;
  }
  void RecordFrame(const DecodedFrame& frame, const Rigid3d& world_from_camera);

  // Keyframes and local mapping.
  absl::StatusOr<features::FrameFeatures> Sift(const DecodedFrame& frame);
  int CreateKeyframe(const DecodedFrame& frame, features::FrameFeatures features, Rigid3d world_from_camera);
  std::vector<int> LocalMapLandmarks() const;
  std::vector<std::pair<int, int>> MatchByProjection(const Keyframe& keyframe, const std::vector<int>& landmarks,
                                                     double search_radius_px);
  int AddLandmark(int keyframe_id, int keypoint);
  void AddObservation(int landmark, int keyframe_id, int keypoint);
  void RemoveObservation(int landmark, int keyframe_id, int keypoint);
  void CullLandmarks(int newest_keyframe);
  absl::Status LocalBundleAdjustment(int newest_keyframe);
  absl::Status RunBundleAdjustment(const std::vector<int>& variable_keyframes, bool global, int max_iterations);

  // Loop closure.
  absl::Status UpdateRetrieval(int keyframe_id);
  absl::Status DetectAndCloseLoop(int keyframe_id, const features::BowVector& bow);
  std::optional<VerifiedLoop> VerifyLoop(int new_kf, int old_kf);
  absl::Status CloseLoop(int new_kf, int old_kf, const VerifiedLoop& loop);
  void FuseLandmark(int keep, int remove);
  void MergeMatchedLandmarks(int keyframe_id, const std::vector<std::pair<int, int>>& keypoint_landmark_matches);

  MapDescriptors LandmarkDescriptors(const Keyframe& keyframe) const;
  std::optional<KeyframeMatchPose> MatchToKeyframe(const std::vector<features::Keypoint>& keypoints,
                                                   const features::Descriptors& descriptors, const Keyframe& keyframe,
                                                   int min_inliers, int ransac_iterations) const;
  std::unordered_set<int> ConnectedKeyframes(int keyframe_id) const;

  // Finishing.
  absl::Status AssociateAcrossPasses();
  std::vector<int> OtherPassLandmarks(int keyframe_id) const;
  std::optional<std::vector<std::pair<int, int>>> VerifyPassMatches(const Keyframe& keyframe,
                                                                    const std::vector<std::pair<int, int>>& matches) const;
  absl::Status Finish(Clock::time_point start, Model* out);
  void TrainModelVocabulary();
  void CompactLandmarks();
  nlohmann::json Report(double total_s) const;

  Eigen::Vector2d Normalize(const Eigen::Vector2d& pixel) const;
  std::optional<Eigen::Vector2d> ProjectToPixel(const Rigid3d& camera_from_world, const Eigen::Vector3d& p_world) const;
  PointObservation Observation(const features::Keypoint& keypoint) const;

  const RgbdScan& scan_;
  const ModelBuilderOptions& options_;
  const Progress& progress_;
  double focal_px_ = 1;
  PoseRefinementOptions refinement_;  // the options' tracking refinement, in this camera's pixels

  Model model_;
  std::vector<LandmarkState> landmark_state_;
  std::vector<FrameRecord> frames_;
  std::vector<LoopConstraint> loops_;
  std::vector<Gap> gaps_;
  int relocalizations_ = 0;
  std::pair<int, int> pass_associations_{0, 0};  // keyframes matched to other passes, matches
  int depth_tracked_frames_ = 0;
  int coasted_frames_ = 0;        // in a row, on the motion model's prediction
  int coasted_frames_total_ = 0;
  // Path length tracked by depth odometry so far, and its value when each keyframe was made:
  // between two keyframes, the difference is how far the map went without landmarks.
  double depth_bridged_m_ = 0;
  std::vector<double> depth_bridged_m_at_keyframe_;
  std::set<int> segment_starts_;  // keyframes that began a segment after a loss
  std::set<int> relocalized_keyframes_;  // keyframes made where a relocalization ended a gap
  features::DepthImage previous_depth_;  // of the last tracked frame, for depth odometry
  bool vocabulary_ready_ = false;
  PhaseTimes times_;

  // Tracking state.
  bool initialized_ = false;
  bool last_frame_tracked_ = false;
  std::vector<cv::Mat> previous_pyramid_;
  std::vector<TrackedPoint> tracked_;
  Rigid3d last_world_from_camera_;
  int64_t last_tracked_timestamp_ns_ = 0;
  int last_tracked_frame_index_ = 0;
  Rigid3d velocity_;  // previous_from_current of the last two tracked frames
  int last_keyframe_ = -1;
  int relocalized_against_ = -1;  // while the keyframe of a relocalization is made
  int last_keyframe_inliers_ = 0;
  int last_tracked_inliers_ = 0;
  double last_tracked_coverage_ = 0;  // bounding box of the followed inliers / image area
};

Eigen::Vector2d Builder::Normalize(const Eigen::Vector2d& pixel) const {
  const Camera& camera = model_.camera;
  if (camera.model == CameraModelType::kPinhole) {
    return {(pixel.x() - camera.cx) / camera.fx, (pixel.y() - camera.cy) / camera.fy};
  }
  const std::optional<Eigen::Vector3d> ray = camera.PixelToRay(pixel);
  if (!ray || ray->z() <= 1e-9) return {1e6, 1e6};  // far off: every residual rejects it
  return ray->head<2>() / ray->z();
}

std::optional<Eigen::Vector2d> Builder::ProjectToPixel(const Rigid3d& camera_from_world,
                                                       const Eigen::Vector3d& p_world) const {
  const Eigen::Vector3d p_camera = camera_from_world * p_world;
  if (p_camera.z() < kMinProjectionDepthM) return std::nullopt;
  std::optional<Eigen::Vector2d> pixel = model_.camera.Project(p_camera);
  if (!pixel || !model_.camera.IsInImage(*pixel)) return std::nullopt;
  return pixel;
}

PointObservation Builder::Observation(const features::Keypoint& keypoint) const {
  PointObservation observation;
  observation.normalized = Normalize(keypoint.pixel.cast<double>());
  observation.depth_m = keypoint.depth_m;
  return observation;
}

absl::StatusOr<features::FrameFeatures> Builder::Sift(const DecodedFrame& frame) {
  auto scope = times_.Measure("sift");
  return features::ExtractSift(frame.gray, &frame.depth, options_.sift);
}

// ---------------------------------------------------------------------------------------
// Tracking

bool Builder::Initialize(const DecodedFrame& frame) {
  absl::StatusOr<features::FrameFeatures> features = Sift(frame);
  if (!features.ok()) return false;
  const int with_depth = KeypointsWithDepth(features->keypoints);
  if (with_depth < std::max(options_.min_tracked_inliers, 100)) return false;
  CreateKeyframe(frame, std::move(*features), Rigid3d::Identity());
  velocity_ = Rigid3d::Identity();
  initialized_ = true;
  return true;
}

std::optional<Rigid3d> Builder::TrackByFlow(const DecodedFrame& frame, const Rigid3d& predicted) {
  auto scope = times_.Measure("tracking");
  std::vector<cv::Mat> pyramid;
  const cv::Size window(options_.klt_window_px, options_.klt_window_px);
  cv::buildOpticalFlowPyramid(WrapGray(frame.gray), pyramid, window, options_.klt_pyramid_levels);
  if (tracked_.empty() || previous_pyramid_.empty()) {
    previous_pyramid_ = std::move(pyramid);
    return std::nullopt;
  }
  const Rigid3d camera_from_world = predicted.Inverse();
  std::vector<cv::Point2f> previous_pixels, next_pixels;
  previous_pixels.reserve(tracked_.size());
  next_pixels.reserve(tracked_.size());
  for (const TrackedPoint& point : tracked_) {
    previous_pixels.push_back(point.pixel);
    const std::optional<Eigen::Vector2d> guess =
        ProjectToPixel(camera_from_world, model_.landmarks[point.landmark].position_world);
    next_pixels.push_back(guess ? cv::Point2f(guess->x(), guess->y()) : point.pixel);
  }
  std::vector<uchar> status;
  std::vector<float> error;
  cv::calcOpticalFlowPyrLK(previous_pyramid_, pyramid, previous_pixels, next_pixels, status, error, window,
                           options_.klt_pyramid_levels,
                           cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 20, 0.03),
                           cv::OPTFLOW_USE_INITIAL_FLOW, options_.klt_min_eigenvalue);
  previous_pyramid_ = std::move(pyramid);

  std::vector<TrackedPoint> followed;
  std::vector<Eigen::Vector3d> points_world;
  std::vector<PointObservation> observations;
  for (size_t i = 0; i < tracked_.size(); ++i) {
    if (!status[i]) continue;
    const Eigen::Vector2f pixel(next_pixels[i].x, next_pixels[i].y);
    if (!model_.camera.IsInImage(pixel.cast<double>())) continue;
    PointObservation observation;
    observation.normalized = Normalize(pixel.cast<double>());
    observation.depth_m = features::SampleDepth(frame.depth, pixel, options_.sift);
    followed.push_back({tracked_[i].landmark, next_pixels[i]});
    points_world.push_back(model_.landmarks[tracked_[i].landmark].position_world);
    observations.push_back(observation);
  }
  const size_t previously_tracked = tracked_.size();
  tracked_.clear();
  if (static_cast<int>(followed.size()) < options_.min_tracked_inliers) {
    A3D_LOG_DEBUG("model builder: frame {}: flow followed {} of {} landmarks", frame.frame_index, followed.size(),
                  previously_tracked);
    return std::nullopt;
  }
  absl::StatusOr<PoseRefinementResult> refined = RefinePose(points_world, observations, predicted, refinement_);
  if (!refined.ok() || refined->num_inliers < options_.min_tracked_inliers) {
    // The motion model was wrong (a sudden turn): estimate the pose afresh, then refine.
    auto scope_ransac = times_.Measure("tracking_ransac");
    const std::optional<PnpEstimate> estimated =
        PnpRansac(points_world, observations, focal_px_, 3.0, options_.min_tracked_inliers, 100);
    if (estimated) {
      refined = RefinePose(points_world, observations, estimated->world_from_camera, refinement_, estimated->inlier);
    }
  }
  if (!refined.ok() || refined->num_inliers < options_.min_tracked_inliers) {
    A3D_LOG_DEBUG("model builder: frame {}: {} of {} followed landmarks fit the pose{}", frame.frame_index,
                  refined.ok() ? refined->num_inliers : 0, followed.size(),
                  refined.ok() ? "" : absl::StrCat(" (", refined.status().message(), ")"));
    return std::nullopt;
  }
  Eigen::AlignedBox2f box;
  for (size_t i = 0; i < followed.size(); ++i) {
    if (!refined->inlier[i]) continue;
    box.extend(Eigen::Vector2f(followed[i].pixel.x, followed[i].pixel.y));
    tracked_.push_back(followed[i]);
  }
  last_tracked_inliers_ = refined->num_inliers;
  last_tracked_coverage_ = box.isEmpty() ? 0 : box.volume() / (model_.camera.width * model_.camera.height);
  return refined->world_from_camera;
}

bool Builder::NeedKeyframe(int frame_index, const Rigid3d& world_from_camera) const {
  if (last_keyframe_ < 0) return true;
  const Keyframe& keyframe = model_.keyframes[last_keyframe_];
  const int tracked = static_cast<int>(tracked_.size());
  if (tracked < options_.keyframe_min_tracked) return true;
  if (tracked < options_.keyframe_min_tracked_ratio * last_keyframe_inliers_) return true;
  if (frame_index - keyframe.frame_index >= options_.keyframe_max_interval_frames) return true;
  if (TranslationDistance(keyframe.world_from_camera, world_from_camera) > options_.keyframe_max_translation_m) {
    return true;
  }
  return RotationDistanceDeg(keyframe.world_from_camera, world_from_camera) > options_.keyframe_max_rotation_deg;
}

void Builder::RecordFrame(const DecodedFrame& frame, const Rigid3d& world_from_camera) {
  FrameRecord& record = frames_[frame.frame_index];
  record.tracked = true;
  record.reference_keyframe = last_keyframe_;
  record.keyframe_from_camera = model_.keyframes[last_keyframe_].world_from_camera.Inverse() * world_from_camera;
  if (last_frame_tracked_) velocity_ = last_world_from_camera_.Inverse() * world_from_camera;
  last_world_from_camera_ = world_from_camera;
  last_tracked_timestamp_ns_ = record.timestamp_ns;
  last_tracked_frame_index_ = frame.frame_index;
  last_frame_tracked_ = true;
}

std::optional<Relocalization> Builder::Relocalize(const DecodedFrame& frame, const features::FrameFeatures& features) {
  auto scope = times_.Measure("relocalization");
  std::vector<int> candidates;
  if (vocabulary_ready_) {
    const features::BowVector bow = model_.vocabulary.Transform(features.descriptors);
    for (const features::ImageQueryResult& result : model_.database.Query(bow, options_.relocalization_candidates)) {
      candidates.push_back(result.image_id);
    }
  }
  for (int k = static_cast<int>(model_.keyframes.size()) - 1;
       k >= 0 && k >= static_cast<int>(model_.keyframes.size()) - options_.local_map_keyframes; --k) {
    if (std::find(candidates.begin(), candidates.end(), k) == candidates.end()) candidates.push_back(k);
  }
  // Every candidate is tried and the one with the most inliers wins, unless another one
  // places the camera elsewhere with nearly as many: repeated packages make look-alike
  // places (a relocalization once put the camera exactly one shelf section, 1 m, off), and a
  // later frame that sees more of the place decides.
  // Every pose a candidate gave; one refused for its jump or coverage is still a rival, since
  // a look-alike place explains the frame too.
  std::vector<Relocalization> placed;
  std::vector<bool> acceptable;
  const double lost_s = 1e-9 * static_cast<double>(scan_.frames[frame.frame_index].timestamp_ns - last_tracked_timestamp_ns_);
  const double max_jump_m = options_.relocalization_max_jump_m + options_.relocalization_max_speed_m_s * lost_s;
  for (int candidate : candidates) {
    std::optional<KeyframeMatchPose> found =
        MatchToKeyframe(features.keypoints, features.descriptors, model_.keyframes[candidate],
                        options_.relocalization_min_inliers, options_.relocalization_ransac_iterations);
    if (!found) continue;
    const double jump_m = TranslationDistance(found->world_from_camera, last_world_from_camera_);
    // Made-up timestamps (image folders) say nothing about how far the camera can have gone.
    const bool jump_refused = !scan_.timestamps_synthesized && jump_m > max_jump_m;
    if (found->coverage < options_.relocalization_min_coverage || jump_refused) {
      A3D_LOG_DEBUG("model builder: frame {}: relocalization against keyframe {} refused ({} inliers, coverage {:.2f}, "
                    "jump {:.2f} m of {:.2f} allowed)",
                    frame.frame_index, candidate, found->inliers, found->coverage, jump_m, max_jump_m);
      placed.push_back({candidate, *std::move(found)});
      acceptable.push_back(false);
      continue;
    }
    placed.push_back({candidate, *std::move(found)});
    acceptable.push_back(true);
  }
  const Relocalization* best = nullptr;
  for (size_t i = 0; i < placed.size(); ++i) {
    if (acceptable[i] && (!best || placed[i].match.inliers > best->match.inliers)) best = &placed[i];
  }
  if (!best) return std::nullopt;
  for (const Relocalization& other : placed) {
    const double apart_m = TranslationDistance(other.match.world_from_camera, best->match.world_from_camera);
    const bool elsewhere =
        apart_m > options_.relocalization_ambiguity_m ||
        RotationDistanceDeg(other.match.world_from_camera, best->match.world_from_camera) > options_.relocalization_ambiguity_deg;
    if (elsewhere && other.match.inliers >= options_.relocalization_ambiguity_ratio * best->match.inliers) {
      A3D_LOG_DEBUG("model builder: frame {}: ambiguous relocalization: keyframes {} ({} inliers) and {} ({}) place the camera {:.2f} m apart",
                    frame.frame_index, best->keyframe, best->match.inliers, other.keyframe, other.match.inliers, apart_m);
      return std::nullopt;
    }
  }
  ++relocalizations_;
  A3D_LOG_INFO("model builder: frame {} relocalized against keyframe {} ({} inliers)", frame.frame_index, best->keyframe,
               best->match.inliers);
  return *best;
}

absl::Status Builder::ProcessFrame(const DecodedFrame& frame) {
  FrameRecord& record = frames_[frame.frame_index];
  record.frame_index = frame.frame_index;
  record.timestamp_ns = scan_.frames[frame.frame_index].timestamp_ns;
  if (!initialized_) {
    if (Initialize(frame)) {
      RecordFrame(frame, model_.keyframes.back().world_from_camera);
      RememberDepth(frame);
      std::vector<cv::Mat> pyramid;
      cv::buildOpticalFlowPyramid(WrapGray(frame.gray), pyramid, cv::Size(options_.klt_window_px, options_.klt_window_px),
                                  options_.klt_pyramid_levels);
      previous_pyramid_ = std::move(pyramid);
    }
    return absl::OkStatus();
  }
  const Rigid3d predicted = last_world_from_camera_ * velocity_;
  std::optional<Rigid3d> pose = TrackByFlow(frame, predicted);
  // A few followed points, or points bunched in a corner of the image (a blank shelf end),
  // fix the pose poorly; where the depth has shape it does better.
  const bool weak_flow = pose && (last_tracked_inliers_ < options_.depth_odometry_below_inliers ||
                                  last_tracked_coverage_ < options_.depth_odometry_below_coverage);
  bool by_depth = false;
  std::optional<Rigid3d> depth_pose;  // the depth alignment, also when refused
  if ((!pose || weak_flow) && options_.depth_odometry && last_frame_tracked_ &&
      !previous_depth_.depth_m.empty()) {
    // Too little texture to follow: align the depth to the last tracked frame instead, and
    // make this a keyframe so SIFT re-anchors it in the map where it can.
    auto scope = times_.Measure("depth_odometry");
    const DepthOdometryResult aligned = AlignDepth(previous_depth_, frame.depth, model_.camera, velocity_);
    A3D_LOG_DEBUG("model builder: frame {}: depth odometry {} ({} of {} points, rms {:.4f} m, normal spread {:.3f})",
                  frame.frame_index, aligned.ok ? "tracked" : "failed", aligned.inliers, aligned.points, aligned.rms_m,
                  aligned.normal_spread);
    // An alignment far from the prediction slid along a surface or locked onto the wrong one.
    const bool depth_near_prediction = NearPrediction(aligned.previous_from_current, velocity_, options_);
    if (aligned.ok) depth_pose = last_world_from_camera_ * aligned.previous_from_current;
    if (aligned.ok && !depth_near_prediction) {
      A3D_LOG_DEBUG("model builder: frame {}: depth odometry refused, {:.3f} m / {:.2f} deg from the prediction",
                    frame.frame_index, TranslationDistance(aligned.previous_from_current, velocity_),
                    RotationDistanceDeg(aligned.previous_from_current, velocity_));
    }
    if (aligned.ok && depth_near_prediction) {
      pose = *depth_pose;
      by_depth = true;
      ++depth_tracked_frames_;
      depth_bridged_m_ += aligned.previous_from_current.translation.norm();
    }
  }
  // Weak flow that leaves the prediction by more than a handheld scanner can within a frame
  // interval, where depth could not confirm another pose, slid along a blank surface's edges
  // (the aperture problem); the prediction is the better guess for a few frames. Taken, the
  // slid pose would also become the motion model's velocity and carry the error on. Where the
  // depth alignment lands on the flow's pose, the two agree on a sudden motion (a quick turn
  // at an aisle end) and the prediction is what is wrong.
  bool coasted = false;
  if (pose && ShouldCoast(*pose, weak_flow, by_depth, depth_pose, predicted, coasted_frames_, options_)) {
    A3D_LOG_DEBUG("model builder: frame {}: weak flow {:.3f} m / {:.2f} deg from the prediction; coasting", frame.frame_index,
                  TranslationDistance(*pose, predicted), RotationDistanceDeg(*pose, predicted));
    pose = predicted;
    coasted = true;
    ++coasted_frames_;
    ++coasted_frames_total_;
  }
  if (!coasted) coasted_frames_ = 0;
  if (pose) {
    RememberDepth(frame);
    if (!coasted && (by_depth || NeedKeyframe(frame.frame_index, *pose))) {
      A3D_ASSIGN_OR_RETURN(features::FrameFeatures features, Sift(frame));
      // A keyframe of a few keypoints is held by few landmarks, and bundle adjustment can
      // move it far (a blank shelf end); such a depth-tracked frame stays a plain frame and
      // the alignment goes on from it.
      const int with_depth = KeypointsWithDepth(features.keypoints);
      if (!by_depth || with_depth >= options_.depth_odometry_keyframe_min_keypoints) {
        const int keyframe = CreateKeyframe(frame, std::move(features), *pose);
        pose = model_.keyframes[keyframe].world_from_camera;
      }
    }
    RecordFrame(frame, *pose);
    return absl::OkStatus();
  }
  // Lost: relocalize with SIFT against keyframes, and restart tracking from a new keyframe.
  last_frame_tracked_ = false;
  A3D_ASSIGN_OR_RETURN(features::FrameFeatures features, Sift(frame));
  std::optional<Relocalization> relocalized = Relocalize(frame, features);
  if (!relocalized && ReinitializeSegment(frame, &features)) return absl::OkStatus();
  if (!relocalized) {
    if (gaps_.empty() || gaps_.back().last_frame != frame.frame_index - 1) {
      gaps_.push_back({frame.frame_index, frame.frame_index});
      A3D_LOG_WARN("model builder: tracking lost at frame {} (t={} ns)", frame.frame_index, record.timestamp_ns);
    } else {
      gaps_.back().last_frame = frame.frame_index;
    }
    return absl::OkStatus();
  }
  velocity_ = Rigid3d::Identity();
  RememberDepth(frame);
  // The new keyframe joins the map where it was found, not where tracking was lost: the
  // local map it matches (and bundle-adjusts with) is the matched keyframe's neighbourhood.
  tracked_.clear();
  for (const auto& [keypoint, landmark] : relocalized->match.inlier_matches) {
    const Eigen::Vector2f& pixel = features.keypoints[keypoint].pixel;
    tracked_.push_back({landmark, cv::Point2f(pixel.x(), pixel.y())});
  }
  relocalized_against_ = relocalized->keyframe;
  const int keyframe = CreateKeyframe(frame, std::move(features), relocalized->match.world_from_camera);
  relocalized_against_ = -1;
  relocalized_keyframes_.insert(keyframe);
  RecordFrame(frame, model_.keyframes[keyframe].world_from_camera);
  return absl::OkStatus();
}

// After a few frames that neither track nor relocalize (an empty shelf close up, then a part
// of the shop not mapped yet, where relocalization has nothing to find), mapping goes on:
// a keyframe at the pose the motion model carries on to starts a new segment with fresh
// landmarks. Its link to the previous keyframe is a guess, so the pose graph holds it only
// weakly and a loop closure may correct the segment by more than ordinary drift.
bool Builder::ReinitializeSegment(const DecodedFrame& frame, features::FrameFeatures* features) {
  const int lost_frames = frame.frame_index - last_tracked_frame_index_;
  if (options_.reinitialize_after_lost_frames <= 0 || lost_frames < options_.reinitialize_after_lost_frames) {
    return false;
  }
  const int with_depth = KeypointsWithDepth(features->keypoints);
  if (with_depth < std::max(options_.min_tracked_inliers, 100)) return false;
  Rigid3d dead_reckoned = last_world_from_camera_;
  for (int i = 0; i < lost_frames; ++i) dead_reckoned = dead_reckoned * velocity_;
  segment_starts_.insert(static_cast<int>(model_.keyframes.size()));
  RememberDepth(frame);
  const int keyframe = CreateKeyframe(frame, std::move(*features), dead_reckoned);
  RecordFrame(frame, model_.keyframes[keyframe].world_from_camera);
  A3D_LOG_INFO("model builder: frame {}: new map segment at keyframe {} after {} lost frames", frame.frame_index,
               keyframe, lost_frames - 1);
  return true;
}

// ---------------------------------------------------------------------------------------
// Keyframes and local mapping

std::vector<int> Builder::LocalMapLandmarks() const {
  std::unordered_set<int> seen;
  std::vector<int> landmarks;
  auto add = [&](int landmark) {
    if (landmark >= 0 && !landmark_state_[landmark].bad && seen.insert(landmark).second) landmarks.push_back(landmark);
  };
  for (const TrackedPoint& point : tracked_) add(point.landmark);
  if (relocalized_against_ >= 0) {
    for (int k : ConnectedKeyframes(relocalized_against_)) {
      for (int landmark : model_.keyframes[k].landmark_of_keypoint) add(landmark);
    }
  }
  const int newest = static_cast<int>(model_.keyframes.size()) - 1;
  for (int k = newest; k >= 0 && k > newest - options_.local_map_keyframes; --k) {
    for (int landmark : model_.keyframes[k].landmark_of_keypoint) add(landmark);
  }
  return landmarks;
}

// (keypoint, landmark) pairs: every landmark projected into the keyframe claims the keypoint
// nearby with the closest descriptor, if it passes the ratio test; a keypoint claimed twice
// goes to the closer descriptor.
std::vector<std::pair<int, int>> Builder::MatchByProjection(const Keyframe& keyframe,
                                                            const std::vector<int>& landmarks,
                                                            double search_radius_px) {
  auto scope = times_.Measure("map_matching");
  const KeypointGrid grid(keyframe.keypoints, model_.camera.width, model_.camera.height, 16);
  const Rigid3d camera_from_world = keyframe.world_from_camera.Inverse();
  const double radius = search_radius_px;
  const int max_distance_sq = options_.max_descriptor_distance * options_.max_descriptor_distance;
  std::unordered_map<int, std::pair<int, int>> best_for_keypoint;  // keypoint -> (landmark, distance)
  for (int landmark : landmarks) {
    const Eigen::Vector3d p_camera = camera_from_world * model_.landmarks[landmark].position_world;
    if (p_camera.z() < kMinProjectionDepthM) continue;
    const std::optional<Eigen::Vector2d> pixel = model_.camera.Project(p_camera);
    if (!pixel || !model_.camera.IsInImage(*pixel)) continue;
    ++landmark_state_[landmark].visible;
    int best = -1, best_distance = std::numeric_limits<int>::max(), second_distance = std::numeric_limits<int>::max();
    grid.ForEachNear(*pixel, radius, [&](int index) {
      const features::Keypoint& keypoint = keyframe.keypoints[index];
      if ((keypoint.pixel.cast<double>() - *pixel).squaredNorm() > radius * radius) return;
      if (keypoint.depth_m > 0 && std::abs(keypoint.depth_m - p_camera.z()) > 0.05 + 0.05 * p_camera.z()) return;
      const int distance = features::DescriptorDistanceSquared(model_.landmarks[landmark].descriptor.data(),
                                                               keyframe.descriptors.row(index).data());
      if (distance < best_distance) {
        second_distance = best_distance;
        best_distance = distance;
        best = index;
      } else if (distance < second_distance) {
        second_distance = distance;
      }
    });
    const double ratio_sq = options_.match_ratio * options_.match_ratio;
    if (best < 0 || best_distance > max_distance_sq) continue;
    if (second_distance != std::numeric_limits<int>::max() && best_distance > ratio_sq * second_distance) continue;
    auto [it, inserted] = best_for_keypoint.try_emplace(best, landmark, best_distance);
    if (!inserted && best_distance < it->second.second) it->second = {landmark, best_distance};
  }
  std::vector<std::pair<int, int>> matches;
  matches.reserve(best_for_keypoint.size());
  for (const auto& [keypoint, landmark_distance] : best_for_keypoint) matches.emplace_back(keypoint, landmark_distance.first);
  std::sort(matches.begin(), matches.end());
  return matches;
}

int Builder::AddLandmark(int keyframe_id, int keypoint) {
  const Keyframe& keyframe = model_.keyframes[keyframe_id];
  const features::Keypoint& k = keyframe.keypoints[keypoint];
  const std::optional<Eigen::Vector3d> p_camera = model_.camera.Unproject(k.pixel.cast<double>(), k.depth_m);
  if (!p_camera) return -1;
  Landmark landmark;
  landmark.id = static_cast<int>(model_.landmarks.size());
  landmark.position_world = keyframe.world_from_camera * *p_camera;
  std::copy_n(keyframe.descriptors.row(keypoint).data(), 128, landmark.descriptor.begin());
  model_.landmarks.push_back(std::move(landmark));
  landmark_state_.push_back({false, keyframe_id, 1, 1});
  AddObservation(model_.landmarks.back().id, keyframe_id, keypoint);
  return model_.landmarks.back().id;
}

void Builder::AddObservation(int landmark, int keyframe_id, int keypoint) {
  model_.keyframes[keyframe_id].landmark_of_keypoint[keypoint] = landmark;
  model_.landmarks[landmark].observations.push_back({keyframe_id, keypoint});
}

void Builder::RemoveObservation(int landmark, int keyframe_id, int keypoint) {
  model_.keyframes[keyframe_id].landmark_of_keypoint[keypoint] = -1;
  std::vector<LandmarkObservation>& observations = model_.landmarks[landmark].observations;
  std::erase_if(observations, [&](const LandmarkObservation& o) { return o.keyframe == keyframe_id && o.keypoint == keypoint; });
  if (observations.empty()) landmark_state_[landmark].bad = true;
}

int Builder::CreateKeyframe(const DecodedFrame& frame, features::FrameFeatures features, Rigid3d world_from_camera) {
  Keyframe keyframe;
  keyframe.id = static_cast<int>(model_.keyframes.size());
  keyframe.frame_index = frame.frame_index;
  keyframe.timestamp_ns = scan_.frames[frame.frame_index].timestamp_ns;
  keyframe.world_from_camera = world_from_camera;
  keyframe.keypoints = std::move(features.keypoints);
  keyframe.descriptors = std::move(features.descriptors);
  keyframe.landmark_of_keypoint.assign(keyframe.keypoints.size(), -1);

  // Match the local map and refine the pose on the SIFT keypoints (exact, unlike the flow).
  std::vector<std::pair<int, int>> matches;
  if (!model_.keyframes.empty()) {
    matches = MatchByProjection(keyframe, LocalMapLandmarks(), options_.projection_search_radius_px);
    std::vector<Eigen::Vector3d> points_world;
    std::vector<PointObservation> observations;
    for (const auto& [keypoint, landmark] : matches) {
      points_world.push_back(model_.landmarks[landmark].position_world);
      observations.push_back(Observation(keyframe.keypoints[keypoint]));
    }
    absl::StatusOr<PoseRefinementResult> refined =
        matches.size() >= 3 ? RefinePose(points_world, observations, world_from_camera, refinement_)
                            : absl::StatusOr<PoseRefinementResult>(absl::InvalidArgumentError("too few"));
    if (refined.ok() && refined->num_inliers >= options_.min_tracked_inliers) {
      keyframe.world_from_camera = refined->world_from_camera;
      std::vector<std::pair<int, int>> inliers;
      for (size_t i = 0; i < matches.size(); ++i) {
        if (refined->inlier[i]) inliers.push_back(matches[i]);
      }
      matches = std::move(inliers);
    } else {
      matches.clear();  // keep the tracked pose; the keyframe starts fresh landmarks
    }
  }
  const int id = keyframe.id;
  model_.keyframes.push_back(std::move(keyframe));
  depth_bridged_m_at_keyframe_.push_back(depth_bridged_m_);
  for (const auto& [keypoint, landmark] : matches) {
    ++landmark_state_[landmark].found;
    AddObservation(landmark, id, keypoint);
  }
  const Keyframe& added = model_.keyframes[id];
  for (int keypoint = 0; keypoint < static_cast<int>(added.keypoints.size()); ++keypoint) {
    if (added.landmark_of_keypoint[keypoint] < 0 && added.keypoints[keypoint].depth_m > 0) AddLandmark(id, keypoint);
  }
  last_keyframe_ = id;

  CullLandmarks(id);
  absl::Status status = LocalBundleAdjustment(id);
  if (!status.ok()) A3D_LOG_WARN("model builder: local bundle adjustment at keyframe {}: {}", id, std::string(status.message()));
  // The retrieval index also serves relocalization, so it is kept with loop closure off.
  status = UpdateRetrieval(id);
  if (!status.ok()) A3D_LOG_WARN("model builder: retrieval at keyframe {}: {}", id, std::string(status.message()));

  // Restart the flow tracks from the keyframe's exact keypoints.
  tracked_.clear();
  const Keyframe& final_keyframe = model_.keyframes[id];
  for (int keypoint = 0; keypoint < static_cast<int>(final_keyframe.keypoints.size()); ++keypoint) {
    const int landmark = final_keyframe.landmark_of_keypoint[keypoint];
    if (landmark < 0 || landmark_state_[landmark].bad) continue;
    const Eigen::Vector2f& pixel = final_keyframe.keypoints[keypoint].pixel;
    tracked_.push_back({landmark, cv::Point2f(pixel.x(), pixel.y())});
  }
  last_keyframe_inliers_ = static_cast<int>(tracked_.size());
  A3D_LOG_DEBUG("model builder: keyframe {} at frame {}: {} keypoints, {} matched to the map, {} tracked", id,
                frame.frame_index, final_keyframe.keypoints.size(), matches.size(), tracked_.size());
  return id;
}

// A landmark created two keyframes ago that no later keyframe matched, or that was found in
// under a quarter of the keyframes that should have seen it, is noise or unrepeatable.
void Builder::CullLandmarks(int newest_keyframe) {
  if (newest_keyframe < 2) return;
  const Keyframe& keyframe = model_.keyframes[newest_keyframe - 2];
  for (int keypoint = 0; keypoint < static_cast<int>(keyframe.landmark_of_keypoint.size()); ++keypoint) {
    const int landmark = keyframe.landmark_of_keypoint[keypoint];
    if (landmark < 0) continue;
    LandmarkState& state = landmark_state_[landmark];
    if (state.bad || state.created_keyframe != newest_keyframe - 2) continue;
    const bool unconfirmed = model_.landmarks[landmark].observations.size() < 2;
    const bool rarely_found = state.found < 0.25 * state.visible;
    if (!unconfirmed && !rarely_found) continue;
    for (const LandmarkObservation& o : model_.landmarks[landmark].observations) {
      model_.keyframes[o.keyframe].landmark_of_keypoint[o.keypoint] = -1;
    }
    model_.landmarks[landmark].observations.clear();
    state.bad = true;
  }
}

absl::Status Builder::LocalBundleAdjustment(int newest_keyframe) {
  if (!options_.local_bundle_adjustment || newest_keyframe < 1) return absl::OkStatus();
  std::vector<int> variable;
  for (int k = newest_keyframe; k >= 1 && k > newest_keyframe - options_.local_ba_keyframes; --k) variable.push_back(k);
  return RunBundleAdjustment(variable, /*global=*/false, options_.bundle_adjustment.max_iterations);
}

// Bundle adjustment over the landmarks seen by `variable_keyframes`; every other keyframe
// observing them is held fixed (global: every keyframe but the first is variable).
absl::Status Builder::RunBundleAdjustment(const std::vector<int>& variable_keyframes, bool global, int max_iterations) {
  auto scope = times_.Measure(global ? "global_ba" : "local_ba");
  std::unordered_map<int, int> pose_index;   // keyframe -> problem pose
  std::unordered_map<int, int> point_index;  // landmark -> problem point
  BundleAdjustmentProblem problem;
  std::vector<int> keyframe_of_pose, landmark_of_point;
  auto add_pose = [&](int keyframe, bool fixed) {
    auto [it, inserted] = pose_index.try_emplace(keyframe, static_cast<int>(problem.world_from_camera.size()));
    if (inserted) {
      problem.world_from_camera.push_back(model_.keyframes[keyframe].world_from_camera);
      problem.pose_fixed.push_back(fixed);
      keyframe_of_pose.push_back(keyframe);
    }
    return it->second;
  };
  for (int k : variable_keyframes) add_pose(k, false);
  for (int k : variable_keyframes) {
    for (int landmark : model_.keyframes[k].landmark_of_keypoint) {
      if (landmark < 0 || landmark_state_[landmark].bad || point_index.count(landmark)) continue;
      if (global && model_.landmarks[landmark].observations.size() < 2) continue;
      point_index[landmark] = static_cast<int>(problem.points_world.size());
      problem.points_world.push_back(model_.landmarks[landmark].position_world);
      landmark_of_point.push_back(landmark);
    }
  }
  std::vector<LandmarkObservation> observation_refs;
  for (size_t point = 0; point < landmark_of_point.size(); ++point) {
    for (const LandmarkObservation& o : model_.landmarks[landmark_of_point[point]].observations) {
      const int pose = add_pose(o.keyframe, /*fixed=*/true);
      problem.observations.push_back({pose, static_cast<int>(point), Observation(model_.keyframes[o.keyframe].keypoints[o.keypoint])});
      observation_refs.push_back(o);
    }
  }
  if (problem.observations.empty()) return absl::OkStatus();
  HoldUnanchoredGroups(keyframe_of_pose, &problem);
  BundleAdjustmentOptions ba = options_.bundle_adjustment;
  ba.residuals.focal_px = focal_px_;
  ba.max_iterations = max_iterations;
  ba.num_threads = options_.threads;
  A3D_ASSIGN_OR_RETURN(BundleAdjustmentReport report, BundleAdjust(&problem, ba));
  for (size_t pose = 0; pose < keyframe_of_pose.size(); ++pose) {
    if (!problem.pose_fixed[pose]) model_.keyframes[keyframe_of_pose[pose]].world_from_camera = problem.world_from_camera[pose];
  }
  for (size_t point = 0; point < landmark_of_point.size(); ++point) {
    model_.landmarks[landmark_of_point[point]].position_world = problem.points_world[point];
  }
  const double max_depth_sigmas = options_.tracking_refinement.outlier_depth_sigmas;
  for (size_t i = 0; i < observation_refs.size(); ++i) {
    if (report.reprojection_error_px[i] > options_.outlier_reprojection_px || report.depth_error_sigmas[i] > max_depth_sigmas) {
      const LandmarkObservation& o = observation_refs[i];
      if (model_.keyframes[o.keyframe].landmark_of_keypoint[o.keypoint] >= 0) {
        RemoveObservation(model_.keyframes[o.keyframe].landmark_of_keypoint[o.keypoint], o.keyframe, o.keypoint);
      }
    }
  }
  return absl::OkStatus();
}

// ---------------------------------------------------------------------------------------
// Loop closure

MapDescriptors Builder::LandmarkDescriptors(const Keyframe& keyframe) const {
  MapDescriptors out;
  std::vector<int> rows;
  for (int keypoint = 0; keypoint < static_cast<int>(keyframe.landmark_of_keypoint.size()); ++keypoint) {
    const int landmark = keyframe.landmark_of_keypoint[keypoint];
    if (landmark < 0 || landmark_state_[landmark].bad) continue;
    rows.push_back(keypoint);
    out.landmarks.push_back(landmark);
  }
  out.descriptors.resize(static_cast<Eigen::Index>(rows.size()), 128);
  for (size_t i = 0; i < rows.size(); ++i) out.descriptors.row(static_cast<Eigen::Index>(i)) = keyframe.descriptors.row(rows[i]);
  return out;
}

// Descriptor matches from `keypoints`/`descriptors` to the keyframe's landmarks, PnP RANSAC
// and refinement: what relocalization and loop verification share; their gates differ.
std::optional<KeyframeMatchPose> Builder::MatchToKeyframe(const std::vector<features::Keypoint>& keypoints,
                                                          const features::Descriptors& descriptors,
                                                          const Keyframe& keyframe, int min_inliers,
                                                          int ransac_iterations) const {
  std::vector<std::pair<int, int>> matches;  // (query keypoint, landmark)
  std::vector<Eigen::Vector3d> points_world;
  std::vector<PointObservation> observations;
  const MapDescriptors train = LandmarkDescriptors(keyframe);
  for (const features::DescriptorMatch& match : features::MatchDescriptors(descriptors, train.descriptors, options_.match_ratio)) {
    const int landmark = train.landmarks[match.train];
    matches.emplace_back(match.query, landmark);
    points_world.push_back(model_.landmarks[landmark].position_world);
    observations.push_back(Observation(keypoints[match.query]));
  }
  const std::optional<PnpEstimate> estimated =
      PnpRansac(points_world, observations, focal_px_, 3.0, min_inliers, ransac_iterations);
  if (!estimated) {
    A3D_LOG_DEBUG("model builder: {} matches to keyframe {}, no PnP pose", matches.size(), keyframe.id);
    return std::nullopt;
  }
  absl::StatusOr<PoseRefinementResult> refined =
      RefinePose(points_world, observations, estimated->world_from_camera, refinement_, estimated->inlier);
  if (!refined.ok() || refined->num_inliers < min_inliers) return std::nullopt;
  KeyframeMatchPose found;
  found.world_from_camera = refined->world_from_camera;
  found.inliers = refined->num_inliers;
  Eigen::AlignedBox2f box;
  for (size_t i = 0; i < matches.size(); ++i) {
    if (!refined->inlier[i]) continue;
    found.inlier_matches.push_back(matches[i]);
    box.extend(keypoints[matches[i].first].pixel);
  }
  found.coverage = box.isEmpty() ? 0 : box.volume() / (model_.camera.width * model_.camera.height);
  return found;
}


// The keyframes sharing a landmark with `keyframe_id`: already connected in the map, so a
// loop to one of them would add nothing.
std::unordered_set<int> Builder::ConnectedKeyframes(int keyframe_id) const {
  std::unordered_set<int> connected;
  for (int landmark : model_.keyframes[keyframe_id].landmark_of_keypoint) {
    if (landmark < 0 || landmark_state_[landmark].bad) continue;
    for (const LandmarkObservation& o : model_.landmarks[landmark].observations) connected.insert(o.keyframe);
  }
  return connected;
}

absl::Status Builder::UpdateRetrieval(int keyframe_id) {
  if (!vocabulary_ready_) {
    if (static_cast<int>(model_.keyframes.size()) < options_.vocabulary_training_keyframes) return absl::OkStatus();
    auto scope = times_.Measure("vocabulary");
    std::vector<const features::Descriptors*> images;
    for (const Keyframe& keyframe : model_.keyframes) images.push_back(&keyframe.descriptors);
    A3D_ASSIGN_OR_RETURN(model_.vocabulary, features::VocabularyTree::Train(images, options_.loop_vocabulary));
    for (const Keyframe& keyframe : model_.keyframes) {
      model_.database.Add(keyframe.id, model_.vocabulary.Transform(keyframe.descriptors));
    }
    vocabulary_ready_ = true;
    return absl::OkStatus();
  }
  features::BowVector bow;
  {
    auto scope = times_.Measure("loop_detection");
    bow = model_.vocabulary.Transform(model_.keyframes[keyframe_id].descriptors);
  }
  if (options_.loop_closure) A3D_RETURN_IF_ERROR(DetectAndCloseLoop(keyframe_id, bow));
  model_.database.Add(keyframe_id, bow);
  return absl::OkStatus();
}

absl::Status Builder::DetectAndCloseLoop(int keyframe_id, const features::BowVector& bow) {
  std::vector<features::ImageQueryResult> candidates;
  {
    auto scope = times_.Measure("loop_detection");
    const int newest_old = keyframe_id - options_.loop_min_keyframe_gap;
    if (newest_old < 0) return absl::OkStatus();
    // Right after a loop closed, the next keyframes see the same old place through the fused
    // landmarks; detecting it again costs matching time and adds nothing.
    if (!loops_.empty() && keyframe_id - loops_.back().new_keyframe < options_.loop_cooldown_keyframes) {
      return absl::OkStatus();
    }
    const std::unordered_set<int> connected = ConnectedKeyframes(keyframe_id);
    candidates = model_.database.Query(bow, options_.loop_candidates, [&](int id) {
      return id <= newest_old && !connected.count(id);
    });
  }
  const Rigid3d& tracked = model_.keyframes[keyframe_id].world_from_camera;
  auto log_closed = [&](int old_kf, const VerifiedLoop& loop, double score) {
    A3D_LOG_INFO("model builder: {}loop closed between keyframes {} and {} ({} inliers, score {:.3f}, correction {:.3f} m / "
                 "{:.2f} deg, {:.2f} m bridged by depth)",
                 loop.kind == LoopCorrection::kRotationOnly ? "heading " : "", keyframe_id, old_kf,
                 loop.keypoint_landmark_matches.size(), score, TranslationDistance(loop.corrected_world_from_new, tracked),
                 RotationDistanceDeg(loop.corrected_world_from_new, tracked),
                 depth_bridged_m_at_keyframe_[keyframe_id] - depth_bridged_m_at_keyframe_[old_kf]);
  };
  // A heading-only loop waits for the other candidates: a second one must agree on the turn.
  std::vector<std::pair<features::ImageQueryResult, VerifiedLoop>> rotation_only;
  for (const features::ImageQueryResult& candidate : candidates) {
    std::optional<VerifiedLoop> verified;
    {
      auto scope = times_.Measure("loop_detection");
      verified = VerifyLoop(keyframe_id, candidate.image_id);
    }
    if (!verified) continue;
    if (verified->kind == LoopCorrection::kRotationOnly) {
      rotation_only.emplace_back(candidate, std::move(*verified));
      continue;
    }
    log_closed(candidate.image_id, *verified, candidate.score);
    return CloseLoop(keyframe_id, candidate.image_id, *verified);
  }
  for (size_t other = 1; other < rotation_only.size(); ++other) {
    const double disagreement_deg = RotationDistanceDeg(
        tracked.Inverse() * rotation_only[0].second.corrected_world_from_new,
        tracked.Inverse() * rotation_only[other].second.corrected_world_from_new);
    if (disagreement_deg <= options_.loop_rotation_only_agreement_deg) {
      const auto& [first, loop] = rotation_only[0];
      log_closed(first.image_id, loop, first.score);
      return CloseLoop(keyframe_id, first.image_id, loop);
    }
  }
  return absl::OkStatus();
}

// Descriptor matches from the new keyframe to the old keyframe's landmarks, PnP RANSAC and
// refinement; accepted with enough inliers spread over the image and a correction small
// enough to be drift (look-alike shelves elsewhere in the shop would need a large jump), or
// as a heading-only loop (ClassifyLoopCorrection).
std::optional<VerifiedLoop> Builder::VerifyLoop(int new_kf, int old_kf) {
  const Keyframe& current = model_.keyframes[new_kf];
  const Keyframe& old = model_.keyframes[old_kf];
  std::optional<KeyframeMatchPose> found =
      MatchToKeyframe(current.keypoints, current.descriptors, old, options_.loop_min_inliers, 300);
  if (!found || found->coverage < options_.loop_min_coverage) return std::nullopt;
  const Rigid3d& corrected = found->world_from_camera;
  // Across a segment start the error is that of dead reckoning through the gap, not drift.
  const bool across_gap = segment_starts_.upper_bound(old_kf) != segment_starts_.end() &&
                          *segment_starts_.upper_bound(old_kf) <= new_kf;
  const LoopCorrection kind =
      ClassifyLoopCorrection(TranslationDistance(corrected, current.world_from_camera),
                             RotationDistanceDeg(corrected, current.world_from_camera), across_gap, options_);
  if (kind == LoopCorrection::kRefused) {
    A3D_LOG_INFO("model builder: loop candidate {} for keyframe {} refused: correction {:.2f} m / {:.1f} deg is no drift "
                 "({:.2f} m bridged by depth between them, {} inliers)",
                 old_kf, new_kf, TranslationDistance(corrected, current.world_from_camera),
                 RotationDistanceDeg(corrected, current.world_from_camera),
                 depth_bridged_m_at_keyframe_[new_kf] - depth_bridged_m_at_keyframe_[old_kf], found->inlier_matches.size());
    return std::nullopt;
  }
  return VerifiedLoop{corrected, std::move(found->inlier_matches), kind};
}

void Builder::FuseLandmark(int keep, int remove) {
  if (keep == remove || landmark_state_[remove].bad) return;
  std::vector<LandmarkObservation> moved = std::move(model_.landmarks[remove].observations);
  model_.landmarks[remove].observations.clear();
  landmark_state_[remove].bad = true;
  for (const LandmarkObservation& o : moved) {
    const bool already_sees_keep = std::any_of(model_.landmarks[keep].observations.begin(), model_.landmarks[keep].observations.end(),
                                               [&](const LandmarkObservation& k) { return k.keyframe == o.keyframe; });
    if (already_sees_keep) {
      model_.keyframes[o.keyframe].landmark_of_keypoint[o.keypoint] = -1;
    } else {
      AddObservation(keep, o.keyframe, o.keypoint);
    }
  }
  landmark_state_[keep].found += landmark_state_[remove].found;
  landmark_state_[keep].visible += landmark_state_[remove].visible;
}

// Pose graph over all keyframes: consecutive keyframes, keyframes sharing many landmarks,
// and every loop so far; then landmarks move with the keyframe that created them.
absl::Status Builder::CloseLoop(int new_kf, int old_kf, const VerifiedLoop& loop_found) {
  auto scope = times_.Measure("loop_correction");
  const int count = static_cast<int>(model_.keyframes.size());
  std::vector<Rigid3d> old_poses(count);
  for (int k = 0; k < count; ++k) old_poses[k] = model_.keyframes[k].world_from_camera;

  std::map<std::pair<int, int>, int> shared;
  for (size_t landmark = 0; landmark < model_.landmarks.size(); ++landmark) {
    if (landmark_state_[landmark].bad) continue;
    const auto& observations = model_.landmarks[landmark].observations;
    for (size_t a = 0; a < observations.size(); ++a) {
      for (size_t b = a + 1; b < observations.size(); ++b) {
        const int i = std::min(observations[a].keyframe, observations[b].keyframe);
        const int j = std::max(observations[a].keyframe, observations[b].keyframe);
        if (i != j) ++shared[{i, j}];
      }
    }
  }
  std::vector<PoseGraphEdge> edges;
  auto relative = [&](int i, int j) { return old_poses[i].Inverse() * old_poses[j]; };
  constexpr double kWeight = 100;  // equal for all edges: 1 cm, 0.01 rad
  // A segment's first keyframe hangs on its predecessor by dead reckoning only, and a
  // relocalized one on a predecessor seen before a gap: 1 m, 1 rad. What ties a relocalized
  // keyframe to the map is the landmarks it shares with the keyframe it was found against.
  for (int k = 1; k < count; ++k) {
    const double weight = segment_starts_.count(k) || relocalized_keyframes_.count(k) ? 1.0 : kWeight;
    edges.push_back({k - 1, k, relative(k - 1, k), weight, weight});
  }
  for (const auto& [pair, landmarks] : shared) {
    if (landmarks >= 50 && pair.second != pair.first + 1) edges.push_back({pair.first, pair.second, relative(pair.first, pair.second), kWeight, kWeight});
  }
  const bool rotation_only = loop_found.kind == LoopCorrection::kRotationOnly;
  loops_.push_back({old_kf, new_kf, old_poses[old_kf].Inverse() * loop_found.corrected_world_from_new,
                    static_cast<int>(loop_found.keypoint_landmark_matches.size()), rotation_only});
  constexpr double kFreeTranslationWeight = 0.01;  // 100 m: the look-alike's shift says nothing
  for (const LoopConstraint& loop : loops_) {
    edges.push_back({loop.old_keyframe, loop.new_keyframe, loop.old_from_new,
                     loop.rotation_only ? kFreeTranslationWeight : kWeight, kWeight});
  }
  std::vector<Rigid3d> poses = old_poses;
  PoseGraphOptions graph_options;
  graph_options.num_threads = options_.threads;
  A3D_RETURN_IF_ERROR(OptimizePoseGraph(&poses, edges, {0}, graph_options).status());
  for (int k = 0; k < count; ++k) model_.keyframes[k].world_from_camera = poses[k];
  for (size_t landmark = 0; landmark < model_.landmarks.size(); ++landmark) {
    if (landmark_state_[landmark].bad) continue;
    const int reference = model_.landmarks[landmark].observations.front().keyframe;
    Landmark& l = model_.landmarks[landmark];
    l.position_world = poses[reference] * (old_poses[reference].Inverse() * l.position_world);
  }
  // The matched landmarks of a heading-only loop are a look-alike's, not the same points.
  if (!rotation_only) MergeMatchedLandmarks(new_kf, loop_found.keypoint_landmark_matches);
  return absl::OkStatus();
}

// The keyframe's keypoints matched to landmarks of another part of the map: a keypoint's own
// landmark merges into the matched one, a keypoint without one observes it.
void Builder::MergeMatchedLandmarks(int keyframe_id, const std::vector<std::pair<int, int>>& keypoint_landmark_matches) {
  for (const auto& [keypoint, landmark] : keypoint_landmark_matches) {
    const int own = model_.keyframes[keyframe_id].landmark_of_keypoint[keypoint];
    if (own == landmark || landmark_state_[landmark].bad) continue;
    if (own >= 0) {
      FuseLandmark(landmark, own);
    } else {
      const bool already = std::any_of(model_.landmarks[landmark].observations.begin(), model_.landmarks[landmark].observations.end(),
                                       [&](const LandmarkObservation& o) { return o.keyframe == keyframe_id; });
      if (!already) AddObservation(landmark, keyframe_id, keypoint);
    }
  }
}

// ---------------------------------------------------------------------------------------
// Finishing

void Builder::TrainModelVocabulary() {
  auto scope = times_.Measure("vocabulary");
  std::vector<const features::Descriptors*> images;
  for (const Keyframe& keyframe : model_.keyframes) images.push_back(&keyframe.descriptors);
  absl::StatusOr<features::VocabularyTree> vocabulary = features::VocabularyTree::Train(images, options_.model_vocabulary);
  if (!vocabulary.ok()) {
    A3D_LOG_WARN("model builder: retrieval vocabulary not trained: {}", std::string(vocabulary.status().message()));
    return;
  }
  model_.vocabulary = std::move(*vocabulary);
  model_.database = features::ImageDatabase();
  for (const Keyframe& keyframe : model_.keyframes) {
    model_.database.Add(keyframe.id, model_.vocabulary.Transform(keyframe.descriptors));
  }
}

// Renumbers landmarks without the culled ones, so ids equal indices in the saved model.
void Builder::CompactLandmarks() {
  std::vector<int> new_id(model_.landmarks.size(), -1);
  std::vector<Landmark> kept;
  for (size_t i = 0; i < model_.landmarks.size(); ++i) {
    if (landmark_state_[i].bad || model_.landmarks[i].observations.empty()) continue;
    new_id[i] = static_cast<int>(kept.size());
    kept.push_back(std::move(model_.landmarks[i]));
    kept.back().id = new_id[i];
  }
  for (Keyframe& keyframe : model_.keyframes) {
    for (int& landmark : keyframe.landmark_of_keypoint) landmark = landmark >= 0 ? new_id[landmark] : -1;
  }
  model_.landmarks = std::move(kept);
  landmark_state_.assign(model_.landmarks.size(), LandmarkState{});
}

// The live landmarks of keyframes whose camera is near `keyframe_id`'s and looks the same
// way, and that `keyframe_id` does not observe yet. Neighbours in time are included: where
// the local matching missed a point, it made a duplicate landmark that this merges.
std::vector<int> Builder::OtherPassLandmarks(int keyframe_id) const {
  const Keyframe& keyframe = model_.keyframes[keyframe_id];
  const Eigen::Vector3d centre = keyframe.world_from_camera.translation;
  const Eigen::Vector3d axis = keyframe.world_from_camera.rotation * Eigen::Vector3d::UnitZ();
  const double min_cos = std::cos(options_.pass_association_max_angle_deg * M_PI / 180.0);
  std::unordered_set<int> own(keyframe.landmark_of_keypoint.begin(), keyframe.landmark_of_keypoint.end());
  std::unordered_set<int> seen;
  std::vector<int> landmarks;
  for (const Keyframe& other : model_.keyframes) {
    if (other.id == keyframe_id) continue;
    if ((other.world_from_camera.translation - centre).norm() > options_.pass_association_radius_m) continue;
    if ((other.world_from_camera.rotation * Eigen::Vector3d::UnitZ()).dot(axis) < min_cos) continue;
    for (int landmark : other.landmark_of_keypoint) {
      if (landmark < 0 || landmark_state_[landmark].bad || own.count(landmark) || !seen.insert(landmark).second) continue;
      landmarks.push_back(landmark);
    }
  }
  return landmarks;
}

// The matches of a keyframe to another pass that agree on one pose by PnP RANSAC and
// refinement, when that pose lies near the keyframe's own (a look-alike shelf elsewhere
// would need a larger jump); nullopt when they do not.
std::optional<std::vector<std::pair<int, int>>> Builder::VerifyPassMatches(
    const Keyframe& keyframe, const std::vector<std::pair<int, int>>& matches) const {
  std::vector<Eigen::Vector3d> points_world;
  std::vector<PointObservation> observations;
  for (const auto& [keypoint, landmark] : matches) {
    points_world.push_back(model_.landmarks[landmark].position_world);
    observations.push_back(Observation(keyframe.keypoints[keypoint]));
  }
  const int min_inliers = options_.pass_association_min_inliers;
  const std::optional<PnpEstimate> estimated = PnpRansac(points_world, observations, focal_px_, 3.0, min_inliers, 200);
  if (!estimated) return std::nullopt;
  absl::StatusOr<PoseRefinementResult> refined =
      RefinePose(points_world, observations, estimated->world_from_camera, refinement_, estimated->inlier);
  if (!refined.ok() || refined->num_inliers < min_inliers) return std::nullopt;
  if (TranslationDistance(refined->world_from_camera, keyframe.world_from_camera) > options_.pass_association_max_correction_m ||
      RotationDistanceDeg(refined->world_from_camera, keyframe.world_from_camera) > options_.pass_association_max_correction_deg) {
    return std::nullopt;
  }
  std::vector<std::pair<int, int>> inliers;
  for (size_t i = 0; i < matches.size(); ++i) {
    if (refined->inlier[i]) inliers.push_back(matches[i]);
  }
  return inliers;
}

// Matches each keyframe against the landmarks of the other passes through its place
// (ModelBuilderOptions::associate_across_passes) and merges the verified matches.
absl::Status Builder::AssociateAcrossPasses() {
  auto scope = times_.Measure("pass_association");
  const int count = static_cast<int>(model_.keyframes.size());
  int associated_keyframes = 0, merged = 0;
  for (int k = 0; k < count; ++k) {
    if (k % 50 == 0) {
      A3D_RETURN_IF_ERROR(progress_.CheckCancelled("build-model"));
      progress_.Report(0.9 + 0.02 * k / count, absl::StrCat("matching the passes through each place: keyframe ", k, "/", count));
    }
    const std::vector<int> candidates = OtherPassLandmarks(k);
    if (static_cast<int>(candidates.size()) < options_.pass_association_min_inliers) continue;
    const std::vector<std::pair<int, int>> matches =
        MatchByProjection(model_.keyframes[k], candidates, options_.pass_association_search_radius_px);
    if (static_cast<int>(matches.size()) < options_.pass_association_min_inliers) continue;
    const std::optional<std::vector<std::pair<int, int>>> verified = VerifyPassMatches(model_.keyframes[k], matches);
    if (!verified) continue;
    MergeMatchedLandmarks(k, *verified);
    ++associated_keyframes;
    merged += static_cast<int>(verified->size());
  }
  pass_associations_ = {associated_keyframes, merged};
  A3D_LOG_INFO("model builder: {} of {} keyframes matched to other passes, {} landmark matches", associated_keyframes, count,
               merged);
  return absl::OkStatus();
}

absl::Status Builder::Finish(Clock::time_point start, Model* out) {
  if (options_.associate_across_passes) A3D_RETURN_IF_ERROR(AssociateAcrossPasses());
  progress_.Report(0.92, "global bundle adjustment");
  if (options_.global_bundle_adjustment && model_.keyframes.size() > 1) {
    std::vector<int> all;
    for (int k = 1; k < static_cast<int>(model_.keyframes.size()); ++k) all.push_back(k);
    A3D_RETURN_IF_ERROR(RunBundleAdjustment(all, /*global=*/true, options_.global_ba_iterations));
  }
  CompactLandmarks();
  TrainModelVocabulary();
  for (const FrameRecord& record : frames_) {
    if (!record.tracked) continue;
    model_.trajectory.push_back(
        {record.timestamp_ns, model_.keyframes[record.reference_keyframe].world_from_camera * record.keyframe_from_camera});
  }
  model_.report = Report(SecondsSince(start));
  *out = std::move(model_);
  return absl::OkStatus();
}

nlohmann::json Builder::Report(double total_s) const {
  int64_t observations = 0;
  for (const Landmark& landmark : model_.landmarks) observations += static_cast<int64_t>(landmark.observations.size());
  const int tracked = static_cast<int>(std::count_if(frames_.begin(), frames_.end(), [](const FrameRecord& r) { return r.tracked; }));
  nlohmann::json gaps = nlohmann::json::array();
  for (const Gap& gap : gaps_) {
    gaps.push_back({{"first_frame", gap.first_frame},
                    {"last_frame", gap.last_frame},
                    {"first_timestamp_ns", scan_.frames[gap.first_frame].timestamp_ns},
                    {"last_timestamp_ns", scan_.frames[gap.last_frame].timestamp_ns}});
  }
  nlohmann::json loops = nlohmann::json::array();
  for (const LoopConstraint& loop : loops_) {
    loops.push_back({{"old_keyframe", loop.old_keyframe},
                     {"new_keyframe", loop.new_keyframe},
                     {"inliers", loop.inliers},
                     {"rotation_only", loop.rotation_only}});
  }
  nlohmann::json timings = nlohmann::json::object();
  for (const auto& [phase, seconds] : times_.seconds) timings[phase] = seconds;
  timings["total"] = total_s;
  return {{"frames", frames_.size()},
          {"tracked_frames", tracked},
          {"lost_frames", static_cast<int>(frames_.size()) - tracked},
          {"gaps", gaps},
          {"keyframes", model_.keyframes.size()},
          {"landmarks", model_.landmarks.size()},
          {"observations", observations},
          {"loops_closed", loops_.size()},
          {"loops", loops},
          {"relocalizations", relocalizations_},
          {"pass_association", {{"keyframes", pass_associations_.first}, {"matches", pass_associations_.second}}},
          {"depth_tracked_frames", depth_tracked_frames_},
          {"coasted_frames", coasted_frames_total_},
          {"segments", segment_starts_.size() + 1},
          {"vocabulary_words", model_.vocabulary.empty() ? 0 : model_.vocabulary.num_words()},
          {"frames_per_second", total_s > 0 ? frames_.size() / total_s : 0.0},
          {"timings_s", timings}};
}

absl::StatusOr<Model> Builder::Run() {
  const Clock::time_point start = Clock::now();
  if (scan_.frames.empty()) return absl::FailedPreconditionError("the scan has no colour/depth frame pairs");
  A3D_RETURN_IF_ERROR(Annotate(model_.camera.Validate(), "scan camera"));
  frames_.resize(scan_.frames.size());
  const int frame_count = static_cast<int>(scan_.frames.size());
  FrameSource source(scan_);
  for (int i = 0; i < frame_count; ++i) {
    A3D_RETURN_IF_ERROR(progress_.CheckCancelled("build-model"));
    Clock::time_point wait_start = Clock::now();
    absl::StatusOr<DecodedFrame> frame = source.Next();
    times_.seconds["decode_wait"] += SecondsSince(wait_start);
    if (!frame.ok()) return frame.status();
    A3D_RETURN_IF_ERROR(ProcessFrame(*frame));
    if (i % 10 == 0 || i + 1 == frame_count) {
      progress_.Report(0.9 * (i + 1) / frame_count,
                       absl::StrCat("tracking: frame ", i + 1, "/", frame_count, ", ", model_.keyframes.size(), " keyframes, ",
                                    loops_.size(), " loops"));
    }
  }
  if (!initialized_) {
    return absl::FailedPreconditionError(absl::StrCat(
        "no frame of the scan has enough SIFT keypoints with valid depth to start the model (", frame_count,
        " frames; are the images blank or the depth images empty?)"));
  }
  const int lost = static_cast<int>(std::count_if(frames_.begin(), frames_.end(), [](const FrameRecord& r) { return !r.tracked; }));
  if (lost > options_.max_lost_fraction * frame_count) {
    const Gap& first = gaps_.empty() ? Gap{0, 0} : gaps_.front();
    return absl::FailedPreconditionError(absl::StrCat(
        "tracking lost on ", lost, " of ", frame_count, " frames (more than max_lost_fraction ", options_.max_lost_fraction,
        "); the first gap is frames ", first.first_frame, "-", first.last_frame, " (", scan_.frames[first.first_frame].rgb_path,
        "): too little texture or depth there"));
  }
  A3D_RETURN_IF_ERROR(progress_.CheckCancelled("build-model"));
  Model model;
  A3D_RETURN_IF_ERROR(Finish(start, &model));
  progress_.Report(1.0, "model built");
  return model;
}

}  // namespace

absl::StatusOr<Model> BuildModel(const RgbdScan& scan, const ModelBuilderOptions& options, const Progress& progress) {
  Builder builder(scan, options, progress);
  return builder.Run();
}

}  // namespace a3d::slam
