// Commands that move bytes: `a3d upload scan|recording|file`, `a3d blob get` and
// `a3d result fetch`. Each checks the study (or blob) with one quick call
// first, so a wrong id or an unreachable server is reported at once, not after hashing a
// folder and a transfer's retries.

#include <fmt/format.h>

#include <random>

#include "client/cli_args.h"
#include "client/cli_text.h"
#include "client/command_helpers.h"
#include "client/server_commands.h"
#include "core/capture/recording_io.h"
#include "core/importers/detect.h"

namespace a3d::client {

namespace fs = std::filesystem;

namespace {

// A transfer's progress bar. Steps of 10% when not on a TTY. `total_bytes` < 0: taken from
// the first report. Folder uploads end with the small tree blob, whose own (done, total)
// would move the bar back: it only moves forward.
class TransferBar {
 public:
  TransferBar(const CommandContext& ctx, std::string label, int64_t total_bytes = -1)
      : line_(ctx.Err(), ctx.err_is_tty, 0.1), label_(std::move(label)), total_(total_bytes) {}

  std::function<void(int64_t, int64_t)> Callback() {
    return [this](int64_t done, int64_t total) {
      if (total_ < 0) total_ = total;
      const double fraction = total_ > 0 ? std::min(1.0, static_cast<double>(done) / static_cast<double>(total_)) : 1.0;
      if (fraction < best_) return;
      best_ = fraction;
      line_.Update(fraction, Message());
    };
  }
  // Also when no byte had to be sent (the server had every blob already).
  void Done(int64_t total_bytes) {
    if (total_ < 0) total_ = total_bytes;
    best_ = 1.0;
    line_.Update(1.0, Message());
    line_.Finish();
  }

 private:
  std::string Message() const { return total_ >= 0 ? fmt::format("{} ({})", label_, FormatBytes(total_)) : label_; }

