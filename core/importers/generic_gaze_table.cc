// A generic gaze table (CSV, TSV, ...): a timestamp, normalised gaze x/y, optionally a scene
// frame index and a confidence, e.g. the gazeData_world.tsv of jeffmacinnes/mobileGazeMapping
// (timestamp [ms], frame_idx, confidence, norm_pos_x, norm_pos_y; y origin at the top: its
// preprocessing/pl_preprocessing.py writes 1 - norm_pos_y, "translate y coord to origin in
// top-left", and tobii_preprocessing.py copies Tobii's top-left gp).
// Column names are matched case-insensitively against the variants below.

#include <algorithm>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/importers/importer.h"
#include "core/importers/importer_util.h"
#include "core/util/delimited_text.h"
#include "core/util/logging.h"
#include "core/util/status.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
namespace ii = importer_internal;

const std::vector<std::string_view> kTimestampBases = {"timestamp", "time", "ts"};
const std::vector<std::string_view> kFrameNames = {"frame_idx",   "frame_index",  "frame",
                                                   "world_index", "frame_number", "frame_num"};
const std::vector<std::string_view> kXNames = {"norm_pos_x",       "x_norm",      "gaze_x_norm",
                                               "norm_x",           "gaze_norm_x", "x_normalized",
                                               "gaze_x_normalized"};
const std::vector<std::string_view> kYNames = {"norm_pos_y",       "y_norm",      "gaze_y_norm",
                                               "norm_y",           "gaze_norm_y", "y_normalized",
                                               "gaze_y_normalized"};
const std::vector<std::string_view> kConfidenceNames = {"confidence", "conf"};
// Used when neither the options nor the column name give the unit: both of
// mobileGazeMapping's preprocessing scripts write milliseconds.
constexpr TimestampUnit kDefaultTimestampUnit = TimestampUnit::kMilliseconds;

std::optional<int> FindAnyColumn(const DelimitedTable& table,
                                 const std::vector<std::string_view>& names) {
  for (std::string_view name : names) {
    for (size_t i = 0; i < table.columns().size(); ++i) {
      if (absl::EqualsIgnoreCase(table.columns()[i], ToAbsl(name))) return static_cast<int>(i);
    }
  }
  return std::nullopt;
}

absl::StatusOr<int> RequireAnyColumn(const DelimitedTable& table,
                                     const std::vector<std::string_view>& names) {
  if (std::optional<int> column = FindAnyColumn(table, names)) return *column;
  return table.RequireAnyColumn(names);  // the error naming the variants and the columns present
}

// The unit a suffix names: "" (none), "s", "ms", "us"/"µs", "ns"; nullopt for anything else.
std::optional<std::optional<TimestampUnit>> UnitFromSuffix(std::string_view suffix) {
  std::string core;
  for (char c : absl::AsciiStrToLower(ToAbsl(suffix))) {
    if (c != '_' && c != '[' && c != ']' && c != '(' && c != ')' && c != ' ') core.push_back(c);
  }
  if (core.empty()) return std::optional<TimestampUnit>();
  if (core == "s" || core == "sec" || core == "seconds") return TimestampUnit::kSeconds;
  if (core == "ms") return TimestampUnit::kMilliseconds;
  if (core == "us" || core == "\xC2\xB5s") return TimestampUnit::kMicroseconds;
  if (core == "ns") return TimestampUnit::kNanoseconds;
  return std::nullopt;
}

struct TimestampColumn {
  int index = 0;
  std::optional<TimestampUnit> unit_from_name;
};

