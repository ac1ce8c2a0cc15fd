#include "server/store/blob_store.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <utility>

#include "absl/strings/str_cat.h"
#include "core/util/sha256.h"
#include "core/util/status.h"
#include "server/store/file_sync.h"

namespace a3d::server {
namespace fs = std::filesystem;
namespace {

constexpr size_t kCopyChunkBytes = size_t{1} << 20;

absl::Status CheckAddress(std::string_view sha256) {
  if (IsSha256Hex(sha256)) return absl::OkStatus();
  constexpr size_t kMaxShown = 80;
  return absl::InvalidArgumentError(absl::StrCat(
      "'", ToAbsl(sha256.substr(0, kMaxShown)), sha256.size() > kMaxShown ? "...'" : "'",
      " is not a SHA-256 address (64 lower-case hex characters)"));
}

// Removing a rejected or redundant source; failing to is not worth hiding the real result.
void RemoveQuietly(const fs::path& path) {
  std::error_code ignored;
  fs::remove(path, ignored);
}

// A new empty file in `dir` (mkstemp: unique, 0600) and its path.
absl::StatusOr<std::pair<UniqueFd, fs::path>> CreateTempFile(const fs::path& dir,
                                                             std::string_view prefix) {
  std::string name = (dir / absl::StrCat(ToAbsl(prefix), "-XXXXXX")).string();
  UniqueFd fd(::mkostemp(name.data(), O_CLOEXEC));
  if (!fd.valid()) return ErrnoError(errno, "create temporary file", dir);
  return std::make_pair(std::move(fd), fs::path(name));
}

class FileBlobStream : public BlobStream {
 public:
  FileBlobStream(UniqueFd fd, fs::path path, std::string sha256, int64_t size_bytes,
                 int64_t offset)
      : fd_(std::move(fd)),
        path_(std::move(path)),
        sha256_(std::move(sha256)),
        size_bytes_(size_bytes),
        position_(offset),
        verify_(offset == 0) {}

  int64_t size_bytes() const override { return size_bytes_; }

  absl::StatusOr<std::string> Read(int64_t max_bytes) override {
    if (!failure_.ok()) return failure_;
    if (max_bytes <= 0) {
      return absl::InvalidArgumentError(absl::StrCat("blob ", sha256_, ": read of ", max_bytes,
                                                     " bytes (must be positive)"));
    }
    const int64_t wanted = std::min(max_bytes, size_bytes_ - position_);
    std::string chunk(static_cast<size_t>(wanted), '\0');
    size_t got = 0;
    while (got < chunk.size()) {
      const ssize_t n = ::pread(fd_.get(), chunk.data() + got, chunk.size() - got,
                                static_cast<off_t>(position_ + static_cast<int64_t>(got)));
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return failure_ = ErrnoError(errno, "read blob", path_);
      if (n == 0) {
        return failure_ = absl::DataLossError(absl::StrCat(
                   "blob ", sha256_, ": stored file ", path_.string(), " ended at byte ",
                   position_ + static_cast<int64_t>(got), " of ", size_bytes_));
      }
      got += static_cast<size_t>(n);
    }
    position_ += wanted;
    if (verify_) hasher_.Update(chunk);
    if (verify_ && position_ == size_bytes_) {
      verify_ = false;
      const std::string actual = hasher_.FinishHex();
      if (actual != sha256_) {
        return failure_ = absl::DataLossError(absl::StrCat(
                   "blob ", sha256_, ": stored bytes hash to ", actual, " (stored file ",
                   path_.string(), " is corrupt)"));
      }
    }
    return chunk;
  }

 private:
  UniqueFd fd_;
  fs::path path_;
  std::string sha256_;
  int64_t size_bytes_;
  int64_t position_;
  bool verify_;  // opened at 0 and not yet verified
  Sha256 hasher_;
  absl::Status failure_;  // once a read fails, every later read repeats the error
};

class FileBlobStore : public BlobStore {
 public:
  explicit FileBlobStore(fs::path root) : root_(std::move(root)), staging_(root_ / "tmp") {}