  ProgressLine line_;
  std::string label_;
  int64_t total_;
  double best_ = 0.0;
};

// Bytes of the files UploadTree sends (regular files, hidden ones skipped as it does).
int64_t FolderBytes(const fs::path& dir) {
  int64_t total = 0;
  std::error_code error;
  fs::recursive_directory_iterator it(dir, error);
  for (; !error && it != fs::recursive_directory_iterator(); it.increment(error)) {
    if (it->path().filename().string().rfind('.', 0) == 0) {
      if (it->is_directory(error)) it.disable_recursion_pending();
      continue;
    }
    if (it->is_regular_file(error)) total += static_cast<int64_t>(it->file_size(error));
  }
  return total;
}

// Existence checks that cannot throw (a permission error reads as "missing").
bool IsFolder(const fs::path& path) {
  std::error_code error;
  return fs::is_directory(path, error);
}
bool IsFile(const fs::path& path) {
  std::error_code error;
  return fs::is_regular_file(path, error);
}

// The last component of `path`, ignoring a trailing '/'.
std::string BaseName(const fs::path& path) {
  std::error_code error;
  fs::path normal = path.lexically_normal();
  if (normal.filename().empty()) normal = normal.parent_path();
  return fs::is_regular_file(path, error) ? normal.stem().string() : normal.filename().string();
}

// A fresh folder under the system temp dir once Create() succeeded, removed with its
// contents on destruction.
class TempFolder {
 public:
  TempFolder() = default;
  TempFolder(const TempFolder&) = delete;
  TempFolder& operator=(const TempFolder&) = delete;
  ~TempFolder() {
    std::error_code error;
    if (!path_.empty()) fs::remove_all(path_, error);
  }
  absl::Status Create() {
    std::random_device seed;
    std::error_code error;
    const fs::path base = fs::temp_directory_path(error);
    const fs::path path = base / fmt::format("a3d-upload-{:x}", (uint64_t{seed()} << 32) | seed());
    if (error || !fs::create_directories(path, error)) {
      return absl::PermissionDeniedError(fmt::format("{}: cannot create a temporary folder: {}", path.string(),
                                                     error.message()));
    }
    path_ = path;
    return absl::OkStatus();
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

struct UploadedTree {
  pb::BlobRef tree;
  int64_t folder_bytes = 0;  // of the files in it (the tree blob itself is a small listing)
};

absl::StatusOr<UploadedTree> UploadTreeWithBar(const CommandContext& ctx, int64_t study_id, const fs::path& dir,
                                               const std::string& label) {
  UploadedTree uploaded;
  uploaded.folder_bytes = FolderBytes(dir);
  TransferBar bar(ctx, label, uploaded.folder_bytes);
  A3D_ASSIGN_OR_RETURN(uploaded.tree, rpc::UploadTree(ctx.server->blobs(), study_id, dir,
                                                      ctx.server->Transfer(bar.Callback())));
  bar.Done(uploaded.folder_bytes);
  return uploaded;
}

absl::StatusOr<pb::BlobRef> UploadFileWithBar(const CommandContext& ctx, int64_t study_id, const fs::path& file,
                                              const std::string& media_type) {
  TransferBar bar(ctx, fmt::format("uploading {}", file.string()));
  A3D_ASSIGN_OR_RETURN(pb::BlobRef blob, rpc::UploadFile(ctx.server->blobs(), study_id, file, media_type,
                                                         ctx.server->Transfer(bar.Callback())));
  bar.Done(blob.size_bytes());
  return blob;
}

// The participant labelled `label` in the study, created when missing.
absl::StatusOr<pb::Participant> FindOrAddParticipant(const CommandContext& ctx, int64_t study_id, const std::string& label) {
  pb::ListParticipantsRequest list;
  *list.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(pb::ListParticipantsResponse participants,
                       Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::ListParticipants, list));
  for (const pb::Participant& participant : participants.participants()) {
    if (participant.label() == label) return participant;
  }
  pb::CreateParticipantRequest create;
  *create.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  create.set_label(label);
  A3D_ASSIGN_OR_RETURN(pb::Participant participant,
                       Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::CreateParticipant, create));
  ctx.Err() << fmt::format("added participant {} '{}' to study {}\n", participant.id().value(), label, study_id);
  return participant;
}

// `path` itself when it is a neutral recording folder; otherwise the recording imported
// and written into `temp` (the importers' errors name the file and record).
absl::StatusOr<fs::path> NeutralRecordingFolder(const CommandContext& ctx, const UploadRecordingArgs& args,
                                                TempFolder& temp) {
  std::error_code error;
  const bool neutral = fs::is_directory(args.path, error) && IsNeutralRecording(args.path);
  if (neutral && (args.format == "auto" || args.format == "neutral")) return args.path;
  std::string format = args.format;
  if (format == "auto") {
    A3D_ASSIGN_OR_RETURN(format, DetectRecordingFormat(args.path));
  }
  ctx.Err() << fmt::format("converting {} ({}) to the neutral recording format\n", args.path.string(), format);
  A3D_ASSIGN_OR_RETURN(Recording recording, ImportRecording(args.path, format, ImportOptions{}));
  A3D_RETURN_IF_ERROR(temp.Create());
  const fs::path out = temp.path() / BaseName(args.path);
  A3D_RETURN_IF_ERROR(WriteNeutralRecording(recording, out, {.overwrite = false, .copy_video = true}));
  return out;
}

// Result `result_id`, from its study's list (the API has no GetResult), or from every
// study the token may read when `study_id` is 0.
absl::StatusOr<pb::Result> FindResult(const CommandContext& ctx, int64_t result_id, int64_t study_id) {
  std::vector<int64_t> studies = {study_id};
  if (study_id == 0) {
    A3D_ASSIGN_OR_RETURN(pb::ListStudiesResponse all, ListAllStudies(ctx));
    studies.clear();
    for (const pb::Study& study : all.studies()) studies.push_back(study.id().value());
  }
  for (int64_t id : studies) {
    pb::ListResultsRequest request;
    *request.mutable_study_id() = MakeId<pb::StudyId>(id);
    A3D_ASSIGN_OR_RETURN(pb::ListResultsResponse results,
                         Unary(ctx, ctx.server->analytics(), &pb::AnalyticsService::Stub::ListResults, request));
    for (const pb::Result& result : results.results()) {
      if (result.id().value() == result_id) return result;
    }
  }
  return absl::NotFoundError(study_id == 0 ? fmt::format("result {} not found in any study this token may read", result_id)
                                           : fmt::format("result {} not found in study {}", result_id, study_id));
}

// Downloads `blob` to `out`: a FileTree into the new folder `out`, anything else as a file.
absl::Status Download(const CommandContext& ctx, const pb::BlobRef& blob, const fs::path& out) {
  TransferBar bar(ctx, fmt::format("downloading {}", out.string()));
  const rpc::TransferOptions options = ctx.server->Transfer(bar.Callback());
  if (blob.media_type() == rpc::kTreeMediaType) {
    A3D_RETURN_IF_ERROR(rpc::DownloadTree(ctx.server->blobs(), blob, out, options));
  } else {
    A3D_RETURN_IF_ERROR(rpc::DownloadBlobToFile(ctx.server->blobs(), blob, out, options));
  }
  bar.Done(blob.media_type() == rpc::kTreeMediaType ? -1 : blob.size_bytes());
  return absl::OkStatus();
}

}  // namespace

absl::Status UploadScan(const CommandContext& ctx, const UploadScanArgs& args) {
  if (!IsFolder(args.dir)) return absl::NotFoundError(fmt::format("{}: no such scan folder", args.dir.string()));
  A3D_RETURN_IF_ERROR(GetStudy(ctx, args.study_id).status());
  A3D_ASSIGN_OR_RETURN(UploadedTree uploaded,
                       UploadTreeWithBar(ctx, args.study_id, args.dir, fmt::format("uploading {}", args.dir.string())));
  pb::CreateScanRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(args.study_id);
  request.set_name(args.name.empty() ? BaseName(args.dir) : args.name);
  *request.mutable_tree() = uploaded.tree;
  A3D_ASSIGN_OR_RETURN(pb::Scan scan, Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::CreateScan, request));
  if (ctx.json) {
    PrintJson(ctx, scan);
    return absl::OkStatus();
  }
  ctx.Out() << fmt::format("scan {} '{}' uploaded to study {} ({})\n", scan.id().value(), scan.name(),
                           scan.study_id().value(), FormatBytes(uploaded.folder_bytes))
            << fmt::format("ingest job {} queued; follow it with: a3d job watch {}\n", scan.ingest_job_id().value(),
                           scan.ingest_job_id().value());
  return absl::OkStatus();
}

