// Blobs and resumable uploads.
#include <algorithm>
#include <fstream>

#include "absl/strings/str_cat.h"
#include "core/util/sha256.h"
#include "core/util/status.h"
#include "proto/rpc/blob_transfer.h"
#include "server/service/service_impl.h"

namespace a3d::server {

namespace fs = std::filesystem;

namespace {

class StoreBlobReader final : public BlobReader {
 public:
  StoreBlobReader(std::unique_ptr<BlobStream> stream, int64_t remaining)
      : stream_(std::move(stream)), remaining_(remaining) {}
  int64_t size_bytes() const override { return stream_->size_bytes(); }
  absl::StatusOr<std::string> Read(int64_t max_bytes) override {
    if (remaining_ == 0) return std::string();
    const int64_t want = remaining_ < 0 ? max_bytes : std::min(max_bytes, remaining_);
    A3D_ASSIGN_OR_RETURN(std::string data, stream_->Read(want));
    if (remaining_ > 0) remaining_ -= static_cast<int64_t>(data.size());
    return data;
  }

 private:
  std::unique_ptr<BlobStream> stream_;
  int64_t remaining_;  // -1: to the end
};

}  // namespace

absl::StatusOr<pb::BlobRef> ServiceImpl::LoadBlob(std::string_view sha256) {
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT size_bytes, media_type FROM blobs WHERE sha256 = ?"));
  query.Bind(1, sha256);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("blob ", ToAbsl(sha256), " is not stored"));
  pb::BlobRef blob;
  blob.set_sha256(std::string(sha256));
  blob.set_size_bytes(query.ColumnInt64(0));
  blob.set_media_type(query.ColumnText(1));
  return blob;
}

absl::StatusOr<pb::BlobRef> ServiceImpl::RequireStudyBlob(std::string_view sha256, int64_t study_id) {
  if (!IsSha256Hex(sha256)) {
    return absl::InvalidArgumentError(absl::StrCat("'", ToAbsl(sha256), "' is not a SHA-256 (64 lower-case hex digits)"));
  }
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT 1 FROM blob_studies WHERE sha256 = ? AND study_id = ?"));
  query.Bind(1, sha256).Bind(2, study_id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) {
    return absl::NotFoundError(absl::StrCat("blob ", ToAbsl(sha256), " was not uploaded to study ", study_id));
  }
  return LoadBlob(sha256);
}

absl::Status ServiceImpl::LinkBlobToStudy(std::string_view sha256, int64_t study_id) {
  A3D_ASSIGN_OR_RETURN(Statement link, db_->Prepare("INSERT OR IGNORE INTO blob_studies (sha256, study_id) VALUES (?, ?)"));
  link.Bind(1, sha256).Bind(2, study_id);
  return link.Run();
}