absl::StatusOr<TimestampColumn> FindTimestampColumn(const DelimitedTable& table) {
  for (std::string_view base : kTimestampBases) {
    for (size_t i = 0; i < table.columns().size(); ++i) {
      const std::string& name = table.columns()[i];
      if (!absl::StartsWithIgnoreCase(name, ToAbsl(base))) continue;
      if (auto unit = UnitFromSuffix(std::string_view(name).substr(base.size()))) {
        return TimestampColumn{static_cast<int>(i), *unit};
      }
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat(table.source_name(),
                   ": missing column 'timestamp' (or time, ts, with an optional unit "
                   "suffix such as _ms, _s, _ns, ' [ms]'; columns present: ",
                   absl::StrJoin(table.columns(), ", "), ")"));
}

struct TableColumns {
  TimestampColumn timestamp;
  TimestampUnit unit = kDefaultTimestampUnit;
  std::string unit_source;  // "options", "column name", "default"
  std::optional<int> frame;
  std::optional<int> confidence;
  int x = 0;
  int y = 0;
};

absl::StatusOr<TableColumns> FindTableColumns(const DelimitedTable& table,
                                              const ImportOptions& options) {
  TableColumns c;
  A3D_ASSIGN_OR_RETURN(c.timestamp, FindTimestampColumn(table));
  A3D_ASSIGN_OR_RETURN(c.x, RequireAnyColumn(table, kXNames));
  A3D_ASSIGN_OR_RETURN(c.y, RequireAnyColumn(table, kYNames));
  c.frame = FindAnyColumn(table, kFrameNames);
  c.confidence = FindAnyColumn(table, kConfidenceNames);
  if (options.timestamp_unit_set) {
    c.unit = options.timestamp_unit;
    c.unit_source = "options";
  } else if (c.timestamp.unit_from_name) {
    c.unit = *c.timestamp.unit_from_name;
    c.unit_source = "column name";
  } else {
    c.unit_source = "default";
  }
  return c;
}

std::string_view UnitName(TimestampUnit unit) {
  switch (unit) {
    case TimestampUnit::kSeconds:
      return "s";
    case TimestampUnit::kMilliseconds:
      return "ms";
    case TimestampUnit::kMicroseconds:
      return "us";
    case TimestampUnit::kNanoseconds:
      return "ns";
  }
  return "?";
}

struct TableGaze {
  std::vector<GazeSample> samples;
  std::map<int64_t, int64_t> first_timestamp_ns_by_frame;
};

absl::Status ReadTableRow(const DelimitedTable& table, const DelimitedTable::Row& row,
                          const TableColumns& c, const ii::SceneGeometry& scene,
                          const ImportOptions& options, ii::MonotonicCheck* time_check,
                          ii::MonotonicCheck* frame_check, TableGaze* gaze) {
  const std::string where = table.Where(row);
  const std::string& time_name = table.columns()[c.timestamp.index];
  A3D_ASSIGN_OR_RETURN(const double t, table.GetDouble(row, c.timestamp.index));
  GazeSample sample;
  A3D_ASSIGN_OR_RETURN(sample.timestamp_ns, ii::TimestampToNs(t, c.unit, where, time_name));
  A3D_RETURN_IF_ERROR(time_check->Check(t, where));
  A3D_ASSIGN_OR_RETURN(const double x, ii::ReadOptionalDouble(table, row, c.x));
  A3D_ASSIGN_OR_RETURN(const double y, ii::ReadOptionalDouble(table, row, c.y));
  if (c.confidence) {
    A3D_ASSIGN_OR_RETURN(const double confidence, table.GetDouble(row, *c.confidence));
    sample.valid = confidence >= options.min_confidence;
    if (sample.valid) {
      A3D_RETURN_IF_ERROR(ii::CheckFinite({x}, where, table.columns()[c.x]));
      A3D_RETURN_IF_ERROR(ii::CheckFinite({y}, where, table.columns()[c.y]));
    }
  } else {
    sample.valid = std::isfinite(x) && std::isfinite(y);  // no validity column: blank = lost
  }
  if (sample.valid) {
    sample.gaze_px = ii::NormalizedToPixel({x, y}, scene.width, scene.height, options.y_origin);
  }
  if (c.frame) {
    A3D_ASSIGN_OR_RETURN(const int64_t frame, table.GetInt(row, *c.frame));
    A3D_RETURN_IF_ERROR(frame_check->Check(static_cast<double>(frame), where));
    if (scene.video && (frame < 0 || frame >= scene.video->frame_count)) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": ", table.columns()[*c.frame], " ",
                                                     frame, " is beyond the scene video's ",
                                                     scene.video->frame_count, " frames"));
    }
    gaze->first_timestamp_ns_by_frame.emplace(frame, sample.timestamp_ns);
  }
  gaze->samples.push_back(std::move(sample));
  return absl::OkStatus();
}

