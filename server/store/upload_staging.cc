#include "server/store/upload_staging.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <system_error>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"
#include "server/store/file_sync.h"

namespace a3d::server {
namespace fs = std::filesystem;
namespace {

constexpr size_t kMaxUploadIdChars = 128;

absl::Status CheckUploadId(std::string_view upload_id) {
  if (IsValidUploadId(upload_id)) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat("upload id '", ToAbsl(upload_id.substr(0, kMaxUploadIdChars)),
                   "' is not 1-128 characters of [A-Za-z0-9_-]"));
}

absl::Status UnknownUpload(std::string_view upload_id) {
  return absl::NotFoundError(absl::StrCat("upload ", ToAbsl(upload_id), ": no staged data"));
}

}  // namespace

bool IsValidUploadId(std::string_view upload_id) {
  if (upload_id.empty() || upload_id.size() > kMaxUploadIdChars) return false;
  for (char c : upload_id) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '_' || c == '-';
    if (!ok) return false;
  }
  return true;
}

UploadStaging::UploadStaging(fs::path root) : root_(std::move(root)) {
  // Best effort here; Create reports the error if the directory still cannot be made.
  std::error_code ignored;
  fs::create_directories(root_, ignored);
}

fs::path UploadStaging::PathOf(std::string_view upload_id) const {
  return root_ / absl::StrCat(ToAbsl(upload_id), ".part");
}

absl::Status UploadStaging::Create(std::string_view upload_id) {
  A3D_RETURN_IF_ERROR(CheckUploadId(upload_id));
  A3D_RETURN_IF_ERROR(CreateDirectoriesDurably(root_));
  const fs::path path = PathOf(upload_id);
  UniqueFd fd(::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600));
  if (!fd.valid()) {
    if (errno == EEXIST) {
      return absl::AlreadyExistsError(
          absl::StrCat("upload ", ToAbsl(upload_id), ": already staged"));
    }
    return ErrnoError(errno, "create staged upload", path);
  }
  A3D_RETURN_IF_ERROR(SyncFd(fd.get(), path));
  A3D_RETURN_IF_ERROR(fd.Close(path));
  return SyncDirectory(root_);  // the (empty) upload exists after a crash
}

absl::StatusOr<int64_t> UploadStaging::CommittedBytes(std::string_view upload_id) {
  A3D_RETURN_IF_ERROR(CheckUploadId(upload_id));
  const fs::path path = PathOf(upload_id);
  struct stat info {};
  if (::stat(path.c_str(), &info) != 0) {
    if (errno == ENOENT) return UnknownUpload(upload_id);
    return ErrnoError(errno, "stat staged upload", path);
  }
  return static_cast<int64_t>(info.st_size);
}

absl::StatusOr<int64_t> UploadStaging::Append(std::string_view upload_id, int64_t offset,
                                              std::string_view data) {
  A3D_RETURN_IF_ERROR(CheckUploadId(upload_id));
  const fs::path path = PathOf(upload_id);
  UniqueFd fd(::open(path.c_str(), O_WRONLY | O_CLOEXEC));
  if (!fd.valid()) {
    if (errno == ENOENT) return UnknownUpload(upload_id);
    return ErrnoError(errno, "open staged upload", path);
  }
  // Two connections resuming the same upload must not both write at the same offset; the
  // lock is released when fd closes.
  while (::flock(fd.get(), LOCK_EX) != 0) {
    if (errno != EINTR) return ErrnoError(errno, "lock staged upload", path);
  }
  struct stat info {};
  if (::fstat(fd.get(), &info) != 0) return ErrnoError(errno, "stat staged upload", path);
  const int64_t committed = info.st_size;
  if (offset != committed) {
    return absl::FailedPreconditionError(absl::StrCat("upload ", ToAbsl(upload_id),
                                                      ": chunk at offset ", offset,
                                                      ", expected ", committed));
  }
  if (data.empty()) return committed;
  A3D_RETURN_IF_ERROR(WriteAllAt(fd.get(), data, offset, path));
  A3D_RETURN_IF_ERROR(SyncFd(fd.get(), path));
  A3D_RETURN_IF_ERROR(fd.Close(path));
  return committed + static_cast<int64_t>(data.size());
}

absl::Status UploadStaging::Discard(std::string_view upload_id) {
  A3D_RETURN_IF_ERROR(CheckUploadId(upload_id));
  const fs::path path = PathOf(upload_id);
  if (::unlink(path.c_str()) != 0 && errno != ENOENT) {
    return ErrnoError(errno, "remove staged upload", path);
  }
  return absl::OkStatus();
}

}  // namespace a3d::server
