#pragma once
// A whole recording's frames localized in a model (the localize-recording stage): the frames
// go forward through a Localizer, and every lost stretch that ends in a relocalization is
// then filled backwards: a second localizer starts at the frame that was found again and
// tracks back, in reverse time, into the frames before it. A fast head turn smears the
// frames while it speeds up and while it slows down alike, but the forward pass can only
// find the place again after the turn; from there the flow reaches back into the slowing
// half of it. Frames are given one at a time; only the current lost stretch is kept.

#include <cstdint>
#include <deque>
#include <memory>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "core/localization/localizer.h"

namespace a3d::localization {

struct SequenceLocalizerOptions {
  LocalizerOptions localizer;
  bool fill_backwards = true;
  // When a full search confirms the place after unconfirmed (chained or refreshed) flow, the
  // difference between the flow's and the search's pose at that frame is drift; it is taken
  // out of the frames since the previous search, in proportion to how far the camera had
  // turned (drift builds up where the view changes).
  bool correct_drift = true;
  // At most this many lost frames before a relocalization are kept for the backward fill
  // (the frames of a longer loss before them stay lost); 48 is 2 s at 24 fps.
  int max_fill_frames = 48;
  // A frame is filled only when its flow pose has at least this many inliers, and this share
  // of the followed landmarks among them; the fill stops at the first that has not. Flow into
  // a smeared frame finds few landmarks and misplaces some: on the sim's blurred turns,
  // tracked frames with 30-50 inliers were 1.5-3 cm off, against about 1 mm for the rest.
  int fill_min_inliers = 50;
  double fill_min_inlier_share = 0.6;
};

class SequenceLocalizer {
 public:
  static absl::StatusOr<std::unique_ptr<SequenceLocalizer>> Create(const slam::Model* model, const Camera& scene_camera,
                                                                   const SequenceLocalizerOptions& options);

  // Localizes the next frame; its result, and any lost frames before it that the backward
  // fill recovered, are in results() afterwards (results()[i] is the i-th frame added).
  absl::Status Add(const features::GrayImage& image, int64_t timestamp_ns);

  const std::vector<FrameLocalization>& results() const { return results_; }
  // Frames recovered by the backward fill so far (their status is kTracked).
  int backward_filled() const { return backward_filled_; }
  // Frames whose pose the drift correction moved.
  int drift_corrected() const { return drift_corrected_; }

 private:
  SequenceLocalizer(const slam::Model* model, const Camera& scene_camera, const SequenceLocalizerOptions& options,
                    std::unique_ptr<Localizer> forward);
  absl::Status FillBackwards(const features::GrayImage& found_image, int64_t found_timestamp_ns);
  void CorrectDrift(size_t searched_index);

  struct LostFrame {
    size_t index = 0;  // into results_
    features::GrayImage image;
  };

  const slam::Model* model_;
  Camera camera_;
  SequenceLocalizerOptions options_;
  std::unique_ptr<Localizer> forward_;
  std::deque<LostFrame> lost_stretch_;
  std::vector<FrameLocalization> results_;
  int backward_filled_ = 0;
  int drift_corrected_ = 0;
  std::optional<size_t> last_search_index_;  // the newest relocalized frame
};

}  // namespace a3d::localization
