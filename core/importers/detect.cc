#include "core/importers/detect.h"

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/capture/recording_io.h"

namespace a3d {
namespace fs = std::filesystem;

namespace {

bool HasFile(const fs::path& dir, const char* name) { return fs::exists(dir / name); }

bool HasTobiiG2Segments(const fs::path& dir) {
  if (!fs::is_directory(dir / "segments")) return false;
  for (const auto& entry : fs::directory_iterator(dir / "segments")) {
    if (fs::exists(entry.path() / "livedata.json.gz")) return true;
  }
  return false;
}

std::string DetectFileFormat(const fs::path& file) {
  const std::string name = file.filename().string();
  if (name == "livedata.json.gz") return "tobii_g2";
  if (name == "gaze_positions.csv") return "pupil_core";
  const std::string ext = file.extension().string();
  if (ext == ".tsv" || ext == ".csv" || ext == ".txt") return "generic_table";
  return "";
}

std::string DetectDirectoryFormat(const fs::path& dir) {
  if (IsNeutralRecording(dir)) return "neutral";
  if (HasFile(dir, "info.json") && (HasFile(dir, "gaze_200hz.raw") || HasFile(dir, "gaze ps1.raw"))) return "neon";
  if (HasFile(dir, "gaze.csv") && HasFile(dir, "world_timestamps.csv")) return "pupil_cloud";
  if (HasFile(dir, "gaze_positions.csv")) return "pupil_core";
  if (HasFile(dir, "livedata.json.gz") || HasTobiiG2Segments(dir)) return "tobii_g2";
  if (HasFile(dir, "gazedata.gz")) return "tobii_g3";
  return "";
}

}  // namespace

const std::vector<std::string>& RecordingFormatNames() {
  static const std::vector<std::string> kNames = {"neutral",    "neon",     "pupil_cloud",  "pupil_core",
                                                  "tobii_g2",   "tobii_g3", "generic_table"};
  return kNames;
}

absl::StatusOr<std::string> DetectRecordingFormat(const fs::path& path) {
  if (!fs::exists(path)) return absl::NotFoundError(absl::StrCat(path.string(), ": no such file or directory"));
  const std::string format = fs::is_directory(path) ? DetectDirectoryFormat(path) : DetectFileFormat(path);
  if (!format.empty()) return format;
  return absl::NotFoundError(absl::StrCat(
      path.string(), ": not a recognised recording. Looked for recording.json (neutral), info.json + "
      "gaze ps1.raw (Neon native), gaze.csv + world_timestamps.csv (Pupil Cloud), gaze_positions.csv "
      "(Pupil Core), livedata.json.gz or segments/*/livedata.json.gz (Tobii Glasses 2), gazedata.gz "
      "(Tobii Glasses 3), or a .tsv/.csv gaze table"));
}

absl::StatusOr<Recording> ImportRecording(const fs::path& path, const std::string& requested,
                                          const ImportOptions& options) {
  std::string format = requested;
  if (format.empty() || format == "auto") {
    absl::StatusOr<std::string> detected = DetectRecordingFormat(path);
    if (!detected.ok()) return detected.status();
    format = *detected;
  }
  if (format == "neutral") return ReadNeutralRecording(path);
  if (format == "neon") return ImportNeonNative(path, options);
  if (format == "pupil_cloud") return ImportPupilCloudCsv(path, options);
  if (format == "pupil_core") return ImportPupilCoreExport(path, options);
  if (format == "tobii_g2") return ImportTobiiGlasses2(path, options);
  if (format == "tobii_g3") return ImportTobiiGlasses3(path, options);
  if (format == "generic_table") return ImportGenericGazeTable(path, options);
  return absl::InvalidArgumentError(absl::StrCat("unknown recording format '", format,
                                                 "' (known: auto, ", absl::StrJoin(RecordingFormatNames(), ", "), ")"));
}

}  // namespace a3d
