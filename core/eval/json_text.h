#pragma once
// Parsed JSON text that phrases errors with the file, the line of the offending key and
// the key path ("aoi_stats.json:12: 'participants.p01.rois.3.dwell_count': expected an
// integer, found string \"2\""). nlohmann keeps no positions, so the line is found by
// searching the text for the keys of the path in order (a heuristic that is right for the
// files we write; 0 = omitted when not found).

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace a3d {

// Keys from the root; array indices are written "[k]" ({"rois", "[3]", "id"} prints as
// rois[3].id).
using JsonKeyPath = std::vector<std::string>;

inline JsonKeyPath AppendKey(JsonKeyPath path, std::string key) {
  path.push_back(std::move(key));
  return path;
}

class JsonText {
 public:
  // InvalidArgument "<source>:<line>: not valid JSON: ..." on a syntax error.
  static absl::StatusOr<JsonText> Parse(std::string_view text, std::string_view source_name);

  const nlohmann::json& root() const { return root_; }
  const std::string& source_name() const { return source_name_; }

  // "<source>:<line>" of the key at `path`, or "<source>" when not found.
  std::string Where(const JsonKeyPath& path) const;
  absl::Status Error(const JsonKeyPath& path, std::string_view message) const;
  // "expected <expected>, found <type> <value>".
  absl::Status TypeError(const JsonKeyPath& path, std::string_view expected,
                         const nlohmann::json& value) const;

 private:
  std::string text_;
  std::string source_name_;
  nlohmann::json root_;
};

}  // namespace a3d
