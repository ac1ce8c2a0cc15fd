#include "server/api/rest_routes.h"

#include <algorithm>
#include <chrono>
#include <limits>
#include <memory>
#include <optional>
#include <string_view>
#include <type_traits>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "core/util/logging.h"
#include "core/util/status.h"
#include "server/api/json_mapping.h"
#include "server/api/status_mapping.h"

namespace a3d::server {

namespace {

constexpr int64_t kBlobPieceBytes = int64_t{1} << 20;
constexpr std::chrono::milliseconds kWatchWait{1000};
// An unchanged job is sent again after this long, so proxies and clients with read
// timeouts keep a quiet watch open.
constexpr std::chrono::seconds kWatchKeepAlive{15};

bool IsFinal(pb::JobState state) {
  return state == pb::JOB_STATE_SUCCEEDED || state == pb::JOB_STATE_FAILED ||
         state == pb::JOB_STATE_CANCELLED;
}

// ------------------------------------------------------------------ binding path and query

// Puts the index-th path id into `id`; a body that names a different id is refused.
template <typename Id>
absl::Status BindPathId(RestCall& call, size_t index, std::string_view field, Id* id) {
  absl::StatusOr<int64_t> value = call.PathId(index);
  if (!value.ok()) return value.status();
  if (id->value() != 0 && id->value() != *value) {
    return absl::InvalidArgumentError(absl::StrCat(
        "body field ", ToAbsl(field), " (", id->value(), ") differs from the id in the path ",
        ToAbsl(call.request().path)));
  }
  id->set_value(*value);
  return absl::OkStatus();
}

template <typename Request>
using Binder = std::function<absl::Status(RestCall&, Request&)>;

// The path's id into the request's typed-id field `field` (e.g. mutable_study_id); no query.
template <typename Request, typename Id>
Binder<Request> IdFromPath(Id* (Request::*field)(), const char* json_name) {
  return [field, json_name](RestCall& call, Request& request) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    return BindPathId(call, 0, json_name, (request.*field)());
  };
}

// The path's string (an upload id, a sha256) into a string field; no query.
template <typename Request>
Binder<Request> StringFromPath(std::string* (Request::*field)()) {
  return [field](RestCall& call, Request& request) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    *(request.*field)() = call.PathArg(0);
    return absl::OkStatus();
  };
}

// Two path ids: the first into `first`, the second into `second` (e.g. study and ROI); no query.
template <typename Request, typename FirstId, typename SecondId>
Binder<Request> TwoIdsFromPath(FirstId* (Request::*first)(), const char* first_name,
                               SecondId* (Request::*second)(), const char* second_name) {
  return [=](RestCall& call, Request& request) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    A3D_RETURN_IF_ERROR(BindPathId(call, 0, first_name, (request.*first)()));
    return BindPathId(call, 1, second_name, (request.*second)());
  };
}

// PUT /v1/studies/{id}/roi-definitions/{roi_id}: the ROI in the body, its id from the path.
absl::Status BindPutRoi(RestCall& call, pb::PutRoiRequest& request) {
  A3D_RETURN_IF_ERROR(call.CheckQuery({}));
  A3D_RETURN_IF_ERROR(BindPathId(call, 0, "studyId", request.mutable_study_id()));
  return BindPathId(call, 1, "roi.id", request.mutable_roi()->mutable_id());
}

// pageSize and pageToken into `request.page` (left unset when neither is given).
template <typename Request>
absl::Status BindPage(RestCall& call, Request& request) {
  absl::StatusOr<std::optional<int64_t>> size = call.QueryInt("pageSize");
  if (!size.ok()) return size.status();
  if (*size) {
    if (**size < 0 || **size > std::numeric_limits<int32_t>::max()) {
      return absl::InvalidArgumentError(
          absl::StrCat("query parameter pageSize=", **size, " is out of range"));
    }
    request.mutable_page()->set_page_size(static_cast<int32_t>(**size));
  }
  if (std::optional<std::string> token = call.Query("pageToken")) {
    request.mutable_page()->set_page_token(*token);
  }
  return absl::OkStatus();
}

// "queued", "QUEUED" or "JOB_STATE_QUEUED".
absl::StatusOr<pb::JobState> ParseJobState(std::string_view text) {
  std::string name = absl::AsciiStrToUpper(ToAbsl(text));
  if (!absl::StartsWith(name, "JOB_STATE_")) name = "JOB_STATE_" + name;
  pb::JobState state = pb::JOB_STATE_UNSPECIFIED;
  if (!pb::JobState_Parse(name, &state) || state == pb::JOB_STATE_UNSPECIFIED) {
    return absl::InvalidArgumentError(absl::StrCat(
        "query parameter state='", ToAbsl(text),
        "' is not a job state (queued, leased, succeeded, failed, cancelled)"));
  }
  return state;
}

