#pragma once
// Resumable partial uploads on disk: one file per upload id, grown only by appends at its
// current end, each made durable before it is acknowledged. The committed size of an upload
// is the size of its file, so it survives a server restart with no other bookkeeping.

#include <cstdint>
#include <filesystem>
#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace a3d::server {

// Safe to call from several threads and processes: appends to one upload are serialized by
// an exclusive flock on its file.
class UploadStaging {
 public:
  explicit UploadStaging(std::filesystem::path root);  // created if missing (errors surface
                                                        // at the first call that needs it)
  // An empty staged file; id = [A-Za-z0-9_-]+ (at most 128 chars) else InvalidArgument;
  // AlreadyExists when the id is staged already (a partial upload is never truncated).
  absl::Status Create(std::string_view upload_id);
  absl::StatusOr<int64_t> CommittedBytes(std::string_view upload_id);  // NotFound if unknown
  // Appends at `offset`, which must equal CommittedBytes (else FailedPrecondition "upload X:
  // chunk at offset A, expected B"); data is written and fsync'd before the new size returns,
  // so a process killed at any point leaves a prefix that a resumed upload continues.
  absl::StatusOr<int64_t> Append(std::string_view upload_id, int64_t offset,
                                 std::string_view data);
  // root/<id>.part (no validation: pass an id that Create accepted). On the same filesystem
  // as root, so placing root beside the blob store lets BlobStore::PutFile rename it.
  std::filesystem::path PathOf(std::string_view upload_id) const;
  absl::Status Discard(std::string_view upload_id);  // removes the staged file; OK if absent
  const std::filesystem::path& root() const { return root_; }

 private:
  std::filesystem::path root_;
};

// True for ids UploadStaging accepts.
bool IsValidUploadId(std::string_view upload_id);

}  // namespace a3d::server
