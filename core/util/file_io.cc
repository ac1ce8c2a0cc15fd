#include "core/util/file_io.h"

#include <zlib.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "core/util/status.h"

namespace a3d {
namespace fs = std::filesystem;

absl::StatusOr<std::string> ReadFileToString(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (!fs::exists(path)) return absl::NotFoundError(absl::StrCat(path.string(), ": no such file"));
    return absl::PermissionDeniedError(
        absl::StrCat(path.string(), ": cannot open: ", std::strerror(errno)));
  }
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) return absl::DataLossError(absl::StrCat(path.string(), ": read failed"));
  return buffer.str();
}

absl::StatusOr<std::string> ReadGzipFileToString(const fs::path& path) {
  if (!fs::exists(path)) return absl::NotFoundError(absl::StrCat(path.string(), ": no such file"));
  gzFile file = gzopen(path.c_str(), "rb");
  if (file == nullptr) {
    return absl::PermissionDeniedError(absl::StrCat(path.string(), ": cannot open"));
  }
  std::string out;
  char buffer[1 << 16];
  int n = 0;
  while ((n = gzread(file, buffer, sizeof(buffer))) > 0) out.append(buffer, n);
  int errnum = Z_OK;
  const char* message = gzerror(file, &errnum);
  const std::string error_text = message ? message : "";
  gzclose(file);
  if (n < 0 || (errnum != Z_OK && errnum != Z_STREAM_END)) {
    return absl::DataLossError(
        absl::StrCat(path.string(), ": corrupt or truncated gzip stream: ", error_text,
                     " (after ", out.size(), " decompressed bytes)"));
  }
  return out;
}

absl::Status WriteFileAtomically(const fs::path& path, std::string_view content) {
  std::random_device seed_source;
  const fs::path temp =
      path.parent_path() / absl::StrCat(".", path.filename().string(), ".tmp", seed_source());
  {
    std::ofstream out(temp, std::ios::binary | std::ios::trunc);
    if (!out) {
      return absl::PermissionDeniedError(
          absl::StrCat(temp.string(), ": cannot create: ", std::strerror(errno)));
    }
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      std::error_code ignored;
      fs::remove(temp, ignored);
      return absl::DataLossError(absl::StrCat(temp.string(), ": write failed"));
    }
  }
  std::error_code error;
  fs::rename(temp, path, error);
  if (error) {
    fs::remove(temp, error);
    return absl::InternalError(absl::StrCat("rename to ", path.string(), " failed"));
  }
  return absl::OkStatus();
}

absl::Status CheckExists(const fs::path& path, std::string_view what) {
  if (fs::exists(path)) return absl::OkStatus();
  return absl::NotFoundError(absl::StrCat(ToAbsl(what), " not found: ", path.string()));
}

}  // namespace a3d
