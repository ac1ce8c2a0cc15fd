#include "client/capture/scan_folder_source.h"

#include <algorithm>
#include <cctype>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/scan/camera_json.h"
#include "core/scan/scan_reader.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::client {
namespace fs = std::filesystem;
namespace {

constexpr int kNone = -1;

// One message to send: a file, or colour/depth/HD image indices into the scan's lists.
struct PlannedMessage {
  int64_t timestamp_ns = 0;
  std::string file_path;     // a CaptureFile when set
  std::string file_content;  // for files made here (image-folder layout); else read from disk
  int rgb = kNone;
  int depth = kNone;
  int hd = kNone;
};

PlannedMessage FileMessage(std::string path, std::string content = {}) {
  PlannedMessage message;
  message.file_path = std::move(path);
  message.file_content = std::move(content);
  return message;
}

PlannedMessage ImageMessage(int rgb, int depth, int hd) {
  PlannedMessage message;
  message.rgb = rgb;
  message.depth = depth;
  message.hd = hd;
  return message;
}

absl::StatusOr<std::string> EncodingOf(const std::string& path) {
  std::string extension = fs::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension == ".png") return std::string("png");
  if (extension == ".jpg" || extension == ".jpeg") return std::string("jpeg");
  return absl::InvalidArgumentError(
      absl::StrCat(path, ": colour images must be .png, .jpg or .jpeg to be streamed"));
}

class ScanFolderSource : public CaptureSource {
 public:
  ScanFolderSource(fs::path dir, RgbdScan scan, std::vector<PlannedMessage> plan)
      : dir_(std::move(dir)), scan_(std::move(scan)), plan_(std::move(plan)) {}

  pb::CaptureKind kind() const override { return pb::CAPTURE_KIND_SCAN; }
  std::string device() const override { return "replay of scan folder " + dir_.string(); }

  absl::StatusOr<std::optional<SourceMessage>> Next() override {
    if (next_ >= plan_.size()) return std::optional<SourceMessage>();
    const PlannedMessage& planned = plan_[next_++];
    SourceMessage message;
    message.timestamp_ns = planned.timestamp_ns;
    if (!planned.file_path.empty()) {
      A3D_RETURN_IF_ERROR(FillFile(planned, message.request.mutable_file()));
    } else {
      A3D_RETURN_IF_ERROR(FillFrame(planned, message.request.mutable_rgbd()));
    }
    return std::optional<SourceMessage>(std::move(message));
  }

 private:
  absl::Status FillFile(const PlannedMessage& planned, pb::CaptureFile* file) const {
    file->set_path(planned.file_path);
    if (!planned.file_content.empty()) {
      file->set_data(planned.file_content);
      return absl::OkStatus();
    }
    A3D_ASSIGN_OR_RETURN(*file->mutable_data(), ReadFileToString(dir_ / planned.file_path));
    return absl::OkStatus();
  }

  absl::Status FillColour(const TimedFile& image, pb::RgbdFrame* frame) const {
    A3D_ASSIGN_OR_RETURN(*frame->mutable_color_encoding(), EncodingOf(image.path));
    frame->set_color_timestamp_ns(image.timestamp_ns);
    A3D_ASSIGN_OR_RETURN(*frame->mutable_color(), ReadFileToString(scan_.root / image.path));
    return absl::OkStatus();
  }

  absl::Status FillFrame(const PlannedMessage& planned, pb::RgbdFrame* frame) const {
    if (planned.hd != kNone) {
      frame->set_hd(true);
      return FillColour(scan_.hd->images[planned.hd], frame);
    }
    if (planned.rgb != kNone) A3D_RETURN_IF_ERROR(FillColour(scan_.rgb[planned.rgb], frame));
    if (planned.depth != kNone) {
      const TimedFile& depth = scan_.depth[planned.depth];
      frame->set_depth_timestamp_ns(depth.timestamp_ns);
      A3D_ASSIGN_OR_RETURN(*frame->mutable_depth_png16(), ReadFileToString(scan_.root / depth.path));
    }
    return absl::OkStatus();
  }

  const fs::path dir_;
  const RgbdScan scan_;
  const std::vector<PlannedMessage> plan_;
  size_t next_ = 0;
};

