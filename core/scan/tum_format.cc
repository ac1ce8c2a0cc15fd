#include "core/scan/tum_format.h"

#include <algorithm>
#include <array>
#include <functional>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "core/geometry/pose_conventions.h"
#include "core/scan/association.h"
#include "core/scan/camera_json.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

constexpr std::string_view kFileListFormat = "timestamp filename";
constexpr std::string_view kTrajectoryFormat = "timestamp tx ty tz qx qy qz qw";
constexpr std::array<std::string_view, 7> kPoseFieldNames = {"tx", "ty", "tz", "qx",
                                                             "qy", "qz", "qw"};

absl::StatusOr<int64_t> ParseTimestampField(std::string_view source, const TextLine& line) {
  std::optional<int64_t> timestamp_ns = ParseSecondsToNs(line.fields[0]);
  if (!timestamp_ns) {
    return absl::InvalidArgumentError(absl::StrCat(WhereLine(source, line), ": timestamp '",
                                                   ToAbsl(line.fields[0]),
                                                   "' is not a number of seconds"));
  }
  return *timestamp_ns;
}

using RowHandler = std::function<absl::Status(const TextLine& line, int64_t timestamp_ns)>;

// The walk every TUM list shares: skip the optional header, check the field count and that
// timestamps strictly increase, then hand each row to `on_row`. Extra fields are an error
// rather than ignored: a filename with a space would otherwise be silently truncated.
absl::Status ForEachTumRow(std::string_view content, std::string_view source,
                           std::string_view format, const RowHandler& on_row) {
  const size_t field_count = std::count(format.begin(), format.end(), ' ') + 1;
  const std::vector<TextLine> lines = SplitTextLines(content, '#');
  const TextLine* previous = nullptr;
  int64_t previous_ns = 0;
  for (size_t i = 0; i < lines.size(); ++i) {
    const TextLine& line = lines[i];
    if (i == 0 && line.fields[0] == "timestamp") continue;  // uncommented header
    if (line.fields.size() != field_count) {
      return absl::InvalidArgumentError(
          absl::StrCat(WhereLine(source, line), ": expected '", ToAbsl(format), "' (", field_count,
                       " fields), found ", line.fields.size(), ": ", QuoteLine(line)));
    }
    A3D_ASSIGN_OR_RETURN(const int64_t timestamp_ns, ParseTimestampField(source, line));
    if (previous != nullptr && timestamp_ns <= previous_ns) {
      return absl::InvalidArgumentError(
          absl::StrCat(WhereLine(source, line), ": timestamp ", ToAbsl(line.fields[0]),
                       " is not after the previous ", ToAbsl(previous->fields[0]), " (line ",
                       previous->line_number, "); timestamps must strictly increase"));
    }
    A3D_RETURN_IF_ERROR(on_row(line, timestamp_ns));
    previous = &line;
    previous_ns = timestamp_ns;
  }
  return absl::OkStatus();
}

absl::Status CheckWritablePath(std::string_view list, const TimedFile& file) {
  if (file.path.empty() || file.path.find_first_of(" \t\r\n") != std::string::npos) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(list), ": image path '", file.path,
                                                   "' is empty or contains whitespace, which the ",
                                                   "'timestamp filename' format cannot represent"));
  }
  return absl::OkStatus();
}

absl::Status WriteTumFileList(const fs::path& path, const std::vector<TimedFile>& files,
                              std::string_view description) {
  for (const TimedFile& file : files) {
    A3D_RETURN_IF_ERROR(CheckWritablePath(path.filename().string(), file));
  }
  return WriteFileAtomically(path, FormatTumFileList(files, description));
}

ScanCameraConfig CameraConfigOf(const RgbdScan& scan) {
  ScanCameraConfig config{scan.camera, scan.depth_scale, std::nullopt};
  if (scan.hd)
    config.hd = HdCameraConfig{scan.hd->camera, scan.hd->rgb_from_hd, scan.hd->image_list};
  return config;
}

}  // namespace

absl::StatusOr<std::vector<TimedFile>> ParseTumFileList(std::string_view content,
                                                        std::string_view source_name) {
  std::vector<TimedFile> files;
  A3D_RETURN_IF_ERROR(ForEachTumRow(content, source_name, kFileListFormat,
                                    [&](const TextLine& line, int64_t timestamp_ns) {
                                      files.push_back({timestamp_ns, std::string(line.fields[1])});
                                      return absl::OkStatus();
                                    }));
  return files;
}

absl::StatusOr<std::vector<TimedFile>> ReadTumFileList(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  return ParseTumFileList(content, path.string());
}