absl::Status ServiceImpl::RequireStoredTree(const pb::BlobRef& tree_ref, int64_t study_id) {
  A3D_ASSIGN_OR_RETURN(pb::BlobRef stored, RequireStudyBlob(tree_ref.sha256(), study_id));
  if (stored.media_type() != rpc::kTreeMediaType) {
    return absl::InvalidArgumentError(absl::StrCat("blob ", tree_ref.sha256(), " has media type '", stored.media_type(),
                                                   "', not a folder tree (", rpc::kTreeMediaType, ")"));
  }
  A3D_ASSIGN_OR_RETURN(std::string json, blobs_->ReadAll(tree_ref.sha256()));
  auto tree = rpc::ParseTree(json);
  if (!tree.ok()) return Annotate(tree.status(), absl::StrCat("folder tree ", tree_ref.sha256()));
  if (tree->entries().empty()) {
    return absl::InvalidArgumentError(absl::StrCat("folder tree ", tree_ref.sha256(), " is empty"));
  }
  for (const pb::TreeEntry& entry : tree->entries()) {
    auto blob = RequireStudyBlob(entry.blob().sha256(), study_id);
    if (!blob.ok()) return Annotate(blob.status(), absl::StrCat("folder tree entry ", entry.path()));
    if (blob->size_bytes() != entry.blob().size_bytes()) {
      return absl::InvalidArgumentError(absl::StrCat("folder tree entry ", entry.path(), ": size ", entry.blob().size_bytes(),
                                                     " but the stored blob has ", blob->size_bytes(), " bytes"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<pb::BlobRef> ServiceImpl::MoveFileIntoStore(const fs::path& file, int64_t study_id,
                                                           const std::string& media_type) {
  A3D_ASSIGN_OR_RETURN(std::string sha256, Sha256FileHex(file));
  std::error_code error;
  const int64_t size = static_cast<int64_t>(fs::file_size(file, error));
  if (error) return absl::InternalError(absl::StrCat(file.string(), ": ", error.message()));
  // PutFile renames the file into the store (it lives under the data dir, on the store's
  // filesystem), so the bytes are not copied.
  A3D_RETURN_IF_ERROR(blobs_->PutFile(file, sha256));
  std::lock_guard lock(mu_);
  return RecordBlob(sha256, size, media_type, study_id);
}

absl::StatusOr<pb::BlobRef> ServiceImpl::RecordBlob(const std::string& sha256, int64_t size_bytes,
                                                    const std::string& media_type, int64_t study_id) {
  A3D_ASSIGN_OR_RETURN(Statement insert,
                       db_->Prepare("INSERT OR IGNORE INTO blobs (sha256, size_bytes, media_type, created_unix_ns) VALUES (?, ?, ?, ?)"));
  insert.Bind(1, sha256).Bind(2, size_bytes).Bind(3, media_type).Bind(4, Now());
  A3D_RETURN_IF_ERROR(insert.Run());
  A3D_RETURN_IF_ERROR(LinkBlobToStudy(sha256, study_id));
  return LoadBlob(sha256);
}

absl::StatusOr<pb::BlobRef> ServiceImpl::StoreBytes(const std::string& bytes, int64_t study_id,
                                                    const std::string& media_type) {
  A3D_ASSIGN_OR_RETURN(std::string sha256, blobs_->PutBytes(bytes));
  std::lock_guard lock(mu_);
  return RecordBlob(sha256, static_cast<int64_t>(bytes.size()), media_type, study_id);
}

absl::StatusOr<pb::BlobRef> ServiceImpl::StoreFolderAsTree(const fs::path& dir, int64_t study_id) {
  std::vector<fs::path> files;
  std::error_code error;
  for (fs::recursive_directory_iterator it(dir, error), end; !error && it != end; it.increment(error)) {
    if (it->is_regular_file()) files.push_back(fs::relative(it->path(), dir));
  }
  if (error) return absl::InternalError(absl::StrCat("listing ", dir.string(), ": ", error.message()));
  std::sort(files.begin(), files.end(), [](const fs::path& a, const fs::path& b) {
    return a.generic_string() < b.generic_string();
  });
  pb::FileTree tree;
  for (const fs::path& relative : files) {
    pb::TreeEntry* entry = tree.add_entries();
    entry->set_path(relative.generic_string());
    A3D_ASSIGN_OR_RETURN(*entry->mutable_blob(), MoveFileIntoStore(dir / relative, study_id, rpc::MediaTypeForPath(relative)));
  }
  return StoreBytes(rpc::TreeToJson(tree), study_id, rpc::kTreeMediaType);
}

// ---------------------------------------------------------------------------- uploads

absl::StatusOr<pb::Upload> ServiceImpl::LoadUpload(std::string_view upload_id) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT study_id, size_bytes, sha256, media_type, state FROM uploads WHERE id = ?"));
  query.Bind(1, upload_id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("upload '", ToAbsl(upload_id), "' does not exist"));
  pb::Upload upload;
  upload.set_upload_id(std::string(upload_id));
  upload.mutable_study_id()->set_value(query.ColumnInt64(0));
  upload.set_size_bytes(query.ColumnInt64(1));
  upload.set_sha256(query.ColumnText(2));
  upload.set_media_type(query.ColumnText(3));
  upload.set_state(static_cast<pb::UploadState>(query.ColumnInt64(4)));
  if (upload.state() == pb::UPLOAD_STATE_COMPLETE) {
    upload.set_committed_bytes(upload.size_bytes());
    A3D_ASSIGN_OR_RETURN(*upload.mutable_blob(), LoadBlob(upload.sha256()));
  } else {
    A3D_ASSIGN_OR_RETURN(int64_t committed, staging_->CommittedBytes(upload_id));
    upload.set_committed_bytes(committed);
  }
  return upload;
}

absl::StatusOr<pb::Upload> ServiceImpl::CreateUpload(const Principal& principal, const pb::CreateUploadRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  if (!IsSha256Hex(request.sha256())) {
    return absl::InvalidArgumentError(absl::StrCat("upload sha256 '", request.sha256(),
                                                   "' is not 64 lower-case hex digits"));
  }
  if (request.size_bytes() < 0) return absl::InvalidArgumentError("upload size_bytes is negative");
  if (request.size_bytes() > options_.max_upload_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("upload of ", request.size_bytes(), " bytes exceeds the server's limit of ",
                                                     options_.max_upload_bytes, " bytes (a3d-server --max-upload-bytes)"));
  }
  const std::string media_type = request.media_type().empty() ? "application/octet-stream" : request.media_type();
  const std::string upload_id = absl::StrCat("u", RandomHex(16));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  auto existing = LoadBlob(request.sha256());
  const bool already_stored = existing.ok() && existing->size_bytes() == request.size_bytes();
  if (!already_stored) A3D_RETURN_IF_ERROR(staging_->Create(upload_id));
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    A3D_ASSIGN_OR_RETURN(Statement insert,
                         db_->Prepare("INSERT INTO uploads (id, study_id, size_bytes, sha256, media_type, state, "
                                      "created_unix_ns, updated_unix_ns) VALUES (?, ?, ?, ?, ?, ?, ?, ?)"));
    insert.Bind(1, upload_id).Bind(2, study_id).Bind(3, request.size_bytes()).Bind(4, request.sha256())
        .Bind(5, media_type)
        .Bind(6, static_cast<int64_t>(already_stored ? pb::UPLOAD_STATE_COMPLETE : pb::UPLOAD_STATE_OPEN))
        .Bind(7, Now()).Bind(8, Now());
    A3D_RETURN_IF_ERROR(insert.Run());
    // Content addressing: a blob already stored is not sent again; the study gains access.
    if (already_stored) A3D_RETURN_IF_ERROR(LinkBlobToStudy(request.sha256(), study_id));
    return absl::OkStatus();
  }));
  return LoadUpload(upload_id);
}

