#include "client/capture/recording_source.h"

#include <algorithm>
#include <fstream>
#include <random>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/strings/str_cat.h"
#include "client/capture/gaze_proto.h"
#include "core/capture/recording_io.h"
#include "core/importers/detect.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::client {
namespace fs = std::filesystem;
namespace {

// One message to send: a file, a range of gaze samples or scene frames, or a video range.
struct PlannedMessage {
  enum class Type { kFile, kGaze, kSceneFrames, kVideo } type = Type::kFile;
  int64_t timestamp_ns = 0;
  std::string file_path;
  std::string file_data;
  size_t begin = 0;  // gaze / frame index, or video byte offset
  size_t end = 0;
};

PlannedMessage Planned(PlannedMessage::Type type, int64_t timestamp_ns, size_t begin, size_t end) {
  PlannedMessage message;
  message.type = type;
  message.timestamp_ns = timestamp_ns;
  message.begin = begin;
  message.end = end;
  return message;
}

// Removes the private neutral copy when the source goes away.
class ScratchDir {
 public:
  ScratchDir()
      : path_(fs::temp_directory_path() / absl::StrCat("a3d-capture-", std::random_device()(), "-",
                                                        std::random_device()())) {}
  ~ScratchDir() {
    std::error_code error;
    fs::remove_all(path_, error);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

class RecordingSource : public CaptureSource {
 public:
  RecordingSource(std::string device, Recording recording, std::vector<PlannedMessage> plan)
      : device_(std::move(device)), recording_(std::move(recording)), plan_(std::move(plan)) {}

  pb::CaptureKind kind() const override { return pb::CAPTURE_KIND_RECORDING; }
  std::string device() const override { return device_; }

  absl::StatusOr<std::optional<SourceMessage>> Next() override {
    if (next_ >= plan_.size()) return std::optional<SourceMessage>();
    const PlannedMessage& planned = plan_[next_++];
    SourceMessage message;
    message.timestamp_ns = planned.timestamp_ns;
    pb::CaptureRequest& request = message.request;
    switch (planned.type) {
      case PlannedMessage::Type::kFile:
        request.mutable_file()->set_path(planned.file_path);
        request.mutable_file()->set_data(planned.file_data);
        break;
      case PlannedMessage::Type::kGaze:
        for (size_t i = planned.begin; i < planned.end; ++i) {
          *request.mutable_gaze()->add_samples() = GazeToProto(recording_.gaze[i]);
        }
        break;
      case PlannedMessage::Type::kSceneFrames:
        for (size_t i = planned.begin; i < planned.end; ++i) {
          request.mutable_scene_frames()->add_timestamps_ns(recording_.scene_video.frame_timestamps_ns[i]);
        }
        break;
      case PlannedMessage::Type::kVideo:
        A3D_RETURN_IF_ERROR(ReadVideo(planned, request.mutable_video()));
        break;
    }
    return std::optional<SourceMessage>(std::move(message));
  }

 private:
  absl::Status ReadVideo(const PlannedMessage& planned, pb::VideoChunk* chunk) {
    const fs::path& path = recording_.scene_video.video_path;
    if (!video_.is_open()) {
      video_.open(path, std::ios::binary);
      if (!video_) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot open the scene video"));
    }
    std::string data(planned.end - planned.begin, '\0');
    video_.seekg(static_cast<std::streamoff>(planned.begin));
    video_.read(data.data(), static_cast<std::streamsize>(data.size()));
    if (video_.gcount() != static_cast<std::streamsize>(data.size())) {
      return absl::DataLossError(absl::StrCat(path.string(), ": the scene video became shorter while streaming (at byte ",
                                              planned.begin, ")"));
    }
    chunk->set_file_name(VideoName(recording_));
    chunk->set_offset(static_cast<int64_t>(planned.begin));
    chunk->set_data(std::move(data));
    return absl::OkStatus();
  }

 public:
  // The neutral format's name for the copied video (recording_io.cc: "scene" + extension).
  static std::string VideoName(const Recording& recording) {
    return "scene" + recording.scene_video.video_path.extension().string();
  }

 private:
  const std::string device_;
  const Recording recording_;
  const std::vector<PlannedMessage> plan_;
  size_t next_ = 0;
  std::ifstream video_;
};

// The neutral files except gaze.csv and scene_timestamps.csv (streamed as data), with
// recording.json naming the video the server will assemble from the chunks.
absl::StatusOr<std::vector<PlannedMessage>> PlanFiles(const Recording& recording) {
  ScratchDir scratch;
  Recording without_video = recording;
  without_video.scene_video.video_path.clear();
  const fs::path dir = scratch.path() / "recording";
  A3D_RETURN_IF_ERROR(WriteNeutralRecording(without_video, dir));
  if (!recording.scene_video.video_path.empty()) {
    A3D_ASSIGN_OR_RETURN(std::string text, ReadFileToString(dir / kRecordingMetadataFileName));
    nlohmann::json metadata = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
    if (metadata.is_discarded()) return absl::InternalError("recording.json just written is not JSON");
    metadata["scene_video"] = RecordingSource::VideoName(recording);
    A3D_RETURN_IF_ERROR(WriteFileAtomically(dir / kRecordingMetadataFileName, metadata.dump(2) + "\n"));
  }
  std::vector<PlannedMessage> files;
  for (const fs::directory_entry& entry : fs::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    const std::string relative = fs::relative(entry.path(), dir).generic_string();
    if (relative == kGazeCsvFileName || relative == kSceneTimestampsCsvFileName) continue;
    PlannedMessage file;
    file.file_path = relative;
    A3D_ASSIGN_OR_RETURN(file.file_data, ReadFileToString(entry.path()));
    files.push_back(std::move(file));
  }
  // recording.json first: it says what the rest is.
  std::stable_sort(files.begin(), files.end(), [](const PlannedMessage& a, const PlannedMessage& b) {
    return (a.file_path == kRecordingMetadataFileName) > (b.file_path == kRecordingMetadataFileName);
  });
  return files;
}

void PlanGaze(const Recording& recording, int64_t batch_ns, std::vector<PlannedMessage>* plan) {
  constexpr size_t kMaxSamplesPerBatch = 5000;  // keeps messages small at any sampling rate
  const std::vector<GazeSample>& gaze = recording.gaze;
  for (size_t begin = 0; begin < gaze.size();) {
    size_t end = begin + 1;
    while (end < gaze.size() && end - begin < kMaxSamplesPerBatch &&
           gaze[end].timestamp_ns < gaze[begin].timestamp_ns + batch_ns) {
      ++end;
    }
    plan->push_back(Planned(PlannedMessage::Type::kGaze, gaze[end - 1].timestamp_ns, begin, end));
    begin = end;
  }
}

void PlanSceneFrames(const Recording& recording, int per_batch, std::vector<PlannedMessage>* plan) {
  const std::vector<int64_t>& frames = recording.scene_video.frame_timestamps_ns;
  for (size_t begin = 0; begin < frames.size(); begin += per_batch) {
    const size_t end = std::min(frames.size(), begin + per_batch);
    plan->push_back(Planned(PlannedMessage::Type::kSceneFrames, frames[end - 1], begin, end));
  }
}

absl::Status PlanVideo(const Recording& recording, int64_t chunk_bytes, int64_t first_ns, int64_t last_ns,
                       std::vector<PlannedMessage>* plan) {
  const fs::path& path = recording.scene_video.video_path;
  if (path.empty()) return absl::OkStatus();
  std::error_code error;
  const uintmax_t size = fs::file_size(path, error);
  if (error) return absl::NotFoundError(absl::StrCat(path.string(), ": cannot read the scene video: ", error.message()));
  const std::vector<int64_t>& frames = recording.scene_video.frame_timestamps_ns;
  if (!frames.empty()) {
    first_ns = frames.front();
    last_ns = frames.back();
  }
  for (uintmax_t offset = 0; offset < size; offset += chunk_bytes) {
    const uintmax_t end = std::min<uintmax_t>(size, offset + chunk_bytes);
    const double fraction = static_cast<double>(end) / static_cast<double>(size);
    const int64_t t = first_ns + static_cast<int64_t>(fraction * static_cast<double>(last_ns - first_ns));
    plan->push_back(Planned(PlannedMessage::Type::kVideo, t, offset, end));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status RecordingSourceOptions::Validate() const {
  if (gaze_batch_ns <= 0) return absl::InvalidArgumentError("gaze_batch_ns must be > 0");
  if (video_chunk_bytes <= 0) return absl::InvalidArgumentError("video_chunk_bytes must be > 0");
  if (scene_frames_per_batch <= 0) return absl::InvalidArgumentError("scene_frames_per_batch must be > 0");
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<CaptureSource>> OpenRecordingSource(const fs::path& path,
                                                                    const RecordingSourceOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  A3D_ASSIGN_OR_RETURN(Recording recording, ImportRecording(path, options.format, options.import));
  std::vector<PlannedMessage> plan;
  A3D_ASSIGN_OR_RETURN(plan, PlanFiles(recording));
  const size_t file_count = plan.size();
  PlanGaze(recording, options.gaze_batch_ns, &plan);
  PlanSceneFrames(recording, options.scene_frames_per_batch, &plan);
  int64_t first_ns = 0, last_ns = 0;
  if (!recording.gaze.empty()) {
    first_ns = recording.gaze.front().timestamp_ns;
    last_ns = recording.gaze.back().timestamp_ns;
  }
  A3D_RETURN_IF_ERROR(PlanVideo(recording, options.video_chunk_bytes, first_ns, last_ns, &plan));
  // Files go first, at the time of the first data; the data interleave by time.
  std::stable_sort(plan.begin() + file_count, plan.end(),
                   [](const PlannedMessage& a, const PlannedMessage& b) { return a.timestamp_ns < b.timestamp_ns; });
  const int64_t start_ns = plan.size() > file_count ? plan[file_count].timestamp_ns : 0;
  for (size_t i = 0; i < file_count; ++i) plan[i].timestamp_ns = start_ns;
  std::string device = recording.device.empty() ? recording.source_format : recording.device;
  device = absl::StrCat(device, device.empty() ? "" : ", ", "replay of ", path.string());
  return std::unique_ptr<CaptureSource>(new RecordingSource(std::move(device), std::move(recording), std::move(plan)));
}

}  // namespace a3d::client
