#pragma once
// SHA-256 (the address of every blob in the server's store) over OpenSSL's EVP API. OpenSSL
// stays out of this header: the digest context is an opaque pointer.

#include <filesystem>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

struct evp_md_ctx_st;  // OpenSSL's EVP_MD_CTX

namespace a3d {

// Incremental hashing, for data that arrives in chunks (uploads, streamed files).
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;

  void Update(std::string_view bytes);
  // 64 lower-case hex chars of everything passed to Update since construction or the last
  // FinishHex; the object is then reset, ready for a new message.
  std::string FinishHex();

 private:
  evp_md_ctx_st* context_;
};

std::string Sha256Hex(std::string_view bytes);
// Streams the file in chunks (constant memory). Errors name the file.
absl::StatusOr<std::string> Sha256FileHex(const std::filesystem::path& file);
// True for exactly 64 characters of [0-9a-f] (the form Sha256Hex returns).
bool IsSha256Hex(std::string_view text);

}  // namespace a3d
