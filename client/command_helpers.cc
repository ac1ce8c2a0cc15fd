#include "client/command_helpers.h"

#include <google/protobuf/util/json_util.h>

#include <fmt/format.h>

namespace a3d::client {

std::string IdText(int64_t value) { return value == 0 ? "-" : std::to_string(value); }

std::string SubjectText(const pb::JobSubject& subject) {
  switch (subject.subject_case()) {
    case pb::JobSubject::kScanId: return fmt::format("scan {}", subject.scan_id().value());
    case pb::JobSubject::kRecordingId: return fmt::format("recording {}", subject.recording_id().value());
    case pb::JobSubject::kStudyId: return fmt::format("study {}", subject.study_id().value());
    default: return "-";
  }
}

std::string StructJson(const google::protobuf::Struct& value) {
  std::string json;
  (void)google::protobuf::util::MessageToJsonString(value, &json);
  return json.empty() ? "{}" : json;
}

std::string ShortSha(const std::string& sha256) { return sha256.empty() ? "-" : sha256.substr(0, 12); }

std::string CameraText(const pb::CameraModel& camera) {
  if (camera.model().empty() && camera.width() == 0) return "-";
  return fmt::format("{} {}x{} fx={:.1f} fy={:.1f} cx={:.1f} cy={:.1f}", camera.model(), camera.width(),
                     camera.height(), camera.fx(), camera.fy(), camera.cx(), camera.cy());
}

std::string CaptureStateName(pb::CaptureState state) {
  switch (state) {
    case pb::CAPTURE_STATE_REGISTERED: return "registered";
    case pb::CAPTURE_STATE_READY: return "ready";
    case pb::CAPTURE_STATE_INVALID: return "invalid";
    default: return "-";
  }
}

absl::StatusOr<pb::ListStudiesResponse> ListAllStudies(const CommandContext& ctx) {
  pb::ListStudiesResponse all;
  pb::ListStudiesRequest request;
  request.mutable_page()->set_page_size(1000);
  for (;;) {
    A3D_ASSIGN_OR_RETURN(pb::ListStudiesResponse page,
                         Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::ListStudies, request));
    for (pb::Study& study : *page.mutable_studies()) *all.add_studies() = std::move(study);
    if (page.next_page_token().empty()) break;
    request.mutable_page()->set_page_token(page.next_page_token());
  }
  return all;
}

absl::StatusOr<pb::Study> GetStudy(const CommandContext& ctx, int64_t study_id) {
  pb::GetStudyRequest request;
  *request.mutable_id() = MakeId<pb::StudyId>(study_id);
  return Unary(ctx, ctx.server->studies(), &pb::StudyService::Stub::GetStudy, request);
}

}  // namespace a3d::client
