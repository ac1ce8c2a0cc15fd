#pragma once
// POSIX durability helpers shared by the blob store and upload staging (internal to
// server/store). Errors name the path and the OS reason.

#include <filesystem>
#include <string_view>

#include "absl/status/status.h"

namespace a3d::server {

// An fd closed on destruction.
class UniqueFd {
 public:
  explicit UniqueFd(int fd = -1) : fd_(fd) {}
  ~UniqueFd();
  UniqueFd(UniqueFd&& other) noexcept;
  UniqueFd& operator=(UniqueFd&& other) noexcept;
  UniqueFd(const UniqueFd&) = delete;
  UniqueFd& operator=(const UniqueFd&) = delete;
  int get() const { return fd_; }
  bool valid() const { return fd_ >= 0; }
  // Closes now, reporting the error close() may return (deferred write errors on some
  // filesystems).
  absl::Status Close(const std::filesystem::path& path);

 private:
  int fd_;
};

// Status from errno for an operation `what` on `path` (ENOENT -> NotFound, EACCES/EPERM ->
// PermissionDenied, ENOSPC/EDQUOT -> ResourceExhausted, else Internal).
absl::Status ErrnoError(int error_number, std::string_view what, const std::filesystem::path& path);

// fsync of an open file / of a directory (so a rename or create inside it is durable).
absl::Status SyncFd(int fd, const std::filesystem::path& path);
absl::Status SyncDirectory(const std::filesystem::path& dir);

// Writes all of `data` at `offset` (pwrite, retried on short writes and EINTR).
absl::Status WriteAllAt(int fd, std::string_view data, int64_t offset,
                        const std::filesystem::path& path);

// create_directories, then fsyncs the parent of every directory it created.
absl::Status CreateDirectoriesDurably(const std::filesystem::path& dir);

}  // namespace a3d::server
