#pragma once
// Moving files and folders to and from the server's blob store over gRPC (BlobService):
// resumable, checksum-verified uploads and verified downloads. Folders travel as FileTree
// blobs (common.proto): every file a blob, the tree a JSON blob listing them.

#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include <grpcpp/grpcpp.h>

#include "absl/status/statusor.h"
#include "attention3d/v1/blobs.grpc.pb.h"
#include "attention3d/v1/common.pb.h"

namespace a3d::rpc {

inline constexpr char kTreeMediaType[] = "application/x-a3d-tree+json";

struct TransferOptions {
  std::string token;
  int64_t chunk_bytes = int64_t{1} << 20;
  int max_attempts = 20;        // reconnect attempts on transient errors, with backoff
  // Called with (bytes done, bytes total) as a transfer progresses; may be empty.
  std::function<void(int64_t, int64_t)> progress;
};

// Uploads one file for `study_id`: hashes it, declares the upload, sends it in chunks, and
// on a transient error asks the server for committed_bytes and resumes there. An already
// stored blob is not sent again.
absl::StatusOr<attention3d::v1::BlobRef> UploadFile(attention3d::v1::BlobService::Stub& stub,
                                                    int64_t study_id,
                                                    const std::filesystem::path& file,
                                                    const std::string& media_type,
                                                    const TransferOptions& options);
absl::StatusOr<attention3d::v1::BlobRef> UploadBytes(attention3d::v1::BlobService::Stub& stub,
                                                     int64_t study_id, const std::string& bytes,
                                                     const std::string& media_type,
                                                     const TransferOptions& options);

// Uploads every regular file under `dir` (recursively; hidden files skipped) and then the
// FileTree; returns the tree's BlobRef.
absl::StatusOr<attention3d::v1::BlobRef> UploadTree(attention3d::v1::BlobService::Stub& stub,
                                                    int64_t study_id,
                                                    const std::filesystem::path& dir,
                                                    const TransferOptions& options);

// Downloads a blob to `file` (written to a temporary sibling, SHA-256 checked, renamed).
absl::Status DownloadBlobToFile(attention3d::v1::BlobService::Stub& stub,
                                const attention3d::v1::BlobRef& blob,
                                const std::filesystem::path& file, const TransferOptions& options);
absl::StatusOr<std::string> DownloadBlobBytes(attention3d::v1::BlobService::Stub& stub,
                                              const attention3d::v1::BlobRef& blob,
                                              const TransferOptions& options);

// Downloads a FileTree blob and every file in it into `dir` (created; must not exist).
absl::Status DownloadTree(attention3d::v1::BlobService::Stub& stub,
                          const attention3d::v1::BlobRef& tree, const std::filesystem::path& dir,
                          const TransferOptions& options);

// The media type recorded for a file by its extension (".mp4" video/mp4, ".json"
// application/json, ...); application/octet-stream when unknown.
std::string MediaTypeForPath(const std::filesystem::path& file);

// FileTree <-> JSON, with the path rules of common.proto checked on parse.
absl::StatusOr<attention3d::v1::FileTree> ParseTree(const std::string& json);
std::string TreeToJson(const attention3d::v1::FileTree& tree);

}  // namespace a3d::rpc
