#include "core/capture/recording_summary.h"

#include <algorithm>
#include <limits>

#include <fmt/format.h>

namespace a3d {
using json = nlohmann::json;

namespace {

// nullopt when the image size is unknown.
std::optional<bool> InsideImage(const SceneVideo& video, const Eigen::Vector2d& pixel) {
  if (video.width <= 0) return std::nullopt;
  return pixel.x() >= -0.5 && pixel.y() >= -0.5 && pixel.x() < video.width - 0.5 && pixel.y() < video.height - 0.5;
}

GazeSummary SummarizeGaze(const Recording& recording) {
  GazeSummary summary;
  std::vector<int64_t> timestamps;
  timestamps.reserve(recording.gaze.size());
  for (const GazeSample& sample : recording.gaze) {
    timestamps.push_back(sample.timestamp_ns);
    sample.valid ? ++summary.valid : ++summary.invalid;
    if (sample.left) ++summary.with_left_eye;
    if (sample.right) ++summary.with_right_eye;
    if (sample.valid && InsideImage(recording.scene_video, sample.gaze_px) == false) ++summary.outside_image;
  }
  summary.timing = ComputeTimingStats(timestamps);
  return summary;
}

double OverallDurationS(const RecordingSummary& summary) {
  int64_t first = std::numeric_limits<int64_t>::max(), last = std::numeric_limits<int64_t>::min();
  for (const TimingStats* stats : {&summary.gaze.timing, &summary.scene_frames}) {
    if (stats->count == 0) continue;
    first = std::min(first, stats->first_ns);
    last = std::max(last, stats->last_ns);
  }
  return first <= last ? static_cast<double>(last - first) * 1e-9 : 0.0;
}

void AddConsistencyWarnings(const Recording& recording, RecordingSummary* summary) {
  const int64_t frames = summary->scene_frames.count;
  if (summary->video && frames > 0 && std::llabs(summary->video->frame_count - frames) > 1) {
    summary->warnings.push_back(fmt::format(
        "scene video has {} frames but {} frame timestamps", summary->video->frame_count, frames));
  }
  const SceneVideo& scene = recording.scene_video;
  if (summary->video && scene.width > 0 && (summary->video->width != scene.width || summary->video->height != scene.height)) {
    summary->warnings.push_back(fmt::format("scene video is {}x{} but the recording says {}x{}", summary->video->width,
                                            summary->video->height, scene.width, scene.height));
  }
  if (scene.width == 0) summary->warnings.push_back("scene image size unknown");
  if (!recording.scene_camera) summary->warnings.push_back("no scene camera calibration (intrinsics unknown)");
  if (recording.scene_video.video_path.empty()) summary->warnings.push_back("no scene video file");
  if (summary->gaze.outside_image > 0) {
    summary->warnings.push_back(fmt::format("{} valid gaze samples lie outside the scene image",
                                            summary->gaze.outside_image));
  }
}

}  // namespace

RecordingSummary SummarizeRecording(const Recording& recording, const std::optional<VideoInfo>& video) {
  RecordingSummary summary;
  summary.source_format = recording.source_format;
  summary.device = recording.device;
  summary.gaze = SummarizeGaze(recording);
  summary.scene_frames = ComputeTimingStats(recording.scene_video.frame_timestamps_ns);
  summary.scene_video_path = recording.scene_video.video_path.string();
  summary.video = video;
  summary.scene_camera = recording.scene_camera;
  summary.scene_width = recording.scene_video.width;
  summary.scene_height = recording.scene_video.height;
  for (const ExtraStream& stream : recording.streams) {
    summary.streams.emplace_back(stream.name, ComputeTimingStats(stream.timestamps_ns));
  }
  for (const RecordingEvent& event : recording.events) ++summary.event_counts[event.kind];
  summary.metadata = recording.metadata;
  summary.duration_s = OverallDurationS(summary);
  AddConsistencyWarnings(recording, &summary);
  return summary;
}

json TimingStatsToJson(const TimingStats& s) {
  return {{"count", s.count},           {"duration_s", s.duration_s},
          {"rate_hz", s.rate_hz},       {"median_interval_s", s.median_interval_s},
          {"gaps", s.gaps},             {"longest_interval_s", s.longest_gap_s},
          {"first_timestamp_ns", s.first_ns}, {"last_timestamp_ns", s.last_ns}};
}

json CameraToSummaryJson(const Camera& c) {
  return {{"model", std::string(CameraModelName(c.model))}, {"width", c.width}, {"height", c.height},
          {"fx", c.fx}, {"fy", c.fy}, {"cx", c.cx}, {"cy", c.cy}, {"distortion", c.distortion}};
}

json RecordingSummaryToJson(const RecordingSummary& s) {
  json j;
  j["kind"] = "recording";
  j["source_format"] = s.source_format;
  j["device"] = s.device;
  j["duration_s"] = s.duration_s;
  j["gaze"] = TimingStatsToJson(s.gaze.timing);
  j["gaze"]["valid"] = s.gaze.valid;
  j["gaze"]["invalid"] = s.gaze.invalid;
  j["gaze"]["outside_image"] = s.gaze.outside_image;
  j["gaze"]["with_left_eye"] = s.gaze.with_left_eye;
  j["gaze"]["with_right_eye"] = s.gaze.with_right_eye;
  j["scene_frames"] = TimingStatsToJson(s.scene_frames);
  j["scene_video"] = s.scene_video_path.empty() ? json() : json(s.scene_video_path);
  if (s.video) {
    j["video"] = {{"width", s.video->width}, {"height", s.video->height}, {"fps", s.video->fps},
                  {"frames", s.video->frame_count}, {"codec", s.video->codec},
                  {"frames_decoded", s.video->decoded_all_frames}};
  }
  j["scene_size"] = s.scene_width > 0 ? json::array({s.scene_width, s.scene_height}) : json();
  j["scene_camera"] = s.scene_camera ? CameraToSummaryJson(*s.scene_camera) : json();
  j["streams"] = json::object();
  for (const auto& [name, stats] : s.streams) j["streams"][name] = TimingStatsToJson(stats);
  j["events"] = s.event_counts;
  j["metadata"] = s.metadata;
  j["warnings"] = s.warnings;
  return j;
}

std::string FormatTimingLine(const TimingStats& s) {
  if (s.count == 0) return "none";
  return fmt::format("{} samples, {:.2f} Hz, {:.3f} s, gaps: {} (longest interval {:.3f} s)", s.count,
                     s.rate_hz, s.duration_s, s.gaps, s.longest_gap_s);
}

std::string FormatRecordingSummaryText(const RecordingSummary& s) {
  std::string out = fmt::format("ETG recording ({})\n", s.source_format);
  if (!s.device.empty()) out += fmt::format("  device        {}\n", s.device);
  out += fmt::format("  duration      {:.3f} s\n", s.duration_s);
  out += fmt::format("  gaze          {}\n", FormatTimingLine(s.gaze.timing));
  const double total = static_cast<double>(std::max<int64_t>(1, s.gaze.valid + s.gaze.invalid));
  out += fmt::format("                {} valid, {} invalid ({:.1f} % valid)", s.gaze.valid, s.gaze.invalid,
                     100.0 * static_cast<double>(s.gaze.valid) / total);
  if (s.gaze.with_left_eye + s.gaze.with_right_eye > 0) {
    out += fmt::format("; per-eye data: left {}, right {}", s.gaze.with_left_eye, s.gaze.with_right_eye);
  }
  out += "\n";
  out += fmt::format("  scene frames  {}\n", FormatTimingLine(s.scene_frames));
  if (s.video) {
    out += fmt::format("  scene video   {} ({}x{}, {:.2f} fps, {} frames, codec {})\n", s.scene_video_path,
                       s.video->width, s.video->height, s.video->fps, s.video->frame_count, s.video->codec);
  } else {
    out += fmt::format("  scene video   {}\n", s.scene_video_path.empty() ? "not included" : s.scene_video_path);
  }
  if (s.scene_width > 0) out += fmt::format("  scene image   {}x{}\n", s.scene_width, s.scene_height);
  if (s.scene_camera) {
    const Camera& c = *s.scene_camera;
    out += fmt::format("  camera        {} {}x{} fx={:.2f} fy={:.2f} cx={:.2f} cy={:.2f} distortion [{:.5g}]\n",
                       CameraModelName(c.model), c.width, c.height, c.fx, c.fy, c.cx, c.cy,
                       fmt::join(c.distortion, ", "));
  }
  for (const auto& [name, stats] : s.streams) out += fmt::format("  stream        {}: {}\n", name, FormatTimingLine(stats));
  for (const auto& [kind, count] : s.event_counts) out += fmt::format("  events        {} {}\n", count, kind);
  for (const std::string& warning : s.warnings) out += fmt::format("  warning       {}\n", warning);
  return out;
}

}  // namespace a3d
