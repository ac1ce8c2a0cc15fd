// The REST front end (and ApiServer itself) over real loopback sockets, against an in-memory
// fake Service: what every route hands the service, authentication, the error mapping, and
// the streamed routes (uploads, blob downloads, job watches, metrics). gRPC: api_grpc_test.cc.

#include <future>
#include <thread>

#include "server/api/api_test_fixture.h"
#include "server/api/status_mapping.h"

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

// ---------------------------------------------------------------------------- mapping

TEST(StatusMappingTest, EveryCodeHasItsHttpStatus) {
  const std::vector<std::pair<absl::StatusCode, int>> table = {
      {absl::StatusCode::kOk, 200},
      {absl::StatusCode::kInvalidArgument, 400},
      {absl::StatusCode::kOutOfRange, 400},
      {absl::StatusCode::kUnauthenticated, 401},
      {absl::StatusCode::kPermissionDenied, 403},
      {absl::StatusCode::kNotFound, 404},
      {absl::StatusCode::kAlreadyExists, 409},
      {absl::StatusCode::kAborted, 409},
      {absl::StatusCode::kFailedPrecondition, 409},
      {absl::StatusCode::kResourceExhausted, 413},
      {absl::StatusCode::kDataLoss, 422},
      {absl::StatusCode::kCancelled, 499},
      {absl::StatusCode::kUnknown, 500},
      {absl::StatusCode::kInternal, 500},
      {absl::StatusCode::kUnimplemented, 501},
      {absl::StatusCode::kUnavailable, 503},
      {absl::StatusCode::kDeadlineExceeded, 504},
  };
  for (const auto& [code, http_status] : table) {
    EXPECT_EQ(HttpStatusFor(code), http_status) << absl::StatusCodeToString(code);
    EXPECT_EQ(static_cast<int>(GrpcStatusFor(absl::Status(code, "x")).error_code()),
              static_cast<int>(code));
  }
  const json body = json::parse(HttpErrorBody(absl::NotFoundError("study 7 \"x\" not found")));
  EXPECT_EQ(body, json::parse(R"({"error":{"code":"NOT_FOUND","httpStatus":404,
                                 "message":"study 7 \"x\" not found"}})"));
}

// ---------------------------------------------------------------------------- REST: auth

TEST_F(ApiTest, HealthzNeedsNoToken) {
  httplib::Result result = http_->Get("/healthz");
  ASSERT_TRUE(result);
  EXPECT_EQ(result->status, 200);
  EXPECT_EQ(json::parse(result->body), json::parse(R"({"status":"ok"})"));
}

TEST_F(ApiTest, RestWithoutTokenIs401) {
  httplib::Result result = http_->Get("/v1/studies");
  ExpectJsonError(result, 401, "UNAUTHENTICATED");
  EXPECT_EQ(result->get_header_value("WWW-Authenticate"), "Bearer");
  EXPECT_EQ(service_.Calls("ListStudies"), 0);
  ExpectJsonError(http_->Get("/v1/studies", {{"Authorization", "Basic abc"}}), 401, "UNAUTHENTICATED");
}

TEST_F(ApiTest, RestWithUnknownTokenIs401) {
  ExpectJsonError(Send("GET", "/v1/studies", "", "not-a-token"), 401, "UNAUTHENTICATED");
  ExpectJsonError(Send("POST", "/v1/studies", R"({"name":"x"})", "not-a-token"), 401,
                  "UNAUTHENTICATED");
  ExpectJsonError(http_->Get("/metrics"), 401, "UNAUTHENTICATED");
  EXPECT_EQ(service_.Calls("ListStudies") + service_.Calls("CreateStudy"), 0);
}

// ---------------------------------------------------------------------------- REST: errors

