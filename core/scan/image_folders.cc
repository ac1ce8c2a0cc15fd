#include "core/scan/image_folders.h"

#include <algorithm>
#include <map>
#include <system_error>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "core/scan/association.h"
#include "core/scan/camera_json.h"
#include "core/scan/scan_text.h"
#include "core/scan/trajectory_log.h"
#include "core/scan/tum_format.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;
namespace {

constexpr std::string_view kColourDirs[] = {"image", "color", "rgb"};
constexpr std::string_view kDepthDir = "depth";
constexpr std::string_view kIclPoseName = "pose.txt";
constexpr std::string_view kColourExtensions[] = {".jpg", ".jpeg", ".png"};
constexpr std::string_view kDepthExtensions[] = {".png"};

bool IsDigit(char c) { return c >= '0' && c <= '9'; }

template <size_t N>
bool HasExtension(const fs::path& path, const std::string_view (&extensions)[N]) {
  const std::string extension = absl::AsciiStrToLower(path.extension().string());
  return std::find(std::begin(extensions), std::end(extensions), extension) != std::end(extensions);
}

// Stem -> file name of the images in `dir` with one of `extensions`. Two images with the
// same stem would make the pairing ambiguous, so that is an error.
template <size_t N>
absl::StatusOr<std::map<std::string, std::string>> ListImagesByStem(
    const fs::path& dir, const std::string_view (&extensions)[N]) {
  std::map<std::string, std::string> by_stem;
  std::error_code error;
  for (const fs::directory_entry& entry : fs::directory_iterator(dir, error)) {
    if (!entry.is_regular_file() || !HasExtension(entry.path(), extensions)) continue;
    const std::string name = entry.path().filename().string();
    const auto [it, inserted] = by_stem.emplace(entry.path().stem().string(), name);
    if (!inserted) {
      return absl::InvalidArgumentError(absl::StrCat(dir.string(), ": both ", it->second, " and ",
                                                     name,
                                                     " have the same stem; cannot pair frames"));
    }
  }
  if (error) {
    return absl::PermissionDeniedError(
        absl::StrCat(dir.string(), ": cannot list: ", error.message()));
  }
  return by_stem;
}

// Fills rgb and depth; a stem missing from one folder leaves that frame unpaired.
void AddFilesByStem(const std::map<std::string, std::string>& colour,
                    const std::map<std::string, std::string>& depth, const std::string& colour_dir,
                    RgbdScan* scan) {
  std::vector<std::string> stems;
  for (const auto* images : {&colour, &depth}) {
    for (const auto& [stem, name] : *images) stems.push_back(stem);
  }
  std::sort(stems.begin(), stems.end(), NaturalLess);
  stems.erase(std::unique(stems.begin(), stems.end()), stems.end());
  for (size_t k = 0; k < stems.size(); ++k) {
    const int64_t timestamp_ns = SynthesizedTimestampNs(static_cast<int64_t>(k));
    if (auto it = colour.find(stems[k]); it != colour.end()) {
      scan->rgb.push_back({timestamp_ns, absl::StrCat(colour_dir, "/", it->second)});
    }
    if (auto it = depth.find(stems[k]); it != depth.end()) {
      scan->depth.push_back({timestamp_ns, absl::StrCat(ToAbsl(kDepthDir), "/", it->second)});
    }
  }
}

// ICL-NUIM pose.txt: line k is frame k, "tx ty tz qx qy qz qw", camera-to-world.
absl::StatusOr<std::vector<TimedPose>> ReadIclPoses(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  std::vector<TimedPose> poses;
  for (const TextLine& line : SplitTextLines(content, '#')) {
    const std::string where = WhereLine(path.string(), line);
    if (line.fields.size() != 7) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": expected 'tx ty tz qx qy qz qw' (7 fields), found ",
                       line.fields.size(), ": ", QuoteLine(line)));
    }
    A3D_ASSIGN_OR_RETURN(Rigid3d world_from_camera, ParseTumPoseFields(line, 0, where));
    poses.push_back(
        {SynthesizedTimestampNs(static_cast<int64_t>(poses.size())), world_from_camera});
  }
  return poses;
}

absl::StatusOr<std::vector<TimedPose>> ReadLogPoses(const fs::path& path) {
  A3D_ASSIGN_OR_RETURN(std::vector<LogPose> log, ReadTrajectoryLog(path));
  std::stable_sort(log.begin(), log.end(),
                   [](const LogPose& a, const LogPose& b) { return a.frame_id < b.frame_id; });
  std::vector<TimedPose> poses;
  for (size_t i = 0; i < log.size(); ++i) {
    if (i > 0 && log[i].frame_id == log[i - 1].frame_id) {
      return absl::InvalidArgumentError(
          absl::StrCat(path.string(), ": frame id ", log[i].frame_id, " has two poses"));
    }
    poses.push_back({SynthesizedTimestampNs(log[i].frame_id), log[i].world_from_camera});
  }
  return poses;
}

