// Single-blob uploads and downloads (folders are in file_tree.cc). Both directions resume
// after transient failures from the byte the other side has: an upload asks the server for
// committed_bytes, a download asks for the blob from the offset it reached. Bytes are
// hashed as they pass, so nothing is read twice for verification.

#include "proto/rpc/blob_transfer.h"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <random>

#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/sha256.h"
#include "core/util/status.h"
#include "proto/rpc/channel.h"
#include "proto/rpc/transfer_retry.h"

namespace a3d::rpc {
namespace pb = ::attention3d::v1;
namespace fs = std::filesystem;

namespace {

// Bytes [offset, offset + max_bytes) of what is being uploaded.
using ReadAtFn = std::function<absl::StatusOr<std::string>(int64_t offset, int64_t max_bytes)>;

struct UploadSource {
  std::string label;  // for messages: the file path, or "N bytes in memory"
  int64_t size_bytes = 0;
  std::string sha256;
  ReadAtFn read_at;
};

ReadAtFn FileReader(const fs::path& file) {
  auto in = std::make_shared<std::ifstream>(file, std::ios::binary);
  return [in, file](int64_t offset, int64_t max_bytes) -> absl::StatusOr<std::string> {
    if (!*in) in->clear();
    in->seekg(offset);
    std::string data(static_cast<size_t>(max_bytes), '\0');
    in->read(data.data(), static_cast<std::streamsize>(max_bytes));
    if (in->gcount() != max_bytes) {
      return absl::DataLossError(absl::StrCat(file.string(), ": read ", in->gcount(), " of ", max_bytes,
                                              " bytes at offset ", offset, " (file changed during upload?)"));
    }
    return data;
  };
}

absl::StatusOr<pb::Upload> CreateUpload(pb::BlobService::Stub& stub, int64_t study_id,
                                        const UploadSource& source, const std::string& media_type,
                                        const TransferOptions& options, RetryBudget& retry) {
  pb::CreateUploadRequest request;
  request.mutable_study_id()->set_value(study_id);
  request.set_size_bytes(source.size_bytes);
  request.set_sha256(source.sha256);
  request.set_media_type(media_type);
  for (;;) {
    grpc::ClientContext context;
    PrepareContext(&context, options.token, kUnaryCallTimeout);
    pb::Upload upload;
    const absl::Status status = FromGrpc(stub.CreateUpload(&context, request, &upload));
    if (status.ok()) return upload;
    A3D_RETURN_IF_ERROR(retry.After(status, absl::StrCat("declaring the upload of ", source.label)));
  }
}

absl::StatusOr<pb::Upload> GetUpload(pb::BlobService::Stub& stub, const std::string& upload_id,
                                     const UploadSource& source, const TransferOptions& options,
                                     RetryBudget& retry) {
  pb::GetUploadRequest request;
  request.set_upload_id(upload_id);
  for (;;) {
    grpc::ClientContext context;
    PrepareContext(&context, options.token, kUnaryCallTimeout);
    pb::Upload upload;
    const absl::Status status = FromGrpc(stub.GetUpload(&context, request, &upload));
    if (status.ok()) return upload;
    A3D_RETURN_IF_ERROR(retry.After(status, absl::StrCat("asking where to resume the upload of ", source.label)));
  }
}

// One UploadChunks stream from upload->committed_bytes() to the end. On success *upload is
// the server's answer (COMPLETE when it verified the blob).
absl::Status SendChunks(pb::BlobService::Stub& stub, const UploadSource& source,
                        const TransferOptions& options, pb::Upload* upload) {
  grpc::ClientContext context;
  PrepareContext(&context, options.token);
  // Blob bytes are mostly compressed already (video, PNG, JPEG); gzip on them cost 6x in
  // upload throughput (bench/service_bench: 35 vs 238 MiB/s), so chunks go uncompressed.
  context.set_compression_algorithm(GRPC_COMPRESS_NONE);
  pb::Upload response;
  std::unique_ptr<grpc::ClientWriter<pb::UploadChunk>> writer = stub.UploadChunks(&context, &response);
  int64_t offset = upload->committed_bytes();
  const int64_t chunk_bytes = std::max<int64_t>(1, options.chunk_bytes);
  // An empty blob still needs one (empty) chunk: the stream names the upload in its chunks.
  bool send_empty = source.size_bytes == 0;
  while (offset < source.size_bytes || send_empty) {
    send_empty = false;
    absl::StatusOr<std::string> data = source.read_at(offset, std::min(chunk_bytes, source.size_bytes - offset));
    if (!data.ok()) {
      context.TryCancel();
      writer->Finish();
      return data.status();
    }
    pb::UploadChunk chunk;
    chunk.set_upload_id(upload->upload_id());
    chunk.set_offset(offset);
    const int64_t size = static_cast<int64_t>(data->size());
    chunk.set_data(std::move(*data));
    if (!writer->Write(chunk)) break;  // the stream is gone; Finish says why
    offset += size;
    if (options.progress) options.progress(offset, source.size_bytes);
  }
  writer->WritesDone();
  A3D_RETURN_IF_ERROR(FromGrpc(writer->Finish()));
  *upload = std::move(response);
  return absl::OkStatus();
}

absl::StatusOr<pb::BlobRef> VerifiedBlob(const pb::Upload& upload, const UploadSource& source,
                                         const std::string& media_type) {
  const pb::BlobRef& blob = upload.blob();
  if (blob.sha256() != source.sha256 || blob.size_bytes() != source.size_bytes) {
    return absl::DataLossError(absl::StrCat("upload of ", source.label, ": the server stored blob ", blob.sha256(),
                                            " (", blob.size_bytes(), " bytes) but the data is ", source.sha256,
                                            " (", source.size_bytes, " bytes)"));
  }
  pb::BlobRef result = blob;
  result.set_media_type(media_type);  // the same bytes may be stored under another type
  return result;
}

absl::StatusOr<pb::BlobRef> Upload(pb::BlobService::Stub& stub, int64_t study_id, const UploadSource& source,
                                   const std::string& media_type, const TransferOptions& options) {
  RetryBudget retry(options.max_attempts);
  A3D_ASSIGN_OR_RETURN(pb::Upload upload, CreateUpload(stub, study_id, source, media_type, options, retry));
  while (upload.state() != pb::UPLOAD_STATE_COMPLETE) {
    const int64_t committed_before = upload.committed_bytes();
    absl::Status status = SendChunks(stub, source, options, &upload);
    if (status.ok() && upload.state() == pb::UPLOAD_STATE_COMPLETE) break;
    if (status.ok()) {
      // Every byte went out but the server has fewer: resume from what it has.
      status = absl::UnavailableError(absl::StrCat("the server kept ", upload.committed_bytes(), " of ",
                                                   source.size_bytes, " bytes"));
    }
    // FAILED_PRECONDITION: the server refused our offset. Worth one more try only when its
    // position moved (another stream of ours got further than we knew).
    const bool offset_conflict = status.code() == absl::StatusCode::kFailedPrecondition;
    if (!offset_conflict) A3D_RETURN_IF_ERROR(retry.After(status, absl::StrCat("uploading ", source.label)));
    absl::StatusOr<pb::Upload> fresh = GetUpload(stub, upload.upload_id(), source, options, retry);
    if (!fresh.ok() && fresh.status().code() == absl::StatusCode::kNotFound) {
      // The server forgot the upload (e.g. it expired): declare it again.
      A3D_LOG_WARN("upload {} of {} is gone on the server; starting it again", upload.upload_id(), source.label);
      fresh = CreateUpload(stub, study_id, source, media_type, options, retry);
    }
    if (!fresh.ok()) return fresh.status();
    if (offset_conflict) {
      if (fresh->committed_bytes() == committed_before && fresh->state() != pb::UPLOAD_STATE_COMPLETE) {
        return Annotate(status, absl::StrCat("uploading ", source.label));
      }
      A3D_RETURN_IF_ERROR(retry.Spend(status, absl::StrCat("uploading ", source.label)));
    }
    if (fresh->committed_bytes() > committed_before) retry.Reset();
    upload = *std::move(fresh);
  }
  return VerifiedBlob(upload, source, media_type);
}

// Receives a blob's bytes in order; an error stops the download.
using SinkFn = std::function<absl::Status(std::string_view bytes)>;

absl::Status CheckBlobRef(const pb::BlobRef& blob) {
  if (!IsSha256Hex(blob.sha256())) {
    return absl::InvalidArgumentError(
        absl::StrCat("blob reference '", blob.sha256(), "' is not a SHA-256 (64 lower-case hex digits)"));
  }
  if (blob.size_bytes() < 0) {
    return absl::InvalidArgumentError(absl::StrCat("blob ", blob.sha256(), ": negative size ", blob.size_bytes()));
  }
  return absl::OkStatus();
}

// Reads one DownloadBlob stream from *offset, feeding `sink`; a bad chunk stops it.
absl::Status ReadStream(pb::BlobService::Stub& stub, const pb::BlobRef& blob, const TransferOptions& options,
                        const SinkFn& sink, Sha256& hash, int64_t* offset) {
  grpc::ClientContext context;
  PrepareContext(&context, options.token);
  pb::DownloadBlobRequest request;
  request.set_sha256(blob.sha256());
  request.set_offset(*offset);
  std::unique_ptr<grpc::ClientReader<pb::BlobChunk>> reader = stub.DownloadBlob(&context, request);
  pb::BlobChunk chunk;
  absl::Status local;
  while (local.ok() && reader->Read(&chunk)) {
    const int64_t size = static_cast<int64_t>(chunk.data().size());
    if (chunk.offset() != *offset) {
      local = absl::DataLossError(absl::StrCat("blob ", blob.sha256(), ": chunk at offset ", chunk.offset(),
                                               ", expected ", *offset));
    } else if (*offset + size > blob.size_bytes()) {
      local = absl::DataLossError(absl::StrCat("blob ", blob.sha256(), ": the server sent more than its ",
                                               blob.size_bytes(), " bytes"));
    } else {
      local = sink(chunk.data());
    }
    if (!local.ok()) break;
    hash.Update(chunk.data());
    *offset += size;
    if (options.progress) options.progress(*offset, blob.size_bytes());
  }
  if (!local.ok()) {
    context.TryCancel();
    reader->Finish();
    return local;
  }
  return FromGrpc(reader->Finish());
}

absl::Status Download(pb::BlobService::Stub& stub, const pb::BlobRef& blob, const SinkFn& sink,
                      const TransferOptions& options) {
  A3D_RETURN_IF_ERROR(CheckBlobRef(blob));
  const std::string what = absl::StrCat("downloading blob ", blob.sha256(), " (", blob.size_bytes(), " bytes)");
  RetryBudget retry(options.max_attempts);
  Sha256 hash;
  int64_t offset = 0;
  for (;;) {
    const int64_t start = offset;
    absl::Status status = ReadStream(stub, blob, options, sink, hash, &offset);
    if (status.ok() && offset == blob.size_bytes()) break;
    if (status.ok()) {
      status = absl::UnavailableError(absl::StrCat("the stream ended at byte ", offset, " of ", blob.size_bytes()));
    }
    if (offset > start) retry.Reset();
    A3D_RETURN_IF_ERROR(retry.After(status, what));
  }
  const std::string actual = hash.FinishHex();
  if (actual != blob.sha256()) {
    return absl::DataLossError(absl::StrCat(what, ": the bytes received hash to ", actual));
  }
  return absl::OkStatus();
}

fs::path TemporarySibling(const fs::path& file) {
  std::random_device seed;
  return file.parent_path() / absl::StrCat(".", file.filename().string(), ".part", seed());
}

}  // namespace

absl::StatusOr<pb::BlobRef> UploadFile(pb::BlobService::Stub& stub, int64_t study_id, const fs::path& file,
                                       const std::string& media_type, const TransferOptions& options) {
  std::error_code error;
  if (!fs::is_regular_file(file, error)) {
    return absl::NotFoundError(absl::StrCat(file.string(), ": no such file to upload"));
  }
  UploadSource source;
  source.label = file.string();
  source.size_bytes = static_cast<int64_t>(fs::file_size(file, error));
  if (error) return absl::UnavailableError(absl::StrCat(file.string(), ": cannot stat: ", error.message()));
  A3D_ASSIGN_OR_RETURN(source.sha256, Sha256FileHex(file));
  source.read_at = FileReader(file);
  return Upload(stub, study_id, source, media_type, options);
}

absl::StatusOr<pb::BlobRef> UploadBytes(pb::BlobService::Stub& stub, int64_t study_id, const std::string& bytes,
                                        const std::string& media_type, const TransferOptions& options) {
  UploadSource source;
  source.label = absl::StrCat(bytes.size(), " bytes of ", media_type);
  source.size_bytes = static_cast<int64_t>(bytes.size());
  source.sha256 = Sha256Hex(bytes);
  source.read_at = [&bytes](int64_t offset, int64_t max_bytes) -> absl::StatusOr<std::string> {
    return bytes.substr(static_cast<size_t>(offset), static_cast<size_t>(max_bytes));
  };
  return Upload(stub, study_id, source, media_type, options);
}

absl::Status DownloadBlobToFile(pb::BlobService::Stub& stub, const pb::BlobRef& blob, const fs::path& file,
                                const TransferOptions& options) {
  std::error_code error;
  if (!file.parent_path().empty()) fs::create_directories(file.parent_path(), error);
  const fs::path temp = TemporarySibling(file);
  std::ofstream out(temp, std::ios::binary | std::ios::trunc);
  if (!out) {
    return absl::PermissionDeniedError(absl::StrCat(temp.string(), ": cannot create: ", std::strerror(errno)));
  }
  const SinkFn sink = [&](std::string_view bytes) {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    // Internal, not ResourceExhausted: a full disk is not a reason to retry the stream.
    if (!out) return absl::InternalError(absl::StrCat(temp.string(), ": write failed (disk full?)"));
    return absl::OkStatus();
  };
  absl::Status status = Download(stub, blob, sink, options);
  out.close();
  if (status.ok() && !out) status = absl::InternalError(absl::StrCat(temp.string(), ": write failed"));
  if (status.ok()) {
    fs::rename(temp, file, error);
    if (error) status = absl::InternalError(absl::StrCat("rename to ", file.string(), ": ", error.message()));
  }
  if (!status.ok()) {
    fs::remove(temp, error);
    return Annotate(status, file.string());
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> DownloadBlobBytes(pb::BlobService::Stub& stub, const pb::BlobRef& blob,
                                              const TransferOptions& options) {
  std::string bytes;
  const SinkFn sink = [&bytes](std::string_view data) {
    bytes.append(data);
    return absl::OkStatus();
  };
  A3D_RETURN_IF_ERROR(Download(stub, blob, sink, options));
  return bytes;
}

}  // namespace a3d::rpc