absl::StatusOr<pb::Upload> ServiceImpl::GetUpload(const Principal& principal, const pb::GetUploadRequest& request) {
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(pb::Upload upload, LoadUpload(request.upload_id()));
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, upload.study_id().value()));
  return upload;
}

absl::StatusOr<pb::Upload> ServiceImpl::AppendUpload(const Principal& principal, const pb::UploadChunk& chunk) {
  pb::Upload upload;
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(upload, LoadUpload(chunk.upload_id()));
  }
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, upload.study_id().value()));
  if (upload.state() == pb::UPLOAD_STATE_COMPLETE) {
    if (chunk.data().empty() || chunk.offset() + static_cast<int64_t>(chunk.data().size()) <= upload.size_bytes()) {
      return upload;  // a resent last chunk after a lost reply
    }
  }
  if (static_cast<int64_t>(chunk.data().size()) > options_.max_chunk_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("upload ", chunk.upload_id(), ": chunk of ", chunk.data().size(),
                                                     " bytes exceeds the limit of ", options_.max_chunk_bytes, " bytes per chunk"));
  }
  if (chunk.offset() + static_cast<int64_t>(chunk.data().size()) > upload.size_bytes()) {
    return absl::InvalidArgumentError(absl::StrCat("upload ", chunk.upload_id(), ": chunk at offset ", chunk.offset(), " with ",
                                                   chunk.data().size(), " bytes runs past the declared size of ",
                                                   upload.size_bytes(), " bytes"));
  }
  // One writer per upload; other uploads and requests proceed in parallel.
  std::shared_ptr<std::mutex> upload_lock;
  {
    std::lock_guard lock(upload_locks_mu_);
    auto& slot = upload_locks_[chunk.upload_id()];
    if (!slot) slot = std::make_shared<std::mutex>();
    upload_lock = slot;
  }
  std::lock_guard writer(*upload_lock);
  A3D_ASSIGN_OR_RETURN(int64_t committed, staging_->Append(chunk.upload_id(), chunk.offset(), chunk.data()));
  uploaded_bytes_total_ += static_cast<int64_t>(chunk.data().size());
  upload.set_committed_bytes(committed);
  if (committed < upload.size_bytes()) return upload;

  // The last byte arrived: verify and publish atomically, or discard everything.
  absl::Status put = blobs_->PutFile(staging_->PathOf(chunk.upload_id()), upload.sha256());
  std::lock_guard lock(mu_);
  if (!put.ok()) {
    (void)staging_->Discard(chunk.upload_id());
    A3D_ASSIGN_OR_RETURN(Statement remove, db_->Prepare("DELETE FROM uploads WHERE id = ?"));
    remove.Bind(1, chunk.upload_id());
    A3D_RETURN_IF_ERROR(remove.Run());
    return Annotate(put, absl::StrCat("upload ", chunk.upload_id(), " was discarded"));
  }
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    A3D_RETURN_IF_ERROR(RecordBlob(upload.sha256(), upload.size_bytes(), upload.media_type(), upload.study_id().value()).status());
    A3D_ASSIGN_OR_RETURN(Statement update, db_->Prepare("UPDATE uploads SET state = ?, updated_unix_ns = ? WHERE id = ?"));
    update.Bind(1, static_cast<int64_t>(pb::UPLOAD_STATE_COMPLETE)).Bind(2, Now()).Bind(3, chunk.upload_id());
    return update.Run();
  }));
  return LoadUpload(chunk.upload_id());
}

