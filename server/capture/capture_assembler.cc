#include "server/capture/capture_assembler.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "core/capture/recording.h"
#include "core/capture/recording_io.h"
#include "core/scan/camera_json.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "server/capture/capture_layout.h"

namespace a3d::server {
namespace fs = std::filesystem;
namespace {

// ------------------------------------------------------------------ proto -> core gaze
std::optional<EyeSample> EyeFromProto(const pb::EyeData& eye) {
  EyeSample out;
  out.valid = eye.valid();
  if (eye.has_gaze_px()) out.gaze_px = Eigen::Vector2d(eye.x_px(), eye.y_px());
  out.pupil_diameter_mm = eye.pupil_diameter_mm();
  if (eye.has_origin()) out.gaze_origin_mm = Eigen::Vector3d(eye.origin_x_mm(), eye.origin_y_mm(), eye.origin_z_mm());
  if (eye.has_direction()) out.gaze_direction = Eigen::Vector3d(eye.dir_x(), eye.dir_y(), eye.dir_z());
  return out;
}

GazeSample GazeFromProto(const pb::GazeSample& sample) {
  GazeSample out;
  out.timestamp_ns = sample.timestamp_ns();
  out.valid = sample.valid();
  if (sample.valid()) out.gaze_px = Eigen::Vector2d(sample.x_px(), sample.y_px());
  if (sample.has_left()) out.left = EyeFromProto(sample.left());
  if (sample.has_right()) out.right = EyeFromProto(sample.right());
  return out;
}

// One image stream of a scan; images may come in any order and are sorted at the end.
struct ImageStream {
  std::vector<TimedFile> files;
  std::map<int64_t, int64_t> seq_by_timestamp_ns;  // which message brought each image
};

absl::Status CreateParentDirs(const fs::path& path) {
  std::error_code error;
  fs::create_directories(path.parent_path(), error);
  if (error) {
    return absl::InternalError(absl::StrCat(path.parent_path().string(), ": cannot create directory: ",
                                            error.message()));
  }
  return absl::OkStatus();
}

// Builds one capture folder in `dir` (the staging directory) message by message.
class CaptureFolderBuilder {
 public:
  CaptureFolderBuilder(const pb::CaptureOpen& open, fs::path dir, const CaptureLimits& limits)
      : open_(open), dir_(std::move(dir)), limits_(limits) {}

  absl::Status Add(const pb::CaptureRequest& request) {
    A3D_RETURN_IF_ERROR(ValidateCaptureMessage(open_, request, limits_));
    if (request.seq() != last_seq_ + 1) {
      return absl::InvalidArgumentError(absl::StrCat(
          "capture message seq ", request.seq(), " follows seq ", last_seq_,
          ": stored messages must be 1, 2, 3, ... without gaps or repeats"));
    }
    last_seq_ = request.seq();
    const std::string where =
        absl::StrCat("capture message seq ", request.seq(), " (", ToAbsl(PayloadName(request.payload_case())), ")");
    return Annotate(AddPayload(request), where);
  }

  // Writes what needs all messages (image lists, gaze.csv, ...) and reads the folder back.
  absl::Status Finish() {
    return open_.kind() == pb::CAPTURE_KIND_SCAN ? FinishScan() : FinishRecording();
  }

 private:
  absl::Status AddPayload(const pb::CaptureRequest& request) {
    switch (request.payload_case()) {
      case pb::CaptureRequest::kFile: return AddFile(request.file());
      case pb::CaptureRequest::kRgbd: return AddRgbd(request.seq(), request.rgbd());
      case pb::CaptureRequest::kGaze: return AddGaze(request.gaze());
      case pb::CaptureRequest::kVideo: return AddVideo(request.video());
      case pb::CaptureRequest::kSceneFrames: return AddSceneFrames(request.scene_frames());
      default: return absl::InternalError("unreachable: ValidateCaptureMessage passed a non-data message");
    }
  }

  absl::Status WriteNewFile(const std::string& relative_path, std::string_view data) {
    if (!written_paths_.insert(relative_path).second) {
      return absl::InvalidArgumentError(absl::StrCat("file '", relative_path, "' was already streamed"));
    }
    const fs::path path = dir_ / relative_path;
    A3D_RETURN_IF_ERROR(CreateParentDirs(path));
    return WriteFileAtomically(path, data);
  }

  absl::Status AddFile(const pb::CaptureFile& file) {
    return WriteNewFile(file.path(), file.data());
  }

  absl::Status AddImage(int64_t seq, std::string_view dir, int64_t timestamp_ns, const std::string& encoding,
                        const std::string& bytes, ImageStream* stream) {
    const auto [it, inserted] = stream->seq_by_timestamp_ns.emplace(timestamp_ns, seq);
    if (!inserted) {
      return absl::InvalidArgumentError(absl::StrCat(ToAbsl(dir), " image at timestamp_ns ", timestamp_ns,
                                                     " was already streamed in seq ", it->second));
    }
    const std::string path = StreamedImagePath(dir, timestamp_ns, encoding);
    A3D_RETURN_IF_ERROR(WriteNewFile(path, bytes));
    stream->files.push_back({timestamp_ns, path});
    return absl::OkStatus();
  }