absl::Status UploadRecording(const CommandContext& ctx, const UploadRecordingArgs& args) {
  if (!IsFolder(args.path) && !IsFile(args.path)) return absl::NotFoundError(fmt::format("{}: no such recording", args.path.string()));
  if (args.participant.empty()) return UsageError("--participant LABEL is required");
  A3D_RETURN_IF_ERROR(GetStudy(ctx, args.study_id).status());
  TempFolder temp;
  A3D_ASSIGN_OR_RETURN(fs::path folder, NeutralRecordingFolder(ctx, args, temp));
  A3D_ASSIGN_OR_RETURN(pb::Participant participant, FindOrAddParticipant(ctx, args.study_id, args.participant));
  A3D_ASSIGN_OR_RETURN(UploadedTree uploaded,
                       UploadTreeWithBar(ctx, args.study_id, folder, fmt::format("uploading {}", args.path.string())));
  pb::CreateRecordingRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(args.study_id);
  *request.mutable_participant_id() = participant.id();
  request.set_name(args.name.empty() ? BaseName(args.path) : args.name);
  *request.mutable_tree() = uploaded.tree;
  A3D_ASSIGN_OR_RETURN(pb::Recording recording,
                       Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::CreateRecording, request));
  if (ctx.json) {
    PrintJson(ctx, recording);
    return absl::OkStatus();
  }
  ctx.Out() << fmt::format("recording {} '{}' of participant {} uploaded to study {} ({})\n", recording.id().value(),
                           recording.name(), participant.label(), recording.study_id().value(),
                           FormatBytes(uploaded.folder_bytes))
            << fmt::format("ingest job {} queued; follow it with: a3d job watch {}\n", recording.ingest_job_id().value(),
                           recording.ingest_job_id().value());
  return absl::OkStatus();
}

absl::Status UploadFile(const CommandContext& ctx, const UploadFileArgs& args) {
  if (!IsFile(args.file)) return absl::NotFoundError(fmt::format("{}: no such file", args.file.string()));
  A3D_RETURN_IF_ERROR(GetStudy(ctx, args.study_id).status());
  const std::string media_type = args.media_type.empty() ? rpc::MediaTypeForPath(args.file) : args.media_type;
  A3D_ASSIGN_OR_RETURN(pb::BlobRef blob, UploadFileWithBar(ctx, args.study_id, args.file, media_type));
  if (ctx.json) {
    PrintJson(ctx, blob);
  } else {
    ctx.Out() << fmt::format("{}  {}  {}\n", blob.sha256(), blob.size_bytes(), blob.media_type());
  }
  return absl::OkStatus();
}

absl::Status BlobGet(const CommandContext& ctx, const std::string& sha256, const fs::path& out) {
  pb::StatBlobRequest request;
  request.set_sha256(sha256);
  A3D_ASSIGN_OR_RETURN(pb::BlobRef blob, Unary(ctx, ctx.server->blobs(), &pb::BlobService::Stub::StatBlob, request));
  // `blob get` fetches the bytes as they are, a tree blob too (its JSON listing).
  TransferBar bar(ctx, fmt::format("downloading {}", out.string()));
  A3D_RETURN_IF_ERROR(rpc::DownloadBlobToFile(ctx.server->blobs(), blob, out, ctx.server->Transfer(bar.Callback())));
  bar.Done(blob.size_bytes());
  if (ctx.json) {
    PrintJson(ctx, blob);
  } else {
    ctx.Out() << fmt::format("wrote {} ({}, {}) to {}\n", blob.sha256(), FormatBytes(blob.size_bytes()),
                             blob.media_type().empty() ? "no media type" : blob.media_type(), out.string());
  }
  return absl::OkStatus();
}

absl::Status ResultFetch(const CommandContext& ctx, int64_t result_id, int64_t study_id, const fs::path& out) {
  A3D_ASSIGN_OR_RETURN(pb::Result result, FindResult(ctx, result_id, study_id));
  if (result.blob().sha256().empty()) {
    return absl::NotFoundError(fmt::format("result {} ({}) has no blob to fetch; its summary: {}", result_id,
                                           result.kind(), StructJson(result.summary())));
  }
  A3D_RETURN_IF_ERROR(Download(ctx, result.blob(), out));
  if (ctx.json) {
    PrintJson(ctx, result);
  } else {
    const bool tree = result.blob().media_type() == rpc::kTreeMediaType;
    ctx.Out() << fmt::format("wrote result {} ({}, job {}) to {}{}\n", result_id, result.kind(),
                             result.job_id().value(), out.string(), tree ? " (folder)" : "");
  }
  return absl::OkStatus();
}

}  // namespace a3d::client