absl::StatusOr<pb::BlobRef> ServiceImpl::StatBlob(const Principal& principal, const pb::StatBlobRequest& request) {
  std::lock_guard lock(mu_);
  if (principal.role == pb::ROLE_ADMIN || principal.role == pb::ROLE_WORKER) {
    if (!IsSha256Hex(request.sha256())) {
      return absl::InvalidArgumentError(absl::StrCat("'", request.sha256(), "' is not a SHA-256 (64 lower-case hex digits)"));
    }
    return LoadBlob(request.sha256());
  }
  // Others see a blob only through a study in their scope.
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT study_id FROM blob_studies WHERE sha256 = ?"));
  query.Bind(1, request.sha256());
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    if (Authorize(principal, Action::kReadStudy, query.ColumnInt64(0)).ok()) return LoadBlob(request.sha256());
  }
  return absl::NotFoundError(absl::StrCat("blob ", request.sha256(), " is not stored in a study this token may read"));
}

absl::StatusOr<std::unique_ptr<BlobReader>> ServiceImpl::OpenBlob(const Principal& principal,
                                                                  const pb::DownloadBlobRequest& request) {
  pb::StatBlobRequest stat;
  stat.set_sha256(request.sha256());
  A3D_ASSIGN_OR_RETURN(pb::BlobRef blob, StatBlob(principal, stat));
  if (request.offset() < 0 || request.offset() > blob.size_bytes()) {
    return absl::OutOfRangeError(absl::StrCat("blob ", request.sha256(), ": offset ", request.offset(),
                                              " is outside its ", blob.size_bytes(), " bytes"));
  }
  if (request.length() < 0) return absl::InvalidArgumentError("download length is negative");
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<BlobStream> stream, blobs_->Open(request.sha256(), request.offset()));
  return std::unique_ptr<BlobReader>(
      std::make_unique<StoreBlobReader>(std::move(stream), request.length() == 0 ? -1 : request.length()));
}

}  // namespace a3d::server
