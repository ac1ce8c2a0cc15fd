#pragma once
// The PLY container (Turk 1994, as written by Open3D, MeshLab, CloudCompare): header
// parsing and a scalar reader over the body for the ASCII and binary encodings. Used by
// ply_io.cc; exposed so other readers (point clouds) can share it.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"

namespace a3d::ply {

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

// "char"/"int8", "uchar"/"uint8", ..., "float"/"float32", "double"/"float64".
std::optional<ScalarType> ParseScalarType(std::string_view name);
int ScalarSize(ScalarType type);
bool IsFloatingPoint(ScalarType type);

struct Property {
  std::string name;
  ScalarType type = ScalarType::kFloat32;  // for a list: the type of its items
  bool is_list = false;
  ScalarType count_type = ScalarType::kUint8;  // lists only
};

struct Element {
  std::string name;
  int64_t count = 0;
  std::vector<Property> properties;
  // Index of property `name`, or -1.
  int FindProperty(std::string_view name) const;
};

enum class Format { kAscii, kBinaryLittleEndian, kBinaryBigEndian };

struct Header {
  Format format = Format::kAscii;
  std::vector<Element> elements;
  size_t body_offset = 0;  // byte offset of the first body byte in the file
  // Index of element `name`, or -1.
  int FindElement(std::string_view name) const;
};

// Parses the header at the start of `content`. Errors name `file_name` and the header line.
absl::StatusOr<Header> ParseHeader(std::string_view content, std::string_view file_name);

// Reads the body's scalars in file order.
class BodyReader {
 public:
  enum class Result { kOk, kEnd, kMalformed };

  BodyReader(std::string_view body, Format format) : body_(body), format_(format) {}

  // Reads one scalar of `type` as a double; kEnd when the body is exhausted, kMalformed for
  // an ASCII token that is not a number (then `bad_token()` holds it).
  Result Read(ScalarType type, double* value);
  std::string_view bad_token() const { return bad_token_; }
  size_t remaining_bytes() const { return body_.size() - position_; }

 private:
  Result ReadBinary(ScalarType type, double* value);
  Result ReadAscii(double* value);

  std::string_view body_;
  Format format_;
  size_t position_ = 0;
  std::string_view bad_token_;
};

}  // namespace a3d::ply
