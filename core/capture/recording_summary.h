#pragma once
// What `a3d inspect` reports about an ETG recording: streams, counts, rates, durations,
// gaps, invalid samples, resolution and intrinsics.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/capture/recording.h"
#include "core/capture/video_probe.h"
#include "core/util/timing_stats.h"

namespace a3d {

struct GazeSummary {
  TimingStats timing;
  int64_t valid = 0;
  int64_t invalid = 0;
  int64_t outside_image = 0;       // valid samples outside the scene image (when size known)
  int64_t with_left_eye = 0;       // samples carrying per-eye data
  int64_t with_right_eye = 0;
};

struct RecordingSummary {
  std::string source_format;
  std::string device;
  double duration_s = 0;           // first to last timestamp over gaze and scene frames
  GazeSummary gaze;
  TimingStats scene_frames;
  std::string scene_video_path;    // empty when the recording has no video file
  std::optional<VideoInfo> video;  // when the video was probed
  int scene_width = 0;              // 0 when unknown
  int scene_height = 0;
  std::optional<Camera> scene_camera;
  std::vector<std::pair<std::string, TimingStats>> streams;
  std::map<std::string, int64_t> event_counts;   // by kind
  std::map<std::string, std::string> metadata;
  std::vector<std::string> warnings;  // e.g. frame count differs from video
};

RecordingSummary SummarizeRecording(const Recording& recording,
                                    const std::optional<VideoInfo>& video);

nlohmann::json RecordingSummaryToJson(const RecordingSummary& summary);
std::string FormatRecordingSummaryText(const RecordingSummary& summary);

nlohmann::json TimingStatsToJson(const TimingStats& stats);
nlohmann::json CameraToSummaryJson(const Camera& camera);
// One line "count, rate, duration, gaps" used by both recording and scan summaries.
std::string FormatTimingLine(const TimingStats& stats);

}  // namespace a3d