  absl::StatusOr<std::optional<int64_t>> Size(std::string_view sha256) override {
    A3D_RETURN_IF_ERROR(CheckAddress(sha256));
    const fs::path path = FileBlobPath(root_, sha256);
    struct stat info {};
    if (::stat(path.c_str(), &info) != 0) {
      if (errno == ENOENT) return std::nullopt;
      return ErrnoError(errno, "stat blob", path);
    }
    return static_cast<int64_t>(info.st_size);
  }

  absl::Status PutFile(const fs::path& file, std::string_view sha256) override {
    A3D_RETURN_IF_ERROR(CheckAddress(sha256));
    A3D_ASSIGN_OR_RETURN(const std::string actual, Sha256FileHex(file));
    if (actual != sha256) {
      RemoveQuietly(file);
      return absl::DataLossError(absl::StrCat(file.string(), ": content has SHA-256 ", actual,
                                              ", expected ", ToAbsl(sha256),
                                              "; the file was discarded"));
    }
    return MoveIn(file, sha256);
  }

  absl::StatusOr<std::string> PutBytes(std::string_view bytes) override {
    std::string sha256 = Sha256Hex(bytes);
    A3D_ASSIGN_OR_RETURN(const std::optional<int64_t> present, Size(sha256));
    if (present) return sha256;
    A3D_ASSIGN_OR_RETURN(auto temp, CreateTempFile(staging_, "put"));
    absl::Status status = WriteAllAt(temp.first.get(), bytes, 0, temp.second);
    if (status.ok()) status = temp.first.Close(temp.second);
    if (status.ok()) status = MoveIn(temp.second, sha256);
    if (!status.ok()) {
      RemoveQuietly(temp.second);
      return status;
    }
    return sha256;
  }

  absl::StatusOr<std::unique_ptr<BlobStream>> Open(std::string_view sha256,
                                                   int64_t offset) override {
    A3D_RETURN_IF_ERROR(CheckAddress(sha256));
    fs::path path = FileBlobPath(root_, sha256);
    UniqueFd fd(::open(path.c_str(), O_RDONLY | O_CLOEXEC));
    if (!fd.valid()) {
      if (errno == ENOENT) {
        return absl::NotFoundError(absl::StrCat("blob ", ToAbsl(sha256), " not found"));
      }
      return ErrnoError(errno, "open blob", path);
    }
    struct stat info {};
    if (::fstat(fd.get(), &info) != 0) return ErrnoError(errno, "stat blob", path);
    const int64_t size_bytes = info.st_size;
    if (offset < 0 || offset > size_bytes) {
      return absl::OutOfRangeError(absl::StrCat("blob ", ToAbsl(sha256), ": offset ", offset,
                                                " outside [0, ", size_bytes, "]"));
    }
    return std::make_unique<FileBlobStream>(std::move(fd), std::move(path), std::string(sha256),
                                            size_bytes, offset);
  }

  absl::StatusOr<std::string> ReadAll(std::string_view sha256) override {
    A3D_ASSIGN_OR_RETURN(std::unique_ptr<BlobStream> stream, Open(sha256, 0));
    // One read to the end (max 1 so an empty blob is verified too).
    return stream->Read(std::max<int64_t>(stream->size_bytes(), 1));
  }

  fs::path staging_dir() const override { return staging_; }

  absl::StatusOr<Totals> ComputeTotals() override {
    Totals totals;
    std::error_code error;
    fs::recursive_directory_iterator it(root_, error), end;
    for (; !error && it != end; it.increment(error)) {
      if (it->path() == staging_) {
        it.disable_recursion_pending();
        continue;
      }
      if (!it->is_regular_file(error) || !IsSha256Hex(it->path().filename().string())) continue;
      const uintmax_t size = it->file_size(error);
      if (error) break;
      ++totals.blobs;
      totals.bytes += static_cast<int64_t>(size);
    }
    if (error) return ErrnoError(error.value(), "walk blob store", root_);
    return totals;
  }

