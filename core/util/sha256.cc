#include "core/util/sha256.h"

#include <openssl/evp.h>

#include <cerrno>
#include <cstring>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"

namespace a3d {
namespace {

constexpr size_t kFileChunkBytes = size_t{1} << 20;

// Failures here mean OpenSSL itself is broken or out of memory, not bad input.
void InitSha256(EVP_MD_CTX* context) {
  A3D_CHECK(EVP_DigestInit_ex(context, EVP_sha256(), nullptr) == 1);
}

}  // namespace

Sha256::Sha256() : context_(EVP_MD_CTX_new()) {
  A3D_CHECK(context_ != nullptr);
  InitSha256(context_);
}

Sha256::~Sha256() { EVP_MD_CTX_free(context_); }

void Sha256::Update(std::string_view bytes) {
  if (bytes.empty()) return;
  A3D_CHECK(EVP_DigestUpdate(context_, bytes.data(), bytes.size()) == 1);
}

std::string Sha256::FinishHex() {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int digest_size = 0;
  A3D_CHECK(EVP_DigestFinal_ex(context_, digest, &digest_size) == 1);
  InitSha256(context_);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string hex;
  hex.reserve(2 * digest_size);
  for (unsigned int i = 0; i < digest_size; ++i) {
    hex.push_back(kHex[digest[i] >> 4]);
    hex.push_back(kHex[digest[i] & 0xf]);
  }
  return hex;
}

std::string Sha256Hex(std::string_view bytes) {
  Sha256 hasher;
  hasher.Update(bytes);
  return hasher.FinishHex();
}

absl::StatusOr<std::string> Sha256FileHex(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    if (!std::filesystem::exists(file)) {
      return absl::NotFoundError(absl::StrCat(file.string(), ": no such file to hash"));
    }
    return absl::PermissionDeniedError(
        absl::StrCat(file.string(), ": cannot open for hashing: ", std::strerror(errno)));
  }
  Sha256 hasher;
  std::string buffer(kFileChunkBytes, '\0');
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    hasher.Update(std::string_view(buffer.data(), static_cast<size_t>(in.gcount())));
  }
  if (in.bad()) return absl::DataLossError(absl::StrCat(file.string(), ": read failed while hashing"));
  return hasher.FinishHex();
}

bool IsSha256Hex(std::string_view text) {
  if (text.size() != 64) return false;
  for (char c : text) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

}  // namespace a3d