std::string FormatTumFileList(const std::vector<TimedFile>& files, std::string_view description) {
  std::string text = absl::StrCat("# ", ToAbsl(description), "\n# written by Attention3D\n# ",
                                  ToAbsl(kFileListFormat), "\n");
  for (const TimedFile& file : files) {
    absl::StrAppend(&text, FormatNsAsSeconds(file.timestamp_ns), " ", file.path, "\n");
  }
  return text;
}

absl::StatusOr<Rigid3d> ParseTumPoseFields(const TextLine& line, size_t first,
                                           std::string_view where) {
  std::array<double, 7> values{};
  for (size_t k = 0; k < values.size(); ++k) {
    const std::optional<double> value = ParseDouble(line.fields[first + k]);
    if (!value) {
      return absl::InvalidArgumentError(
          absl::StrCat(ToAbsl(where), ": field '", ToAbsl(kPoseFieldNames[k]), "': '",
                       ToAbsl(line.fields[first + k]), "' is not a number"));
    }
    values[k] = *value;
  }
  absl::StatusOr<Rigid3d> pose = RigidFromTum(values);
  if (!pose.ok()) return Annotate(pose.status(), where);
  return pose;
}

absl::StatusOr<std::vector<TimedPose>> ParseTumTrajectory(std::string_view content,
                                                          std::string_view source_name) {
  std::vector<TimedPose> poses;
  A3D_RETURN_IF_ERROR(ForEachTumRow(
      content, source_name, kTrajectoryFormat,
      [&](const TextLine& line, int64_t timestamp_ns) -> absl::Status {
        A3D_ASSIGN_OR_RETURN(Rigid3d world_from_camera,
                             ParseTumPoseFields(line, 1, WhereLine(source_name, line)));
        poses.push_back({timestamp_ns, world_from_camera});
        return absl::OkStatus();
      }));
  return poses;
}

absl::StatusOr<std::vector<TimedPose>> ReadTumTrajectory(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  return ParseTumTrajectory(content, path.string());
}

std::string FormatTumTrajectory(const std::vector<TimedPose>& poses) {
  std::string text = absl::StrCat("# trajectory, world_from_camera (metres)\n",
                                  "# written by Attention3D\n# ", ToAbsl(kTrajectoryFormat), "\n");
  for (const TimedPose& pose : poses) {
    absl::StrAppend(&text, FormatNsAsSeconds(pose.timestamp_ns));
    for (double value : RigidToTum(pose.world_from_camera)) {
      absl::StrAppend(&text, " ", FormatDoubleExact(value));
    }
    absl::StrAppend(&text, "\n");
  }
  return text;
}

absl::StatusOr<RgbdScan> ReadTumScan(const fs::path& dir, const ScanReadOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  RgbdScan scan;
  scan.root = dir;
  scan.layout = ScanLayout::kTum;
  A3D_ASSIGN_OR_RETURN(scan.rgb, ReadTumFileList(dir / kTumRgbListName));
  A3D_ASSIGN_OR_RETURN(scan.depth, ReadTumFileList(dir / kTumDepthListName));
  A3D_RETURN_IF_ERROR(LoadScanCamera(
      dir, {KinectDefaultCamera(), 5000.0, "Kinect default: 640x480, f=525"}, &scan));
  const fs::path groundtruth = dir / kTumGroundTruthName;
  if (fs::exists(groundtruth)) {
    A3D_ASSIGN_OR_RETURN(scan.trajectory, ReadTumTrajectory(groundtruth));
    scan.trajectory_source = std::string(kTumGroundTruthName);
  }
  scan.max_association_difference_ns = options.max_association_difference_ns;
  scan.frames = AssociateNearest(scan.rgb, scan.depth, options.max_association_difference_ns);
  return scan;
}

absl::Status WriteTumScan(const RgbdScan& scan, const fs::path& dir) {
  A3D_RETURN_IF_ERROR(Annotate(scan.camera.Validate(), "WriteTumScan: camera"));
  std::error_code error;
  fs::create_directories(dir, error);
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat(dir.string(), ": cannot create directory: ", error.message()));
  }
  A3D_RETURN_IF_ERROR(WriteTumFileList(dir / kTumRgbListName, scan.rgb, "color images"));
  A3D_RETURN_IF_ERROR(WriteTumFileList(dir / kTumDepthListName, scan.depth, "depth maps"));
  if (scan.hd) {
    A3D_RETURN_IF_ERROR(
        WriteTumFileList(dir / scan.hd->image_list, scan.hd->images, "HD color images"));
  }
  A3D_RETURN_IF_ERROR(
      WriteFileAtomically(dir / kCameraJsonName, FormatCameraJson(CameraConfigOf(scan))));
  if (!scan.trajectory.empty()) {
    A3D_RETURN_IF_ERROR(
        WriteFileAtomically(dir / kTumGroundTruthName, FormatTumTrajectory(scan.trajectory)));
  }
  return absl::OkStatus();
}

}  // namespace a3d