// The scene video beside the table: the only .mp4 there, or one of the usual names.
absl::StatusOr<std::optional<fs::path>> FindTableVideo(const fs::path& file,
                                                       const ImportOptions& options) {
  if (options.video_path) return options.video_path;
  const fs::path dir = fs::absolute(file).parent_path();
  std::vector<fs::path> videos;
  std::error_code error;
  for (const auto& entry : fs::directory_iterator(dir, error)) {
    if (entry.is_regular_file() &&
        absl::EqualsIgnoreCase(entry.path().extension().string(), ".mp4")) {
      videos.push_back(entry.path());
    }
  }
  if (videos.size() == 1) return std::optional<fs::path>(videos.front());
  for (const char* name : {"worldCamera.mp4", "world.mp4", "scenevideo.mp4", "scene.mp4"}) {
    if (fs::exists(dir / name)) return std::optional<fs::path>(dir / name);
  }
  if (videos.empty()) return std::optional<fs::path>();
  return absl::FailedPreconditionError(absl::StrCat(
      dir.string(), ": ", videos.size(), " videos beside ", file.filename().string(),
      " and none has a scene-video name; give the scene video (ImportOptions::video_path)"));
}

// Frame timestamps: from the frame index column when there is one (frame k at its first row),
// else frames at the video's rate with frame 0 at the first gaze sample (an assumption).
absl::StatusOr<std::vector<int64_t>> TableFrameTimestamps(const TableGaze& gaze,
                                                          const ii::SceneGeometry& scene,
                                                          bool has_frame_column,
                                                          const fs::path& file,
                                                          Recording* recording) {
  const int64_t frame_count = scene.video ? scene.video->frame_count : 0;
  const double fps = scene.video ? scene.video->fps : 0.0;
  if (has_frame_column) {
    recording->metadata["scene_frame_timing"] = "first gaze row of each frame index";
    return ii::FrameTimestampsFromReferences(gaze.first_timestamp_ns_by_frame, frame_count, fps,
                                             file.string());
  }
  if (!scene.video || gaze.samples.empty()) return std::vector<int64_t>();
  recording->metadata["scene_frame_timing"] = "assumed: frame 0 at the first gaze row, video fps";
  return ii::FrameTimestampsFromRate(frame_count, fps, gaze.samples.front().timestamp_ns);
}

}  // namespace

absl::StatusOr<Recording> ImportGenericGazeTable(const std::filesystem::path& file,
                                                 const ImportOptions& options) {
  A3D_ASSIGN_OR_RETURN(const DelimitedTable table, DelimitedTable::Read(file));
  A3D_ASSIGN_OR_RETURN(const TableColumns columns, FindTableColumns(table, options));
  A3D_ASSIGN_OR_RETURN(const std::optional<fs::path> video, FindTableVideo(file, options));
  A3D_ASSIGN_OR_RETURN(
      const ii::SceneGeometry scene,
      ii::ResolveSceneGeometry(video, options, std::nullopt, std::nullopt, file.string()));
  TableGaze gaze;
  ii::MonotonicCheck time_check(table.columns()[columns.timestamp.index]);
  ii::MonotonicCheck frame_check(columns.frame ? table.columns()[*columns.frame] : "frame");
  for (const auto& row : table.rows()) {
    A3D_RETURN_IF_ERROR(
        ReadTableRow(table, row, columns, scene, options, &time_check, &frame_check, &gaze));
  }
  Recording recording;
  recording.source_format = "generic_table";
  recording.device = "generic gaze table";
  recording.metadata["timestamp_column"] = table.columns()[columns.timestamp.index];
  recording.metadata["timestamp_unit"] = std::string(UnitName(columns.unit));
  recording.metadata["timestamp_unit_source"] = columns.unit_source;
  recording.metadata["y_origin"] = options.y_origin == NormalizedYOrigin::kTop ? "top" : "bottom";
  A3D_ASSIGN_OR_RETURN(
      recording.scene_video.frame_timestamps_ns,
      TableFrameTimestamps(gaze, scene, columns.frame.has_value(), file, &recording));
  recording.gaze = std::move(gaze.samples);
  ii::AssignSceneCamera(options, std::nullopt, scene, &recording);
  return ii::FinishRecording(scene, file.string(), std::move(recording));
}

}  // namespace a3d
