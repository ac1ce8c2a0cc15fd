#pragma once
// Little-endian byte buffers for the project's binary files (the model's keyframes and
// landmarks, the scan's free space): values appended in order, and read back in order with
// a sticky failure, so a record is decoded in straight-line code and checked once at its end.

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

namespace a3d {

class ByteWriter {
 public:
  void U32(uint32_t value) { PutLittleEndian(value); }
  void I32(int32_t value) { PutLittleEndian(static_cast<uint32_t>(value)); }
  void I64(int64_t value) { PutLittleEndian(static_cast<uint64_t>(value)); }
  void U64(uint64_t value) { PutLittleEndian(value); }
  void F32(float value) { PutLittleEndian(std::bit_cast<uint32_t>(value)); }
  void F64(double value) { PutLittleEndian(std::bit_cast<uint64_t>(value)); }
  void Bytes(const uint8_t* data, size_t size) {
    if (size > 0) buffer_.append(reinterpret_cast<const char*>(data), size);
  }
  void Text(std::string_view text) { buffer_.append(text); }
  std::string Take() { return std::move(buffer_); }

 private:
  template <typename U>
  void PutLittleEndian(U value) {
    for (size_t i = 0; i < sizeof(U); ++i) buffer_.push_back(static_cast<char>(value >> (8 * i)));
  }
  std::string buffer_;
};

// Reads values in order; running past the end sets a sticky failure (the values read then
// are zero), so a record is decoded in straight-line code and checked once at its end.
class ByteReader {
 public:
  explicit ByteReader(std::string_view data) : data_(data) {}

  uint32_t U32() { return GetLittleEndian<uint32_t>(); }
  int32_t I32() { return static_cast<int32_t>(GetLittleEndian<uint32_t>()); }
  int64_t I64() { return static_cast<int64_t>(GetLittleEndian<uint64_t>()); }
  uint64_t U64() { return GetLittleEndian<uint64_t>(); }
  float F32() { return std::bit_cast<float>(GetLittleEndian<uint32_t>()); }
  double F64() { return std::bit_cast<double>(GetLittleEndian<uint64_t>()); }
  void Bytes(uint8_t* out, size_t size) {
    if (!Have(size)) return;
    if (size > 0) std::memcpy(out, data_.data() + position_, size);
    position_ += size;
  }
  std::string_view Text(size_t size) {
    if (!Have(size)) return {};
    position_ += size;
    return data_.substr(position_ - size, size);
  }

  bool failed() const { return failed_; }
  size_t remaining() const { return data_.size() - position_; }

 private:
  bool Have(size_t size) {
    if (failed_ || remaining() < size) failed_ = true;
    return !failed_;
  }
  template <typename U>
  U GetLittleEndian() {
    if (!Have(sizeof(U))) return 0;
    U value = 0;
    for (size_t i = 0; i < sizeof(U); ++i) {
      value |= static_cast<U>(static_cast<uint8_t>(data_[position_ + i])) << (8 * i);
    }
    position_ += sizeof(U);
    return value;
  }

  std::string_view data_;
  size_t position_ = 0;
  bool failed_ = false;
};

}  // namespace a3d
