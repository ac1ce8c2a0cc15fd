// `a3d study|participant|scan|recording|model ...` (StudyService).
#include <fmt/format.h>

#include <map>

#include "absl/strings/str_join.h"
#include "client/cli_args.h"
#include "client/cli_text.h"
#include "client/command_helpers.h"
#include "client/server_commands.h"

namespace a3d::client {

namespace {

using Stub = pb::StudyService::Stub;

absl::StatusOr<pb::ListParticipantsResponse> Participants(const CommandContext& ctx, int64_t study_id) {
  pb::ListParticipantsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  return Unary(ctx, ctx.server->studies(), &Stub::ListParticipants, request);
}

// Count of a list for `study show`; "-" when the token may not list it.
template <typename Request, typename Response, typename CountFn>
std::string CountOrDash(const CommandContext& ctx, grpc::Status (Stub::*method)(grpc::ClientContext*, const Request&, Response*),
                        int64_t study_id, CountFn count) {
  Request request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  absl::StatusOr<Response> response = Unary(ctx, ctx.server->studies(), method, request);
  return response.ok() ? std::to_string(count(*response)) : "-";
}

// The ingest summary after the fields, as indented JSON (it is as long as `a3d inspect --json`).
std::string SummaryText(const google::protobuf::Struct& summary) {
  if (summary.fields().empty()) return "";
  return "summary:\n" + ToJson(summary);
}

void AddTimingStats(FieldList& fields, const std::string& name, const pb::TimingStats& stats) {
  if (stats.count() == 0) return;
  fields.Add(name, fmt::format("{} samples, {:.1f} s at {:.1f} Hz, {} gaps (longest {:.3f} s)", stats.count(),
                               stats.duration_s(), stats.rate_hz(), stats.gaps(), stats.longest_interval_s()));
}

}  // namespace

absl::Status StudyCreate(const CommandContext& ctx, const std::string& name, const std::string& description) {
  pb::CreateStudyRequest request;
  request.set_name(name);
  request.set_description(description);
  A3D_ASSIGN_OR_RETURN(pb::Study study, Unary(ctx, ctx.server->studies(), &Stub::CreateStudy, request));
  if (ctx.json) {
    PrintJson(ctx, study);
  } else {
    ctx.Out() << fmt::format("created study {} '{}'\n", study.id().value(), study.name());
  }
  return absl::OkStatus();
}

absl::Status StudyList(const CommandContext& ctx) {
  A3D_ASSIGN_OR_RETURN(pb::ListStudiesResponse response, ListAllStudies(ctx));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.studies().empty()) {
    ctx.Out() << "no studies yet (create one: a3d study create NAME)\n";
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"NAME"}, {"CREATED"}, {"DESCRIPTION"}});
  for (const pb::Study& study : response.studies()) {
    table.AddRow({std::to_string(study.id().value()), study.name(), FormatUnixNs(study.created_unix_ns()),
                  Truncate(study.description(), 60)});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status StudyShow(const CommandContext& ctx, int64_t study_id) {
  A3D_ASSIGN_OR_RETURN(pb::Study study, GetStudy(ctx, study_id));
  if (ctx.json) {
    PrintJson(ctx, study);
    return absl::OkStatus();
  }
  FieldList fields;
  fields.Add("id", std::to_string(study.id().value()));
  fields.Add("name", study.name());
  fields.Add("description", study.description().empty() ? "-" : study.description());
  fields.Add("created", FormatUnixNs(study.created_unix_ns()));
  fields.Add("participants", CountOrDash<pb::ListParticipantsRequest, pb::ListParticipantsResponse>(
                                 ctx, &Stub::ListParticipants, study_id, [](const auto& r) { return r.participants_size(); }));
  fields.Add("scans", CountOrDash<pb::ListScansRequest, pb::ListScansResponse>(
                          ctx, &Stub::ListScans, study_id, [](const auto& r) { return r.scans_size(); }));
  fields.Add("recordings", CountOrDash<pb::ListRecordingsRequest, pb::ListRecordingsResponse>(
                               ctx, &Stub::ListRecordings, study_id, [](const auto& r) { return r.recordings_size(); }));
  // The ROIs are RoiService's definitions (`a3d roi-definitions list`).
  pb::GetRoiDefinitionsRequest definitions_request;
  *definitions_request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  const absl::StatusOr<pb::RoiDefinitions> definitions =
      Unary(ctx, ctx.server->rois(), &pb::RoiService::Stub::GetRoiDefinitions, definitions_request);
  fields.Add("rois", definitions.ok() ? std::to_string(definitions->rois_size()) : "-");
  ctx.Out() << fields.Render();
  return absl::OkStatus();
}

absl::Status ParticipantAdd(const CommandContext& ctx, int64_t study_id, const std::string& label) {
  pb::CreateParticipantRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  request.set_label(label);
  A3D_ASSIGN_OR_RETURN(pb::Participant participant, Unary(ctx, ctx.server->studies(), &Stub::CreateParticipant, request));
  if (ctx.json) {
    PrintJson(ctx, participant);
  } else {
    ctx.Out() << fmt::format("added participant {} '{}' to study {}\n", participant.id().value(), participant.label(),
                             participant.study_id().value());
  }
  return absl::OkStatus();
}

absl::Status ParticipantList(const CommandContext& ctx, int64_t study_id) {
  A3D_ASSIGN_OR_RETURN(pb::ListParticipantsResponse response, Participants(ctx, study_id));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.participants().empty()) {
    ctx.Out() << fmt::format("no participants in study {} yet\n", study_id);
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"LABEL"}, {"CREATED"}});
  for (const pb::Participant& participant : response.participants()) {
    table.AddRow({std::to_string(participant.id().value()), participant.label(), FormatUnixNs(participant.created_unix_ns())});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status ScanList(const CommandContext& ctx, int64_t study_id) {
  pb::ListScansRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(pb::ListScansResponse response, Unary(ctx, ctx.server->studies(), &Stub::ListScans, request));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.scans().empty()) {
    ctx.Out() << fmt::format("no scans in study {} yet (upload one: a3d upload scan --study {} DIR)\n", study_id, study_id);
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"NAME"}, {"STATE"}, {"FRAMES", Table::Align::kRight},
               {"INGEST JOB", Table::Align::kRight}, {"CREATED"}});
  for (const pb::Scan& scan : response.scans()) {
    table.AddRow({std::to_string(scan.id().value()), scan.name(), CaptureStateName(scan.state()),
                  std::to_string(scan.frame_count()),
                  IdText(scan.ingest_job_id().value()), FormatUnixNs(scan.created_unix_ns())});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status ScanShow(const CommandContext& ctx, int64_t scan_id) {
  pb::GetScanRequest request;
  *request.mutable_id() = MakeId<pb::ScanId>(scan_id);
  A3D_ASSIGN_OR_RETURN(pb::Scan scan, Unary(ctx, ctx.server->studies(), &Stub::GetScan, request));
  if (ctx.json) {
    PrintJson(ctx, scan);
    return absl::OkStatus();
  }
  FieldList fields;
  fields.Add("id", std::to_string(scan.id().value()));
  fields.Add("study", std::to_string(scan.study_id().value()));
  fields.Add("name", scan.name());
  fields.Add("state", CaptureStateName(scan.state()));
  if (!scan.invalid_reason().empty()) fields.Add("invalid reason", scan.invalid_reason());
  fields.Add("ingest job", IdText(scan.ingest_job_id().value()));
  fields.Add("frames", std::to_string(scan.frame_count()));
  fields.Add("camera", CameraText(scan.camera()));
  fields.Add("file tree", scan.tree().sha256());
  fields.Add("created", FormatUnixNs(scan.created_unix_ns()));
  ctx.Out() << fields.Render() << SummaryText(scan.summary());
  return absl::OkStatus();
}

absl::Status RecordingList(const CommandContext& ctx, int64_t study_id) {
  pb::ListRecordingsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(pb::ListRecordingsResponse response,
                       Unary(ctx, ctx.server->studies(), &Stub::ListRecordings, request));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.recordings().empty()) {
    ctx.Out() << fmt::format("no recordings in study {} yet\n", study_id);
    return absl::OkStatus();
  }
  // Participant labels read better than ids; without permission to list them, ids it is.
  std::map<int64_t, std::string> labels;
  if (absl::StatusOr<pb::ListParticipantsResponse> participants = Participants(ctx, study_id); participants.ok()) {
    for (const pb::Participant& p : participants->participants()) labels[p.id().value()] = p.label();
  }
  Table table({{"ID", Table::Align::kRight}, {"PARTICIPANT"}, {"NAME"}, {"FORMAT"}, {"STATE"},
               {"GAZE", Table::Align::kRight}, {"DURATION", Table::Align::kRight}, {"INGEST JOB", Table::Align::kRight},
               {"CREATED"}});
  for (const pb::Recording& recording : response.recordings()) {
    const int64_t participant_id = recording.participant_id().value();
    const auto label = labels.find(participant_id);
    table.AddRow({std::to_string(recording.id().value()), label != labels.end() ? label->second : IdText(participant_id),
                  recording.name(), recording.source_format().empty() ? "-" : recording.source_format(),
                  CaptureStateName(recording.state()), std::to_string(recording.gaze().count()),
                  recording.gaze().count() > 0 ? fmt::format("{:.1f} s", recording.gaze().duration_s()) : "-",
                  IdText(recording.ingest_job_id().value()), FormatUnixNs(recording.created_unix_ns())});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status RecordingShow(const CommandContext& ctx, int64_t recording_id) {
  pb::GetRecordingRequest request;
  *request.mutable_id() = MakeId<pb::RecordingId>(recording_id);
  A3D_ASSIGN_OR_RETURN(pb::Recording recording, Unary(ctx, ctx.server->studies(), &Stub::GetRecording, request));
  if (ctx.json) {
    PrintJson(ctx, recording);
    return absl::OkStatus();
  }
  FieldList fields;
  fields.Add("id", std::to_string(recording.id().value()));
  fields.Add("study", std::to_string(recording.study_id().value()));
  std::string participant = IdText(recording.participant_id().value());
  if (absl::StatusOr<pb::ListParticipantsResponse> participants = Participants(ctx, recording.study_id().value());
      participants.ok()) {
    for (const pb::Participant& p : participants->participants()) {
      if (p.id().value() == recording.participant_id().value()) participant = fmt::format("{} ({})", p.label(), participant);
    }
  }
  fields.Add("participant", participant);
  fields.Add("name", recording.name());
  fields.Add("source format", recording.source_format().empty() ? "-" : recording.source_format());
  fields.Add("state", CaptureStateName(recording.state()));
  if (!recording.invalid_reason().empty()) fields.Add("invalid reason", recording.invalid_reason());
  fields.Add("ingest job", IdText(recording.ingest_job_id().value()));
  AddTimingStats(fields, "gaze", recording.gaze());
  if (recording.gaze().count() > 0) fields.Add("valid gaze", std::to_string(recording.valid_gaze_samples()));
  AddTimingStats(fields, "scene frames", recording.scene_frames());
  fields.Add("scene camera", CameraText(recording.scene_camera()));
  fields.Add("file tree", recording.tree().sha256());
  fields.Add("created", FormatUnixNs(recording.created_unix_ns()));
  ctx.Out() << fields.Render() << SummaryText(recording.summary());
  return absl::OkStatus();
}

absl::Status ModelList(const CommandContext& ctx, int64_t study_id) {
  pb::ListModelsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  A3D_ASSIGN_OR_RETURN(pb::ListModelsResponse response, Unary(ctx, ctx.server->studies(), &Stub::ListModels, request));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.models().empty()) {
    ctx.Out() << fmt::format("no models in study {} yet (a build-model job makes one from a scan)\n", study_id);
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"SCAN", Table::Align::kRight}, {"JOB", Table::Align::kRight},
               {"CREATED"}, {"FILES"}});
  for (const pb::Model& model : response.models()) {
    // map order is unspecified; sort the names so the table is stable.
    std::map<std::string, int64_t> files;
    for (const auto& [name, blob] : model.files()) files[name] = blob.size_bytes();
    std::vector<std::string> file_texts;
    for (const auto& [name, size] : files) file_texts.push_back(fmt::format("{} ({})", name, FormatBytes(size)));
    table.AddRow({std::to_string(model.id().value()), IdText(model.scan_id().value()), IdText(model.job_id().value()),
                  FormatUnixNs(model.created_unix_ns()), absl::StrJoin(file_texts, ", ")});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

}  // namespace a3d::client
