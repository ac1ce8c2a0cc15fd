// The service layer on its own (no sockets): access control, resumable uploads, the job
// queue with leases, retries and a dependency DAG, and capture sessions. A fake clock makes
// lease expiry deterministic.
#include "server/service/service.h"

#include <atomic>
#include <filesystem>
#include <thread>

#include <opencv2/imgcodecs.hpp>

#include "core/scan/camera_json.h"
#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "tests/support/test_support.h"

namespace a3d::server {
namespace {

using ::testing::HasSubstr;
using ::a3d::testing::ReadTextFile;
using ::a3d::testing::TempDir;

class ServiceTest : public ::testing::Test {
 protected:
  void SetUp() override { Reopen(); }

  ServiceOptions Options() {
    ServiceOptions options;
    options.data_dir = dir_.path() / "data";
    options.max_upload_bytes = 1 << 20;
    options.max_chunk_bytes = 64 << 10;
    options.default_lease = std::chrono::milliseconds(10'000);
    options.now_unix_ns = [this] { return now_ns_.load(); };
    return options;
  }

  // Closes the service (if open) and opens it again on the same data dir: a restart.
  void Reopen() {
    service_.reset();
    std::string bootstrap;
    auto opened = Service::Open(Options(), &bootstrap);
    ASSERT_TRUE(opened.ok()) << opened.status();
    service_ = std::move(*opened);
    if (!bootstrap.empty()) admin_token_ = bootstrap;
    auto admin = service_->Authenticate(admin_token_);
    ASSERT_TRUE(admin.ok()) << admin.status();
    admin_ = *admin;
  }

  void Advance(std::chrono::milliseconds ms) { now_ns_ += std::chrono::duration_cast<std::chrono::nanoseconds>(ms).count(); }

  int64_t MakeStudy(const std::string& name) {
    pb::CreateStudyRequest request;
    request.set_name(name);
    auto study = service_->CreateStudy(admin_, request);
    EXPECT_TRUE(study.ok()) << study.status();
    return study->id().value();
  }

  Principal MakePrincipal(pb::Role role, std::vector<int64_t> studies, const std::string& name) {
    pb::CreateTokenRequest request;
    request.set_name(name);
    request.set_role(role);
    for (int64_t s : studies) request.add_study_ids()->set_value(s);
    auto created = service_->CreateToken(admin_, request);
    EXPECT_TRUE(created.ok()) << created.status();
    auto principal = service_->Authenticate(created->token());
    EXPECT_TRUE(principal.ok()) << principal.status();
    return *principal;
  }

  // Uploads `bytes` in chunks of `chunk` bytes; returns the final upload.
  absl::StatusOr<pb::Upload> Upload(const Principal& who, int64_t study, const std::string& bytes,
                                    const std::string& media_type, size_t chunk = 1000) {
    pb::CreateUploadRequest create;
    create.mutable_study_id()->set_value(study);
    create.set_size_bytes(static_cast<int64_t>(bytes.size()));
    create.set_sha256(Sha256Hex(bytes));
    create.set_media_type(media_type);
    auto upload = service_->CreateUpload(who, create);
    if (!upload.ok() || upload->state() == pb::UPLOAD_STATE_COMPLETE) return upload;
    for (size_t offset = 0; offset < bytes.size(); offset += chunk) {
      pb::UploadChunk piece;
      piece.set_upload_id(upload->upload_id());
      piece.set_offset(static_cast<int64_t>(offset));
      piece.set_data(bytes.substr(offset, chunk));
      upload = service_->AppendUpload(who, piece);
      if (!upload.ok()) return upload;
    }
    return upload;
  }

  // A tree of one file, uploaded; returns the tree ref.
  pb::BlobRef UploadTree(int64_t study, const std::string& file_name, const std::string& content) {
    auto file = Upload(admin_, study, content, "text/plain");
    EXPECT_TRUE(file.ok()) << file.status();
    pb::FileTree tree;
    pb::TreeEntry* entry = tree.add_entries();
    entry->set_path(file_name);
    *entry->mutable_blob() = file->blob();
    auto uploaded = Upload(admin_, study, rpc::TreeToJson(tree), rpc::kTreeMediaType);
    EXPECT_TRUE(uploaded.ok()) << uploaded.status();
    return uploaded->blob();
  }

  pb::Scan MakeScan(int64_t study) {
    pb::CreateScanRequest request;
    request.mutable_study_id()->set_value(study);
    request.set_name("aisle");
    *request.mutable_tree() = UploadTree(study, "rgb.txt", "# empty\n");
    auto scan = service_->CreateScan(admin_, request);
    EXPECT_TRUE(scan.ok()) << scan.status();
    return *scan;
  }

  absl::StatusOr<pb::LeaseJobResponse> Lease(const std::string& worker) {
    pb::LeaseJobRequest request;
    request.set_worker_id(worker);
    request.add_job_types("ingest");
    return service_->LeaseJob(admin_, request);
  }

  pb::Job Complete(const pb::LeaseJobResponse& lease, bool succeeded, bool retryable = false) {
    pb::CompleteJobRequest request;
    *request.mutable_id() = lease.job().id();
    request.set_lease_token(lease.lease_token());
    request.set_succeeded(succeeded);
    request.set_retryable(retryable);
    if (!succeeded) request.set_error("decoder: scene.mp4 is truncated at frame 12");
    auto job = service_->CompleteJob(admin_, request);
    EXPECT_TRUE(job.ok()) << job.status();
    return *job;
  }

  TempDir dir_;
  std::atomic<int64_t> now_ns_{1'700'000'000'000'000'000};
  std::unique_ptr<Service> service_;
  std::string admin_token_;
  Principal admin_;
};

TEST_F(ServiceTest, TokensAuthenticateAndAreStoredHashed) {
  EXPECT_EQ(admin_.role, pb::ROLE_ADMIN);
  EXPECT_EQ(service_->Authenticate("a3d_wrong").status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_EQ(service_->Authenticate("").status().code(), absl::StatusCode::kUnauthenticated);
  // The secret is not in the database file, only its hash.
  // (WAL mode: recent pages are in the -wal file until a checkpoint.)
  std::string db_bytes = ReadTextFile(dir_.path() / "data" / "attention3d.sqlite");
  if (std::filesystem::exists(dir_.path() / "data" / "attention3d.sqlite-wal")) {
    db_bytes += ReadTextFile(dir_.path() / "data" / "attention3d.sqlite-wal");
  }
  EXPECT_EQ(db_bytes.find(admin_token_), std::string::npos);
  EXPECT_NE(db_bytes.find(Sha256Hex(admin_token_)), std::string::npos);
  // A restart keeps the token and creates no second bootstrap token.
  Reopen();
  auto tokens = service_->ListTokens(admin_, {});
  ASSERT_TRUE(tokens.ok());
  EXPECT_EQ(tokens->tokens_size(), 1);
}

TEST_F(ServiceTest, RevokedTokenIsRefused) {
  const int64_t study = MakeStudy("shop");
  pb::CreateTokenRequest request;
  request.set_name("tablet");
  request.set_role(pb::ROLE_CAPTURE);
  request.add_study_ids()->set_value(study);
  auto created = service_->CreateToken(admin_, request);
  ASSERT_TRUE(created.ok()) << created.status();
  ASSERT_TRUE(service_->Authenticate(created->token()).ok());
  pb::RevokeTokenRequest revoke;
  *revoke.mutable_id() = created->info().id();
  ASSERT_TRUE(service_->RevokeToken(admin_, revoke).ok());
  auto after = service_->Authenticate(created->token());
  EXPECT_EQ(after.status().code(), absl::StatusCode::kUnauthenticated);
  EXPECT_THAT(std::string(after.status().message()), HasSubstr("revoked"));
}

TEST_F(ServiceTest, RolesAndStudyScopesAreEnforced) {
  const int64_t shop = MakeStudy("shop");
  const int64_t museum = MakeStudy("museum");
  const Principal analyst = MakePrincipal(pb::ROLE_ANALYST, {shop}, "ana");
  pb::GetStudyRequest get;
  get.mutable_id()->set_value(shop);
  EXPECT_TRUE(service_->GetStudy(analyst, get).ok());
  get.mutable_id()->set_value(museum);
  auto denied = service_->GetStudy(analyst, get);
  EXPECT_EQ(denied.status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_THAT(std::string(denied.status().message()), HasSubstr("not scoped to study"));
  // The list shows only studies in scope.
  auto studies = service_->ListStudies(analyst, {});
  ASSERT_TRUE(studies.ok());
  ASSERT_EQ(studies->studies_size(), 1);
  EXPECT_EQ(studies->studies(0).name(), "shop");
  // Analysts do not create studies or participants; capture tokens do not lease jobs.
  pb::CreateStudyRequest create;
  create.set_name("x");
  EXPECT_EQ(service_->CreateStudy(analyst, create).status().code(), absl::StatusCode::kPermissionDenied);
  pb::CreateParticipantRequest participant;
  participant.mutable_study_id()->set_value(shop);
  participant.set_label("P01");
  EXPECT_EQ(service_->CreateParticipant(analyst, participant).status().code(), absl::StatusCode::kPermissionDenied);
  const Principal capture = MakePrincipal(pb::ROLE_CAPTURE, {shop}, "tablet");
  EXPECT_TRUE(service_->CreateParticipant(capture, participant).ok());
  pb::LeaseJobRequest lease;
  lease.set_worker_id("w");
  lease.add_job_types("ingest");
  EXPECT_EQ(service_->LeaseJob(capture, lease).status().code(), absl::StatusCode::kPermissionDenied);
  // A scoped role without studies is refused at creation.
  pb::CreateTokenRequest unscoped;
  unscoped.set_name("everything");
  unscoped.set_role(pb::ROLE_ANALYST);
  EXPECT_EQ(service_->CreateToken(admin_, unscoped).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ServiceTest, UploadIsVisibleOnlyWhenCompleteAndVerified) {
  const int64_t study = MakeStudy("shop");
  const std::string bytes(5000, 'x');
  pb::CreateUploadRequest create;
  create.mutable_study_id()->set_value(study);
  create.set_size_bytes(5000);
  create.set_sha256(Sha256Hex(bytes));
  auto upload = service_->CreateUpload(admin_, create);
  ASSERT_TRUE(upload.ok()) << upload.status();
  pb::UploadChunk chunk;
  chunk.set_upload_id(upload->upload_id());
  chunk.set_offset(0);
  chunk.set_data(bytes.substr(0, 3000));
  ASSERT_TRUE(service_->AppendUpload(admin_, chunk).ok());
  // Not complete: no blob yet.
  pb::StatBlobRequest stat;
  stat.set_sha256(Sha256Hex(bytes));
  EXPECT_EQ(service_->StatBlob(admin_, stat).status().code(), absl::StatusCode::kNotFound);
  // A chunk at the wrong offset is refused, naming both offsets.
  chunk.set_offset(1000);
  auto wrong = service_->AppendUpload(admin_, chunk);
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(std::string(wrong.status().message()), HasSubstr("3000"));
  chunk.set_offset(3000);
  chunk.set_data(bytes.substr(3000));
  auto done = service_->AppendUpload(admin_, chunk);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->state(), pb::UPLOAD_STATE_COMPLETE);
  auto blob = service_->StatBlob(admin_, stat);
  ASSERT_TRUE(blob.ok());
  EXPECT_EQ(blob->size_bytes(), 5000);
  // The same bytes again: complete at once, nothing to send.
  auto again = service_->CreateUpload(admin_, create);
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->state(), pb::UPLOAD_STATE_COMPLETE);
  // Download reads back the bytes.
  pb::DownloadBlobRequest download;
  download.set_sha256(Sha256Hex(bytes));
  download.set_offset(4000);
  auto reader = service_->OpenBlob(admin_, download);
  ASSERT_TRUE(reader.ok()) << reader.status();
  auto tail = (*reader)->Read(1 << 20);
  ASSERT_TRUE(tail.ok());
  EXPECT_EQ(*tail, bytes.substr(4000));
}

TEST_F(ServiceTest, OversizedMismatchedAndOverrunningUploadsAreRefusedLeavingNothing) {
  const int64_t study = MakeStudy("shop");
  pb::CreateUploadRequest big;
  big.mutable_study_id()->set_value(study);
  big.set_size_bytes(2 << 20);
  big.set_sha256(std::string(64, 'a'));
  auto oversized = service_->CreateUpload(admin_, big);
  EXPECT_EQ(oversized.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(std::string(oversized.status().message()), HasSubstr("--max-upload-bytes"));

  // Declared checksum does not match the bytes: refused on the last chunk, nothing stored.
  const std::string bytes = "hello world";
  pb::CreateUploadRequest create;
  create.mutable_study_id()->set_value(study);
  create.set_size_bytes(static_cast<int64_t>(bytes.size()));
  create.set_sha256(Sha256Hex("something else"));
  auto upload = service_->CreateUpload(admin_, create);
  ASSERT_TRUE(upload.ok());
  pb::UploadChunk chunk;
  chunk.set_upload_id(upload->upload_id());
  chunk.set_data(bytes);
  auto mismatch = service_->AppendUpload(admin_, chunk);
  EXPECT_EQ(mismatch.status().code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(mismatch.status().message()), HasSubstr("discarded"));
  pb::StatBlobRequest stat;
  stat.set_sha256(Sha256Hex(bytes));
  EXPECT_EQ(service_->StatBlob(admin_, stat).status().code(), absl::StatusCode::kNotFound);
  pb::GetUploadRequest get;
  get.set_upload_id(upload->upload_id());
  EXPECT_EQ(service_->GetUpload(admin_, get).status().code(), absl::StatusCode::kNotFound);
  EXPECT_TRUE(std::filesystem::is_empty(dir_.path() / "data" / "uploads"));

  // More bytes than declared.
  create.set_sha256(Sha256Hex(bytes));
  create.set_size_bytes(5);
  upload = service_->CreateUpload(admin_, create);
  ASSERT_TRUE(upload.ok());
  chunk.set_upload_id(upload->upload_id());
  auto overrun = service_->AppendUpload(admin_, chunk);
  EXPECT_EQ(overrun.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(overrun.status().message()), HasSubstr("past the declared size"));
  // Bad sha256 text.
  create.set_sha256("XYZ");
  EXPECT_EQ(service_->CreateUpload(admin_, create).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(ServiceTest, UploadResumesAfterRestart) {
  const int64_t study = MakeStudy("shop");
  std::string bytes;
  for (int i = 0; i < 20000; ++i) bytes.push_back(static_cast<char>('a' + i % 26));
  pb::CreateUploadRequest create;
  create.mutable_study_id()->set_value(study);
  create.set_size_bytes(static_cast<int64_t>(bytes.size()));
  create.set_sha256(Sha256Hex(bytes));
  auto upload = service_->CreateUpload(admin_, create);
  ASSERT_TRUE(upload.ok());
  pb::UploadChunk chunk;
  chunk.set_upload_id(upload->upload_id());
  chunk.set_data(bytes.substr(0, 7000));
  ASSERT_TRUE(service_->AppendUpload(admin_, chunk).ok());
  Reopen();
  pb::GetUploadRequest get;
  get.set_upload_id(upload->upload_id());
  auto resumed = service_->GetUpload(admin_, get);
  ASSERT_TRUE(resumed.ok()) << resumed.status();
  EXPECT_EQ(resumed->committed_bytes(), 7000);
  EXPECT_EQ(resumed->state(), pb::UPLOAD_STATE_OPEN);
  chunk.set_offset(7000);
  chunk.set_data(bytes.substr(7000));
  auto done = service_->AppendUpload(admin_, chunk);
  ASSERT_TRUE(done.ok()) << done.status();
  EXPECT_EQ(done->state(), pb::UPLOAD_STATE_COMPLETE);
  EXPECT_EQ(done->blob().sha256(), Sha256Hex(bytes));
}

TEST_F(ServiceTest, ScanQueuesIngestAndSuccessMarksItReady) {
  const int64_t study = MakeStudy("shop");
  const pb::Scan scan = MakeScan(study);
  EXPECT_EQ(scan.state(), pb::CAPTURE_STATE_REGISTERED);
  ASSERT_GT(scan.ingest_job_id().value(), 0);
  auto lease = Lease("w1");
  ASSERT_TRUE(lease.ok()) << lease.status();
  ASSERT_TRUE(lease->leased());
  EXPECT_EQ(lease->job().type(), "ingest");
  EXPECT_EQ(lease->job().inputs().at("tree").sha256(), scan.tree().sha256());
  EXPECT_EQ(lease->job().attempts(), 1);
  // Nothing else to lease.
  auto none = Lease("w2");
  ASSERT_TRUE(none.ok());
  EXPECT_FALSE(none->leased());

  pb::HeartbeatRequest beat;
  *beat.mutable_id() = lease->job().id();
  beat.set_lease_token(lease->lease_token());
  beat.set_progress_fraction(0.5);
  beat.set_progress_message("decoding video");
  ASSERT_TRUE(service_->Heartbeat(admin_, beat).ok());
  pb::GetJobRequest get;
  *get.mutable_id() = lease->job().id();
  EXPECT_EQ(service_->GetJob(admin_, get)->progress_message(), "decoding video");

  auto summary = Upload(admin_, study, R"({"kind": "scan"})", "application/json");
  ASSERT_TRUE(summary.ok());
  pb::CompleteJobRequest complete;
  *complete.mutable_id() = lease->job().id();
  complete.set_lease_token(lease->lease_token());
  complete.set_succeeded(true);
  (*complete.mutable_outputs())["summary"] = summary->blob();
  (*complete.mutable_result_summary()->mutable_fields())["frames"].mutable_struct_value();
  (*complete.mutable_result_summary()->mutable_fields())["kind"].set_string_value("scan");
  auto job = service_->CompleteJob(admin_, complete);
  ASSERT_TRUE(job.ok()) << job.status();
  EXPECT_EQ(job->state(), pb::JOB_STATE_SUCCEEDED);
  pb::GetScanRequest get_scan;
  *get_scan.mutable_id() = scan.id();
  auto ready = service_->GetScan(admin_, get_scan);
  ASSERT_TRUE(ready.ok());
  EXPECT_EQ(ready->state(), pb::CAPTURE_STATE_READY);
  EXPECT_EQ(ready->summary().fields().at("kind").string_value(), "scan");
  pb::ListResultsRequest results;
  results.mutable_study_id()->set_value(study);
  auto listed = service_->ListResults(admin_, results);
  ASSERT_TRUE(listed.ok());
  ASSERT_EQ(listed->results_size(), 1);
  EXPECT_EQ(listed->results(0).kind(), "ingest.summary");
  // Completing twice is refused: the lease is gone.
  EXPECT_EQ(service_->CompleteJob(admin_, complete).status().code(), absl::StatusCode::kFailedPrecondition);
}

// The typed timing fields come from the summary file with exact integers, not from the
// Struct copy whose numbers are doubles (TUM epoch nanoseconds need 61 bits).
TEST_F(ServiceTest, RecordingTimestampsFromTheIngestSummaryAreExact) {
  const int64_t study = MakeStudy("shop");
  pb::CreateParticipantRequest participant;
  participant.mutable_study_id()->set_value(study);
  participant.set_label("P01");
  auto p01 = service_->CreateParticipant(admin_, participant);
  ASSERT_TRUE(p01.ok());
  pb::CreateRecordingRequest create;
  create.mutable_study_id()->set_value(study);
  *create.mutable_participant_id() = p01->id();
  *create.mutable_tree() = UploadTree(study, "recording.json", "{}");
  auto recording = service_->CreateRecording(admin_, create);
  ASSERT_TRUE(recording.ok()) << recording.status();
  auto lease = Lease("w");
  ASSERT_TRUE(lease.ok() && lease->leased());
  const std::string summary =
      R"({"kind": "recording", "source_format": "neon", "gaze": {"count": 3, "valid": 2,)"
      R"( "first_timestamp_ns": 1305031102175304123, "last_timestamp_ns": 1305031102185304127}})";
  auto blob = Upload(admin_, study, summary, "application/json");
  ASSERT_TRUE(blob.ok());
  pb::CompleteJobRequest complete;
  *complete.mutable_id() = lease->job().id();
  complete.set_lease_token(lease->lease_token());
  complete.set_succeeded(true);
  (*complete.mutable_outputs())["summary"] = blob->blob();
  (*complete.mutable_result_summary()->mutable_fields())["kind"].set_string_value("recording");
  ASSERT_TRUE(service_->CompleteJob(admin_, complete).ok());
  pb::GetRecordingRequest get;
  *get.mutable_id() = recording->id();
  auto ready = service_->GetRecording(admin_, get);
  ASSERT_TRUE(ready.ok()) << ready.status();
  EXPECT_EQ(ready->state(), pb::CAPTURE_STATE_READY);
  EXPECT_EQ(ready->source_format(), "neon");
  EXPECT_EQ(ready->gaze().first_timestamp_ns(), 1305031102175304123);
  EXPECT_EQ(ready->gaze().last_timestamp_ns(), 1305031102185304127);
  EXPECT_EQ(ready->valid_gaze_samples(), 2);
}

TEST_F(ServiceTest, ExpiredLeaseGoesToAnotherWorkerAndTheStaleWorkerCannotComplete) {
  const int64_t study = MakeStudy("shop");
  MakeScan(study);
  auto first = Lease("doomed");
  ASSERT_TRUE(first.ok() && first->leased());
  Advance(std::chrono::milliseconds(11'000));  // past the 10 s lease, no heartbeat
  auto second = Lease("rescuer");
  ASSERT_TRUE(second.ok() && second->leased());
  EXPECT_EQ(second->job().id().value(), first->job().id().value());
  EXPECT_EQ(second->job().attempts(), 2);
  EXPECT_THAT(second->job().last_error(), HasSubstr("doomed"));
  // The first worker wakes up: its heartbeat and completion are refused.
  pb::HeartbeatRequest beat;
  *beat.mutable_id() = first->job().id();
  beat.set_lease_token(first->lease_token());
  EXPECT_EQ(service_->Heartbeat(admin_, beat).status().code(), absl::StatusCode::kFailedPrecondition);
  pb::CompleteJobRequest stale;
  *stale.mutable_id() = first->job().id();
  stale.set_lease_token(first->lease_token());
  stale.set_succeeded(true);
  EXPECT_EQ(service_->CompleteJob(admin_, stale).status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(Complete(*second, true).state(), pb::JOB_STATE_SUCCEEDED);
}

TEST_F(ServiceTest, RetriesAreBoundedAndBadInputFailsAtOnce) {
  const int64_t study = MakeStudy("shop");
  const pb::Scan transient = MakeScan(study);
  for (int attempt = 1; attempt <= 3; ++attempt) {
    auto lease = Lease("w");
    ASSERT_TRUE(lease.ok() && lease->leased()) << attempt;
    const pb::Job job = Complete(*lease, false, /*retryable=*/true);
    EXPECT_EQ(job.state(), attempt < 3 ? pb::JOB_STATE_QUEUED : pb::JOB_STATE_FAILED) << attempt;
  }
  pb::GetScanRequest get;
  *get.mutable_id() = transient.id();
  auto invalid = service_->GetScan(admin_, get);
  EXPECT_EQ(invalid->state(), pb::CAPTURE_STATE_INVALID);
  EXPECT_THAT(invalid->invalid_reason(), HasSubstr("truncated at frame 12"));

  MakeScan(study);
  auto lease = Lease("w");
  ASSERT_TRUE(lease.ok() && lease->leased());
  const pb::Job failed = Complete(*lease, false, /*retryable=*/false);
  EXPECT_EQ(failed.state(), pb::JOB_STATE_FAILED);
  EXPECT_EQ(failed.attempts(), 1);
  EXPECT_THAT(failed.last_error(), HasSubstr("truncated"));
}

TEST_F(ServiceTest, DependentJobWaitsForItsDependencyAndFailsWithIt) {
  const int64_t study = MakeStudy("shop");
  const pb::Scan scan = MakeScan(study);  // ingest job A
  pb::SubmitJobRequest submit;
  submit.set_type("ingest");
  submit.mutable_subject()->mutable_scan_id()->set_value(scan.id().value());
  *submit.add_depends_on() = scan.ingest_job_id();
  auto dependent = service_->SubmitJob(admin_, submit);  // job B after A
  ASSERT_TRUE(dependent.ok()) << dependent.status();
  auto lease = Lease("w");
  ASSERT_TRUE(lease.ok() && lease->leased());
  EXPECT_EQ(lease->job().id().value(), scan.ingest_job_id().value());
  auto blocked = Lease("w2");
  ASSERT_TRUE(blocked.ok());
  EXPECT_FALSE(blocked->leased()) << "B must wait for A";
  Complete(*lease, false, /*retryable=*/false);
  pb::GetJobRequest get;
  *get.mutable_id() = dependent->id();
  auto b = service_->GetJob(admin_, get);
  EXPECT_EQ(b->state(), pb::JOB_STATE_FAILED);
  EXPECT_THAT(b->last_error(), HasSubstr("dependency job"));
  // Submitting after a failed dependency is refused outright.
  EXPECT_EQ(service_->SubmitJob(admin_, submit).status().code(), absl::StatusCode::kFailedPrecondition);
  // Unknown job types name the known ones.
  submit.set_type("teleport");
  submit.clear_depends_on();
  auto unknown = service_->SubmitJob(admin_, submit);
  EXPECT_EQ(unknown.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(unknown.status().message()), HasSubstr("ingest"));
}

TEST_F(ServiceTest, DependentJobRunsAfterItsDependencySucceeded) {
  const int64_t study = MakeStudy("shop");
  const pb::Scan scan = MakeScan(study);
  pb::SubmitJobRequest submit;
  submit.set_type("ingest");
  submit.mutable_subject()->mutable_scan_id()->set_value(scan.id().value());
  *submit.add_depends_on() = scan.ingest_job_id();
  auto dependent = service_->SubmitJob(admin_, submit);
  ASSERT_TRUE(dependent.ok());
  auto a = Lease("w");
  Complete(*a, true);
  auto b = Lease("w");
  ASSERT_TRUE(b.ok() && b->leased());
  EXPECT_EQ(b->job().id().value(), dependent->id().value());
}

TEST_F(ServiceTest, CancelQueuedAtOnceAndLeasedAtTheNextHeartbeat) {
  const int64_t study = MakeStudy("shop");
  const pb::Scan first = MakeScan(study);
  const pb::Scan second = MakeScan(study);
  auto lease = Lease("w");  // takes the first
  ASSERT_TRUE(lease.ok() && lease->leased());
  pb::CancelJobRequest cancel;
  *cancel.mutable_id() = second.ingest_job_id();
  auto queued = service_->CancelJob(admin_, cancel);
  ASSERT_TRUE(queued.ok());
  EXPECT_EQ(queued->state(), pb::JOB_STATE_CANCELLED);
  *cancel.mutable_id() = first.ingest_job_id();
  auto leased = service_->CancelJob(admin_, cancel);
  ASSERT_TRUE(leased.ok());
  EXPECT_EQ(leased->state(), pb::JOB_STATE_LEASED);
  EXPECT_TRUE(leased->cancel_requested());
  pb::HeartbeatRequest beat;
  *beat.mutable_id() = lease->job().id();
  beat.set_lease_token(lease->lease_token());
  auto answer = service_->Heartbeat(admin_, beat);
  ASSERT_TRUE(answer.ok());
  EXPECT_TRUE(answer->cancel_requested());
  pb::CompleteJobRequest stop;
  *stop.mutable_id() = lease->job().id();
  stop.set_lease_token(lease->lease_token());
  stop.set_cancelled(true);
  EXPECT_EQ(service_->CompleteJob(admin_, stop)->state(), pb::JOB_STATE_CANCELLED);
  EXPECT_EQ(service_->CancelJob(admin_, cancel).status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST_F(ServiceTest, WaitForJobChangeWakesOnProgress) {
  const int64_t study = MakeStudy("shop");
  const pb::Scan scan = MakeScan(study);
  pb::GetJobRequest get;
  *get.mutable_id() = scan.ingest_job_id();
  const pb::Job before = *service_->GetJob(admin_, get);
  std::thread worker([&] {
    auto lease = Lease("w");
    ASSERT_TRUE(lease.ok() && lease->leased());
  });
  auto changed = service_->WaitForJobChange(admin_, scan.ingest_job_id(), before.version(), std::chrono::seconds(30));
  worker.join();
  ASSERT_TRUE(changed.ok());
  EXPECT_GT(changed->version(), before.version());
  EXPECT_EQ(changed->state(), pb::JOB_STATE_LEASED);
}

TEST_F(ServiceTest, CaptureSessionKeepsOrderAcrossReconnectsAndRestarts) {
  const int64_t study = MakeStudy("shop");
  auto session = service_->StartCapture(admin_);
  ASSERT_TRUE(session.ok());
  pb::CaptureRequest open;
  open.mutable_open()->mutable_study_id()->set_value(study);
  open.mutable_open()->set_kind(pb::CAPTURE_KIND_SCAN);
  auto opened = (*session)->Handle(open);
  ASSERT_TRUE(opened.ok()) << opened.status();
  const std::string id = opened->session_id();
  EXPECT_EQ(opened->committed_seq(), 0);
  pb::CaptureRequest file;
  file.set_seq(1);
  file.mutable_file()->set_path("camera.json");
  file.mutable_file()->set_data("{}");
  EXPECT_EQ((*session)->Handle(file)->committed_seq(), 1);
  EXPECT_EQ((*session)->Handle(file)->committed_seq(), 1) << "a duplicate is acknowledged, not stored twice";
  file.set_seq(3);
  auto gap = (*session)->Handle(file);
  EXPECT_EQ(gap.status().code(), absl::StatusCode::kOutOfRange);
  EXPECT_THAT(std::string(gap.status().message()), HasSubstr("expected 2"));
  // Data before open is refused.
  auto fresh = service_->StartCapture(admin_);
  EXPECT_EQ((*fresh)->Handle(file).status().code(), absl::StatusCode::kFailedPrecondition);

  Reopen();
  auto resumed = service_->StartCapture(admin_);
  open.mutable_open()->set_session_id(id);
  auto reopened = (*resumed)->Handle(open);
  ASSERT_TRUE(reopened.ok()) << reopened.status();
  EXPECT_EQ(reopened->committed_seq(), 1);
  // Finish must name the last message the server has.
  pb::CaptureRequest finish;
  finish.mutable_finish()->set_last_seq(2);
  EXPECT_EQ((*resumed)->Handle(finish).status().code(), absl::StatusCode::kFailedPrecondition);
  // A capture tokens of another study cannot open sessions in this one.
  const int64_t other = MakeStudy("museum");
  const Principal capture = MakePrincipal(pb::ROLE_CAPTURE, {other}, "tablet");
  auto foreign = service_->StartCapture(capture);
  ASSERT_TRUE(foreign.ok());
  open.mutable_open()->clear_session_id();
  EXPECT_EQ((*foreign)->Handle(open).status().code(), absl::StatusCode::kPermissionDenied);
}

// A valid two-frame scan streamed as capture messages; finishing twice (an agent that lost
// the first answer) registers it once and answers both times with the same ids.
TEST_F(ServiceTest, CaptureFinishRegistersTheScanOnceEvenWhenRepeated) {
  const int64_t study = MakeStudy("shop");
  auto session = service_->StartCapture(admin_);
  ASSERT_TRUE(session.ok());
  pb::CaptureRequest open;
  open.mutable_open()->mutable_study_id()->set_value(study);
  open.mutable_open()->set_kind(pb::CAPTURE_KIND_SCAN);
  auto opened = (*session)->Handle(open);
  ASSERT_TRUE(opened.ok()) << opened.status();
  ScanCameraConfig camera;
  camera.camera = KinectDefaultCamera();
  camera.depth_scale = 5000;
  pb::CaptureRequest file;
  file.set_seq(1);
  file.mutable_file()->set_path("camera.json");
  file.mutable_file()->set_data(FormatCameraJson(camera));
  ASSERT_TRUE((*session)->Handle(file).ok());
  std::vector<uchar> colour, depth;
  cv::imencode(".png", cv::Mat(480, 640, CV_8UC3, cv::Scalar(40, 80, 120)), colour);
  cv::imencode(".png", cv::Mat(480, 640, CV_16UC1, cv::Scalar(5000)), depth);
  for (int i = 0; i < 2; ++i) {
    pb::CaptureRequest frame;
    frame.set_seq(2 + i);
    pb::RgbdFrame* rgbd = frame.mutable_rgbd();
    rgbd->set_color_timestamp_ns(1'000'000'000 + i * 33'333'333);
    rgbd->set_depth_timestamp_ns(1'000'000'000 + i * 33'333'333);
    rgbd->set_color(std::string(colour.begin(), colour.end()));
    rgbd->set_color_encoding("png");
    rgbd->set_depth_png16(std::string(depth.begin(), depth.end()));
    auto ack = (*session)->Handle(frame);
    ASSERT_TRUE(ack.ok()) << ack.status();
    EXPECT_EQ(ack->committed_seq(), 2 + i);
  }
  pb::CaptureRequest finish;
  finish.mutable_finish()->set_last_seq(3);
  auto first = (*session)->Handle(finish);
  ASSERT_TRUE(first.ok()) << first.status();
  EXPECT_TRUE(first->finished());
  ASSERT_GT(first->scan_id().value(), 0);
  // The agent reconnects after a lost answer and finishes again.
  auto resumed = service_->StartCapture(admin_);
  open.mutable_open()->set_session_id(opened->session_id());
  ASSERT_TRUE((*resumed)->Handle(open).ok());
  auto second = (*resumed)->Handle(finish);
  ASSERT_TRUE(second.ok()) << second.status();
  EXPECT_EQ(second->scan_id().value(), first->scan_id().value());
  EXPECT_EQ(second->ingest_job_id().value(), first->ingest_job_id().value());
  pb::ListScansRequest list;
  list.mutable_study_id()->set_value(study);
  auto scans = service_->ListScans(admin_, list);
  ASSERT_TRUE(scans.ok());
  ASSERT_EQ(scans->scans_size(), 1);
  EXPECT_EQ(scans->scans(0).name(), "scan");
  // The registered tree holds the assembled TUM folder.
  pb::DownloadBlobRequest download;
  download.set_sha256(scans->scans(0).tree().sha256());
  auto reader = service_->OpenBlob(admin_, download);
  ASSERT_TRUE(reader.ok());
  auto tree_json = (*reader)->Read(1 << 20);
  ASSERT_TRUE(tree_json.ok());
  EXPECT_THAT(*tree_json, HasSubstr("rgb.txt"));
  EXPECT_THAT(*tree_json, HasSubstr("depth.txt"));
  EXPECT_THAT(*tree_json, HasSubstr("camera.json"));
}

}  // namespace
}  // namespace a3d::server
