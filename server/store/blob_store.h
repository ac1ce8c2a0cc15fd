#pragma once
// Content-addressed blob store: every blob is named by the SHA-256 of its bytes (64 lower-case
// hex chars), verified when written and when read back. An interface, so an S3-compatible
// store can be added beside the file store.

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace a3d::server {

// Sequential reader of one blob. Not thread-safe (one reader per stream).
class BlobStream {
 public:
  virtual ~BlobStream() = default;
  virtual int64_t size_bytes() const = 0;  // whole blob size
  // Up to max_bytes (> 0) from the current position; empty at the end. When the stream was
  // opened at offset 0 and reaches the end, the bytes read are hashed and a mismatch with the
  // blob's address is DataLoss (a corrupted store is never served silently). The DataLoss
  // replaces the final chunk, so a consumer never receives the last bytes of a bad blob.
  virtual absl::StatusOr<std::string> Read(int64_t max_bytes) = 0;
};

// Implementations are safe to call from several threads at once.
class BlobStore {
 public:
  virtual ~BlobStore() = default;
  virtual absl::StatusOr<std::optional<int64_t>> Size(std::string_view sha256) = 0;  // nullopt: absent
  // Hashes `file`; if it matches `sha256`, moves it into the store atomically (rename in the
  // same filesystem; fsync file + dir). Already present: the source is removed, OK. Mismatch:
  // DataLoss naming expected and actual hashes, the source is removed, nothing is stored.
  virtual absl::Status PutFile(const std::filesystem::path& file, std::string_view sha256) = 0;
  virtual absl::StatusOr<std::string> PutBytes(std::string_view bytes) = 0;  // returns sha256
  // A stream positioned at `offset` (0 <= offset <= size, else OutOfRange). NotFound when
  // the blob is absent.
  virtual absl::StatusOr<std::unique_ptr<BlobStream>> Open(std::string_view sha256,
                                                           int64_t offset) = 0;
  virtual absl::StatusOr<std::string> ReadAll(std::string_view sha256) = 0;  // verified
  // Directory on the same filesystem where callers stage files they will PutFile.
  virtual std::filesystem::path staging_dir() const = 0;
  struct Totals {
    int64_t blobs = 0;
    int64_t bytes = 0;
  };
  // Walks the whole store (O(blobs)): for metrics and checks, not per request.
  virtual absl::StatusOr<Totals> ComputeTotals() = 0;
};

// root/sha[0:2]/sha[2:4]/sha ; root/tmp for staging (created if missing). Invalid sha256
// strings -> InvalidArgument. Stored files are made read-only (0444) against accidents.
absl::StatusOr<std::unique_ptr<BlobStore>> OpenFileBlobStore(const std::filesystem::path& root);

// Where the file store keeps `sha256` under `root` (for tools and tests; no validation).
std::filesystem::path FileBlobPath(const std::filesystem::path& root, std::string_view sha256);

}  // namespace a3d::server