// Frames pair colour with depth; a depth image serving several colour images (nearest in
// time, core/scan/association.h) goes with the first of them only, so no image is sent twice.
std::vector<PlannedMessage> PlanImages(const RgbdScan& scan) {
  std::vector<PlannedMessage> plan;
  std::vector<bool> rgb_sent(scan.rgb.size(), false), depth_sent(scan.depth.size(), false);
  for (const RgbdFrame& frame : scan.frames) {
    PlannedMessage message = ImageMessage(frame.rgb_index, kNone, kNone);
    rgb_sent[frame.rgb_index] = true;
    if (!depth_sent[frame.depth_index]) {
      message.depth = frame.depth_index;
      depth_sent[frame.depth_index] = true;
    }
    plan.push_back(message);
  }
  for (size_t i = 0; i < scan.rgb.size(); ++i) {
    if (!rgb_sent[i]) plan.push_back(ImageMessage(static_cast<int>(i), kNone, kNone));
  }
  for (size_t i = 0; i < scan.depth.size(); ++i) {
    if (!depth_sent[i]) plan.push_back(ImageMessage(kNone, static_cast<int>(i), kNone));
  }
  if (scan.hd) {
    for (size_t i = 0; i < scan.hd->images.size(); ++i) plan.push_back(ImageMessage(kNone, kNone, static_cast<int>(i)));
  }
  // A pair is complete when its later image exists.
  for (PlannedMessage& message : plan) {
    int64_t t = 0;
    if (message.rgb != kNone) t = std::max(t, scan.rgb[message.rgb].timestamp_ns);
    if (message.depth != kNone) t = std::max(t, scan.depth[message.depth].timestamp_ns);
    if (message.hd != kNone) t = scan.hd->images[message.hd].timestamp_ns;
    message.timestamp_ns = t;
  }
  std::stable_sort(plan.begin(), plan.end(), [](const PlannedMessage& a, const PlannedMessage& b) {
    return a.timestamp_ns < b.timestamp_ns;
  });
  return plan;
}

// camera.json and groundtruth.txt: the TUM files verbatim; for image folders, the same
// facts written in the TUM layout's files.
std::vector<PlannedMessage> PlanFiles(const fs::path& dir, const RgbdScan& scan) {
  std::vector<PlannedMessage> files;
  if (scan.layout == ScanLayout::kTum) {
    if (fs::exists(dir / kCameraJsonName)) files.push_back(FileMessage(std::string(kCameraJsonName)));
    if (fs::exists(dir / kTumGroundTruthName)) files.push_back(FileMessage(std::string(kTumGroundTruthName)));
    return files;
  }
  ScanCameraConfig config{scan.camera, scan.depth_scale, std::nullopt};
  files.push_back(FileMessage(std::string(kCameraJsonName), FormatCameraJson(config)));
  if (!scan.trajectory.empty()) {
    files.push_back(FileMessage(std::string(kTumGroundTruthName), FormatTumTrajectory(scan.trajectory)));
  }
  return files;
}

}  // namespace

absl::StatusOr<std::unique_ptr<CaptureSource>> OpenScanFolderSource(const fs::path& dir) {
  A3D_ASSIGN_OR_RETURN(RgbdScan scan, ReadScan(dir));
  if (scan.rgb.empty() || scan.depth.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(dir.string(), ": the scan has ", scan.rgb.size(),
                                                   " colour and ", scan.depth.size(),
                                                   " depth images; both are needed"));
  }
  for (const TimedFile& image : scan.rgb) A3D_RETURN_IF_ERROR(EncodingOf(image.path).status());
  if (scan.hd) {
    for (const TimedFile& image : scan.hd->images) A3D_RETURN_IF_ERROR(EncodingOf(image.path).status());
  }
  std::vector<PlannedMessage> plan = PlanFiles(dir, scan);
  std::vector<PlannedMessage> images = PlanImages(scan);
  for (PlannedMessage& file : plan) file.timestamp_ns = images.front().timestamp_ns;
  plan.insert(plan.end(), images.begin(), images.end());
  return std::unique_ptr<CaptureSource>(new ScanFolderSource(dir, std::move(scan), std::move(plan)));
}

}  // namespace a3d::client