// ------------------------------------------------------------------ JSON routes

template <typename Request, typename Response>
using ServiceMethod = absl::StatusOr<Response> (Service::*)(const Principal&, const Request&);

enum class Body { kNone, kJson };

// The common route: the request message from the JSON body (kJson) completed from the path
// and query by `bind` (none: no query parameters taken), the service's answer as JSON.
template <typename Request, typename Response>
RouteHandler JsonRoute(const RestRouteContext* context, Body body,
                       ServiceMethod<Request, Response> method,
                       std::type_identity_t<Binder<Request>> bind = nullptr) {
  return [context, body, method, bind](RestCall& call) -> absl::Status {
    Request request;
    if (body == Body::kJson) {
      absl::StatusOr<std::string> text = call.ReadBody(context->max_json_bytes);
      if (!text.ok()) return text.status();
      A3D_RETURN_IF_ERROR(ParseRestJson(*text, &request));
    }
    A3D_RETURN_IF_ERROR(bind ? bind(call, request) : call.CheckQuery({}));
    absl::StatusOr<Response> response = (context->service->*method)(call.principal(), request);
    if (!response.ok()) return response.status();
    call.ReplyJson(*response);
    return absl::OkStatus();
  };
}

absl::Status BindListJobs(RestCall& call, pb::ListJobsRequest& request) {
  A3D_RETURN_IF_ERROR(call.CheckQuery({"studyId", "state", "pageSize", "pageToken"}));
  absl::StatusOr<std::optional<int64_t>> study = call.QueryInt("studyId");
  if (!study.ok()) return study.status();
  if (*study) request.mutable_study_id()->set_value(**study);
  if (std::optional<std::string> state = call.Query("state")) {
    absl::StatusOr<pb::JobState> parsed = ParseJobState(*state);
    if (!parsed.ok()) return parsed.status();
    request.set_state(*parsed);
  }
  return BindPage(call, request);
}

absl::Status BindListResults(RestCall& call, pb::ListResultsRequest& request) {
  A3D_RETURN_IF_ERROR(call.CheckQuery({"kind", "jobId"}));
  A3D_RETURN_IF_ERROR(BindPathId(call, 0, "studyId", request.mutable_study_id()));
  if (std::optional<std::string> kind = call.Query("kind")) request.set_kind(*kind);
  absl::StatusOr<std::optional<int64_t>> job = call.QueryInt("jobId");
  if (!job.ok()) return job.status();
  if (*job) request.mutable_job_id()->set_value(**job);
  return absl::OkStatus();
}

absl::Status BindStatistics(RestCall& call, pb::GetAoiStatisticsRequest& request) {
  A3D_RETURN_IF_ERROR(call.CheckQuery({"participant", "roi"}));
  A3D_RETURN_IF_ERROR(BindPathId(call, 0, "studyId", request.mutable_study_id()));
  if (std::optional<std::string> participant = call.Query("participant")) {
    request.set_participant(*participant);
  }
  if (std::optional<std::string> roi = call.Query("roi")) request.set_roi(*roi);
  return absl::OkStatus();
}

// ------------------------------------------------------------------ special routes

absl::Status Healthz(RestCall& call) {
  A3D_RETURN_IF_ERROR(call.CheckQuery({}));
  call.response().status = 200;
  call.response().set_content("{\"status\":\"ok\"}", "application/json");
  return absl::OkStatus();
}

RouteHandler Metrics(const RestRouteContext* context) {
  return [context](RestCall& call) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    call.response().status = 200;
    call.response().set_content(RenderMetrics(context->service->Metrics(),
                                              *context->http_counters, *context->grpc_counters),
                                "text/plain; version=0.0.4");
    return absl::OkStatus();
  };
}

RouteHandler WhoAmI(const RestRouteContext* context) {
  return [context](RestCall& call) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    absl::StatusOr<pb::TokenInfo> info = context->service->WhoAmI(call.principal());
    if (!info.ok()) return info.status();
    call.ReplyJson(*info);
    return absl::OkStatus();
  };
}

