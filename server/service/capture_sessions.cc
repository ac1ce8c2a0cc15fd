// Capture sessions: what a3d-capture streams is stored message by message (each accepted
// message is a file, then committed_seq advances in SQLite), so a session survives both a
// dropped connection and a server restart; on finish the folder is assembled, stored as a
// tree and registered as a scan or recording with its ingest job.
#include <fstream>

#include "absl/strings/str_cat.h"
#include "core/util/file_io.h"
#include "core/util/status.h"
#include "server/capture/capture_assembler.h"
#include "server/service/service_impl.h"

namespace a3d::server {

namespace fs = std::filesystem;

namespace {

class CaptureSessionImpl final : public CaptureSession {
 public:
  CaptureSessionImpl(ServiceImpl* service, Principal principal)
      : service_(service), principal_(std::move(principal)) {}
  absl::StatusOr<pb::CaptureResponse> Handle(const pb::CaptureRequest& request) override {
    return service_->HandleCapture(principal_, &session_id_, request);
  }

 private:
  ServiceImpl* service_;
  Principal principal_;
  std::string session_id_;  // set by the open message
};

fs::path MessagePath(const fs::path& session_dir, int64_t seq) {
  return session_dir / "messages" / absl::StrCat(seq, ".pb");
}

absl::Status WriteMessageDurably(const fs::path& path, const pb::CaptureRequest& request) {
  std::string bytes;
  if (!request.SerializeToString(&bytes)) return absl::InternalError("capture message does not serialize");
  return WriteFileAtomically(path, bytes);
}

}  // namespace

absl::StatusOr<std::unique_ptr<CaptureSession>> ServiceImpl::StartCapture(const Principal& principal) {
  if (principal.role != pb::ROLE_ADMIN && principal.role != pb::ROLE_CAPTURE) {
    return absl::PermissionDeniedError(absl::StrCat("token '", principal.token_name, "' (role ", RoleName(principal.role),
                                                    ") may not stream captures"));
  }
  return std::unique_ptr<CaptureSession>(std::make_unique<CaptureSessionImpl>(this, principal));
}

absl::StatusOr<pb::CaptureResponse> ServiceImpl::HandleCapture(const Principal& principal, std::string* session_id,
                                                               const pb::CaptureRequest& request) {
  if (request.has_open()) {
    const pb::CaptureOpen& open = request.open();
    const int64_t study_id = open.study_id().value();
    A3D_RETURN_IF_ERROR(Authorize(principal, Action::kWriteCaptures, study_id));
    std::lock_guard lock(mu_);
    if (open.session_id().empty()) {
      if (open.kind() != pb::CAPTURE_KIND_SCAN && open.kind() != pb::CAPTURE_KIND_RECORDING) {
        return absl::InvalidArgumentError("capture open: kind is missing (scan or recording)");
      }
      if (open.kind() == pb::CAPTURE_KIND_RECORDING && open.participant_label().empty()) {
        return absl::InvalidArgumentError("capture open: a recording needs participant_label");
      }
      A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
      const std::string id = absl::StrCat("c", RandomHex(12));
      std::error_code error;
      fs::create_directories(captures_dir_ / id / "messages", error);
      if (error) return absl::InternalError(absl::StrCat("capture session ", id, ": ", error.message()));
      A3D_ASSIGN_OR_RETURN(Statement insert,
                           db_->Prepare("INSERT INTO capture_sessions (id, study_id, token_id, open_json, created_unix_ns, "
                                        "updated_unix_ns) VALUES (?, ?, ?, ?, ?, ?)"));
      pb::CaptureOpen stored = open;
      stored.set_session_id(id);
      insert.Bind(1, id).Bind(2, study_id).Bind(3, principal.token_id).Bind(4, ToJson(stored)).Bind(5, Now()).Bind(6, Now());
      A3D_RETURN_IF_ERROR(insert.Run());
      *session_id = id;
      pb::CaptureResponse response;
      response.set_session_id(id);
      return response;
    }
    A3D_ASSIGN_OR_RETURN(Statement query,
                         db_->Prepare("SELECT study_id, committed_seq, finished, response_json FROM capture_sessions WHERE id = ?"));
    query.Bind(1, open.session_id());
    A3D_ASSIGN_OR_RETURN(bool found, query.Step());
    if (!found) return absl::NotFoundError(absl::StrCat("capture session '", open.session_id(), "' does not exist"));
    if (query.ColumnInt64(0) != study_id) {
      return absl::InvalidArgumentError(absl::StrCat("capture session '", open.session_id(), "' belongs to study ",
                                                     query.ColumnInt64(0), ", not ", study_id));
    }
    *session_id = open.session_id();
    pb::CaptureResponse response;
    if (query.ColumnInt64(2) != 0) {
      A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(3), &response, "capture response"));
      return response;
    }
    response.set_session_id(open.session_id());
    response.set_committed_seq(query.ColumnInt64(1));
    return response;
  }
  if (session_id->empty()) {
    return absl::FailedPreconditionError("capture stream: the first message must be 'open'");
  }

  // One handler per session at a time (a reconnecting agent may overlap a dying stream).
  std::shared_ptr<std::mutex> session_lock;
  {
    std::lock_guard lock(capture_locks_mu_);
    auto& slot = capture_locks_[*session_id];
    if (!slot) slot = std::make_shared<std::mutex>();
    session_lock = slot;
  }
  std::lock_guard session_guard(*session_lock);

  pb::CaptureOpen open;
  int64_t committed = 0;
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(Statement query,
                         db_->Prepare("SELECT open_json, committed_seq, finished, response_json FROM capture_sessions WHERE id = ?"));
    query.Bind(1, *session_id);
    A3D_ASSIGN_OR_RETURN(bool found, query.Step());
    if (!found) return absl::NotFoundError(absl::StrCat("capture session '", *session_id, "' does not exist"));
    A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(0), &open, "capture open"));
    committed = query.ColumnInt64(1);
    if (query.ColumnInt64(2) != 0) {
      pb::CaptureResponse response;
      A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(3), &response, "capture response"));
      return response;
    }
  }
  const fs::path session_dir = captures_dir_ / *session_id;
  pb::CaptureResponse response;
  response.set_session_id(*session_id);

  if (request.has_finish()) {
    if (request.finish().last_seq() != committed) {
      return absl::FailedPreconditionError(absl::StrCat("capture session ", *session_id, ": finish says the last message is ",
                                                        request.finish().last_seq(), " but the server has 1..", committed));
    }
    if (committed == 0) return absl::InvalidArgumentError(absl::StrCat("capture session ", *session_id, " has no data"));
    const fs::path assembled = session_dir / "assembled";
    std::error_code error;
    fs::remove_all(assembled, error);
    int64_t next_seq = 1;
    auto next = [&]() -> absl::StatusOr<std::optional<pb::CaptureRequest>> {
      if (next_seq > committed) return std::optional<pb::CaptureRequest>();
      A3D_ASSIGN_OR_RETURN(std::string bytes, ReadFileToString(MessagePath(session_dir, next_seq)));
      pb::CaptureRequest message;
      if (!message.ParseFromString(bytes)) {
        return absl::DataLossError(absl::StrCat("capture session ", *session_id, ": stored message ", next_seq, " is damaged"));
      }
      ++next_seq;
      return std::optional<pb::CaptureRequest>(std::move(message));
    };
    CaptureLimits limits;
    limits.max_message_bytes = options_.max_chunk_bytes;
    A3D_RETURN_IF_ERROR(AssembleCapture(open, next, assembled, limits));
    const int64_t study_id = open.study_id().value();
    A3D_ASSIGN_OR_RETURN(pb::BlobRef tree, StoreFolderAsTree(assembled, study_id));
    // Unnamed captures are called after what they are: "scan", or the participant's label.
    const FinishingCapture finishing{*session_id, committed};
    const std::string name = !open.name().empty() ? open.name()
                             : open.kind() == pb::CAPTURE_KIND_SCAN ? std::string("scan")
                                                                    : open.participant_label();
    if (open.kind() == pb::CAPTURE_KIND_SCAN) {
      pb::CreateScanRequest create;
      create.mutable_study_id()->set_value(study_id);
      create.set_name(name);
      *create.mutable_tree() = tree;
      A3D_ASSIGN_OR_RETURN(pb::Scan scan, RegisterScan(principal, create, &finishing));
      *response.mutable_scan_id() = scan.id();
      *response.mutable_ingest_job_id() = scan.ingest_job_id();
    } else {
      int64_t participant_id = 0;
      {
        std::lock_guard lock(mu_);
        A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT id FROM participants WHERE study_id = ? AND label = ?"));
        query.Bind(1, study_id).Bind(2, open.participant_label());
        A3D_ASSIGN_OR_RETURN(bool found, query.Step());
        if (found) participant_id = query.ColumnInt64(0);
      }
      if (participant_id == 0) {
        pb::CreateParticipantRequest participant;
        participant.mutable_study_id()->set_value(study_id);
        participant.set_label(open.participant_label());
        A3D_ASSIGN_OR_RETURN(pb::Participant created, CreateParticipant(principal, participant));
        participant_id = created.id().value();
      }
      pb::CreateRecordingRequest create;
      create.mutable_study_id()->set_value(study_id);
      create.mutable_participant_id()->set_value(participant_id);
      create.set_name(name);
      *create.mutable_tree() = tree;
      A3D_ASSIGN_OR_RETURN(pb::Recording recording, RegisterRecording(principal, create, &finishing));
      *response.mutable_recording_id() = recording.id();
      *response.mutable_ingest_job_id() = recording.ingest_job_id();
    }
    response.set_committed_seq(committed);
    response.set_finished(true);
    fs::remove_all(session_dir, error);  // the blobs hold everything now
    return response;
  }

  // A data message.
  if (request.seq() <= committed) {  // resent after a reconnect: already durable
    response.set_committed_seq(committed);
    return response;
  }
  if (request.seq() != committed + 1) {
    return absl::OutOfRangeError(absl::StrCat("capture session ", *session_id, ": message ", request.seq(),
                                              " arrived after ", committed, "; expected ", committed + 1,
                                              " (a message was lost; reconnect and resend from ", committed + 1, ")"));
  }
  if (static_cast<int64_t>(request.ByteSizeLong()) > options_.max_chunk_bytes) {
    return absl::ResourceExhaustedError(absl::StrCat("capture session ", *session_id, ": message ", request.seq(), " has ",
                                                     request.ByteSizeLong(), " bytes, more than the limit of ",
                                                     options_.max_chunk_bytes, " bytes per message"));
  }
  CaptureLimits limits;
  limits.max_message_bytes = options_.max_chunk_bytes;
  A3D_RETURN_IF_ERROR(ValidateCaptureMessage(open, request, limits));
  A3D_RETURN_IF_ERROR(WriteMessageDurably(MessagePath(session_dir, request.seq()), request));
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(Statement update,
                         db_->Prepare("UPDATE capture_sessions SET committed_seq = ?, updated_unix_ns = ? WHERE id = ?"));
    update.Bind(1, request.seq()).Bind(2, Now()).Bind(3, *session_id);
    A3D_RETURN_IF_ERROR(update.Run());
  }
  response.set_committed_seq(request.seq());
  return response;
}

absl::Status ServiceImpl::MarkCaptureFinished(const FinishingCapture& capture, const pb::JobSubject& subject,
                                              int64_t ingest_job_id) {
  pb::CaptureResponse response;
  response.set_session_id(capture.session_id);
  response.set_committed_seq(capture.committed_seq);
  response.set_finished(true);
  if (subject.has_scan_id()) *response.mutable_scan_id() = subject.scan_id();
  if (subject.has_recording_id()) *response.mutable_recording_id() = subject.recording_id();
  response.mutable_ingest_job_id()->set_value(ingest_job_id);
  A3D_ASSIGN_OR_RETURN(Statement update,
                       db_->Prepare("UPDATE capture_sessions SET finished = 1, response_json = ?, updated_unix_ns = ? "
                                    "WHERE id = ? AND finished = 0"));
  update.Bind(1, ToJson(response)).Bind(2, Now()).Bind(3, capture.session_id);
  A3D_RETURN_IF_ERROR(update.Run());
  if (db_->Changes() != 1) {
    // Another stream of the same session finished it first: roll this registration back.
    return absl::AbortedError(absl::StrCat("capture session ", capture.session_id, " was finished by another stream"));
  }
  return absl::OkStatus();
}

}  // namespace a3d::server
