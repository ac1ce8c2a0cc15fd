// Job results and the attention statistics built from them.
#include "absl/strings/str_cat.h"
#include "core/eval/aoi_stats.h"
#include "core/util/status.h"
#include "server/service/service_impl.h"

namespace a3d::server {

absl::StatusOr<pb::ListResultsResponse> ServiceImpl::ListResults(const Principal& principal,
                                                                 const pb::ListResultsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::lock_guard lock(mu_);
  A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
  A3D_ASSIGN_OR_RETURN(Statement query,
                       db_->Prepare("SELECT id, job_id, kind, subject_json, blob_sha256, summary_json, created_unix_ns "
                                    "FROM results WHERE study_id = ? AND (? = '' OR kind = ?) AND (? = 0 OR job_id = ?) "
                                    "ORDER BY id"));
  query.Bind(1, study_id).Bind(2, request.kind()).Bind(3, request.kind()).Bind(4, request.job_id().value())
      .Bind(5, request.job_id().value());
  struct Row { pb::Result result; std::string sha; };
  std::vector<Row> rows;
  while (true) {
    A3D_ASSIGN_OR_RETURN(bool found, query.Step());
    if (!found) break;
    Row row;
    row.result.mutable_id()->set_value(query.ColumnInt64(0));
    row.result.mutable_study_id()->set_value(study_id);
    row.result.mutable_job_id()->set_value(query.ColumnInt64(1));
    row.result.set_kind(query.ColumnText(2));
    A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(3), row.result.mutable_subject(), "result subject"));
    if (!query.ColumnIsNull(4)) row.sha = query.ColumnText(4);
    A3D_RETURN_IF_ERROR(FromJson(query.ColumnText(5), row.result.mutable_summary(), "result summary"));
    row.result.set_created_unix_ns(query.ColumnInt64(6));
    rows.push_back(std::move(row));
  }
  pb::ListResultsResponse response;
  for (Row& row : rows) {
    if (!row.sha.empty()) {
      A3D_ASSIGN_OR_RETURN(*row.result.mutable_blob(), LoadBlob(row.sha));
    }
    *response.add_results() = std::move(row.result);
  }
  return response;
}

// Rows from every "*.aoi_stats" result of the study (the aoi_stats.json schema of
// docs/evaluation.md). The analytics stage that writes them lands with its own issue; until
// then the list is empty and source_jobs says so.
absl::StatusOr<pb::GetAoiStatisticsResponse> ServiceImpl::GetAoiStatistics(const Principal& principal,
                                                                           const pb::GetAoiStatisticsRequest& request) {
  const int64_t study_id = request.study_id().value();
  A3D_RETURN_IF_ERROR(Authorize(principal, Action::kReadStudy, study_id));
  std::vector<std::pair<int64_t, std::string>> sources;  // job id, blob
  {
    std::lock_guard lock(mu_);
    A3D_RETURN_IF_ERROR(RequireStudyExists(study_id));
    A3D_ASSIGN_OR_RETURN(Statement query,
                         db_->Prepare("SELECT job_id, blob_sha256 FROM results WHERE study_id = ? AND kind LIKE '%.aoi_stats' "
                                      "AND blob_sha256 IS NOT NULL ORDER BY id"));
    query.Bind(1, study_id);
    while (true) {
      A3D_ASSIGN_OR_RETURN(bool found, query.Step());
      if (!found) break;
      sources.emplace_back(query.ColumnInt64(0), query.ColumnText(1));
    }
  }
  pb::GetAoiStatisticsResponse response;
  for (const auto& [job_id, sha] : sources) {
    A3D_ASSIGN_OR_RETURN(std::string text, blobs_->ReadAll(sha));
    A3D_ASSIGN_OR_RETURN(AoiStats stats, ParseAoiStatsJson(text, absl::StrCat("aoi_stats of job ", job_id)));
    response.add_source_jobs()->set_value(job_id);
    for (const auto& [participant, participant_stats] : stats.participants) {
      if (!request.participant().empty() && request.participant() != participant) continue;
      for (const auto& [roi_id, roi_stats] : participant_stats) {
        const std::string roi = std::to_string(roi_id);
        if (!request.roi().empty() && request.roi() != roi) continue;
        pb::AoiStatistic* row = response.add_statistics();
        row->set_roi(roi);
        row->set_participant(participant);
        row->set_fixation_count(roi_stats.fixation_count);
        row->set_dwell_count(roi_stats.dwell_count);
        row->set_total_dwell_ms(roi_stats.total_dwell_ms);
        for (double dwell : roi_stats.dwell_times_ms) row->add_dwell_times_ms(dwell);
        row->set_has_first_fixation(roi_stats.first_fixation_ms.has_value());
        if (roi_stats.first_fixation_ms) row->set_first_fixation_ms(*roi_stats.first_fixation_ms);
      }
    }
  }
  return response;
}

}  // namespace a3d::server