// PUT /v1/uploads/{upload_id}?offset=N: the raw body, appended from `offset` in pieces of
// at most max_chunk_bytes as it arrives (a large body is never held whole).
RouteHandler PutUpload(const RestRouteContext* context) {
  return [context](RestCall& call) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({"offset"}));
    absl::StatusOr<std::optional<int64_t>> offset = call.QueryInt("offset");
    if (!offset.ok()) return offset.status();
    if (!*offset || **offset < 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "PUT ", ToAbsl(call.request().path),
          ": query parameter offset=N (N >= 0, the upload's committedBytes) is required"));
    }
    pb::UploadChunk chunk;
    chunk.set_upload_id(call.PathArg(0));
    chunk.set_offset(**offset);
    std::optional<pb::Upload> last;
    std::string pending;
    const auto append = [&](std::string_view data) -> absl::Status {
      chunk.set_data(std::string(data));
      absl::StatusOr<pb::Upload> upload = context->service->AppendUpload(call.principal(), chunk);
      if (!upload.ok()) return upload.status();
      chunk.set_offset(chunk.offset() + static_cast<int64_t>(data.size()));
      last = *std::move(upload);
      return absl::OkStatus();
    };
    const auto max_chunk = static_cast<size_t>(std::max<int64_t>(1, context->max_chunk_bytes));
    A3D_RETURN_IF_ERROR(call.StreamBody([&](std::string_view piece) -> absl::Status {
      pending.append(piece);
      size_t start = 0;
      for (; pending.size() - start >= max_chunk; start += max_chunk) {
        A3D_RETURN_IF_ERROR(append(std::string_view(pending).substr(start, max_chunk)));
      }
      pending.erase(0, start);
      return absl::OkStatus();
    }));
    if (!pending.empty()) A3D_RETURN_IF_ERROR(append(pending));
    if (!last) {  // an empty body appends nothing: answer with the upload as it is
      pb::GetUploadRequest get;
      get.set_upload_id(call.PathArg(0));
      absl::StatusOr<pb::Upload> upload = context->service->GetUpload(call.principal(), get);
      if (!upload.ok()) return upload.status();
      last = *std::move(upload);
    }
    call.ReplyJson(*last);
    return absl::OkStatus();
  };
}

// The byte range a "Range: bytes=..." header asks of a blob of `size` bytes, as [first, last];
// OutOfRange when it is not satisfiable. cpp-httplib parsed the header into ranges
// (-1 for an absent bound) and serves the range from the content provider itself, with the
// same arithmetic; a last byte past the end is clamped to the end here (RFC 9110), which
// httplib does not do.
absl::StatusOr<std::pair<int64_t, int64_t>> RequestedRange(const httplib::Request& request,
                                                           int64_t size) {
  if (request.ranges.empty()) return std::make_pair(int64_t{0}, size - 1);
  if (request.ranges.size() > 1) {
    return absl::OutOfRangeError("Range: only one byte range per request is supported");
  }
  auto [first, last] = request.ranges[0];
  if (first == -1) {  // "bytes=-N": the last N bytes
    first = std::max<int64_t>(0, size - last);
    last = size - 1;
  }
  if (last == -1 || last >= size) last = size - 1;
  if (first >= size || first > last) {
    return absl::OutOfRangeError(absl::StrCat("Range: bytes ", first, "-", last,
                                              " are not within the blob of ", size, " bytes"));
  }
  // httplib reads the range from the request when it writes the response.
  const_cast<httplib::Request&>(request).ranges[0] = {first, last};
  return std::make_pair(int64_t{first}, int64_t{last});
}

