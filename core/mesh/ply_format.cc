#include "core/mesh/ply_format.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cstring>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::ply {
namespace {

struct TypeName {
  const char* name;
  ScalarType type;
};
constexpr TypeName kTypeNames[] = {
    {"char", ScalarType::kInt8},     {"int8", ScalarType::kInt8},
    {"uchar", ScalarType::kUint8},   {"uint8", ScalarType::kUint8},
    {"short", ScalarType::kInt16},   {"int16", ScalarType::kInt16},
    {"ushort", ScalarType::kUint16}, {"uint16", ScalarType::kUint16},
    {"int", ScalarType::kInt32},     {"int32", ScalarType::kInt32},
    {"uint", ScalarType::kUint32},   {"uint32", ScalarType::kUint32},
    {"float", ScalarType::kFloat32}, {"float32", ScalarType::kFloat32},
    {"double", ScalarType::kFloat64}, {"float64", ScalarType::kFloat64},
};

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const size_t start = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

// The header, line by line; tracks the line number for messages.
class HeaderParser {
 public:
  HeaderParser(std::string_view content, std::string_view file_name)
      : content_(content), file_name_(file_name) {}

  absl::StatusOr<Header> Parse();

 private:
  bool NextLine(std::string_view* line);
  absl::Status Error(std::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat(ToAbsl(file_name_), ": PLY header line ",
                                                   line_number_, ": ", ToAbsl(what)));
  }
  absl::Status ParseFormat(const std::vector<std::string_view>& words, Header* header) const;
  absl::Status ParseElement(const std::vector<std::string_view>& words, Header* header) const;
  absl::Status ParseProperty(const std::vector<std::string_view>& words, Header* header) const;
  absl::StatusOr<ScalarType> Type(std::string_view name) const;

  std::string_view content_;
  std::string_view file_name_;
  size_t position_ = 0;
  int line_number_ = 0;
};

bool HeaderParser::NextLine(std::string_view* line) {
  if (position_ >= content_.size()) return false;
  const size_t end = content_.find('\n', position_);
  if (end == std::string_view::npos) return false;  // a header line always ends in '\n'
  *line = content_.substr(position_, end - position_);
  if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
  position_ = end + 1;
  ++line_number_;
  return true;
}

absl::StatusOr<ScalarType> HeaderParser::Type(std::string_view name) const {
  const std::optional<ScalarType> type = ParseScalarType(name);
  if (!type) return Error(absl::StrCat("unknown property type '", ToAbsl(name), "'"));
  return *type;
}

absl::Status HeaderParser::ParseFormat(const std::vector<std::string_view>& words,
                                       Header* header) const {
  if (words.size() != 3) return Error("expected 'format <encoding> 1.0'");
  if (words[1] == "ascii") {
    header->format = Format::kAscii;
  } else if (words[1] == "binary_little_endian") {
    header->format = Format::kBinaryLittleEndian;
  } else if (words[1] == "binary_big_endian") {
    header->format = Format::kBinaryBigEndian;
  } else {
    return Error(absl::StrCat("unknown format '", ToAbsl(words[1]), "'"));
  }
  if (words[2] != "1.0") return Error(absl::StrCat("unsupported PLY version ", ToAbsl(words[2])));
  return absl::OkStatus();
}

absl::Status HeaderParser::ParseElement(const std::vector<std::string_view>& words,
                                        Header* header) const {
  if (words.size() != 3) return Error("expected 'element <name> <count>'");
  Element element;
  element.name = std::string(words[1]);
  const auto [end, error] =
      std::from_chars(words[2].data(), words[2].data() + words[2].size(), element.count);
  if (error != std::errc() || end != words[2].data() + words[2].size() || element.count < 0) {
    return Error(absl::StrCat("element count '", ToAbsl(words[2]), "' is not a count"));
  }
  header->elements.push_back(std::move(element));
  return absl::OkStatus();
}

absl::Status HeaderParser::ParseProperty(const std::vector<std::string_view>& words,
                                         Header* header) const {
  if (header->elements.empty()) return Error("property before any element");
  Property property;
  if (words.size() == 5 && words[1] == "list") {
    property.is_list = true;
    A3D_ASSIGN_OR_RETURN(property.count_type, Type(words[2]));
    if (IsFloatingPoint(property.count_type)) return Error("list count type must be an integer");
    A3D_ASSIGN_OR_RETURN(property.type, Type(words[3]));
    property.name = std::string(words[4]);
  } else if (words.size() == 3 && words[1] != "list") {
    A3D_ASSIGN_OR_RETURN(property.type, Type(words[1]));
    property.name = std::string(words[2]);
  } else {
    return Error("expected 'property <type> <name>' or 'property list <type> <type> <name>'");
  }
  header->elements.back().properties.push_back(std::move(property));
  return absl::OkStatus();
}

