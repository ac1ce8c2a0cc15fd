#include "core/util/delimited_text.h"

#include <charconv>
#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d {
namespace {

char DetectDelimiter(std::string_view header) {
  for (char candidate : {'\t', ',', ';'}) {
    if (header.find(candidate) != std::string_view::npos) return candidate;
  }
  return ' ';
}

// Splits one line. Commas inside double quotes do not split (CSV quoting); quotes are removed.
std::vector<std::string> SplitLine(absl::string_view line, char delimiter) {
  std::vector<std::string> fields;
  if (delimiter == ' ') {
    for (absl::string_view part : absl::StrSplit(line, absl::ByAnyChar(" \t"), absl::SkipEmpty())) {
      fields.emplace_back(part);
    }
    return fields;
  }
  std::string current;
  bool in_quotes = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (c == '"') {
      if (in_quotes && i + 1 < line.size() && line[i + 1] == '"') {
        current.push_back('"');
        ++i;
      } else {
        in_quotes = !in_quotes;
      }
    } else if (c == delimiter && !in_quotes) {
      fields.push_back(std::string(absl::StripAsciiWhitespace(current)));
      current.clear();
    } else {
      current.push_back(c);
    }
  }
  fields.push_back(std::string(absl::StripAsciiWhitespace(current)));
  return fields;
}

}  // namespace

std::optional<double> ParseDouble(std::string_view input) {
  const absl::string_view text = absl::StripAsciiWhitespace(ToAbsl(input));
  if (text.empty()) return std::nullopt;
  double value = 0;
  if (!absl::SimpleAtod(text, &value)) return std::nullopt;
  return value;
}

std::optional<int64_t> ParseInt(std::string_view input) {
  const absl::string_view text = absl::StripAsciiWhitespace(ToAbsl(input));
  int64_t value = 0;
  if (text.empty() || !absl::SimpleAtoi(text, &value)) return std::nullopt;
  return value;
}

absl::StatusOr<DelimitedTable> DelimitedTable::Parse(std::string_view content,
                                                     std::string source_name,
                                                     const DelimitedTextOptions& options) {
  DelimitedTable table;
  table.source_name_ = std::move(source_name);
  char delimiter = options.delimiter;
  bool header_pending = options.has_header;
  int line_number = 0;
  size_t expected_fields = 0;
  for (absl::string_view raw_line : absl::StrSplit(ToAbsl(content), '\n')) {
    ++line_number;
    absl::string_view line = absl::StripTrailingAsciiWhitespace(raw_line);
    if (line_number == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);  // BOM
    if (absl::StripAsciiWhitespace(line).empty()) continue;
    if (options.comment != '\0' && absl::StripLeadingAsciiWhitespace(line)[0] == options.comment) {
      continue;
    }
    if (delimiter == 0) delimiter = DetectDelimiter(ToStd(line));
    std::vector<std::string> fields = SplitLine(line, delimiter);
    if (header_pending) {
      table.columns_ = std::move(fields);
      expected_fields = table.columns_.size();
      header_pending = false;
      continue;
    }
    if (table.columns_.empty()) {
      for (size_t i = 0; i < fields.size(); ++i) table.columns_.push_back(std::to_string(i));
      expected_fields = fields.size();
    }
    if (fields.size() < expected_fields) {
      return absl::InvalidArgumentError(absl::StrCat(
          table.source_name_, ":", line_number, ": expected ", expected_fields,
          " fields, found ", fields.size(), " (missing column '",
          table.columns_[fields.size()], "')"));
    }
    table.rows_.push_back(Row{line_number, std::move(fields)});
  }
  if (header_pending) {
    return absl::InvalidArgumentError(absl::StrCat(table.source_name_, ": empty, no header line"));
  }
  return table;
}

absl::StatusOr<DelimitedTable> DelimitedTable::Read(const std::filesystem::path& path,
                                                    const DelimitedTextOptions& options) {
  A3D_ASSIGN_OR_RETURN(std::string content, ReadFileToString(path));
  return Parse(content, path.string(), options);
}

std::optional<int> DelimitedTable::FindColumn(std::string_view name) const {
  for (size_t i = 0; i < columns_.size(); ++i) {
    if (columns_[i] == name) return static_cast<int>(i);
  }
  return std::nullopt;
}

absl::StatusOr<int> DelimitedTable::RequireColumn(std::string_view name) const {
  return RequireAnyColumn({name});
}

absl::StatusOr<int> DelimitedTable::RequireAnyColumn(
    const std::vector<std::string_view>& names) const {
  std::vector<std::string> wanted;
  for (std::string_view name : names) {
    if (auto index = FindColumn(name)) return *index;
    wanted.emplace_back(name);
  }
  return absl::InvalidArgumentError(absl::StrCat(
      source_name_, ": missing column '", absl::StrJoin(wanted, "' or '"),
      "' (columns present: ", absl::StrJoin(columns_, ", "), ")"));
}

std::string DelimitedTable::Where(const Row& row) const {
  return absl::StrCat(source_name_, ":", row.line_number);
}

absl::StatusOr<std::string_view> DelimitedTable::GetString(const Row& row, int column) const {
  if (column < 0 || static_cast<size_t>(column) >= row.fields.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(Where(row), ": no field for column ", column));
  }
  return std::string_view(row.fields[column]);
}

absl::StatusOr<double> DelimitedTable::GetDouble(const Row& row, int column) const {
  A3D_ASSIGN_OR_RETURN(std::string_view text, GetString(row, column));
  std::optional<double> value = ParseDouble(text);
  if (!value) {
    return absl::InvalidArgumentError(absl::StrCat(Where(row), ": column '", columns_[column],
                                                   "': '", ToAbsl(text), "' is not a number"));
  }
  return *value;
}

absl::StatusOr<int64_t> DelimitedTable::GetInt(const Row& row, int column) const {
  A3D_ASSIGN_OR_RETURN(std::string_view text, GetString(row, column));
  std::optional<int64_t> value = ParseInt(text);
  if (!value) {
    return absl::InvalidArgumentError(absl::StrCat(Where(row), ": column '", columns_[column],
                                                   "': '", ToAbsl(text), "' is not an integer"));
  }
  return *value;
}

}  // namespace a3d