TEST_F(ApiTest, PermissionDeniedIs403AndGrpcPermissionDenied) {
  ASSERT_EQ(Send("POST", "/v1/studies", R"({"name":"a"})")->status, 200);
  ASSERT_EQ(Send("POST", "/v1/studies", R"({"name":"b"})")->status, 200);
  EXPECT_EQ(Send("GET", "/v1/studies/1", "", kAnalystToken)->status, 200);
  httplib::Result result = Send("GET", "/v1/studies/2", "", kAnalystToken);
  ExpectJsonError(result, 403, "PERMISSION_DENIED");
  EXPECT_THAT(result->body, HasSubstr("study 2"));

  auto stub = pb::StudyService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context, kAnalystToken);
  pb::GetStudyRequest request;
  request.mutable_id()->set_value(2);
  pb::Study study;
  const grpc::Status status = stub->GetStudy(&context, request, &study);
  EXPECT_EQ(status.error_code(), grpc::StatusCode::PERMISSION_DENIED);
  EXPECT_THAT(status.error_message(), HasSubstr("study 2"));
}

TEST_F(ApiTest, NotFoundIs404) {
  httplib::Result result = Send("GET", "/v1/studies/99");
  ExpectJsonError(result, 404, "NOT_FOUND");
  EXPECT_THAT(result->body, HasSubstr("study 99 not found"));
}

TEST_F(ApiTest, ServiceErrorsMapThroughTheTable) {
  const std::vector<std::pair<absl::Status, int>> cases = {
      {absl::AlreadyExistsError("participant P01 exists"), 409},
      {absl::FailedPreconditionError("job 3 finished"), 409},
      {absl::ResourceExhaustedError("too big"), 413},
      {absl::DataLossError("checksum mismatch"), 422},
      {absl::UnavailableError("database locked"), 503},
      {absl::InternalError("bug"), 500},
  };
  for (const auto& [status, http_status] : cases) {
    service_.FailNext("ListParticipants", status);
    httplib::Result result = Send("GET", "/v1/studies/1/participants");
    ExpectJsonError(result, http_status, std::string(absl::StatusCodeToString(status.code())));
    EXPECT_THAT(result->body, HasSubstr(std::string(status.message())));
  }
}

TEST_F(ApiTest, UnknownJsonFieldIs400NamingTheField) {
  httplib::Result result = Send("POST", "/v1/studies", R"({"name":"x","bogusField":1})");
  ExpectJsonError(result, 400, "INVALID_ARGUMENT");
  EXPECT_THAT(result->body, HasSubstr("bogusField"));
  EXPECT_EQ(service_.Calls("CreateStudy"), 0);
  ExpectJsonError(Send("POST", "/v1/studies", "{not json"), 400, "INVALID_ARGUMENT");
}

TEST_F(ApiTest, BadPathIdsAndQueryParametersAre400) {
  ExpectJsonError(Send("GET", "/v1/studies/abc"), 400, "INVALID_ARGUMENT");
  ExpectJsonError(Send("GET", "/v1/studies/0/scans"), 400, "INVALID_ARGUMENT");
  httplib::Result result = Send("GET", "/v1/jobs?colour=red");
  ExpectJsonError(result, 400, "INVALID_ARGUMENT");
  EXPECT_THAT(result->body, HasSubstr("colour"));
  ExpectJsonError(Send("GET", "/v1/jobs?state=sleeping"), 400, "INVALID_ARGUMENT");
  ExpectJsonError(Send("GET", "/v1/jobs?studyId=x"), 400, "INVALID_ARGUMENT");
  // A body naming another study than the path is refused, not silently overridden.
  result = Send("POST", "/v1/studies/2/participants", R"({"studyId":{"value":"3"},"label":"P"})");
  ExpectJsonError(result, 400, "INVALID_ARGUMENT");
  EXPECT_EQ(service_.Calls("ListJobs") + service_.Calls("CreateParticipant"), 0);
}

TEST_F(ApiTest, UnknownRouteIs404AndWrongMethodIs405) {
  ExpectJsonError(Send("GET", "/v1/nothing"), 404, "NOT_FOUND");
  ExpectJsonError(Send("GET", "/"), 404, "NOT_FOUND");
  httplib::Result result = Send("DELETE", "/v1/studies");
  ExpectJsonError(result, 405, "METHOD_NOT_ALLOWED");
  EXPECT_EQ(result->get_header_value("Allow"), "POST, GET, HEAD");
  ExpectJsonError(Send("PUT", "/v1/jobs/3:cancel", ""), 405, "METHOD_NOT_ALLOWED");
  // The retired draft ROI routes (StudyService CreateRoi / ListRois); RoiService's
  // /v1/studies/{id}/roi-definitions replaced them.
  ExpectJsonError(Send("POST", "/v1/studies/2/rois", "{}"), 404, "NOT_FOUND");
  ExpectJsonError(Send("GET", "/v1/studies/2/rois"), 404, "NOT_FOUND");
}

