#include "server/service/service_impl.h"

#include <algorithm>
#include <fstream>
#include <random>

#include <google/protobuf/util/json_util.h>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "core/util/logging.h"
#include "core/util/sha256.h"
#include "core/util/status.h"
#include "server/service/schema.h"

namespace a3d::server {

namespace fs = std::filesystem;

std::string ToJson(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.preserve_proto_field_names = false;
  (void)google::protobuf::util::MessageToJsonString(message, &json, options);
  return json;
}

absl::Status FromJson(std::string_view json, google::protobuf::Message* message, std::string_view what) {
  if (json.empty()) return absl::OkStatus();
  auto status = google::protobuf::util::JsonStringToMessage(
      google::protobuf::StringPiece(json.data(), json.size()), message);
  if (!status.ok()) {
    return absl::InternalError(absl::StrCat("stored ", ToAbsl(what), " is not valid JSON for ",
                                            message->GetTypeName(), ": ", status.message().as_string()));
  }
  return absl::OkStatus();
}

std::string RandomHex(int bytes) {
  static thread_local std::random_device device;
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  out.reserve(2 * bytes);
  for (int i = 0; i < bytes; ++i) {
    const unsigned value = device() & 0xff;
    out.push_back(kHex[value >> 4]);
    out.push_back(kHex[value & 15]);
  }
  return out;
}

const char* RoleName(pb::Role role) {
  switch (role) {
    case pb::ROLE_ADMIN: return "admin";
    case pb::ROLE_CAPTURE: return "capture";
    case pb::ROLE_ANALYST: return "analyst";
    case pb::ROLE_WORKER: return "worker";
    default: return "unspecified";
  }
}

absl::StatusOr<std::unique_ptr<Service>> Service::Open(ServiceOptions options,
                                                       std::string* bootstrap_admin_token) {
  if (options.data_dir.empty()) return absl::InvalidArgumentError("--data-dir is empty");
  std::error_code error;
  fs::create_directories(options.data_dir, error);
  if (error) {
    return absl::FailedPreconditionError(absl::StrCat("data dir ", options.data_dir.string(),
                                                      ": cannot create: ", error.message()));
  }
  if (!options.now_unix_ns) {
    options.now_unix_ns = [] {
      return std::chrono::duration_cast<std::chrono::nanoseconds>(
                 std::chrono::system_clock::now().time_since_epoch()).count();
    };
  }
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<Database> db,
                       Database::Open(options.data_dir / "attention3d.sqlite", SchemaMigrations()));
  A3D_ASSIGN_OR_RETURN(std::unique_ptr<BlobStore> blobs, OpenFileBlobStore(options.data_dir / "blobs"));
  auto service = std::make_unique<ServiceImpl>(std::move(options), std::move(db), std::move(blobs));
  A3D_RETURN_IF_ERROR(service->Initialize(bootstrap_admin_token));
  return std::unique_ptr<Service>(std::move(service));
}

ServiceImpl::ServiceImpl(ServiceOptions options, std::unique_ptr<Database> db,
                         std::unique_ptr<BlobStore> blobs)
    : options_(std::move(options)), db_(std::move(db)), blobs_(std::move(blobs)) {
  staging_ = std::make_unique<UploadStaging>(options_.data_dir / "uploads");
  captures_dir_ = options_.data_dir / "captures";
}

ServiceImpl::~ServiceImpl() {
  Shutdown();
  if (reaper_.joinable()) reaper_.join();
}

absl::Status ServiceImpl::Initialize(std::string* bootstrap_admin_token) {
  std::error_code error;
  fs::create_directories(captures_dir_, error);
  if (error) return absl::FailedPreconditionError(absl::StrCat(captures_dir_.string(), ": ", error.message()));
  {
    std::lock_guard lock(mu_);
    A3D_ASSIGN_OR_RETURN(Statement count, db_->Prepare("SELECT COUNT(*) FROM tokens"));
    A3D_ASSIGN_OR_RETURN(bool row, count.Step());
    if (row && count.ColumnInt64(0) == 0) {
      // First start: without a token nobody could call the server.
      const std::string secret = absl::StrCat("a3d_", RandomHex(24));
      A3D_ASSIGN_OR_RETURN(Statement insert,
                           db_->Prepare("INSERT INTO tokens (name, secret_sha256, role, created_unix_ns) "
                                        "VALUES ('bootstrap-admin', ?, ?, ?)"));
      insert.Bind(1, Sha256Hex(secret)).Bind(2, static_cast<int64_t>(pb::ROLE_ADMIN)).Bind(3, Now());
      A3D_RETURN_IF_ERROR(insert.Run());
      if (bootstrap_admin_token != nullptr) *bootstrap_admin_token = secret;
    }
  }
  reaper_ = std::thread([this] { ReaperLoop(); });
  return absl::OkStatus();
}

int64_t ServiceImpl::Now() const { return options_.now_unix_ns(); }

