// The gRPC front end over real loopback sockets, against an in-memory fake Service: what
// every RPC hands the service, authentication, error codes, and the streaming RPCs
// (UploadChunks, DownloadBlob, WatchJob, Capture Stream).

#include <thread>

#include "server/api/api_test_fixture.h"

namespace a3d::server {
namespace {

using ::a3d::server::testing::ApiTest;
using ::a3d::server::testing::FakeService;
using ::a3d::server::testing::kAdminToken;
using ::a3d::server::testing::kAnalystToken;
using ::a3d::server::testing::kSha;
using ::a3d::server::testing::MakeJob;
using ::a3d::server::testing::NdjsonLines;
using ::testing::HasSubstr;
using nlohmann::json;

// ---------------------------------------------------------------------------- gRPC

TEST_F(ApiTest, GrpcWithoutOrWithAWrongTokenIsUnauthenticated) {
  auto stub = pb::StudyService::NewStub(channel_);
  for (const std::string token : {"", "wrong"}) {
    grpc::ClientContext context;
    Prepare(&context, token);
    pb::ListStudiesResponse response;
    const grpc::Status status = stub->ListStudies(&context, pb::ListStudiesRequest(), &response);
    EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAUTHENTICATED) << "token '" << token << "'";
  }
  EXPECT_EQ(service_.Calls("ListStudies"), 0);
  // Streaming RPCs authenticate before touching the service too.
  auto blobs = pb::BlobService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context, "wrong");
  pb::DownloadBlobRequest request;
  request.set_sha256(kSha);
  auto reader = blobs->DownloadBlob(&context, request);
  pb::BlobChunk chunk;
  EXPECT_FALSE(reader->Read(&chunk));
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(service_.Calls("OpenBlob"), 0);
}

TEST_F(ApiTest, GrpcUnaryCallRoundTripsAndMapsErrors) {
  auto stub = pb::StudyService::NewStub(channel_);
  pb::CreateStudyRequest create;
  create.set_name("Shop");
  pb::Study created;
  {
    grpc::ClientContext context;
    Prepare(&context);
    ASSERT_TRUE(stub->CreateStudy(&context, create, &created).ok());
  }
  EXPECT_EQ(created.name(), "Shop");
  EXPECT_EQ(created.id().value(), 1);
  pb::GetStudyRequest get;
  get.mutable_id()->set_value(42);
  grpc::ClientContext context;
  Prepare(&context);
  pb::Study study;
  const grpc::Status status = stub->GetStudy(&context, get, &study);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(status.error_message(), "study 42 not found");
}

