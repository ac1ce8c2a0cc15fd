// Folders as FileTree blobs (common.proto): every file a blob, then the tree itself as a
// JSON blob. Downloads stage into a hidden sibling and rename it at the end, so `dir`
// appears whole or not at all.

#include <google/protobuf/util/json_util.h>

#include <algorithm>
#include <random>
#include <set>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/sha256.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"

namespace a3d::rpc {
namespace pb = ::attention3d::v1;
namespace fs = std::filesystem;

namespace {

// Why `path` breaks the FileTree path rules; empty when it is fine.
std::string PathProblem(const std::string& path) {
  if (path.empty()) return "empty path";
  if (path.front() == '/') return "absolute path";
  if (path.find('\\') != std::string::npos) return "backslash in path (separators are '/')";
  if (path.find('\0') != std::string::npos) return "NUL character in path";
  size_t begin = 0;
  for (;;) {
    const size_t end = path.find('/', begin);
    const std::string component = path.substr(begin, end == std::string::npos ? std::string::npos : end - begin);
    if (component.empty()) return "empty path component";
    if (component == "." || component == "..") return absl::StrCat("'", component, "' component");
    if (end == std::string::npos) return "";
    begin = end + 1;
  }
}

absl::Status CheckTree(const pb::FileTree& tree) {
  std::set<std::string> files;
  for (int i = 0; i < tree.entries_size(); ++i) {
    const pb::TreeEntry& entry = tree.entries(i);
    const std::string where = absl::StrCat("file tree entry ", i, " ('", entry.path(), "')");
    const std::string problem = PathProblem(entry.path());
    if (!problem.empty()) return absl::InvalidArgumentError(absl::StrCat(where, ": ", problem));
    if (i > 0 && !(tree.entries(i - 1).path() < entry.path())) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": paths must be sorted and unique; it follows '",
                                                     tree.entries(i - 1).path(), "'"));
    }
    if (!IsSha256Hex(entry.blob().sha256())) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": blob sha256 '", entry.blob().sha256(),
                                                     "' is not 64 lower-case hex digits"));
    }
    if (entry.blob().size_bytes() < 0) return absl::InvalidArgumentError(absl::StrCat(where, ": negative size"));
    files.insert(entry.path());
  }
  // A path may not be both a file and a folder ("a" and "a/b").
  for (const std::string& path : files) {
    for (size_t slash = path.find('/'); slash != std::string::npos; slash = path.find('/', slash + 1)) {
      if (files.count(path.substr(0, slash))) {
        return absl::InvalidArgumentError(
            absl::StrCat("file tree: '", path.substr(0, slash), "' is a file and also a folder of '", path, "'"));
      }
    }
  }
  return absl::OkStatus();
}

bool IsHidden(const fs::path& relative) {
  for (const fs::path& component : relative) {
    const std::string name = component.string();
    if (!name.empty() && name.front() == '.') return true;
  }
  return false;
}

// The regular files under `dir` (hidden ones skipped) as sorted relative '/' paths.
absl::StatusOr<std::vector<std::string>> ListFiles(const fs::path& dir) {
  std::error_code error;
  if (!fs::is_directory(dir, error)) return absl::NotFoundError(absl::StrCat(dir.string(), ": no such folder to upload"));
  std::vector<std::string> files;
  fs::recursive_directory_iterator it(dir, error);
  for (; !error && it != fs::recursive_directory_iterator(); it.increment(error)) {
    const fs::path relative = it->path().lexically_relative(dir);
    if (IsHidden(relative)) {
      if (it->is_directory(error)) it.disable_recursion_pending();
      continue;
    }
    if (!it->is_regular_file(error)) continue;
    const std::string path = relative.generic_string();
    const std::string problem = PathProblem(path);
    if (!problem.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(it->path().string(), ": cannot be stored in a file tree: ", problem));
    }
    files.push_back(path);
  }
  if (error) return absl::UnavailableError(absl::StrCat(dir.string(), ": cannot list: ", error.message()));
  std::sort(files.begin(), files.end());
  return files;
}

// Reports progress over a whole folder: `done_before` bytes of earlier files plus this one's.
TransferOptions WithFolderProgress(const TransferOptions& options, int64_t done_before, int64_t total) {
  TransferOptions file_options = options;
  if (options.progress) {
    file_options.progress = [&options, done_before, total](int64_t done, int64_t) {
      options.progress(done_before + done, total);
    };
  }
  return file_options;
}

}  // namespace

