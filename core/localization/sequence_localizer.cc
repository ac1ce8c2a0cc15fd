#include "core/localization/sequence_localizer.h"

#include <utility>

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
  if (!lost_stretch_.empty() && result->status == FrameStatus::kRelocalized) {
    status = FillBackwards(image, timestamp_ns);
  }
  lost_stretch_.clear();
  return status;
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