TEST_F(ApiTest, EveryUnaryRpcForwardsItsRequest) {
  auto studies = pb::StudyService::NewStub(channel_);
  auto blobs = pb::BlobService::NewStub(channel_);
  auto jobs = pb::JobService::NewStub(channel_);
  auto workers = pb::WorkerService::NewStub(channel_);
  auto access = pb::AccessService::NewStub(channel_);
  auto analytics = pb::AnalyticsService::NewStub(channel_);
  using SS = pb::StudyService::Stub;
  using BS = pb::BlobService::Stub;
  using JS = pb::JobService::Stub;
  using WS = pb::WorkerService::Stub;
  using AS = pb::AccessService::Stub;
  using NS = pb::AnalyticsService::Stub;

  pb::CreateStudyRequest create_study;
  create_study.set_name("Shop");
  ExpectForwarded(*studies, &SS::CreateStudy, create_study, "CreateStudy");
  pb::GetStudyRequest get_study;
  get_study.mutable_id()->set_value(1);
  ExpectForwarded(*studies, &SS::GetStudy, get_study, "GetStudy");
  pb::ListStudiesRequest list_studies;
  list_studies.mutable_page()->set_page_size(3);
  ExpectForwarded(*studies, &SS::ListStudies, list_studies, "ListStudies");
  pb::CreateParticipantRequest participant;
  participant.mutable_study_id()->set_value(1);
  participant.set_label("P01");
  ExpectForwarded(*studies, &SS::CreateParticipant, participant, "CreateParticipant");
  pb::ListParticipantsRequest participants;
  participants.mutable_study_id()->set_value(1);
  ExpectForwarded(*studies, &SS::ListParticipants, participants, "ListParticipants");
  pb::CreateScanRequest scan;
  scan.mutable_study_id()->set_value(1);
  scan.mutable_tree()->set_sha256("ab");
  ExpectForwarded(*studies, &SS::CreateScan, scan, "CreateScan");
  pb::GetScanRequest get_scan;
  get_scan.mutable_id()->set_value(6);
  ExpectForwarded(*studies, &SS::GetScan, get_scan, "GetScan");
  pb::ListScansRequest scans;
  scans.mutable_study_id()->set_value(1);
  ExpectForwarded(*studies, &SS::ListScans, scans, "ListScans");
  pb::CreateRecordingRequest recording;
  recording.mutable_study_id()->set_value(1);
  recording.mutable_participant_id()->set_value(4);
  ExpectForwarded(*studies, &SS::CreateRecording, recording, "CreateRecording");
  pb::GetRecordingRequest get_recording;
  get_recording.mutable_id()->set_value(7);
  ExpectForwarded(*studies, &SS::GetRecording, get_recording, "GetRecording");
  pb::ListRecordingsRequest recordings;
  recordings.mutable_study_id()->set_value(1);
  ExpectForwarded(*studies, &SS::ListRecordings, recordings, "ListRecordings");
  pb::ListModelsRequest models;
  models.mutable_study_id()->set_value(1);
  ExpectForwarded(*studies, &SS::ListModels, models, "ListModels");

  pb::CreateUploadRequest upload;
  upload.mutable_study_id()->set_value(1);
  upload.set_size_bytes(10);
  upload.set_sha256("ab");
  ExpectForwarded(*blobs, &BS::CreateUpload, upload, "CreateUpload");
  pb::GetUploadRequest get_upload;
  get_upload.set_upload_id("u1");
  ExpectForwarded(*blobs, &BS::GetUpload, get_upload, "GetUpload");
  pb::StatBlobRequest stat;
  stat.set_sha256("ab");
  ExpectForwarded(*blobs, &BS::StatBlob, stat, "StatBlob");

  pb::SubmitJobRequest submit;
  submit.set_type("ingest");
  submit.mutable_subject()->mutable_recording_id()->set_value(7);
  submit.add_depends_on()->set_value(3);
  ExpectForwarded(*jobs, &JS::SubmitJob, submit, "SubmitJob");
  pb::GetJobRequest get_job;
  get_job.mutable_id()->set_value(11);
  ExpectForwarded(*jobs, &JS::GetJob, get_job, "GetJob");
  pb::ListJobsRequest list_jobs;
  list_jobs.set_state(pb::JOB_STATE_LEASED);
  ExpectForwarded(*jobs, &JS::ListJobs, list_jobs, "ListJobs");
  pb::CancelJobRequest cancel;
  cancel.mutable_id()->set_value(11);
  ExpectForwarded(*jobs, &JS::CancelJob, cancel, "CancelJob");

  pb::LeaseJobRequest lease;
  lease.set_worker_id("w1");
  lease.add_job_types("ingest");
  ExpectForwarded(*workers, &WS::LeaseJob, lease, "LeaseJob");
  pb::HeartbeatRequest heartbeat;
  heartbeat.mutable_id()->set_value(11);
  heartbeat.set_lease_token("lease-1");
  heartbeat.set_progress_fraction(0.25);
  ExpectForwarded(*workers, &WS::Heartbeat, heartbeat, "Heartbeat");
  pb::CompleteJobRequest complete;
  complete.mutable_id()->set_value(11);
  complete.set_succeeded(true);
  (*complete.mutable_outputs())["summary"].set_sha256("cd");
  ExpectForwarded(*workers, &WS::CompleteJob, complete, "CompleteJob");

  pb::CreateTokenRequest token;
  token.set_name("cap");
  token.set_role(pb::ROLE_CAPTURE);
  ExpectForwarded(*access, &AS::CreateToken, token, "CreateToken");
  ExpectForwarded(*access, &AS::ListTokens, pb::ListTokensRequest(), "ListTokens");
  pb::RevokeTokenRequest revoke;
  revoke.mutable_id()->set_value(3);
  ExpectForwarded(*access, &AS::RevokeToken, revoke, "RevokeToken");
  ExpectForwarded(*access, &AS::WhoAmI, pb::WhoAmIRequest(), "WhoAmI");

  pb::ListResultsRequest results;
  results.mutable_study_id()->set_value(1);
  results.set_kind("ingest_summary");
  ExpectForwarded(*analytics, &NS::ListResults, results, "ListResults");
  pb::GetAoiStatisticsRequest statistics;
  statistics.mutable_study_id()->set_value(1);
  statistics.set_roi("cereal_a");
  ExpectForwarded(*analytics, &NS::GetAoiStatistics, statistics, "GetAoiStatistics");
}