std::string MediaTypeForPath(const fs::path& file) {
  std::string extension = file.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(), [](unsigned char c) { return std::tolower(c); });
  static const std::pair<const char*, const char*> kTypes[] = {
      {".json", "application/json"}, {".csv", "text/csv"},     {".txt", "text/plain"},
      {".png", "image/png"},         {".jpg", "image/jpeg"},   {".jpeg", "image/jpeg"},
      {".mp4", "video/mp4"},         {".mkv", "video/x-matroska"}, {".avi", "video/x-msvideo"},
      {".ply", "application/x-ply"}, {".gz", "application/gzip"}};
  for (const auto& [suffix, type] : kTypes) {
    if (extension == suffix) return type;
  }
  return "application/octet-stream";
}

absl::StatusOr<pb::FileTree> ParseTree(const std::string& json) {
  pb::FileTree tree;
  const auto status = google::protobuf::util::JsonStringToMessage(json, &tree);
  if (!status.ok()) return absl::InvalidArgumentError(absl::StrCat("file tree JSON: ", status.ToString()));
  A3D_RETURN_IF_ERROR(CheckTree(tree));
  return tree;
}

std::string TreeToJson(const pb::FileTree& tree) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  A3D_CHECK(google::protobuf::util::MessageToJsonString(tree, &json, options).ok());
  return json;
}

absl::StatusOr<pb::BlobRef> UploadTree(pb::BlobService::Stub& stub, int64_t study_id, const fs::path& dir,
                                       const TransferOptions& options) {
  A3D_ASSIGN_OR_RETURN(std::vector<std::string> files, ListFiles(dir));
  int64_t total = 0;
  for (const std::string& path : files) {
    std::error_code error;
    total += static_cast<int64_t>(fs::file_size(dir / path, error));
  }
  pb::FileTree tree;
  int64_t done = 0;
  for (const std::string& path : files) {
    A3D_LOG_DEBUG("uploading {}", (dir / path).string());
    A3D_ASSIGN_OR_RETURN(pb::BlobRef blob, UploadFile(stub, study_id, dir / path, MediaTypeForPath(path),
                                                      WithFolderProgress(options, done, total)));
    done += blob.size_bytes();
    pb::TreeEntry* entry = tree.add_entries();
    entry->set_path(path);
    *entry->mutable_blob() = std::move(blob);
  }
  TransferOptions quiet = options;  // the progress is over the files; the tree is tiny
  quiet.progress = nullptr;
  return UploadBytes(stub, study_id, TreeToJson(tree), kTreeMediaType, quiet);
}

absl::Status DownloadTree(pb::BlobService::Stub& stub, const pb::BlobRef& tree_blob, const fs::path& dir,
                          const TransferOptions& options) {
  std::error_code error;
  if (fs::exists(dir, error)) {
    return absl::AlreadyExistsError(absl::StrCat(dir.string(), ": already exists (a tree downloads into a new folder)"));
  }
  if (!tree_blob.media_type().empty() && tree_blob.media_type() != kTreeMediaType) {
    return absl::InvalidArgumentError(absl::StrCat("blob ", tree_blob.sha256(), " is ", tree_blob.media_type(),
                                                   ", not a file tree (", kTreeMediaType, ")"));
  }
  TransferOptions quiet = options;
  quiet.progress = nullptr;
  A3D_ASSIGN_OR_RETURN(std::string json, DownloadBlobBytes(stub, tree_blob, quiet));
  absl::StatusOr<pb::FileTree> tree = ParseTree(json);
  if (!tree.ok()) return Annotate(tree.status(), absl::StrCat("tree blob ", tree_blob.sha256()));
  std::random_device seed;
  const fs::path staging = dir.parent_path() / absl::StrCat(".", dir.filename().string(), ".partial", seed());
  fs::create_directories(staging, error);
  if (error) return absl::PermissionDeniedError(absl::StrCat(staging.string(), ": cannot create: ", error.message()));
  int64_t total = 0, done = 0;
  for (const pb::TreeEntry& entry : tree->entries()) total += entry.blob().size_bytes();
  absl::Status status;
  for (const pb::TreeEntry& entry : tree->entries()) {
    status = DownloadBlobToFile(stub, entry.blob(), staging / entry.path(), WithFolderProgress(options, done, total));
    if (!status.ok()) {
      // Name the file as the tree does, not by the staging folder that is about to go.
      std::string message(status.message());
      const std::string prefix = (staging / entry.path()).string() + ": ";
      if (message.rfind(prefix, 0) == 0) message.erase(0, prefix.size());
      status = absl::Status(status.code(), absl::StrCat("file tree entry '", entry.path(), "': ", message));
      break;
    }
    done += entry.blob().size_bytes();
  }
  if (status.ok()) {
    fs::rename(staging, dir, error);
    if (error) status = absl::InternalError(absl::StrCat("rename to ", dir.string(), ": ", error.message()));
  }
  if (!status.ok()) fs::remove_all(staging, error);
  return status;
}

}  // namespace a3d::rpc
