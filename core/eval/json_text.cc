#include "core/eval/json_text.h"

#include "absl/strings/str_cat.h"
#include "core/util/status.h"
#include "core/util/text_position.h"

namespace a3d {
namespace {

std::string JoinPath(const JsonKeyPath& path) {
  std::string joined;
  for (const std::string& key : path) {
    if (!joined.empty() && key.front() != '[') joined += '.';
    joined += key;
  }
  return joined;
}

}  // namespace

absl::StatusOr<JsonText> JsonText::Parse(std::string_view text, std::string_view source_name) {
  JsonText parsed;
  parsed.text_ = std::string(text);
  parsed.source_name_ = std::string(source_name);
  try {
    parsed.root_ = nlohmann::json::parse(parsed.text_);
  } catch (const nlohmann::json::parse_error& error) {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(source_name), ":", LineOfOffset(text, error.byte),
                     ": not valid JSON: ", error.what()));
  }
  return parsed;
}

std::string JsonText::Where(const JsonKeyPath& path) const {
  const int line = LineOfJsonKey(text_, path);
  return line > 0 ? absl::StrCat(source_name_, ":", line) : source_name_;
}

absl::Status JsonText::Error(const JsonKeyPath& path, std::string_view message) const {
  if (path.empty()) return absl::InvalidArgumentError(absl::StrCat(Where(path), ": ", ToAbsl(message)));
  return absl::InvalidArgumentError(
      absl::StrCat(Where(path), ": '", JoinPath(path), "': ", ToAbsl(message)));
}

absl::Status JsonText::TypeError(const JsonKeyPath& path, std::string_view expected,
                                 const nlohmann::json& value) const {
  constexpr size_t kMaxShown = 60;  // a whole object would drown the message
  std::string shown = value.dump();
  if (shown.size() > kMaxShown) shown = shown.substr(0, kMaxShown) + "...";
  return Error(path, absl::StrCat("expected ", ToAbsl(expected), ", found ", value.type_name(),
                                  " ", shown));
}

}  // namespace a3d
