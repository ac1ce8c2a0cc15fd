#pragma once
// Reader for delimited text tables (CSV, TSV, whitespace-separated lists) with a header row.
// Every error names the file, the line and the column, e.g.
//   gaze.csv:17: column 'gaze x [px]': 'abc' is not a number

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace a3d {

struct DelimitedTextOptions {
  // 0 = detect from the header line: tab, then comma, then semicolon, else whitespace.
  char delimiter = 0;
  // Lines starting with this are skipped (TUM lists use '#'); '\0' disables comments.
  char comment = '\0';
  // When false the first non-comment line is data and columns are named "0", "1", ...
  bool has_header = true;
};

class DelimitedTable {
 public:
  struct Row {
    int line_number = 0;  // 1-based line in the file
    std::vector<std::string> fields;
  };

  // Parses `content`; `source_name` (usually the file name) prefixes every error.
  static absl::StatusOr<DelimitedTable> Parse(std::string_view content, std::string source_name,
                                              const DelimitedTextOptions& options = {});
  static absl::StatusOr<DelimitedTable> Read(const std::filesystem::path& path,
                                             const DelimitedTextOptions& options = {});

  const std::vector<std::string>& columns() const { return columns_; }
  const std::vector<Row>& rows() const { return rows_; }
  const std::string& source_name() const { return source_name_; }

  std::optional<int> FindColumn(std::string_view name) const;
  // Index of `name`, or InvalidArgument naming the file, the missing column and those present.
  absl::StatusOr<int> RequireColumn(std::string_view name) const;
  // Index of the first of `names` present, or an error listing all of them.
  absl::StatusOr<int> RequireAnyColumn(const std::vector<std::string_view>& names) const;

  // Typed field access; errors name file, line and column. "nan" parses as NaN for doubles.
  absl::StatusOr<double> GetDouble(const Row& row, int column) const;
  absl::StatusOr<int64_t> GetInt(const Row& row, int column) const;
  absl::StatusOr<std::string_view> GetString(const Row& row, int column) const;
  // "file:line" for messages about a row as a whole.
  std::string Where(const Row& row) const;

 private:
  std::string source_name_;
  std::vector<std::string> columns_;
  std::vector<Row> rows_;
};

// Strict number parsing of a whole string (no trailing garbage); "nan"/"inf" accepted.
std::optional<double> ParseDouble(std::string_view text);
std::optional<int64_t> ParseInt(std::string_view text);

}  // namespace a3d
