// `a3d result list` and `a3d stats` (AnalyticsService). `result fetch` is in
// upload_commands.cc with the other transfers.
#include <fmt/format.h>

#include <map>

#include "absl/strings/numbers.h"
#include "absl/strings/str_join.h"
#include "client/cli_text.h"
#include "client/command_helpers.h"
#include "client/server_commands.h"

namespace a3d::client {

namespace {

using Stub = pb::AnalyticsService::Stub;

// ROI id (as the statistics name it) -> name, for the table: the study's ROI definitions
// (whose ids the results carry); empty when they cannot be read.
std::map<std::string, std::string> RoiNames(const CommandContext& ctx, int64_t study_id) {
  std::map<std::string, std::string> names;
  pb::GetRoiDefinitionsRequest definitions_request;
  *definitions_request.mutable_study_id() = MakeId<pb::StudyId>(study_id);
  absl::StatusOr<pb::RoiDefinitions> definitions =
      Unary(ctx, ctx.server->rois(), &pb::RoiService::Stub::GetRoiDefinitions, definitions_request);
  if (definitions.ok()) {
    for (const pb::Roi& roi : definitions->rois()) names[std::to_string(roi.id().value())] = roi.name();
  }
  return names;
}

// `--roi` accepts an id or a name; the statistics are keyed by id.
std::string RoiFilter(const std::string& roi, const std::map<std::string, std::string>& names) {
  int64_t id = 0;
  if (roi.empty() || absl::SimpleAtoi(roi, &id)) return roi;
  for (const auto& [roi_id, name] : names) {
    if (name == roi) return roi_id;
  }
  return roi;  // the server then finds no rows, and the message says so
}

}  // namespace

absl::Status ResultList(const CommandContext& ctx, const ResultListArgs& args) {
  pb::ListResultsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(args.study_id);
  request.set_kind(args.kind);
  if (args.job_id != 0) *request.mutable_job_id() = MakeId<pb::JobId>(args.job_id);
  A3D_ASSIGN_OR_RETURN(pb::ListResultsResponse response, Unary(ctx, ctx.server->analytics(), &Stub::ListResults, request));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.results().empty()) {
    ctx.Out() << fmt::format("no results in study {}{}{} yet\n", args.study_id,
                             args.kind.empty() ? "" : fmt::format(" of kind '{}'", args.kind),
                             args.job_id != 0 ? fmt::format(" from job {}", args.job_id) : "");
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"KIND"}, {"JOB", Table::Align::kRight}, {"SUBJECT"}, {"BLOB"},
               {"SIZE", Table::Align::kRight}, {"CREATED"}, {"SUMMARY"}});
  for (const pb::Result& result : response.results()) {
    const bool has_blob = !result.blob().sha256().empty();
    table.AddRow({std::to_string(result.id().value()), result.kind(), IdText(result.job_id().value()),
                  SubjectText(result.subject()), ShortSha(result.blob().sha256()),
                  has_blob ? FormatBytes(result.blob().size_bytes()) : "-", FormatUnixNs(result.created_unix_ns()),
                  Truncate(StructJson(result.summary()), 50)});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status Stats(const CommandContext& ctx, const StatsArgs& args) {
  const std::map<std::string, std::string> roi_names = RoiNames(ctx, args.study_id);
  pb::GetAoiStatisticsRequest request;
  *request.mutable_study_id() = MakeId<pb::StudyId>(args.study_id);
  request.set_participant(args.participant);
  request.set_roi(RoiFilter(args.roi, roi_names));
  A3D_ASSIGN_OR_RETURN(pb::GetAoiStatisticsResponse response,
                       Unary(ctx, ctx.server->analytics(), &Stub::GetAoiStatistics, request));
  if (ctx.json) {
    PrintJson(ctx, response);
    return absl::OkStatus();
  }
  if (response.statistics().empty()) {
    if (response.source_jobs().empty()) {
      ctx.Out() << fmt::format("no AOI statistics yet: no analytics job has produced any in study {}\n", args.study_id);
    } else {
      ctx.Out() << fmt::format("no AOI statistics match{}{} (in the results of {} analytics job(s))\n",
                               args.participant.empty() ? "" : " participant " + args.participant,
                               args.roi.empty() ? "" : " ROI " + args.roi, response.source_jobs_size());
    }
    return absl::OkStatus();
  }
  Table table({{"ROI"}, {"PARTICIPANT"}, {"FIXATIONS", Table::Align::kRight}, {"DWELLS", Table::Align::kRight},
               {"TOTAL DWELL MS", Table::Align::kRight}, {"FIRST FIXATION MS", Table::Align::kRight}});
  for (const pb::AoiStatistic& row : response.statistics()) {
    const auto name = roi_names.find(row.roi());
    table.AddRow({name != roi_names.end() ? fmt::format("{} ({})", row.roi(), name->second) : row.roi(),
                  row.participant(), std::to_string(row.fixation_count()), std::to_string(row.dwell_count()),
                  fmt::format("{:.1f}", row.total_dwell_ms()),
                  row.has_first_fixation() ? fmt::format("{:.1f}", row.first_fixation_ms()) : "-"});
  }
  ctx.Out() << table.Render();
  std::vector<int64_t> jobs;
  for (const pb::JobId& id : response.source_jobs()) jobs.push_back(id.value());
  ctx.Err() << fmt::format("from the aoi_stats results of job(s) {}\n", absl::StrJoin(jobs, ", "));
  return absl::OkStatus();
}

}  // namespace a3d::client
