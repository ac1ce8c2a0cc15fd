#pragma once
// Reading of the JSON files Tobii glasses write (newline-delimited records, small metadata
// documents). Internal to core/importers/; nlohmann::json does not leave this module.
// Every error names the source, the record (1-based line of the decompressed stream) and
// the field, e.g. "livedata.json.gz: record 118: invalid JSON: ..." or
// "gazedata.gz: record 5: field data.gaze2d: expected 2 numbers".

#include <Eigen/Core>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace a3d::importer_internal {

using Json = nlohmann::json;

// Calls `visit(where, record)` for every non-blank line, `where` being
// "<source>: record <n>". A line that is not JSON is an InvalidArgument error. Bare NaN,
// Infinity and -Infinity tokens (written by Python's json module) are read as null, which
// the number readers below return as NaN. nlohmann exceptions thrown by `visit` are caught
// and reported with `where`.
absl::Status ForEachJsonLine(
    absl::string_view content, absl::string_view source,
    const std::function<absl::Status(const std::string& where, const Json& record)>& visit);

// A whole JSON document (recording.json, recording.g3, ...); errors name `source`.
absl::StatusOr<Json> ParseJsonDocument(absl::string_view content, absl::string_view source);
absl::StatusOr<Json> ReadJsonFile(const std::filesystem::path& path);

// The member `key` of `object`, or nullptr when `object` is not an object or lacks it.
const Json* FindMember(const Json& object, absl::string_view key);
// The member `key`, or InvalidArgument "<where>: missing field <key>".
absl::StatusOr<const Json*> RequireMember(const Json& object, absl::string_view key,
                                          absl::string_view where);
// The string member `key`, or "" when absent or not a string.
std::string StringMember(const Json& object, absl::string_view key);

// A scalar as metadata text: strings as they are, numbers and booleans as JSON, "" for
// null or a missing member (nullptr).
std::string ScalarText(const Json* value);

// A number; null reads as NaN. Errors: "<where>: field <field>: expected a number".
absl::StatusOr<double> ReadNumber(const Json& value, absl::string_view where,
                                  absl::string_view field);
// An integer (a float with an integral value is accepted).
absl::StatusOr<int64_t> ReadInteger(const Json& value, absl::string_view where,
                                    absl::string_view field);
// An array of exactly `count` numbers (null elements read as NaN).
absl::StatusOr<Eigen::VectorXd> ReadNumbers(const Json& value, int count, absl::string_view where,
                                            absl::string_view field);
// The member `key` of `object` as above; "missing field" errors when absent.
absl::StatusOr<double> ReadNumberMember(const Json& object, absl::string_view key,
                                        absl::string_view where,
                                        absl::string_view field_prefix = "");
absl::StatusOr<int64_t> ReadIntegerMember(const Json& object, absl::string_view key,
                                          absl::string_view where);
absl::StatusOr<Eigen::VectorXd> ReadNumbersMember(const Json& object, absl::string_view key,
                                                  int count, absl::string_view where,
                                                  absl::string_view field_prefix = "");

}  // namespace a3d::importer_internal
