#include "core/importers/json_records.h"

#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

namespace a3d::importer_internal {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Replaces the non-standard number tokens NaN, Infinity, -Infinity outside strings by null.
std::string NullifyNonFiniteTokens(absl::string_view line) {
  std::string out;
  out.reserve(line.size());
  bool in_string = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (in_string) {
      out.push_back(c);
      if (c == '\\' && i + 1 < line.size()) out.push_back(line[++i]);
      if (c == '"') in_string = false;
      continue;
    }
    if (c == '"') in_string = true;
    bool replaced = false;
    for (absl::string_view token : {"NaN", "Infinity", "-Infinity"}) {
      if (line.substr(i, token.size()) == token) {
        out += "null";
        i += token.size() - 1;
        replaced = true;
        break;
      }
    }
    if (!replaced) out.push_back(c);
  }
  return out;
}

absl::StatusOr<Json> ParseLine(absl::string_view line, absl::string_view where) {
  try {
    return Json::parse(line);
  } catch (const Json::parse_error& first_error) {
    const std::string sanitised = NullifyNonFiniteTokens(line);
    if (sanitised != line) {
      Json retry = Json::parse(sanitised, nullptr, /*allow_exceptions=*/false);
      if (!retry.is_discarded()) return retry;
    }
    return absl::InvalidArgumentError(absl::StrCat(where, ": invalid JSON: ", first_error.what()));
  }
}

std::string FieldName(absl::string_view prefix, absl::string_view key) {
  return prefix.empty() ? std::string(key) : absl::StrCat(prefix, ".", key);
}

}  // namespace

absl::Status ForEachJsonLine(
    absl::string_view content, absl::string_view source,
    const std::function<absl::Status(const std::string& where, const Json& record)>& visit) {
  int record_number = 0;
  for (absl::string_view line : absl::StrSplit(content, '\n')) {
    ++record_number;
    line = absl::StripAsciiWhitespace(line);
    if (line.empty()) continue;
    const std::string where = absl::StrCat(source, ": record ", record_number);
    A3D_ASSIGN_OR_RETURN(Json record, ParseLine(line, where));
    if (!record.is_object()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": expected a JSON object"));
    }
    try {
      A3D_RETURN_IF_ERROR(visit(where, record));
    } catch (const Json::exception& error) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": ", error.what()));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Json> ParseJsonDocument(absl::string_view content, absl::string_view source) {
  try {
    return Json::parse(content);
  } catch (const Json::parse_error& error) {
    return absl::InvalidArgumentError(absl::StrCat(source, ": invalid JSON: ", error.what()));
  }
}

absl::StatusOr<Json> ReadJsonFile(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(std::string content, ReadFileToString(path));
  return ParseJsonDocument(content, path.string());
}

const Json* FindMember(const Json& object, absl::string_view key) {
  if (!object.is_object()) return nullptr;
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

absl::StatusOr<const Json*> RequireMember(const Json& object, absl::string_view key,
                                          absl::string_view where) {
  const Json* value = FindMember(object, key);
  if (value == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": missing field ", key));
  }
  return value;
}

std::string StringMember(const Json& object, absl::string_view key) {
  const Json* value = FindMember(object, key);
  return value != nullptr && value->is_string() ? value->get<std::string>() : std::string();
}

std::string ScalarText(const Json* value) {
  if (value == nullptr || value->is_null()) return "";
  return value->is_string() ? value->get<std::string>() : value->dump();
}

absl::StatusOr<double> ReadNumber(const Json& value, absl::string_view where,
                                  absl::string_view field) {
  if (value.is_null()) return kNaN;
  if (!value.is_number()) {
    return absl::InvalidArgumentError(
        absl::StrCat(where, ": field ", field, ": expected a number, found ", value.dump()));
  }
  return value.get<double>();
}

absl::StatusOr<int64_t> ReadInteger(const Json& value, absl::string_view where,
                                    absl::string_view field) {
  if (value.is_number_integer()) return value.get<int64_t>();
  if (value.is_number_float()) {
    const double number = value.get<double>();
    if (std::isfinite(number) && number == std::floor(number) && std::abs(number) < 9.2e18) {
      return static_cast<int64_t>(number);
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat(where, ": field ", field, ": expected an integer, found ", value.dump()));
}

absl::StatusOr<Eigen::VectorXd> ReadNumbers(const Json& value, int count, absl::string_view where,
                                            absl::string_view field) {
  if (!value.is_array() || static_cast<int>(value.size()) != count) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": field ", field, ": expected ", count,
                                                   " numbers, found ", value.dump()));
  }
  Eigen::VectorXd numbers(count);
  for (int i = 0; i < count; ++i) {
    A3D_ASSIGN_OR_RETURN(numbers[i], ReadNumber(value[i], where, field));
  }
  return numbers;
}

absl::StatusOr<double> ReadNumberMember(const Json& object, absl::string_view key,
                                        absl::string_view where, absl::string_view field_prefix) {
  const std::string field = FieldName(field_prefix, key);
  const Json* value = FindMember(object, key);
  if (value == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": missing field ", field));
  }
  return ReadNumber(*value, where, field);
}

absl::StatusOr<int64_t> ReadIntegerMember(const Json& object, absl::string_view key,
                                          absl::string_view where) {
  const Json* value = FindMember(object, key);
  if (value == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": missing field ", key));
  }
  return ReadInteger(*value, where, key);
}

absl::StatusOr<Eigen::VectorXd> ReadNumbersMember(const Json& object, absl::string_view key,
                                                  int count, absl::string_view where,
                                                  absl::string_view field_prefix) {
  const std::string field = FieldName(field_prefix, key);
  const Json* value = FindMember(object, key);
  if (value == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": missing field ", field));
  }
  return ReadNumbers(*value, count, where, field);
}

}  // namespace a3d::importer_internal