TEST_F(ApiTest, GrpcUploadChunksAppendsEachChunk) {
  service_.SetUpload(10);
  auto stub = pb::BlobService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context);
  pb::Upload upload;
  auto writer = stub->UploadChunks(&context, &upload);
  pb::UploadChunk chunk;
  chunk.set_upload_id("u1");
  for (const auto& [offset, data] : std::vector<std::pair<int, std::string>>{{0, "01234"}, {5, "56789"}}) {
    chunk.set_offset(offset);
    chunk.set_data(data);
    ASSERT_TRUE(writer->Write(chunk));
  }
  ASSERT_TRUE(writer->WritesDone());
  const grpc::Status status = writer->Finish();
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(upload.state(), pb::UPLOAD_STATE_COMPLETE);
  EXPECT_EQ(upload.committed_bytes(), 10);
  const std::vector<std::pair<int64_t, std::string>> expected = {{0, "01234"}, {5, "56789"}};
  EXPECT_EQ(service_.AppendedChunks(), expected);
}

TEST_F(ApiTest, GrpcUploadChunksStopsAtTheFirstRefusedChunk) {
  service_.SetUpload(10);
  auto stub = pb::BlobService::NewStub(channel_);
  {
    grpc::ClientContext context;
    Prepare(&context);
    pb::Upload upload;
    auto writer = stub->UploadChunks(&context, &upload);
    pb::UploadChunk chunk;
    chunk.set_upload_id("u1");
    chunk.set_offset(4);  // committed_bytes is 0
    chunk.set_data("xx");
    writer->Write(chunk);
    writer->WritesDone();
    const grpc::Status status = writer->Finish();
    EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
    EXPECT_THAT(status.error_message(), HasSubstr("committed_bytes is 0"));
  }
  grpc::ClientContext context;
  Prepare(&context);
  pb::Upload upload;
  auto writer = stub->UploadChunks(&context, &upload);
  writer->WritesDone();
  EXPECT_EQ(writer->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);  // no chunk
}