void ServiceImpl::Shutdown() {
  {
    std::lock_guard lock(mu_);
    shutdown_ = true;
    ++job_change_epoch_;
  }
  job_changed_.notify_all();
}

void ServiceImpl::NotifyJobChange() {
  ++job_change_epoch_;
  job_changed_.notify_all();
}

// Expired leases are also noticed by every lease call; this loop makes them visible to
// watchers when no worker is asking.
void ServiceImpl::ReaperLoop() {
  std::unique_lock lock(mu_);
  while (!shutdown_) {
    job_changed_.wait_for(lock, std::chrono::milliseconds(200));
    if (shutdown_) break;
    absl::Status status = ExpireLeases();
    if (!status.ok()) A3D_LOG_WARN("lease expiry: {}", std::string(status.message()));
  }
}

// ---------------------------------------------------------------------------- access

absl::Status ServiceImpl::Authorize(const Principal& principal, Action action, int64_t study_id) const {
  const pb::Role role = principal.role;
  bool allowed = false;
  const char* what = "";
  switch (action) {
    case Action::kAdmin:
      allowed = role == pb::ROLE_ADMIN;
      what = "manage studies and tokens";
      break;
    case Action::kWorker:
      allowed = role == pb::ROLE_ADMIN || role == pb::ROLE_WORKER;
      what = "lease or complete jobs";
      break;
    case Action::kReadStudy:
      allowed = role != pb::ROLE_UNSPECIFIED;
      what = "read this study";
      break;
    case Action::kWriteCaptures:
      allowed = role == pb::ROLE_ADMIN || role == pb::ROLE_CAPTURE;
      what = "add participants, scans or recordings";
      break;
    case Action::kWriteAnalysis:
      allowed = role == pb::ROLE_ADMIN || role == pb::ROLE_ANALYST;
      what = "define ROIs or submit and cancel jobs";
      break;
  }
  if (!allowed) {
    return absl::PermissionDeniedError(absl::StrCat("token '", principal.token_name, "' (role ",
                                                    RoleName(role), ") may not ", what));
  }
  if (study_id > 0 && !principal.study_ids.empty() &&
      std::find(principal.study_ids.begin(), principal.study_ids.end(), study_id) ==
          principal.study_ids.end()) {
    return absl::PermissionDeniedError(absl::StrCat("token '", principal.token_name, "' (role ",
                                                    RoleName(role), ") is not scoped to study ",
                                                    study_id));
  }
  return absl::OkStatus();
}

absl::StatusOr<Principal> ServiceImpl::Authenticate(std::string_view bearer_token) {
  if (bearer_token.empty()) {
    return absl::UnauthenticatedError("no API token: send the header 'authorization: Bearer <token>'");
  }
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT id, name, role, revoked FROM tokens WHERE secret_sha256 = ?"));
  query.Bind(1, Sha256Hex(bearer_token));
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::UnauthenticatedError("unknown API token");
  if (query.ColumnInt64(3) != 0) {
    return absl::UnauthenticatedError(absl::StrCat("API token '", query.ColumnText(1), "' was revoked"));
  }
  A3D_ASSIGN_OR_RETURN(pb::TokenInfo info, LoadToken(query.ColumnInt64(0)));
  Principal principal;
  principal.token_id = info.id().value();
  principal.token_name = info.name();
  principal.role = info.role();
  for (const pb::StudyId& study : info.study_ids()) principal.study_ids.push_back(study.value());
  return principal;
}

absl::StatusOr<pb::TokenInfo> ServiceImpl::LoadToken(int64_t id) {
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT name, role, created_unix_ns, revoked FROM tokens WHERE id = ?"));
  query.Bind(1, id);
  A3D_ASSIGN_OR_RETURN(bool found, query.Step());
  if (!found) return absl::NotFoundError(absl::StrCat("token ", id, " does not exist"));
  pb::TokenInfo info;
  info.mutable_id()->set_value(id);
  info.set_name(query.ColumnText(0));
  info.set_role(static_cast<pb::Role>(query.ColumnInt64(1)));
  info.set_created_unix_ns(query.ColumnInt64(2));
  info.set_revoked(query.ColumnInt64(3) != 0);
  A3D_ASSIGN_OR_RETURN(Statement scopes, db_->Prepare("SELECT study_id FROM token_studies WHERE token_id = ? ORDER BY study_id"));
  scopes.Bind(1, id);
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, scopes.Step());
    if (!row) break;
    info.add_study_ids()->set_value(scopes.ColumnInt64(0));
  }
  return info;
}