// ---------------------------------------------------------------------------- REST: routes

TEST_F(ApiTest, CreateAndListStudiesRoundTripThroughJson) {
  httplib::Result created = Send("POST", "/v1/studies", R"({"name":"Shop","description":"aisle 4"})");
  ASSERT_TRUE(created);
  ASSERT_EQ(created->status, 200) << created->body;
  EXPECT_EQ(created->get_header_value("Content-Type"), "application/json");
  const json study = json::parse(created->body);
  EXPECT_EQ(study["name"], "Shop");
  EXPECT_EQ(study["description"], "aisle 4");
  EXPECT_EQ(study["id"]["value"], "1");  // int64 is a JSON string in protobuf's mapping
  EXPECT_EQ(service_.LastCaller(), "admin");

  httplib::Result listed = Send("GET", "/v1/studies");
  ASSERT_TRUE(listed);
  ASSERT_EQ(listed->status, 200) << listed->body;
  const json list = json::parse(listed->body);
  ASSERT_EQ(list["studies"].size(), 1u);
  EXPECT_EQ(list["studies"][0], study);

  httplib::Result fetched = Send("GET", "/v1/studies/1");
  ASSERT_EQ(fetched->status, 200);
  EXPECT_EQ(json::parse(fetched->body), study);
}

// Every JSON route: what the service receives (ShortDebugString of the request).
TEST_F(ApiTest, EveryRouteTranslatesIntoItsServiceCall) {
  struct Case {
    std::string method, path, body, service_method, request;
    int http_status;
  };
  const std::vector<Case> cases = {
      {"GET", "/v1/whoami", "", "WhoAmI", "", 200},
      {"POST", "/v1/tokens", R"({"name":"cap","role":"ROLE_CAPTURE","studyIds":[{"value":"1"}]})",
       "CreateToken", R"(name: "cap" role: ROLE_CAPTURE study_ids { value: 1 })", 200},
      {"GET", "/v1/tokens", "", "ListTokens", "", 200},
      {"POST", "/v1/tokens/3:revoke", "", "RevokeToken", "id { value: 3 }", 200},
      {"POST", "/v1/studies", R"({"name":"Shop"})", "CreateStudy", R"(name: "Shop")", 200},
      {"GET", "/v1/studies?pageSize=5&pageToken=abc", "", "ListStudies",
       R"(page { page_size: 5 page_token: "abc" })", 200},
      {"GET", "/v1/studies/1", "", "GetStudy", "id { value: 1 }", 200},
      {"POST", "/v1/studies/2/participants", R"({"label":"P01"})", "CreateParticipant",
       R"(study_id { value: 2 } label: "P01")", 200},
      {"GET", "/v1/studies/2/participants", "", "ListParticipants", "study_id { value: 2 }", 200},
      {"POST", "/v1/studies/2/scans", R"({"name":"shop","tree":{"sha256":"ab","sizeBytes":"10"}})",
       "CreateScan", R"(study_id { value: 2 } name: "shop" tree { sha256: "ab" size_bytes: 10 })", 200},
      {"GET", "/v1/studies/2/scans", "", "ListScans", "study_id { value: 2 }", 200},
      {"GET", "/v1/scans/6", "", "GetScan", "id { value: 6 }", 200},
      {"POST", "/v1/studies/2/recordings", R"({"participantId":{"value":4},"name":"walk"})",
       "CreateRecording", R"(study_id { value: 2 } participant_id { value: 4 } name: "walk")", 200},
      {"GET", "/v1/studies/2/recordings", "", "ListRecordings", "study_id { value: 2 }", 200},
      {"GET", "/v1/recordings/7", "", "GetRecording", "id { value: 7 }", 200},
      {"GET", "/v1/studies/2/models", "", "ListModels", "study_id { value: 2 }", 200},
      {"POST", "/v1/uploads", R"({"studyId":{"value":"1"},"sizeBytes":"10","sha256":"ab","mediaType":"video/mp4"})",
       "CreateUpload", R"(study_id { value: 1 } size_bytes: 10 sha256: "ab" media_type: "video/mp4")", 200},
      {"GET", "/v1/uploads/u1", "", "GetUpload", R"(upload_id: "u1")", 200},
      {"GET", "/v1/blobs/ab:stat", "", "StatBlob", R"(sha256: "ab")", 404},
      {"POST", "/v1/jobs", R"({"type":"ingest","subject":{"scanId":{"value":"6"}}})", "SubmitJob",
       R"(type: "ingest" subject { scan_id { value: 6 } })", 200},
      {"GET", "/v1/jobs?studyId=2&state=queued&pageSize=10", "", "ListJobs",
       "study_id { value: 2 } state: JOB_STATE_QUEUED page { page_size: 10 }", 200},
      {"GET", "/v1/jobs?state=JOB_STATE_FAILED", "", "ListJobs", "state: JOB_STATE_FAILED", 200},
      {"GET", "/v1/jobs/11", "", "GetJob", "id { value: 11 }", 404},
      {"POST", "/v1/jobs/11:cancel", "", "CancelJob", "id { value: 11 }", 200},
      {"GET", "/v1/studies/2/results?kind=ingest_summary&jobId=11", "", "ListResults",
       R"(study_id { value: 2 } kind: "ingest_summary" job_id { value: 11 })", 200},
      {"GET", "/v1/studies/2/statistics?participant=P01&roi=cereal_a", "", "GetAoiStatistics",
       R"(study_id { value: 2 } participant: "P01" roi: "cereal_a")", 200},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.method + " " + c.path);
    const int calls_before = service_.Calls(c.service_method);
    httplib::Result result = Send(c.method, c.path, c.body);
    ASSERT_TRUE(result);
    EXPECT_EQ(result->status, c.http_status) << result->body;
    EXPECT_TRUE(json::accept(result->body)) << result->body;
    EXPECT_EQ(service_.Calls(c.service_method), calls_before + 1);
    EXPECT_EQ(service_.LastRequest(c.service_method), c.request);
  }
}