  absl::Status AddRgbd(int64_t seq, const pb::RgbdFrame& frame) {
    if (!frame.color().empty()) {
      A3D_RETURN_IF_ERROR(AddImage(seq, frame.hd() ? kHdRgbDir : kRgbDir, frame.color_timestamp_ns(),
                                   frame.color_encoding(), frame.color(), frame.hd() ? &hd_ : &rgb_));
    }
    if (!frame.depth_png16().empty()) {
      A3D_RETURN_IF_ERROR(AddImage(seq, kDepthDir, frame.depth_timestamp_ns(), "png", frame.depth_png16(), &depth_));
    }
    return absl::OkStatus();
  }

  absl::Status AddGaze(const pb::GazeBatch& batch) {
    const int64_t first_ns = batch.samples(0).timestamp_ns();
    if (!gaze_.empty() && first_ns < gaze_.back().timestamp_ns) {
      return absl::InvalidArgumentError(absl::StrCat("first gaze sample at timestamp_ns ", first_ns,
                                                     " is earlier than the last one streamed before (",
                                                     gaze_.back().timestamp_ns, ")"));
    }
    for (const pb::GazeSample& sample : batch.samples()) gaze_.push_back(GazeFromProto(sample));
    return absl::OkStatus();
  }

  absl::Status AddSceneFrames(const pb::SceneFrames& frames) {
    const int64_t first_ns = frames.timestamps_ns(0);
    if (!scene_timestamps_ns_.empty() && first_ns <= scene_timestamps_ns_.back()) {
      return absl::InvalidArgumentError(absl::StrCat("first scene frame at timestamp_ns ", first_ns,
                                                     " is not after the last one streamed before (",
                                                     scene_timestamps_ns_.back(), ")"));
    }
    scene_timestamps_ns_.insert(scene_timestamps_ns_.end(), frames.timestamps_ns().begin(),
                                frames.timestamps_ns().end());
    return absl::OkStatus();
  }

  absl::Status AddVideo(const pb::VideoChunk& chunk) {
    if (video_name_.empty()) {
      if (chunk.offset() != 0) {
        return absl::InvalidArgumentError(absl::StrCat("first chunk of video '", chunk.file_name(),
                                                       "' starts at offset ", chunk.offset(), ", not 0"));
      }
      if (!written_paths_.insert(chunk.file_name()).second) {
        return absl::InvalidArgumentError(absl::StrCat("video '", chunk.file_name(), "' was also streamed as a file"));
      }
      video_name_ = chunk.file_name();
      video_.open(dir_ / video_name_, std::ios::binary | std::ios::trunc);
    } else if (chunk.file_name() != video_name_) {
      return absl::InvalidArgumentError(absl::StrCat("video chunk names file '", chunk.file_name(),
                                                     "' but the video being streamed is '", video_name_,
                                                     "' (one video per recording)"));
    }
    if (chunk.offset() != video_bytes_) {
      return absl::InvalidArgumentError(absl::StrCat(
          "video '", video_name_, "' chunk at offset ", chunk.offset(), ", expected ", video_bytes_,
          chunk.offset() > video_bytes_ ? " (a gap: bytes are missing)" : " (overlaps bytes already streamed)",
          "; chunks must be contiguous"));
    }
    video_.write(chunk.data().data(), static_cast<std::streamsize>(chunk.data().size()));
    if (!video_) return absl::InternalError(absl::StrCat((dir_ / video_name_).string(), ": write failed"));
    video_bytes_ += static_cast<int64_t>(chunk.data().size());
    return absl::OkStatus();
  }

  // ---------------------------------------------------------------- scan
  static std::vector<TimedFile> SortedFiles(std::vector<TimedFile> files) {
    std::sort(files.begin(), files.end(),
              [](const TimedFile& a, const TimedFile& b) { return a.timestamp_ns < b.timestamp_ns; });
    return files;
  }

  // The HD image list goes where camera.json says (hd_camera.image_list); HD frames without
  // an hd_camera section would be silently dropped by every reader, so they are an error.
  absl::Status WriteHdList() {
    std::optional<HdCameraConfig> hd;
    if (written_paths_.count(std::string(kCameraJsonName)) > 0) {
      A3D_ASSIGN_OR_RETURN(ScanCameraConfig config, ReadCameraJson(dir_ / kCameraJsonName));
      hd = config.hd;
    }
    if (!hd) {
      if (hd_.files.empty()) return absl::OkStatus();
      return absl::InvalidArgumentError(absl::StrCat(
          hd_.files.size(), " HD colour frames were streamed but no camera.json with an 'hd_camera' section "
          "describes the HD camera"));
    }
    const fs::path list = fs::path(hd->image_list).lexically_normal();
    if (list.is_absolute() || list.string().rfind("..", 0) == 0 || written_paths_.count(list.string()) > 0) {
      return absl::InvalidArgumentError(absl::StrCat("camera.json: hd_camera.image_list '", hd->image_list,
                                                     "' must be a new relative path inside the scan folder"));
    }
    A3D_RETURN_IF_ERROR(CreateParentDirs(dir_ / list));
    return WriteFileAtomically(dir_ / list, FormatTumFileList(SortedFiles(hd_.files), "HD color images"));
  }