TEST_F(ApiTest, GrpcDownloadBlobStreamsMebibyteChunksWithinTheRange) {
  std::string bytes(2 * 1024 * 1024 + 512 * 1024, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 7 % 253);
  service_.SetBlob(kSha, bytes, "application/octet-stream");
  auto stub = pb::BlobService::NewStub(channel_);

  const auto download = [&](int64_t offset, int64_t length) {
    grpc::ClientContext context;
    Prepare(&context);
    pb::DownloadBlobRequest request;
    request.set_sha256(kSha);
    request.set_offset(offset);
    request.set_length(length);
    auto reader = stub->DownloadBlob(&context, request);
    std::vector<pb::BlobChunk> chunks;
    for (pb::BlobChunk chunk; reader->Read(&chunk);) chunks.push_back(chunk);
    const grpc::Status status = reader->Finish();
    EXPECT_TRUE(status.ok()) << status.error_message();
    return chunks;
  };
  std::vector<pb::BlobChunk> whole = download(0, 0);
  ASSERT_EQ(whole.size(), 3u);
  std::string joined;
  for (const pb::BlobChunk& chunk : whole) {
    EXPECT_EQ(chunk.offset(), static_cast<int64_t>(joined.size()));
    EXPECT_LE(chunk.data().size(), 1u << 20);
    joined += chunk.data();
  }
  EXPECT_TRUE(joined == bytes);

  const int64_t offset = 100, length = (1 << 20) + 1000;
  std::vector<pb::BlobChunk> part = download(offset, length);
  ASSERT_EQ(part.size(), 2u);
  EXPECT_EQ(part[0].offset(), offset);
  EXPECT_EQ(part[1].offset(), offset + (1 << 20));
  EXPECT_TRUE(part[0].data() + part[1].data() == bytes.substr(offset, length));

  grpc::ClientContext context;
  Prepare(&context);
  pb::DownloadBlobRequest missing;
  missing.set_sha256("00");
  auto reader = stub->DownloadBlob(&context, missing);
  pb::BlobChunk chunk;
  EXPECT_FALSE(reader->Read(&chunk));
  EXPECT_EQ(reader->Finish().error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(ApiTest, GrpcWatchJobEndsAtTheFinalState) {
  service_.SetJob(MakeJob(1, pb::JOB_STATE_QUEUED),
                  {MakeJob(2, pb::JOB_STATE_LEASED), MakeJob(2, pb::JOB_STATE_LEASED),
                   MakeJob(3, pb::JOB_STATE_FAILED)});
  auto stub = pb::JobService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context);
  pb::WatchJobRequest request;
  request.mutable_id()->set_value(11);
  auto reader = stub->WatchJob(&context, request);
  std::vector<pb::JobState> states;
  for (pb::Job job; reader->Read(&job);) states.push_back(job.state());
  const grpc::Status status = reader->Finish();
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(states, (std::vector<pb::JobState>{pb::JOB_STATE_QUEUED, pb::JOB_STATE_LEASED,
                                               pb::JOB_STATE_FAILED}));
}

TEST_F(ApiTest, ShutdownEndsAnOpenGrpcWatchWithUnavailable) {
  service_.SetJob(MakeJob(1, pb::JOB_STATE_QUEUED), {});  // never finishes
  auto stub = pb::JobService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context);
  pb::WatchJobRequest request;
  request.mutable_id()->set_value(11);
  auto reader = stub->WatchJob(&context, request);
  pb::Job job;
  ASSERT_TRUE(reader->Read(&job));  // the watch is open on the server
  std::thread stopper([&] { server_->Shutdown(); });
  EXPECT_FALSE(reader->Read(&job));
  const grpc::Status status = reader->Finish();
  stopper.join();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::UNAVAILABLE) << status.error_message();
  EXPECT_TRUE(service_.shut_down());
}

TEST_F(ApiTest, GrpcCaptureStreamAnswersEveryMessage) {
  auto stub = pb::CaptureService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context);
  auto stream = stub->Stream(&context);
  pb::CaptureRequest request;
  request.mutable_open()->set_kind(pb::CAPTURE_KIND_RECORDING);
  request.mutable_open()->mutable_study_id()->set_value(1);
  ASSERT_TRUE(stream->Write(request));
  pb::CaptureResponse response;
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_EQ(response.session_id(), "s1");
  EXPECT_EQ(response.committed_seq(), 0);
  for (int seq = 1; seq <= 2; ++seq) {
    request.Clear();
    request.set_seq(seq);
    request.mutable_file()->set_path("recording.json");
    ASSERT_TRUE(stream->Write(request));
    ASSERT_TRUE(stream->Read(&response));
    EXPECT_EQ(response.committed_seq(), seq);
  }
  request.Clear();
  request.set_seq(3);
  request.mutable_finish()->set_last_seq(2);
  ASSERT_TRUE(stream->Write(request));
  ASSERT_TRUE(stream->Read(&response));
  EXPECT_TRUE(response.finished());
  EXPECT_EQ(response.recording_id().value(), 5);
  ASSERT_TRUE(stream->WritesDone());
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status status = stream->Finish();
  EXPECT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(service_.Calls("StartCapture"), 1);
}

TEST_F(ApiTest, GrpcCaptureStreamEndsWithTheSessionsError) {
  auto stub = pb::CaptureService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context);
  auto stream = stub->Stream(&context);
  pb::CaptureRequest request;
  request.mutable_open()->mutable_study_id()->set_value(1);
  ASSERT_TRUE(stream->Write(request));
  pb::CaptureResponse response;
  ASSERT_TRUE(stream->Read(&response));
  request.Clear();
  request.set_seq(2);  // 1 is missing
  request.mutable_gaze();
  stream->Write(request);
  EXPECT_FALSE(stream->Read(&response));
  const grpc::Status status = stream->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::FAILED_PRECONDITION);
  EXPECT_THAT(status.error_message(), HasSubstr("gap"));
}

}  // namespace
}  // namespace a3d::server