TEST_F(ApiTest, ResponsesPrintEveryFieldInCamelCase) {
  httplib::Result result = Send("GET", "/v1/studies/2/statistics");
  ASSERT_EQ(result->status, 200) << result->body;
  const json body = json::parse(result->body);
  ASSERT_EQ(body["statistics"].size(), 1u);
  EXPECT_EQ(body["statistics"][0]["fixationCount"], "3");
  EXPECT_EQ(body["statistics"][0]["hasFirstFixation"], false);  // defaults are printed too
  EXPECT_TRUE(body["sourceJobs"].is_array());
}

TEST_F(ApiTest, PutUploadSplitsTheBodyIntoChunksAtTheOffset) {
  service_.SetUpload(10);
  httplib::Result first = Send("PUT", "/v1/uploads/u1?offset=0", "012345");
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 200) << first->body;
  EXPECT_EQ(json::parse(first->body)["committedBytes"], "6");
  EXPECT_EQ(json::parse(first->body)["state"], "UPLOAD_STATE_OPEN");
  // Resumed from committedBytes, as a client does after a dropped connection.
  httplib::Result second = Send("PUT", "/v1/uploads/u1?offset=6", "6789");
  ASSERT_EQ(second->status, 200) << second->body;
  EXPECT_EQ(json::parse(second->body)["state"], "UPLOAD_STATE_COMPLETE");
  const std::vector<std::pair<int64_t, std::string>> expected = {
      {0, "0123"}, {4, "45"}, {6, "6789"}};
  EXPECT_EQ(service_.AppendedChunks(), expected);
  EXPECT_EQ(service_.LastCaller(), "admin");
}