absl::StatusOr<Header> HeaderParser::Parse() {
  std::string_view line;
  if (!NextLine(&line) || line != "ply") {
    return absl::InvalidArgumentError(
        absl::StrCat(ToAbsl(file_name_), ": not a PLY file (does not start with 'ply')"));
  }
  Header header;
  bool has_format = false;
  while (NextLine(&line)) {
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty() || words[0] == "comment" || words[0] == "obj_info") continue;
    if (words[0] == "end_header") {
      if (!has_format) return Error("end_header before the format line");
      header.body_offset = position_;
      return header;
    }
    absl::Status status;
    if (words[0] == "format") {
      status = ParseFormat(words, &header);
      has_format = true;
    } else if (words[0] == "element") {
      status = ParseElement(words, &header);
    } else if (words[0] == "property") {
      status = ParseProperty(words, &header);
    } else {
      status = Error(absl::StrCat("unknown keyword '", ToAbsl(words[0]), "'"));
    }
    A3D_RETURN_IF_ERROR(status);
  }
  return absl::InvalidArgumentError(
      absl::StrCat(ToAbsl(file_name_), ": PLY header has no end_header line (truncated?)"));
}

template <typename T>
double LoadScalar(const char* bytes, bool swap) {
  char buffer[sizeof(T)];
  std::memcpy(buffer, bytes, sizeof(T));
  if (swap) std::reverse(buffer, buffer + sizeof(T));
  T value;
  std::memcpy(&value, buffer, sizeof(T));
  return static_cast<double>(value);
}

}  // namespace

std::optional<ScalarType> ParseScalarType(std::string_view name) {
  for (const TypeName& entry : kTypeNames) {
    if (name == entry.name) return entry.type;
  }
  return std::nullopt;
}

int ScalarSize(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8: case ScalarType::kUint8: return 1;
    case ScalarType::kInt16: case ScalarType::kUint16: return 2;
    case ScalarType::kInt32: case ScalarType::kUint32: case ScalarType::kFloat32: return 4;
    case ScalarType::kFloat64: return 8;
  }
  return 0;
}

bool IsFloatingPoint(ScalarType type) {
  return type == ScalarType::kFloat32 || type == ScalarType::kFloat64;
}

int Element::FindProperty(std::string_view property_name) const {
  for (size_t i = 0; i < properties.size(); ++i) {
    if (properties[i].name == property_name) return static_cast<int>(i);
  }
  return -1;
}

int Header::FindElement(std::string_view element_name) const {
  for (size_t i = 0; i < elements.size(); ++i) {
    if (elements[i].name == element_name) return static_cast<int>(i);
  }
  return -1;
}

absl::StatusOr<Header> ParseHeader(std::string_view content, std::string_view file_name) {
  return HeaderParser(content, file_name).Parse();
}

BodyReader::Result BodyReader::Read(ScalarType type, double* value) {
  return format_ == Format::kAscii ? ReadAscii(value) : ReadBinary(type, value);
}

BodyReader::Result BodyReader::ReadBinary(ScalarType type, double* value) {
  const size_t size = ScalarSize(type);
  if (position_ + size > body_.size()) return Result::kEnd;
  const bool file_little = format_ == Format::kBinaryLittleEndian;
  const bool swap = file_little != (std::endian::native == std::endian::little);
  const char* bytes = body_.data() + position_;
  position_ += size;
  switch (type) {
    case ScalarType::kInt8: *value = LoadScalar<int8_t>(bytes, swap); break;
    case ScalarType::kUint8: *value = LoadScalar<uint8_t>(bytes, swap); break;
    case ScalarType::kInt16: *value = LoadScalar<int16_t>(bytes, swap); break;
    case ScalarType::kUint16: *value = LoadScalar<uint16_t>(bytes, swap); break;
    case ScalarType::kInt32: *value = LoadScalar<int32_t>(bytes, swap); break;
    case ScalarType::kUint32: *value = LoadScalar<uint32_t>(bytes, swap); break;
    case ScalarType::kFloat32: *value = LoadScalar<float>(bytes, swap); break;
    case ScalarType::kFloat64: *value = LoadScalar<double>(bytes, swap); break;
  }
  return Result::kOk;
}

BodyReader::Result BodyReader::ReadAscii(double* value) {
  while (position_ < body_.size() && std::isspace(static_cast<unsigned char>(body_[position_]))) {
    ++position_;
  }
  if (position_ >= body_.size()) return Result::kEnd;
  const size_t start = position_;
  while (position_ < body_.size() && !std::isspace(static_cast<unsigned char>(body_[position_]))) {
    ++position_;
  }
  const char* first = body_.data() + start;
  const char* last = body_.data() + position_;
  if (*first == '+') ++first;  // from_chars rejects a leading '+'
  const auto [end, error] = std::from_chars(first, last, *value);
  if (error != std::errc() || end != last) {
    bad_token_ = body_.substr(start, position_ - start);
    return Result::kMalformed;
  }
  return Result::kOk;
}

}  // namespace a3d::ply