// GET (or HEAD) /v1/blobs/{sha256}: the verified bytes, streamed from the blob store; a
// single `Range: bytes=a-`, `a-b` or `-n` answers 206 with that part.
RouteHandler GetBlob(const RestRouteContext* context) {
  return [context](RestCall& call) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    pb::StatBlobRequest stat;
    stat.set_sha256(call.PathArg(0));
    absl::StatusOr<pb::BlobRef> blob = context->service->StatBlob(call.principal(), stat);
    if (!blob.ok()) return blob.status();
    httplib::Response& response = call.response();
    const std::string media_type =
        blob->media_type().empty() ? "application/octet-stream" : blob->media_type();
    response.set_header("ETag", absl::StrCat("\"", ToAbsl(blob->sha256()), "\""));
    response.set_header("Accept-Ranges", "bytes");
    if (blob->size_bytes() == 0 && call.request().ranges.empty()) {
      response.status = 200;
      response.set_content("", media_type);
      return absl::OkStatus();
    }
    absl::StatusOr<std::pair<int64_t, int64_t>> range =
        RequestedRange(call.request(), blob->size_bytes());
    if (!range.ok()) {
      response.set_header("Content-Range", absl::StrCat("bytes */", blob->size_bytes()));
      response.status = 416;
      response.set_content(HttpErrorBody("OUT_OF_RANGE", 416, ToStd(range.status().message())),
                           "application/json");
      return absl::OkStatus();
    }
    pb::DownloadBlobRequest download;
    download.set_sha256(blob->sha256());
    download.set_offset(range->first);
    download.set_length(range->second - range->first + 1);
    absl::StatusOr<std::unique_ptr<BlobReader>> reader =
        context->service->OpenBlob(call.principal(), download);
    if (!reader.ok()) return reader.status();
    std::shared_ptr<BlobReader> shared(*std::move(reader));
    auto position = std::make_shared<int64_t>(range->first);
    const std::string sha256 = blob->sha256();
    // Status stays unset: httplib answers 200, or 206 with Content-Range for a range.
    response.set_content_provider(
        static_cast<size_t>(blob->size_bytes()), media_type,
        [shared, position, sha256](size_t offset, size_t length, httplib::DataSink& sink) {
          if (static_cast<int64_t>(offset) != *position) return false;
          absl::StatusOr<std::string> data =
              shared->Read(std::min<int64_t>(kBlobPieceBytes, static_cast<int64_t>(length)));
          if (!data.ok() || data->empty()) {
            // The headers are out: ending the connection early is how the client learns.
            A3D_LOG_ERROR("GET /v1/blobs/{}: stopped at byte {}: {}", sha256, offset,
                          data.ok() ? std::string("blob ended early")
                                    : std::string(data.status().message()));
            return false;
          }
          *position += static_cast<int64_t>(data->size());
          return sink.write(data->data(), data->size());
        });
    return absl::OkStatus();
  };
}

// One GET /v1/jobs/{id}:watch stream: the job, then each change, one JSON object a line.
struct JobWatch {
  const RestRouteContext* context;
  Principal principal;
  pb::Job job;
  bool started = false;
  std::chrono::steady_clock::time_point last_line;

  bool WriteLine(httplib::DataSink& sink, const std::string& line) {
    last_line = std::chrono::steady_clock::now();
    const std::string text = line + "\n";
    return sink.write(text.data(), text.size());
  }

  // httplib calls this until it calls sink.done() or returns false (connection dropped).
  bool Step(httplib::DataSink& sink) {
    if (!started) {
      started = true;
      if (!WriteLine(sink, ToRestJson(job))) return false;
      if (IsFinal(job.state())) sink.done();
      return true;
    }
    if (context->stopping->load()) {  // shutdown: the client watches again after a restart
      sink.done();
      return true;
    }
    absl::StatusOr<pb::Job> next =
        context->service->WaitForJobChange(principal, job.id(), job.version(), kWatchWait);
    if (!next.ok()) {  // the status line is sent already: the error is the last line
      const bool written = WriteLine(sink, HttpErrorBody(next.status()));
      sink.done();
      return written;
    }
    if (next->version() > job.version()) {
      job = *std::move(next);
      if (!WriteLine(sink, ToRestJson(job))) return false;
      if (IsFinal(job.state())) sink.done();
    } else if (std::chrono::steady_clock::now() - last_line >= kWatchKeepAlive) {
      return WriteLine(sink, ToRestJson(job));
    }
    return true;
  }
};

RouteHandler WatchJob(const RestRouteContext* context) {
  return [context](RestCall& call) -> absl::Status {
    A3D_RETURN_IF_ERROR(call.CheckQuery({}));
    pb::GetJobRequest get;
    A3D_RETURN_IF_ERROR(BindPathId(call, 0, "id", get.mutable_id()));
    absl::StatusOr<pb::Job> job = context->service->GetJob(call.principal(), get);
    if (!job.ok()) return job.status();
    auto watch = std::make_shared<JobWatch>();
    watch->context = context;
    watch->principal = call.principal();
    watch->job = *std::move(job);
    call.response().status = 200;
    call.response().set_chunked_content_provider(
        "application/x-ndjson",
        [watch](size_t, httplib::DataSink& sink) { return watch->Step(sink); });
    return absl::OkStatus();
  };
}

}  // namespace

