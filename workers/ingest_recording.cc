// Ingest of an ETG recording: import it (the importers and ValidateRecording reject
// non-monotonic timestamps, NaN gaze marked valid, truncated files), decode the scene video
// to the end, check gaze and frames belong together, summarise it as `a3d inspect
// --decode-video` does, and make thumbnails with the gaze point drawn.

#include <algorithm>

#include "absl/strings/str_cat.h"
#include "core/capture/recording_summary.h"
#include "core/capture/video_probe.h"
#include "core/importers/detect.h"
#include "core/util/status.h"
#include "workers/ingest_stage.h"
#include "workers/thumbnails.h"

namespace a3d::workers {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

// Gaze further than this from a frame is not drawn on its thumbnail.
constexpr int64_t kGazeMatchWindowNs = 100'000'000;

absl::Status CheckGaze(const Recording& recording) {
  if (recording.gaze.empty()) return absl::InvalidArgumentError("the recording has no gaze samples");
  const auto valid = std::count_if(recording.gaze.begin(), recording.gaze.end(),
                                   [](const GazeSample& sample) { return sample.valid; });
  if (valid == 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("none of the recording's ", recording.gaze.size(), " gaze samples is valid"));
  }
  const std::vector<int64_t>& frames = recording.scene_video.frame_timestamps_ns;
  if (frames.empty()) return absl::OkStatus();
  const int64_t gaze_first = recording.gaze.front().timestamp_ns, gaze_last = recording.gaze.back().timestamp_ns;
  if (gaze_last < frames.front() || gaze_first > frames.back()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "gaze samples (", gaze_first, " to ", gaze_last, " ns) and scene frames (", frames.front(), " to ",
        frames.back(), " ns) do not overlap in time: different clocks or mismatched files"));
  }
  return absl::OkStatus();
}

absl::Status CheckFrameCount(const Recording& recording, const VideoInfo& video, const IngestOptions& options) {
  const int64_t timestamps = static_cast<int64_t>(recording.scene_video.frame_timestamps_ns.size());
  if (options.allow_frame_count_mismatch || timestamps == 0 || std::llabs(video.frame_count - timestamps) <= 1) {
    return absl::OkStatus();
  }
  return absl::DataLossError(absl::StrCat(recording.scene_video.video_path.string(), ": the scene video decodes to ",
                                          video.frame_count, " frames but the recording has ", timestamps,
                                          " frame timestamps (set allow_frame_count_mismatch to accept)"));
}

// The valid gaze sample nearest `timestamp_ns` within the window.
std::optional<Eigen::Vector2d> GazeNear(const std::vector<GazeSample>& gaze, int64_t timestamp_ns) {
  const auto it = std::lower_bound(gaze.begin(), gaze.end(), timestamp_ns,
                                   [](const GazeSample& sample, int64_t t) { return sample.timestamp_ns < t; });
  const int64_t n = static_cast<int64_t>(gaze.size());
  std::optional<Eigen::Vector2d> best;
  int64_t best_distance = kGazeMatchWindowNs + 1;
  // Walk outwards both ways; the first valid sample each way is that side's nearest.
  for (const int step : {1, -1}) {
    for (int64_t i = (it - gaze.begin()) - (step < 0 ? 1 : 0); i >= 0 && i < n; i += step) {
      const GazeSample& sample = gaze[static_cast<size_t>(i)];
      const int64_t distance = std::llabs(sample.timestamp_ns - timestamp_ns);
      if (distance >= best_distance) break;
      if (sample.valid) {
        best = sample.gaze_px;
        best_distance = distance;
        break;
      }
    }
  }
  return best;
}

absl::StatusOr<std::vector<fs::path>> WriteRecordingThumbnails(const Recording& recording, const VideoInfo& video,
                                                               const StageContext& context,
                                                               const IngestOptions& options) {
  const std::vector<int64_t>& frame_times = recording.scene_video.frame_timestamps_ns;
  std::vector<VideoFrameThumbnail> frames;
  std::vector<fs::path> thumbnails;
  for (const int64_t index : EvenlySpacedIndexes(video.frame_count, options.thumbnails)) {
    VideoFrameThumbnail frame;
    frame.frame_index = index;
    if (index < static_cast<int64_t>(frame_times.size())) {
      frame.gaze_px = GazeNear(recording.gaze, frame_times[static_cast<size_t>(index)]);
    }
    const fs::path relative = fs::path("thumbnails") / absl::StrCat(absl::Dec(frames.size(), absl::kZeroPad3), ".jpg");
    frame.target = context.output_dir / relative;
    frames.push_back(frame);
    thumbnails.push_back(relative);
  }
  A3D_RETURN_IF_ERROR(WriteVideoThumbnails(recording.scene_video.video_path, frames, recording.scene_video.width,
                                           recording.scene_video.height,
                                           ThumbnailOptions{.width_px = options.thumbnail_width_px}));
  return thumbnails;
}

// Paths inside the summary relative to the upload (where it was unpacked means nothing).
void MakePathsRelative(const fs::path& input_dir, json* summary) {
  (*summary)["path"] = ".";
  if ((*summary)["scene_video"].is_string()) {
    const fs::path video = (*summary)["scene_video"].get<std::string>();
    const fs::path relative = video.lexically_relative(fs::absolute(input_dir).lexically_normal());
    if (!relative.empty() && *relative.begin() != "..") (*summary)["scene_video"] = relative.generic_string();
  }
}

std::string Headline(const RecordingSummary& summary, size_t thumbnails) {
  std::string video = "no scene video";
  if (summary.video) video = absl::StrCat(summary.video->frame_count, " video frames decoded");
  return absl::StrCat("recording (", summary.source_format, "): ", absl::SixDigits(summary.duration_s), " s, ",
                      summary.gaze.valid + summary.gaze.invalid, " gaze samples (", summary.gaze.valid, " valid), ",
                      video, ", ", thumbnails, " thumbnails",
                      summary.warnings.empty() ? "" : absl::StrCat(", ", summary.warnings.size(), " warnings"));
}

}  // namespace

absl::StatusOr<IngestIndex> IngestRecording(const StageContext& context, const IngestOptions& options) {
  A3D_ASSIGN_OR_RETURN(const Recording recording, ImportRecording(context.input_dir, options.format, ImportOptions{}));
  A3D_RETURN_IF_ERROR(CheckGaze(recording));
  A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("reading the recording"));
  std::optional<VideoInfo> video;
  if (!recording.scene_video.video_path.empty()) {
    context.progress.Report(0.1, "decoding the scene video");
    A3D_ASSIGN_OR_RETURN(video, ProbeVideo(recording.scene_video.video_path, {.decode_all_frames = true}));
    A3D_RETURN_IF_ERROR(CheckFrameCount(recording, *video, options));
    A3D_RETURN_IF_ERROR(context.progress.CheckCancelled("decoding the scene video"));
  }
  context.progress.Report(0.8, "writing thumbnails");
  std::vector<fs::path> thumbnails;
  if (video) {
    A3D_ASSIGN_OR_RETURN(thumbnails, WriteRecordingThumbnails(recording, *video, context, options));
  }
  const RecordingSummary summary = SummarizeRecording(recording, video);
  IngestIndex index;
  index.summary = RecordingSummaryToJson(summary);
  MakePathsRelative(context.input_dir, &index.summary);
  index.summary["ingest"] = {{"video_decoded", video.has_value()}};
  index.headline = Headline(summary, thumbnails.size());
  index.thumbnails = std::move(thumbnails);
  return index;
}

}  // namespace a3d::workers
