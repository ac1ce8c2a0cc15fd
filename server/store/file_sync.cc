#include "server/store/file_sync.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d::server {
namespace fs = std::filesystem;

UniqueFd::~UniqueFd() {
  if (fd_ >= 0) ::close(fd_);
}

UniqueFd::UniqueFd(UniqueFd&& other) noexcept : fd_(std::exchange(other.fd_, -1)) {}

UniqueFd& UniqueFd::operator=(UniqueFd&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) ::close(fd_);
    fd_ = std::exchange(other.fd_, -1);
  }
  return *this;
}

absl::Status UniqueFd::Close(const fs::path& path) {
  const int fd = std::exchange(fd_, -1);
  if (fd >= 0 && ::close(fd) != 0) return ErrnoError(errno, "close", path);
  return absl::OkStatus();
}

absl::Status ErrnoError(int error_number, std::string_view what, const fs::path& path) {
  const std::string message =
      absl::StrCat(path.string(), ": ", ToAbsl(what), " failed: ", std::strerror(error_number));
  switch (error_number) {
    case ENOENT:
      return absl::NotFoundError(message);
    case EACCES:
    case EPERM:
    case EROFS:
      return absl::PermissionDeniedError(message);
    case ENOSPC:
    case EDQUOT:
      return absl::ResourceExhaustedError(message);
    default:
      return absl::InternalError(message);
  }
}

absl::Status SyncFd(int fd, const fs::path& path) {
  if (::fsync(fd) != 0) return ErrnoError(errno, "fsync", path);
  return absl::OkStatus();
}

absl::Status SyncDirectory(const fs::path& dir) {
  UniqueFd fd(::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC));
  if (!fd.valid()) return ErrnoError(errno, "open directory", dir);
  A3D_RETURN_IF_ERROR(SyncFd(fd.get(), dir));
  return fd.Close(dir);
}

absl::Status WriteAllAt(int fd, std::string_view data, int64_t offset, const fs::path& path) {
  while (!data.empty()) {
    const ssize_t written = ::pwrite(fd, data.data(), data.size(), static_cast<off_t>(offset));
    if (written < 0) {
      if (errno == EINTR) continue;
      return ErrnoError(errno, "write", path);
    }
    data.remove_prefix(static_cast<size_t>(written));
    offset += written;
  }
  return absl::OkStatus();
}

absl::Status CreateDirectoriesDurably(const fs::path& dir) {
  std::vector<fs::path> missing;  // innermost first
  for (fs::path p = dir; !p.empty() && !fs::exists(p); p = p.parent_path()) {
    missing.push_back(p);
    if (p == p.parent_path()) break;
  }
  if (missing.empty()) return absl::OkStatus();
  std::error_code error;
  fs::create_directories(dir, error);
  if (error) return ErrnoError(error.value(), "create directory", dir);
  for (const fs::path& created : missing) {
    const fs::path parent = created.parent_path().empty() ? fs::path(".") : created.parent_path();
    A3D_RETURN_IF_ERROR(SyncDirectory(parent));
  }
  return absl::OkStatus();
}

}  // namespace a3d::server