absl::StatusOr<pb::CreateTokenResponse> ServiceImpl::CreateToken(const Principal& principal,
                                                                 const pb::CreateTokenRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kAdmin, 0));
  if (request.name().empty()) return absl::InvalidArgumentError("token name is empty");
  if (request.role() == pb::ROLE_UNSPECIFIED || !pb::Role_IsValid(request.role())) {
    return absl::InvalidArgumentError("token role is missing: use admin, capture, analyst or worker");
  }
  if ((request.role() == pb::ROLE_CAPTURE || request.role() == pb::ROLE_ANALYST) &&
      request.study_ids().empty()) {
    return absl::InvalidArgumentError(absl::StrCat("a ", RoleName(request.role()),
                                                   " token must be scoped to at least one study"));
  }
  std::lock_guard lock(mu_);
  pb::CreateTokenResponse response;
  const std::string secret = absl::StrCat("a3d_", RandomHex(24));
  int64_t token_id = 0;
  A3D_RETURN_IF_ERROR(db_->Transaction([&]() -> absl::Status {
    for (const pb::StudyId& study : request.study_ids()) A3D_RETURN_IF_ERROR(RequireStudyExists(study.value()));
    A3D_ASSIGN_OR_RETURN(Statement insert,
                         db_->Prepare("INSERT INTO tokens (name, secret_sha256, role, created_unix_ns) VALUES (?, ?, ?, ?)"));
    insert.Bind(1, request.name()).Bind(2, Sha256Hex(secret)).Bind(3, static_cast<int64_t>(request.role())).Bind(4, Now());
    A3D_RETURN_IF_ERROR(insert.Run());
    token_id = db_->LastInsertRowId();
    for (const pb::StudyId& study : request.study_ids()) {
      A3D_ASSIGN_OR_RETURN(Statement scope,
                           db_->Prepare("INSERT OR IGNORE INTO token_studies (token_id, study_id) VALUES (?, ?)"));
      scope.Bind(1, token_id).Bind(2, study.value());
      A3D_RETURN_IF_ERROR(scope.Run());
    }
    return absl::OkStatus();
  }));
  A3D_ASSIGN_OR_RETURN(*response.mutable_info(), LoadToken(token_id));
  response.set_token(secret);
  return response;
}

absl::StatusOr<pb::ListTokensResponse> ServiceImpl::ListTokens(const Principal& principal,
                                                               const pb::ListTokensRequest&) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kAdmin, 0));
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(Statement query, db_->Prepare("SELECT id FROM tokens ORDER BY id"));
  std::vector<int64_t> ids;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool row, query.Step());
    if (!row) break;
    ids.push_back(query.ColumnInt64(0));
  }
  pb::ListTokensResponse response;
  for (int64_t id : ids) {
    A3D_ASSIGN_OR_RETURN(*response.add_tokens(), LoadToken(id));
  }
  return response;
}

absl::StatusOr<pb::TokenInfo> ServiceImpl::RevokeToken(const Principal& principal,
                                                       const pb::RevokeTokenRequest& request) {
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kAdmin, 0));
  std::lock_guard lock(mu_);
  A3D_ASSIGN_OR_RETURN(pb::TokenInfo info, LoadToken(request.id().value()));
  A3D_ASSIGN_OR_RETURN(Statement update, db_->Prepare("UPDATE tokens SET revoked = 1 WHERE id = ?"));
  update.Bind(1, request.id().value());
  A3D_RETURN_IF_ERROR(update.Run());
  info.set_revoked(true);
  return info;
}

absl::StatusOr<pb::TokenInfo> ServiceImpl::WhoAmI(const Principal& principal) {
  std::lock_guard lock(mu_);
  return LoadToken(principal.token_id);
}

// ---------------------------------------------------------------------------- metrics

ServiceMetrics ServiceImpl::Metrics() {
  ServiceMetrics metrics;
  metrics.uploaded_bytes_total = uploaded_bytes_total_.load();
  std::lock_guard lock(mu_);
  auto count = [&](const char* sql) -> int64_t {
    auto query = db_->Prepare(sql);
    if (!query.ok()) return -1;
    auto row = query->Step();
    return row.ok() && *row ? query->ColumnInt64(0) : -1;
  };
  for (int state = pb::JOB_STATE_QUEUED; state <= pb::JOB_STATE_CANCELLED; ++state) {
    auto query = db_->Prepare("SELECT COUNT(*) FROM jobs WHERE state = ?");
    int64_t n = -1;
    if (query.ok()) {
      query->Bind(1, static_cast<int64_t>(state));
      auto row = query->Step();
      if (row.ok() && *row) n = query->ColumnInt64(0);
    }
    metrics.jobs_by_state.emplace_back(pb::JobState_Name(static_cast<pb::JobState>(state)), n);
  }
  metrics.blobs = count("SELECT COUNT(*) FROM blobs");
  metrics.blob_bytes = count("SELECT COALESCE(SUM(size_bytes), 0) FROM blobs");
  metrics.uploads_open = count("SELECT COUNT(*) FROM uploads WHERE state = 1");
  metrics.capture_sessions_open = count("SELECT COUNT(*) FROM capture_sessions WHERE finished = 0");
  return metrics;
}

}  // namespace a3d::server
