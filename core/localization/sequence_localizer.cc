#include "core/localization/sequence_localizer.h"

#include <utility>

#include <Eigen/Geometry>

namespace a3d::localization {

absl::StatusOr<std::unique_ptr<SequenceLocalizer>> SequenceLocalizer::Create(const slam::Model* model,
                                                                             const Camera& scene_camera,
                                                                             const SequenceLocalizerOptions& options) {
  if (options.max_fill_frames < 0) {
    return absl::InvalidArgumentError("sequence localizer: max_fill_frames must be >= 0");
  }
  absl::StatusOr<std::unique_ptr<Localizer>> forward = Localizer::Create(model, scene_camera, options.localizer);
  if (!forward.ok()) return forward.status();
  return std::unique_ptr<SequenceLocalizer>(new SequenceLocalizer(model, scene_camera, options, *std::move(forward)));
}

SequenceLocalizer::SequenceLocalizer(const slam::Model* model, const Camera& scene_camera,
                                     const SequenceLocalizerOptions& options, std::unique_ptr<Localizer> forward)
    : model_(model), camera_(scene_camera), options_(options), forward_(std::move(forward)) {}

absl::Status SequenceLocalizer::Add(const features::GrayImage& image, int64_t timestamp_ns) {
  absl::StatusOr<FrameLocalization> result = forward_->Localize(image, timestamp_ns);
  if (!result.ok()) return result.status();
  results_.push_back(*result);
  const bool fill = options_.fill_backwards && options_.localizer.tracking && options_.max_fill_frames > 0;
  if (result->status == FrameStatus::kLost) {
    if (!fill) return absl::OkStatus();
    lost_stretch_.push_back({results_.size() - 1, image});
    if (static_cast<int>(lost_stretch_.size()) > options_.max_fill_frames) lost_stretch_.pop_front();
    return absl::OkStatus();
  }
  absl::Status status = absl::OkStatus();
  if (result->status == FrameStatus::kRelocalized) {
    if (options_.correct_drift && result->flow_world_from_camera) CorrectDrift(results_.size() - 1);
    last_search_index_ = results_.size() - 1;
    if (!lost_stretch_.empty()) status = FillBackwards(image, timestamp_ns);
  }
  lost_stretch_.clear();
  return status;
}

// The frames after the previous search up to `searched_index` (all tracked: a loss would
// have ended the flow) get a share of the correction that grows with the rotation since
// the previous search; the searched frame itself has the full correction (its search pose).
void SequenceLocalizer::CorrectDrift(size_t searched_index) {
  if (!last_search_index_) return;
  const FrameLocalization& searched = results_[searched_index];
  const Eigen::Vector3d shift = searched.world_from_camera.translation - searched.flow_world_from_camera->translation;
  const Eigen::Quaterniond turn = searched.world_from_camera.rotation * searched.flow_world_from_camera->rotation.inverse();
  const size_t first = *last_search_index_ + 1;
  std::vector<double> turned_deg(searched_index + 1 - first, 0.0);
  double total_deg = 0;
  for (size_t i = first; i < searched_index; ++i) {
    if (results_[i].status == FrameStatus::kLost || results_[i - 1].status == FrameStatus::kLost) return;
    total_deg += RotationDistanceDeg(results_[i].world_from_camera, results_[i - 1].world_from_camera);
    turned_deg[i - first] = total_deg;
  }
  total_deg += RotationDistanceDeg(*searched.flow_world_from_camera, results_[searched_index - 1].world_from_camera);
  for (size_t i = first; i < searched_index; ++i) {
    // No turn at all: spread the correction evenly over the frames instead.
    const double share = total_deg > 1e-6 ? turned_deg[i - first] / total_deg
                                          : static_cast<double>(i + 1 - first) / static_cast<double>(searched_index + 1 - first);
    Rigid3d& pose = results_[i].world_from_camera;
    pose.translation += share * shift;
    pose.rotation = (Eigen::Quaterniond::Identity().slerp(share, turn) * pose.rotation).normalized();
    ++drift_corrected_;
  }
}

// A fresh localizer sees the found frame, then the lost frames newest first, at negated
// timestamps (its clock must run forwards); it stops at the first frame it loses.
absl::Status SequenceLocalizer::FillBackwards(const features::GrayImage& found_image, int64_t found_timestamp_ns) {
  absl::StatusOr<std::unique_ptr<Localizer>> backward = Localizer::Create(model_, camera_, options_.localizer);
  if (!backward.ok()) return backward.status();
  absl::StatusOr<FrameLocalization> start = (*backward)->Localize(found_image, -found_timestamp_ns);
  if (!start.ok()) return start.status();
  if (start->status == FrameStatus::kLost) return absl::OkStatus();
  for (auto it = lost_stretch_.rbegin(); it != lost_stretch_.rend(); ++it) {
    FrameLocalization& lost = results_[it->index];
    absl::StatusOr<FrameLocalization> back = (*backward)->Localize(it->image, -lost.timestamp_ns);
    if (!back.ok()) return back.status();
    // Only flow-tracked frames are taken: a fresh search inside the stretch is what the
    // forward pass already tried and failed.
    if (back->status != FrameStatus::kTracked || back->inliers < options_.fill_min_inliers ||
        back->inliers < options_.fill_min_inlier_share * back->matches) {
      break;
    }
    back->timestamp_ns = lost.timestamp_ns;
    lost = *back;
    ++backward_filled_;
  }
  return absl::OkStatus();
}

}  // namespace a3d::localization