TEST_F(ApiTest, PutUploadErrors) {
  service_.SetUpload(10);
  ExpectJsonError(Send("PUT", "/v1/uploads/u1", "0123"), 400, "INVALID_ARGUMENT");  // no offset
  httplib::Result wrong_offset = Send("PUT", "/v1/uploads/u1?offset=3", "0123");
  ExpectJsonError(wrong_offset, 409, "FAILED_PRECONDITION");
  EXPECT_THAT(wrong_offset->body, HasSubstr("committed_bytes is 0"));
  ExpectJsonError(Send("PUT", "/v1/uploads/u1?offset=0", "0123456789abc"), 413, "RESOURCE_EXHAUSTED");
  ExpectJsonError(Send("PUT", "/v1/uploads/nope?offset=0", "01"), 404, "NOT_FOUND");
  // An empty body appends nothing and answers with the upload as it is.
  httplib::Result empty = Send("PUT", "/v1/uploads/u1?offset=0", "");
  ASSERT_EQ(empty->status, 200) << empty->body;
  EXPECT_EQ(json::parse(empty->body)["uploadId"], "u1");
}

TEST_F(ApiTest, BlobGetStreamsTheBytesAndServesRanges) {
  std::string bytes(3 * 1024 * 1024 + 17, '\0');
  for (size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(i * 31 % 251);
  service_.SetBlob(kSha, bytes, "video/mp4");

  httplib::Result whole = Send("GET", std::string("/v1/blobs/") + kSha);
  ASSERT_TRUE(whole);
  ASSERT_EQ(whole->status, 200) << whole->body.substr(0, 200);
  EXPECT_EQ(whole->get_header_value("Content-Type"), "video/mp4");
  EXPECT_TRUE(whole->body == bytes);

  httplib::Headers range = Auth();
  range.emplace("Range", "bytes=1000-");
  httplib::Result tail = http_->Get(std::string("/v1/blobs/") + kSha, range);
  ASSERT_EQ(tail->status, 206);
  EXPECT_EQ(tail->get_header_value("Content-Range"),
            "bytes 1000-" + std::to_string(bytes.size() - 1) + "/" + std::to_string(bytes.size()));
  EXPECT_TRUE(tail->body == bytes.substr(1000));
  EXPECT_EQ(service_.LastRequest("OpenBlob"),
            std::string("sha256: \"") + kSha + "\" offset: 1000 length: " +
                std::to_string(bytes.size() - 1000));

  httplib::Headers middle = Auth();
  middle.emplace("Range", "bytes=10-19");
  httplib::Result part = http_->Get(std::string("/v1/blobs/") + kSha, middle);
  ASSERT_EQ(part->status, 206);
  EXPECT_EQ(part->body, bytes.substr(10, 10));

  httplib::Headers past_end = Auth();
  past_end.emplace("Range", "bytes=" + std::to_string(bytes.size()) + "-");
  ExpectJsonError(http_->Get(std::string("/v1/blobs/") + kSha, past_end), 416, "OUT_OF_RANGE");

  ExpectJsonError(Send("GET", "/v1/blobs/0000"), 404, "NOT_FOUND");
  // An error answer to a ranged request is the whole JSON body, not a slice of it.
  httplib::Headers ranged_missing = Auth();
  ranged_missing.emplace("Range", "bytes=5-");
  ExpectJsonError(http_->Get("/v1/blobs/0000", ranged_missing), 404, "NOT_FOUND");
  ExpectJsonError(http_->Get("/v1/nothing", ranged_missing), 404, "NOT_FOUND");
  ExpectJsonError(http_->Get(std::string("/v1/blobs/") + kSha), 401, "UNAUTHENTICATED");
}

TEST_F(ApiTest, BlobStatAnswersHeadAndGet) {
  service_.SetBlob(kSha, "hello", "text/plain");
  httplib::Result head = http_->Head(std::string("/v1/blobs/") + kSha + ":stat", Auth());
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_TRUE(head->body.empty());
  httplib::Result get = Send("GET", std::string("/v1/blobs/") + kSha + ":stat");
  ASSERT_EQ(get->status, 200);
  EXPECT_EQ(json::parse(get->body)["sizeBytes"], "5");
  // HEAD of the blob itself: its length, no bytes.
  httplib::Result blob_head = http_->Head(std::string("/v1/blobs/") + kSha, Auth());
  ASSERT_EQ(blob_head->status, 200);
  EXPECT_EQ(blob_head->get_header_value("Content-Length"), "5");
}

TEST_F(ApiTest, JobWatchStreamsNdjsonUntilAFinalState) {
  pb::Job leased = MakeJob(2, pb::JOB_STATE_LEASED);
  leased.set_progress_fraction(0.5);
  service_.SetJob(MakeJob(1, pb::JOB_STATE_QUEUED),
                  {MakeJob(1, pb::JOB_STATE_QUEUED),  // an unchanged wake-up: not sent
                   leased, MakeJob(3, pb::JOB_STATE_SUCCEEDED)});
  httplib::Result result = Send("GET", "/v1/jobs/11:watch");
  ASSERT_TRUE(result);
  ASSERT_EQ(result->status, 200) << result->body;
  EXPECT_EQ(result->get_header_value("Content-Type"), "application/x-ndjson");
  const std::vector<json> lines = NdjsonLines(result->body);
  ASSERT_EQ(lines.size(), 3u) << result->body;
  EXPECT_EQ(lines[0]["state"], "JOB_STATE_QUEUED");
  EXPECT_EQ(lines[1]["state"], "JOB_STATE_LEASED");
  EXPECT_EQ(lines[1]["progressFraction"], 0.5);
  EXPECT_EQ(lines[2]["state"], "JOB_STATE_SUCCEEDED");
  EXPECT_EQ(lines[2]["version"], "3");

  ExpectJsonError(Send("GET", "/v1/jobs/12:watch"), 404, "NOT_FOUND");
}

TEST_F(ApiTest, JobWatchEndsWithAnErrorLineWhenTheServiceFails) {
  service_.SetJob(MakeJob(1, pb::JOB_STATE_QUEUED), {});
  service_.FailNext("WaitForJobChange", absl::PermissionDeniedError("token revoked"));
  httplib::Result result = Send("GET", "/v1/jobs/11:watch");
  ASSERT_EQ(result->status, 200);
  const std::vector<json> lines = NdjsonLines(result->body);
  ASSERT_EQ(lines.size(), 2u) << result->body;
  EXPECT_EQ(lines[1]["error"]["code"], "PERMISSION_DENIED");
}

TEST_F(ApiTest, ShutdownEndsAnOpenRestWatch) {
  service_.SetJob(MakeJob(1, pb::JOB_STATE_QUEUED), {});  // never finishes
  std::promise<void> first_line;
  std::string body;
  std::thread client([&] {
    bool signalled = false;
    http_->Get("/v1/jobs/11:watch", Auth(), [&](const char* data, size_t size) {
      body.append(data, size);
      if (!signalled && body.find('\n') != std::string::npos) {
        signalled = true;
        first_line.set_value();
      }
      return true;
    });
  });
  first_line.get_future().wait();
  server_->Shutdown();
  client.join();
  EXPECT_TRUE(service_.shut_down());
  ASSERT_EQ(NdjsonLines(body).size(), 1u) << body;
}

TEST_F(ApiTest, MetricsCountRequestsPerRouteAndStatus) {
  ASSERT_EQ(Send("POST", "/v1/studies", R"({"name":"a"})")->status, 200);
  ASSERT_EQ(Send("GET", "/v1/studies/1")->status, 200);
  ASSERT_EQ(Send("GET", "/v1/studies/5")->status, 404);
  ASSERT_EQ(Send("GET", "/v1/studies", "", "wrong")->status, 401);
  auto stub = pb::AccessService::NewStub(channel_);
  grpc::ClientContext context;
  Prepare(&context);
  pb::TokenInfo info;
  ASSERT_TRUE(stub->WhoAmI(&context, pb::WhoAmIRequest(), &info).ok());

  httplib::Result result = Send("GET", "/metrics");
  ASSERT_EQ(result->status, 200);
  EXPECT_THAT(result->get_header_value("Content-Type"), HasSubstr("text/plain"));
  const std::string& text = result->body;
  EXPECT_THAT(text, HasSubstr("a3d_http_requests_total{route=\"POST /v1/studies\",status=\"200\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("a3d_http_requests_total{route=\"GET /v1/studies/{id}\",status=\"200\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("a3d_http_requests_total{route=\"GET /v1/studies/{id}\",status=\"404\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("a3d_http_requests_total{route=\"GET /v1/studies\",status=\"401\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("a3d_grpc_requests_total{method=\"AccessService/WhoAmI\",code=\"OK\"} 1\n"));
  EXPECT_THAT(text, HasSubstr("a3d_jobs{state=\"JOB_STATE_SUCCEEDED\"} 5\n"));
  EXPECT_THAT(text, HasSubstr("a3d_blobs 3\n"));
  EXPECT_THAT(text, HasSubstr("# TYPE a3d_http_requests_total counter\n"));
}

// ---------------------------------------------------------------------------- TLS

class ApiTlsTest : public ApiTest {
 protected:
  void SetUp() override {
    // A throwaway self-signed certificate for 127.0.0.1 (EC: generated in milliseconds).
    const ::a3d::testing::CommandResult made = ::a3d::testing::RunCommand(
        "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes -days 1"
        " -subj /CN=localhost -addext subjectAltName=DNS:localhost,IP:127.0.0.1"
        " -keyout " + ::a3d::testing::ShellQuote(dir_ / "key.pem") +
        " -out " + ::a3d::testing::ShellQuote(dir_ / "cert.pem"));
    ASSERT_EQ(made.exit_code, 0) << made.err;
    ApiServer::Options options;
    options.tls_cert_file = (dir_ / "cert.pem").string();
    options.tls_key_file = (dir_ / "key.pem").string();
    StartServer(options);
  }
  ::a3d::testing::TempDir dir_;
};

TEST_F(ApiTlsTest, BothFrontEndsServeTls) {
  httplib::SSLClient https("127.0.0.1", server_->http_port());
  https.set_ca_cert_path((dir_ / "cert.pem").c_str());
  https.enable_server_certificate_verification(true);
  httplib::Result health = https.Get("/healthz");
  ASSERT_TRUE(health) << httplib::to_string(health.error());
  EXPECT_EQ(health->status, 200);
  httplib::Result whoami = https.Get("/v1/whoami", Auth());
  ASSERT_TRUE(whoami);
  EXPECT_EQ(json::parse(whoami->body)["name"], "admin");

  // Plain HTTP to the HTTPS port gets no answer.
  httplib::Client plain("127.0.0.1", server_->http_port());
  plain.set_read_timeout(5, 0);
  httplib::Result refused = plain.Get("/healthz");
  EXPECT_TRUE(!refused || refused->status != 200);

  rpc::ChannelOptions channel;
  channel.address = "127.0.0.1:" + std::to_string(server_->grpc_port());
  channel.tls_ca_file = (dir_ / "cert.pem").string();
  channel.tls_server_name = "localhost";
  absl::StatusOr<std::shared_ptr<grpc::Channel>> made = rpc::MakeChannel(channel);
  ASSERT_TRUE(made.ok()) << made.status();
  auto stub = pb::AccessService::NewStub(*made);
  grpc::ClientContext context;
  Prepare(&context);
  pb::TokenInfo info;
  const grpc::Status status = stub->WhoAmI(&context, pb::WhoAmIRequest(), &info);
  ASSERT_TRUE(status.ok()) << status.error_message();
  EXPECT_EQ(info.name(), "admin");
}

TEST(ApiServerTest, RefusesHalfATlsConfigurationAndBusyPorts) {
  FakeService service;
  ApiServer::Options options;
  options.tls_cert_file = "/nonexistent/cert.pem";
  absl::StatusOr<std::unique_ptr<ApiServer>> server = ApiServer::Start(&service, options);
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  options.tls_key_file = "/nonexistent/key.pem";
  server = ApiServer::Start(&service, options);
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(server.status().message()), HasSubstr("/nonexistent/cert.pem"));

  absl::StatusOr<std::unique_ptr<ApiServer>> first = ApiServer::Start(&service, ApiServer::Options());
  ASSERT_TRUE(first.ok()) << first.status();
  ApiServer::Options same_http;
  same_http.http_port = (*first)->http_port();
  server = ApiServer::Start(&service, same_http);
  EXPECT_EQ(server.status().code(), absl::StatusCode::kUnavailable) << server.status();
  ApiServer::Options same_grpc;
  same_grpc.grpc_port = (*first)->grpc_port();
  server = ApiServer::Start(&service, same_grpc);
  EXPECT_EQ(server.status().code(), absl::StatusCode::kUnavailable) << server.status();
  EXPECT_FALSE(service.shut_down());  // a failed start leaves the service alone
}


}  // namespace
}  // namespace a3d::server