 private:
  // `file` holds exactly the bytes of `sha256`: make it durable and rename it into place.
  absl::Status MoveIn(const fs::path& file, std::string_view sha256) {
    const fs::path destination = FileBlobPath(root_, sha256);
    if (fs::exists(destination)) {
      RemoveQuietly(file);
      return absl::OkStatus();
    }
    {
      UniqueFd fd(::open(file.c_str(), O_RDONLY | O_CLOEXEC));
      if (!fd.valid()) return ErrnoError(errno, "open", file);
      if (::fchmod(fd.get(), 0444) != 0) return ErrnoError(errno, "chmod", file);
      A3D_RETURN_IF_ERROR(SyncFd(fd.get(), file));
      A3D_RETURN_IF_ERROR(fd.Close(file));
    }
    A3D_RETURN_IF_ERROR(CreateDirectoriesDurably(destination.parent_path()));
    if (::rename(file.c_str(), destination.c_str()) != 0) {
      if (errno != EXDEV) return ErrnoError(errno, "rename into blob store", file);
      A3D_RETURN_IF_ERROR(CopyInAcrossFilesystems(file, sha256, destination));
    }
    return SyncDirectory(destination.parent_path());
  }

  // Fallback when a caller staged outside staging_dir() on another filesystem: copy into the
  // staging dir (hashing again, since the copy is new bytes), then rename from there.
  absl::Status CopyInAcrossFilesystems(const fs::path& file, std::string_view sha256,
                                       const fs::path& destination) {
    UniqueFd in(::open(file.c_str(), O_RDONLY | O_CLOEXEC));
    if (!in.valid()) return ErrnoError(errno, "open", file);
    A3D_ASSIGN_OR_RETURN(auto temp, CreateTempFile(staging_, "copy"));
    absl::Status status = CopyAndCheck(in.get(), file, temp.first.get(), temp.second, sha256);
    if (status.ok()) status = SyncFd(temp.first.get(), temp.second);
    if (status.ok()) status = temp.first.Close(temp.second);
    if (status.ok() && ::chmod(temp.second.c_str(), 0444) != 0) {
      status = ErrnoError(errno, "chmod", temp.second);
    }
    if (status.ok() && ::rename(temp.second.c_str(), destination.c_str()) != 0) {
      status = ErrnoError(errno, "rename into blob store", temp.second);
    }
    if (!status.ok()) {
      RemoveQuietly(temp.second);
      return status;
    }
    RemoveQuietly(file);
    return absl::OkStatus();
  }

  static absl::Status CopyAndCheck(int in_fd, const fs::path& in_path, int out_fd,
                                   const fs::path& out_path, std::string_view sha256) {
    std::string buffer(kCopyChunkBytes, '\0');
    Sha256 hasher;
    int64_t offset = 0;
    while (true) {
      const ssize_t n = ::read(in_fd, buffer.data(), buffer.size());
      if (n < 0 && errno == EINTR) continue;
      if (n < 0) return ErrnoError(errno, "read", in_path);
      if (n == 0) break;
      const std::string_view chunk(buffer.data(), static_cast<size_t>(n));
      hasher.Update(chunk);
      A3D_RETURN_IF_ERROR(WriteAllAt(out_fd, chunk, offset, out_path));
      offset += n;
    }
    const std::string actual = hasher.FinishHex();
    if (actual != sha256) {
      return absl::DataLossError(absl::StrCat(in_path.string(), ": changed while stored (now ",
                                              actual, ", expected ", ToAbsl(sha256), ")"));
    }
    return absl::OkStatus();
  }

  fs::path root_;
  fs::path staging_;
};

}  // namespace

fs::path FileBlobPath(const fs::path& root, std::string_view sha256) {
  if (sha256.size() < 4) return root / sha256;
  return root / sha256.substr(0, 2) / sha256.substr(2, 2) / sha256;
}

absl::StatusOr<std::unique_ptr<BlobStore>> OpenFileBlobStore(const fs::path& root) {
  A3D_RETURN_IF_ERROR(Annotate(CreateDirectoriesDurably(root / "tmp"), "opening blob store"));
  return std::make_unique<FileBlobStore>(root);
}

}  // namespace a3d::server