// The first trajectory file present, in order of preference; none is fine.
absl::Status ReadFolderTrajectory(const fs::path& dir, RgbdScan* scan) {
  for (std::string_view name : {kTrajectoryLogName, std::string_view("open3d_trajectory.log")}) {
    if (!fs::exists(dir / name)) continue;
    A3D_ASSIGN_OR_RETURN(scan->trajectory, ReadLogPoses(dir / name));
    scan->trajectory_source = std::string(name);
    return absl::OkStatus();
  }
  if (fs::exists(dir / kIclPoseName)) {
    A3D_ASSIGN_OR_RETURN(scan->trajectory, ReadIclPoses(dir / kIclPoseName));
    scan->trajectory_source = std::string(kIclPoseName);
  }
  return absl::OkStatus();
}

IntrinsicsDefaults FolderDefaults(const fs::path& dir) {
  if (fs::exists(dir / kIclPoseName)) {
    return {IclNuimDefaultCamera(), 5000.0, "ICL-NUIM default (pose.txt present)"};
  }
  return {KinectDefaultCamera(), 1000.0, "Kinect default: 640x480, f=525, depth in mm"};
}

}  // namespace

int64_t SynthesizedTimestampNs(int64_t frame_index) {
  return frame_index * 1'000'000'000 / kSynthesizedFrameRateHz;
}

bool NaturalLess(std::string_view a, std::string_view b) {
  size_t i = 0, j = 0;
  while (i < a.size() && j < b.size()) {
    if (IsDigit(a[i]) && IsDigit(b[j])) {
      size_t i_end = i, j_end = j;
      while (i_end < a.size() && IsDigit(a[i_end])) ++i_end;
      while (j_end < b.size() && IsDigit(b[j_end])) ++j_end;
      std::string_view x = a.substr(i, i_end - i), y = b.substr(j, j_end - j);
      x.remove_prefix(std::min(x.find_first_not_of('0'), x.size()));
      y.remove_prefix(std::min(y.find_first_not_of('0'), y.size()));
      if (x.size() != y.size()) return x.size() < y.size();
      if (x != y) return x < y;
      i = i_end;
      j = j_end;
    } else {
      if (a[i] != b[j]) return a[i] < b[j];
      ++i;
      ++j;
    }
  }
  if ((a.size() - i) != (b.size() - j)) return (a.size() - i) < (b.size() - j);
  return a < b;  // equal up to leading zeros: any strict order will do
}

std::optional<std::string> FindImageFolderColourDir(const fs::path& dir) {
  if (!fs::is_directory(dir / kDepthDir)) return std::nullopt;
  for (std::string_view name : kColourDirs) {
    if (fs::is_directory(dir / name)) return std::string(name);
  }
  return std::nullopt;
}

absl::StatusOr<RgbdScan> ReadImageFolderScan(const fs::path& dir, const ScanReadOptions& options) {
  A3D_RETURN_IF_ERROR(options.Validate());
  const std::optional<std::string> colour_dir = FindImageFolderColourDir(dir);
  if (!colour_dir) {
    return absl::NotFoundError(absl::StrCat(
        dir.string(), ": not an image-folder scan: needs depth/ and one of image/, color/, rgb/"));
  }
  RgbdScan scan;
  scan.root = dir;
  scan.layout = ScanLayout::kImageFolders;
  scan.timestamps_synthesized = true;
  A3D_ASSIGN_OR_RETURN(const auto colour, ListImagesByStem(dir / *colour_dir, kColourExtensions));
  A3D_ASSIGN_OR_RETURN(const auto depth, ListImagesByStem(dir / kDepthDir, kDepthExtensions));
  AddFilesByStem(colour, depth, *colour_dir, &scan);
  A3D_RETURN_IF_ERROR(LoadScanCamera(dir, FolderDefaults(dir), &scan));
  A3D_RETURN_IF_ERROR(ReadFolderTrajectory(dir, &scan));
  // Paired frames share a synthesised timestamp, so exact association pairs by stem.
  scan.max_association_difference_ns = 0;
  scan.frames = AssociateNearest(scan.rgb, scan.depth, 0);
  return scan;
}

}  // namespace a3d