  absl::Status FinishScan() {
    if (rgb_.files.empty() || depth_.files.empty()) {
      return absl::InvalidArgumentError(absl::StrCat("the scan has ", rgb_.files.size(), " colour and ", depth_.files.size(),
                                                     " depth images; both streams need at least one"));
    }
    A3D_RETURN_IF_ERROR(WriteFileAtomically(dir_ / kTumRgbListName, FormatTumFileList(SortedFiles(rgb_.files), "color images")));
    A3D_RETURN_IF_ERROR(
        WriteFileAtomically(dir_ / kTumDepthListName, FormatTumFileList(SortedFiles(depth_.files), "depth maps")));
    A3D_RETURN_IF_ERROR(WriteHdList());
    return Annotate(ReadScan(dir_).status(), "the assembled scan does not read back");
  }

  // ---------------------------------------------------------------- recording
  absl::Status FinishRecording() {
    if (written_paths_.count(kRecordingMetadataFileName) == 0) {
      return absl::InvalidArgumentError("no recording.json was streamed (a recording needs its metadata file)");
    }
    video_.close();
    if (!video_name_.empty() && !video_) {
      return absl::InternalError(absl::StrCat((dir_ / video_name_).string(), ": write failed on close"));
    }
    A3D_RETURN_IF_ERROR(WriteGazeCsv(gaze_, dir_ / kGazeCsvFileName));
    if (!scene_timestamps_ns_.empty()) {
      A3D_RETURN_IF_ERROR(WriteSceneTimestampsCsv(scene_timestamps_ns_, dir_ / kSceneTimestampsCsvFileName));
    }
    absl::StatusOr<Recording> recording = ReadNeutralRecording(dir_);
    if (!recording.ok()) return Annotate(recording.status(), "the assembled recording does not read back");
    const std::string named = recording->scene_video.video_path.empty()
                                  ? std::string()
                                  : recording->scene_video.video_path.filename().string();
    if (!video_name_.empty() && named != video_name_) {
      return absl::InvalidArgumentError(absl::StrCat(
          "video '", video_name_, "' was streamed but recording.json names scene_video '", named,
          "'; they must agree"));
    }
    return absl::OkStatus();
  }

  const pb::CaptureOpen& open_;
  const fs::path dir_;
  const CaptureLimits limits_;
  int64_t last_seq_ = 0;
  std::set<std::string> written_paths_;
  ImageStream rgb_, depth_, hd_;
  std::vector<GazeSample> gaze_;
  std::vector<int64_t> scene_timestamps_ns_;
  std::string video_name_;
  std::ofstream video_;
  int64_t video_bytes_ = 0;
};

absl::Status BuildFolder(const pb::CaptureOpen& open, const CaptureMessageSource& next_message,
                         const fs::path& dir, const CaptureLimits& limits) {
  CaptureFolderBuilder builder(open, dir, limits);
  while (true) {
    A3D_ASSIGN_OR_RETURN(std::optional<pb::CaptureRequest> request, next_message());
    if (!request || request->has_finish()) break;
    A3D_RETURN_IF_ERROR(builder.Add(*request));
  }
  return builder.Finish();
}

}  // namespace

absl::Status AssembleCapture(const pb::CaptureOpen& open, const CaptureMessageSource& next_message,
                             const fs::path& out_dir, const CaptureLimits& limits) {
  A3D_RETURN_IF_ERROR(ValidateCaptureOpen(open));
  std::error_code error;
  if (fs::exists(out_dir, error)) {
    return absl::AlreadyExistsError(absl::StrCat(out_dir.string(), ": capture folder already exists"));
  }
  const fs::path target = fs::absolute(out_dir).lexically_normal();
  const fs::path staging =
      target.parent_path() / absl::StrCat(".", target.filename().string(), ".partial", std::random_device()());
  fs::create_directories(staging, error);
  if (error) {
    return absl::InternalError(absl::StrCat(staging.string(), ": cannot create directory: ", error.message()));
  }
  absl::Status status = Annotate(BuildFolder(open, next_message, staging, limits),
                                 absl::StrCat("assembling ", ToAbsl(CaptureKindName(open.kind())), " ",
                                              target.string()));
  if (status.ok()) {
    fs::rename(staging, target, error);
    if (error) status = absl::InternalError(absl::StrCat("renaming into ", target.string(), ": ", error.message()));
  }
  if (!status.ok()) {
    fs::remove_all(staging, error);
    // Messages name the folder the caller asked for, not the temporary one.
    status = absl::Status(status.code(), absl::StrReplaceAll(status.message(), {{staging.string(), target.string()}}));
  }
  return status;
}

}  // namespace a3d::server
