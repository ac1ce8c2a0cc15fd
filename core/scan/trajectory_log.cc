#include "core/scan/trajectory_log.h"

#include <cmath>

#include <Eigen/Dense>

#include "absl/strings/str_cat.h"
#include "core/scan/scan_text.h"
#include "core/util/delimited_text.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace {

constexpr size_t kLinesPerPose = 5;  // metadata + 4 matrix rows
constexpr double kLastRowTolerance = 1e-6;

absl::StatusOr<int64_t> ParseMetadata(std::string_view source, const TextLine& line) {
  std::optional<int64_t> ids[3];
  if (line.fields.size() == 3) {
    for (int k = 0; k < 3; ++k) ids[k] = ParseInt(line.fields[k]);
  }
  if (!ids[0] || !ids[1] || !ids[2]) {
    return absl::InvalidArgumentError(absl::StrCat(
        WhereLine(source, line), ": expected a metadata line 'id id next' (3 integers), found ",
        QuoteLine(line)));
  }
  if (*ids[0] < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(WhereLine(source, line), ": frame id ", *ids[0], " is negative"));
  }
  return *ids[0];
}

absl::Status ParseMatrixRow(std::string_view source, const TextLine& line, int64_t frame_id,
                            int row, Eigen::Matrix4d* matrix) {
  const std::string where =
      absl::StrCat(WhereLine(source, line), ": frame ", frame_id, ": matrix row ", row + 1);
  if (line.fields.size() != 4) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": expected 4 numbers, found ",
                                                   line.fields.size(), ": ", QuoteLine(line),
                                                   " (incomplete matrix?)"));
  }
  for (int col = 0; col < 4; ++col) {
    const std::optional<double> value = ParseDouble(line.fields[col]);
    if (!value || !std::isfinite(*value)) {
      return absl::InvalidArgumentError(absl::StrCat(where, ", column ", col + 1, ": '",
                                                     ToAbsl(line.fields[col]),
                                                     "' is not a finite number"));
    }
    (*matrix)(row, col) = *value;
  }
  return absl::OkStatus();
}

// `rows` are the 4 matrix lines, for messages.
absl::Status ValidateMatrix(std::string_view source, const TextLine* rows, int64_t frame_id,
                            const Eigen::Matrix4d& matrix) {
  const Eigen::Vector4d last_row = matrix.row(3).transpose();
  if ((last_row - Eigen::Vector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > kLastRowTolerance) {
    return absl::InvalidArgumentError(absl::StrCat(WhereLine(source, rows[3]), ": frame ", frame_id,
                                                   ": last matrix row must be 0 0 0 1, found ",
                                                   QuoteLine(rows[3])));
  }
  const Eigen::Matrix3d rotation = matrix.topLeftCorner<3, 3>();
  const double error =
      (rotation.transpose() * rotation - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const std::string where = absl::StrCat(ToAbsl(source), ":", rows[0].line_number, "-",
                                         rows[2].line_number, ": frame ", frame_id);
  if (error > kRotationOrthonormalTolerance) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": rotation is not orthonormal (max |R^T R - I| = ", error,
                     ", tolerance ", kRotationOrthonormalTolerance, ")"));
  }
  if (rotation.determinant() < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        where, ": rotation is a reflection (determinant ", rotation.determinant(), ")"));
  }
  return absl::OkStatus();
}

// One pose from lines[first] (metadata) and the 4 lines after it.
absl::StatusOr<LogPose> ParsePose(std::string_view source, const std::vector<TextLine>& lines,
                                  size_t first) {
  A3D_ASSIGN_OR_RETURN(const int64_t frame_id, ParseMetadata(source, lines[first]));
  const size_t rows_present = std::min(lines.size() - first - 1, kLinesPerPose - 1);
  if (rows_present < kLinesPerPose - 1) {
    return absl::InvalidArgumentError(
        absl::StrCat(WhereLine(source, lines[first + rows_present]), ": frame ", frame_id,
                     ": incomplete matrix, the file ends after ", rows_present, " of 4 rows"));
  }
  Eigen::Matrix4d matrix;
  for (int row = 0; row < 4; ++row) {
    A3D_RETURN_IF_ERROR(ParseMatrixRow(source, lines[first + 1 + row], frame_id, row, &matrix));
  }
  A3D_RETURN_IF_ERROR(ValidateMatrix(source, &lines[first + 1], frame_id, matrix));
  return LogPose{frame_id, Rigid3d::FromMatrix(matrix)};
}

}  // namespace

absl::StatusOr<std::vector<LogPose>> ParseTrajectoryLog(std::string_view content,
                                                        std::string_view source_name) {
  const std::vector<TextLine> lines = SplitTextLines(content, '#');
  if (lines.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(source_name), ": contains no poses"));
  }
  std::vector<LogPose> poses;
  for (size_t first = 0; first < lines.size(); first += kLinesPerPose) {
    A3D_ASSIGN_OR_RETURN(LogPose pose, ParsePose(source_name, lines, first));
    poses.push_back(pose);
  }
  return poses;
}

absl::StatusOr<std::vector<LogPose>> ReadTrajectoryLog(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  return ParseTrajectoryLog(content, path.string());
}

std::string FormatTrajectoryLog(const std::vector<LogPose>& poses) {
  std::string text;
  for (const LogPose& pose : poses) {
    absl::StrAppend(&text, pose.frame_id, " ", pose.frame_id, " ", pose.frame_id + 1, "\n");
    const Eigen::Matrix4d matrix = pose.world_from_camera.ToMatrix();
    for (int row = 0; row < 4; ++row) {
      for (int col = 0; col < 4; ++col) {
        absl::StrAppend(&text, col == 0 ? "" : " ", FormatDoubleExact(matrix(row, col)));
      }
      absl::StrAppend(&text, "\n");
    }
  }
  return text;
}

absl::Status WriteTrajectoryLog(const std::filesystem::path& path,
                                const std::vector<LogPose>& poses) {
  return WriteFileAtomically(path, FormatTrajectoryLog(poses));
}

}  // namespace a3d