void AddRestRoutes(const RestRouteContext* c, RestRouter* router) {
  using S = Service;
  router->Add("GET", "/healthz", Healthz, /*authenticated=*/false);
  router->Add("GET", "/metrics", Metrics(c));

  router->Add("GET", "/v1/whoami", WhoAmI(c));
  router->Add("POST", "/v1/tokens", JsonRoute(c, Body::kJson, &S::CreateToken));
  router->Add("GET", "/v1/tokens", JsonRoute(c, Body::kNone, &S::ListTokens));
  router->Add("POST", "/v1/tokens/{id}:revoke",
              JsonRoute(c, Body::kJson, &S::RevokeToken,
                        IdFromPath(&pb::RevokeTokenRequest::mutable_id, "id")));

  router->Add("POST", "/v1/studies", JsonRoute(c, Body::kJson, &S::CreateStudy));
  router->Add("GET", "/v1/studies",
              JsonRoute(c, Body::kNone, &S::ListStudies,
                        [](RestCall& call, pb::ListStudiesRequest& request) -> absl::Status {
                          A3D_RETURN_IF_ERROR(call.CheckQuery({"pageSize", "pageToken"}));
                          return BindPage(call, request);
                        }));
  router->Add("GET", "/v1/studies/{id}",
              JsonRoute(c, Body::kNone, &S::GetStudy,
                        IdFromPath(&pb::GetStudyRequest::mutable_id, "id")));
  router->Add("POST", "/v1/studies/{id}/participants",
              JsonRoute(c, Body::kJson, &S::CreateParticipant,
                        IdFromPath(&pb::CreateParticipantRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/studies/{id}/participants",
              JsonRoute(c, Body::kNone, &S::ListParticipants,
                        IdFromPath(&pb::ListParticipantsRequest::mutable_study_id, "studyId")));
  router->Add("POST", "/v1/studies/{id}/scans",
              JsonRoute(c, Body::kJson, &S::CreateScan,
                        IdFromPath(&pb::CreateScanRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/studies/{id}/scans",
              JsonRoute(c, Body::kNone, &S::ListScans,
                        IdFromPath(&pb::ListScansRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/scans/{id}",
              JsonRoute(c, Body::kNone, &S::GetScan,
                        IdFromPath(&pb::GetScanRequest::mutable_id, "id")));
  router->Add("POST", "/v1/studies/{id}/recordings",
              JsonRoute(c, Body::kJson, &S::CreateRecording,
                        IdFromPath(&pb::CreateRecordingRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/studies/{id}/recordings",
              JsonRoute(c, Body::kNone, &S::ListRecordings,
                        IdFromPath(&pb::ListRecordingsRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/recordings/{id}",
              JsonRoute(c, Body::kNone, &S::GetRecording,
                        IdFromPath(&pb::GetRecordingRequest::mutable_id, "id")));
  router->Add("GET", "/v1/studies/{id}/models",
              JsonRoute(c, Body::kNone, &S::ListModels,
                        IdFromPath(&pb::ListModelsRequest::mutable_study_id, "studyId")));

  // ROIs (issue 8): a study's definitions, a model's 3D ROIs, a scan's manual polygons.
  router->Add("PUT", "/v1/studies/{id}/roi-definitions",
              JsonRoute(c, Body::kJson, &S::SetRoiDefinitions,
                        IdFromPath(&pb::SetRoiDefinitionsRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/studies/{id}/roi-definitions",
              JsonRoute(c, Body::kNone, &S::GetRoiDefinitions,
                        IdFromPath(&pb::GetRoiDefinitionsRequest::mutable_study_id, "studyId")));
  router->Add("DELETE", "/v1/studies/{id}/roi-definitions",
              JsonRoute(c, Body::kNone, &S::DeleteRoiDefinitions,
                        IdFromPath(&pb::DeleteRoiDefinitionsRequest::mutable_study_id, "studyId")));
  router->Add("GET", "/v1/studies/{id}/roi-definitions/{roi_id}",
              JsonRoute(c, Body::kNone, &S::GetRoi,
                        TwoIdsFromPath(&pb::GetRoiRequest::mutable_study_id, "studyId",
                                       &pb::GetRoiRequest::mutable_roi_id, "roiId")));
  router->Add("PUT", "/v1/studies/{id}/roi-definitions/{roi_id}",
              JsonRoute(c, Body::kJson, &S::PutRoi, BindPutRoi));
  router->Add("DELETE", "/v1/studies/{id}/roi-definitions/{roi_id}",
              JsonRoute(c, Body::kNone, &S::DeleteRoi,
                        TwoIdsFromPath(&pb::DeleteRoiRequest::mutable_study_id, "studyId",
                                       &pb::DeleteRoiRequest::mutable_roi_id, "roiId")));
  router->Add("GET", "/v1/models/{id}/rois",
              JsonRoute(c, Body::kNone, &S::ListModelRois,
                        IdFromPath(&pb::ListModelRoisRequest::mutable_model_id, "modelId")));
  router->Add("PUT", "/v1/models/{id}/rois",
              JsonRoute(c, Body::kJson, &S::ReplaceModelRois,
                        IdFromPath(&pb::ReplaceModelRoisRequest::mutable_model_id, "modelId")));
  router->Add("DELETE", "/v1/models/{id}/rois",
              JsonRoute(c, Body::kNone, &S::DeleteModelRois,
                        IdFromPath(&pb::DeleteModelRoisRequest::mutable_model_id, "modelId")));
  router->Add("DELETE", "/v1/models/{id}/rois/{roi_id}",
              JsonRoute(c, Body::kNone, &S::DeleteModelRoi,
                        TwoIdsFromPath(&pb::DeleteModelRoiRequest::mutable_model_id, "modelId",
                                       &pb::DeleteModelRoiRequest::mutable_roi_id, "roiId")));
  router->Add("PUT", "/v1/models/{id}/rois3d",
              JsonRoute(c, Body::kJson, &S::SetModelManualRois,
                        IdFromPath(&pb::SetModelManualRoisRequest::mutable_model_id, "modelId")));
  router->Add("DELETE", "/v1/models/{id}/rois3d",
              JsonRoute(c, Body::kNone, &S::DeleteModelManualRois,
                        IdFromPath(&pb::DeleteModelManualRoisRequest::mutable_model_id, "modelId")));
  router->Add("PUT", "/v1/scans/{id}/roi-polygons",
              JsonRoute(c, Body::kJson, &S::SetScanRoiPolygons,
                        IdFromPath(&pb::SetScanRoiPolygonsRequest::mutable_scan_id, "scanId")));
  router->Add("GET", "/v1/scans/{id}/roi-polygons",
              JsonRoute(c, Body::kNone, &S::GetScanRoiPolygons,
                        IdFromPath(&pb::GetScanRoiPolygonsRequest::mutable_scan_id, "scanId")));
  router->Add("DELETE", "/v1/scans/{id}/roi-polygons",
              JsonRoute(c, Body::kNone, &S::DeleteScanRoiPolygons,
                        IdFromPath(&pb::DeleteScanRoiPolygonsRequest::mutable_scan_id, "scanId")));

  router->Add("POST", "/v1/uploads", JsonRoute(c, Body::kJson, &S::CreateUpload));
  router->Add("GET", "/v1/uploads/{upload_id}",
              JsonRoute(c, Body::kNone, &S::GetUpload,
                        StringFromPath(&pb::GetUploadRequest::mutable_upload_id)));
  router->Add("PUT", "/v1/uploads/{upload_id}", PutUpload(c));
  router->Add("GET", "/v1/blobs/{sha256}", GetBlob(c));
  router->Add("GET", "/v1/blobs/{sha256}:stat",
              JsonRoute(c, Body::kNone, &S::StatBlob,
                        StringFromPath(&pb::StatBlobRequest::mutable_sha256)));

  router->Add("POST", "/v1/jobs", JsonRoute(c, Body::kJson, &S::SubmitJob));
  router->Add("GET", "/v1/jobs", JsonRoute(c, Body::kNone, &S::ListJobs, BindListJobs));
  router->Add("GET", "/v1/jobs/{id}",
              JsonRoute(c, Body::kNone, &S::GetJob, IdFromPath(&pb::GetJobRequest::mutable_id, "id")));
  router->Add("POST", "/v1/jobs/{id}:cancel",
              JsonRoute(c, Body::kJson, &S::CancelJob,
                        IdFromPath(&pb::CancelJobRequest::mutable_id, "id")));
  router->Add("GET", "/v1/jobs/{id}:watch", WatchJob(c));

  router->Add("GET", "/v1/studies/{id}/results",
              JsonRoute(c, Body::kNone, &S::ListResults, BindListResults));
  router->Add("GET", "/v1/studies/{id}/statistics",
              JsonRoute(c, Body::kNone, &S::GetAoiStatistics, BindStatistics));
}

}  // namespace a3d::server
