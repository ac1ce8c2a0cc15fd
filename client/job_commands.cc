// `a3d job submit|list|show|watch|cancel` (JobService).
#include <fmt/format.h>

#include <map>
#include <thread>

#include "absl/strings/str_join.h"
#include "client/cli_args.h"
#include "client/cli_text.h"
#include "client/command_helpers.h"
#include "client/server_commands.h"

namespace a3d::client {

namespace {

using Stub = pb::JobService::Stub;

// A watch that worked once survives this many transient failures in a row (a server
// restart), with backoff between attempts.
constexpr int kMaxWatchReconnects = 8;

bool IsFinal(pb::JobState state) {
  return state == pb::JOB_STATE_SUCCEEDED || state == pb::JOB_STATE_FAILED || state == pb::JOB_STATE_CANCELLED;
}

// What the progress bar says next to the percentage.
std::string ProgressMessage(const pb::Job& job) {
  switch (job.state()) {
    case pb::JOB_STATE_QUEUED:
      if (job.attempts() > 0) return fmt::format("queued again (attempt {} failed: {})", job.attempts(), Truncate(job.last_error(), 60));
      return job.depends_on().empty() ? "queued, waiting for a worker" : "queued, waiting for its dependencies or a worker";
    case pb::JOB_STATE_LEASED:
      if (!job.progress_message().empty()) return job.progress_message();
      return job.worker_id().empty() ? "running" : fmt::format("running on {}", job.worker_id());
    default:
      return JobStateName(job.state());
  }
}

std::string JobTitle(const pb::Job& job) {
  return fmt::format("job {} ({}, {})", job.id().value(), job.type(), SubjectText(job.subject()));
}

// The blob map of a job as "name sha (size)" lines, sorted by name.
std::string BlobMapText(const google::protobuf::Map<std::string, pb::BlobRef>& blobs) {
  std::map<std::string, const pb::BlobRef*> sorted;
  for (const auto& [name, blob] : blobs) sorted[name] = &blob;
  std::vector<std::string> parts;
  for (const auto& [name, blob] : sorted) {
    parts.push_back(fmt::format("{} {} ({})", name, ShortSha(blob->sha256()), FormatBytes(blob->size_bytes())));
  }
  return parts.empty() ? "-" : absl::StrJoin(parts, ", ");
}

// The end of a watch: a line on stdout (or the job as JSON), and the job's failure as the
// command's error.
absl::Status ReportFinalJob(const CommandContext& ctx, const pb::Job& job) {
  if (ctx.json) PrintJson(ctx, job);
  const std::string took = FormatDurationNs(job.updated_unix_ns() - job.created_unix_ns());
  switch (job.state()) {
    case pb::JOB_STATE_SUCCEEDED:
      if (!ctx.json) ctx.Out() << fmt::format("{} succeeded ({} after it was submitted)\n", JobTitle(job), took);
      return absl::OkStatus();
    case pb::JOB_STATE_CANCELLED:
      return absl::CancelledError(fmt::format("{} was cancelled", JobTitle(job)));
    default:
      return absl::AbortedError(fmt::format("{} failed after {} attempt(s): {}", JobTitle(job), job.attempts(),
                                            job.last_error().empty() ? "(no error text)" : job.last_error()));
  }
}

// One WatchJob stream: updates the bar with each message until a final state or the end
// of the stream. Returns the stream's status; `*last` is the latest job seen.
absl::Status ReadWatchStream(const CommandContext& ctx, int64_t job_id, ProgressLine& bar, std::optional<pb::Job>* last) {
  grpc::ClientContext context;
  ctx.server->Prepare(&context, /*unary=*/false);
  pb::WatchJobRequest request;
  *request.mutable_id() = MakeId<pb::JobId>(job_id);
  std::unique_ptr<grpc::ClientReader<pb::Job>> reader = ctx.server->jobs().WatchJob(&context, request);
  pb::Job job;
  while (reader->Read(&job)) {
    const bool succeeded = job.state() == pb::JOB_STATE_SUCCEEDED;
    bar.Update(succeeded ? 1.0 : job.progress_fraction(), ProgressMessage(job));
    *last = job;
    if (IsFinal(job.state())) {
      // The server ends the stream itself after a final state; no need to wait for it.
      context.TryCancel();
      reader->Finish();
      return absl::OkStatus();
    }
  }
  return rpc::FromGrpc(reader->Finish());
}

}  // namespace

absl::Status JobSubmit(const CommandContext& ctx, const JobSubmitArgs& args) {
  const int subjects = (args.scan_id != 0) + (args.recording_id != 0) + (args.study_id != 0);
  if (subjects != 1) return UsageError("give exactly one of --scan ID, --recording ID, --study ID (what the job is about)");
  pb::SubmitJobRequest request;
  request.set_type(args.type);
  if (args.scan_id != 0) *request.mutable_subject()->mutable_scan_id() = MakeId<pb::ScanId>(args.scan_id);
  if (args.recording_id != 0) *request.mutable_subject()->mutable_recording_id() = MakeId<pb::RecordingId>(args.recording_id);
  if (args.study_id != 0) *request.mutable_subject()->mutable_study_id() = MakeId<pb::StudyId>(args.study_id);
  for (int64_t after : args.after) *request.add_depends_on() = MakeId<pb::JobId>(after);
  A3D_ASSIGN_OR_RETURN(*request.mutable_parameters(), ParseParams(args.params));
  request.set_max_attempts(args.max_attempts);
  A3D_ASSIGN_OR_RETURN(pb::Job job, Unary(ctx, ctx.server->jobs(), &Stub::SubmitJob, request));
  if (ctx.json) {
    PrintJson(ctx, job);
  } else {
    ctx.Out() << fmt::format("submitted {}: {}; follow it with: a3d job watch {}\n", JobTitle(job),
                             JobStateName(job.state()), job.id().value());
  }
  return absl::OkStatus();
}

absl::Status JobList(const CommandContext& ctx, const JobListArgs& args) {
  pb::ListJobsRequest request;
  if (args.study_id != 0) *request.mutable_study_id() = MakeId<pb::StudyId>(args.study_id);
  if (!args.state.empty()) {
    A3D_ASSIGN_OR_RETURN(pb::JobState state, ParseJobState(args.state));
    request.set_state(state);
  }
  request.mutable_page()->set_page_size(1000);
  pb::ListJobsResponse all;
  for (;;) {
    A3D_ASSIGN_OR_RETURN(pb::ListJobsResponse page, Unary(ctx, ctx.server->jobs(), &Stub::ListJobs, request));
    for (pb::Job& job : *page.mutable_jobs()) *all.add_jobs() = std::move(job);
    if (page.next_page_token().empty()) break;
    request.mutable_page()->set_page_token(page.next_page_token());
  }
  if (ctx.json) {
    PrintJson(ctx, all);
    return absl::OkStatus();
  }
  if (all.jobs().empty()) {
    ctx.Out() << "no jobs" << (args.state.empty() ? "" : " " + args.state)
              << (args.study_id != 0 ? fmt::format(" in study {}", args.study_id) : "") << "\n";
    return absl::OkStatus();
  }
  Table table({{"ID", Table::Align::kRight}, {"STUDY", Table::Align::kRight}, {"TYPE"}, {"SUBJECT"}, {"STATE"},
               {"PROGRESS", Table::Align::kRight}, {"ATTEMPTS", Table::Align::kRight}, {"UPDATED"}, {"MESSAGE"}});
  for (const pb::Job& job : all.jobs()) {
    const std::string message = job.state() == pb::JOB_STATE_FAILED ? job.last_error() : job.progress_message();
    table.AddRow({std::to_string(job.id().value()), IdText(job.study_id().value()), job.type(), SubjectText(job.subject()),
                  JobStateName(job.state()), FormatPercent(job.progress_fraction()),
                  fmt::format("{}/{}", job.attempts(), job.max_attempts()), FormatUnixNs(job.updated_unix_ns()),
                  Truncate(message, 60)});
  }
  ctx.Out() << table.Render();
  return absl::OkStatus();
}

absl::Status JobShow(const CommandContext& ctx, int64_t job_id) {
  pb::GetJobRequest request;
  *request.mutable_id() = MakeId<pb::JobId>(job_id);
  A3D_ASSIGN_OR_RETURN(pb::Job job, Unary(ctx, ctx.server->jobs(), &Stub::GetJob, request));
  if (ctx.json) {
    PrintJson(ctx, job);
    return absl::OkStatus();
  }
  std::vector<int64_t> depends_on;
  for (const pb::JobId& id : job.depends_on()) depends_on.push_back(id.value());
  FieldList fields;
  fields.Add("id", std::to_string(job.id().value()));
  fields.Add("study", IdText(job.study_id().value()));
  fields.Add("type", job.type());
  fields.Add("subject", SubjectText(job.subject()));
  fields.Add("state", JobStateName(job.state()) + (job.cancel_requested() && !IsFinal(job.state()) ? " (cancel requested)" : ""));
  fields.Add("progress", fmt::format("{} {}", FormatPercent(job.progress_fraction()), job.progress_message()));
  fields.Add("attempts", fmt::format("{} of {}", job.attempts(), job.max_attempts()));
  fields.Add("worker", job.worker_id().empty() ? "-" : job.worker_id());
  fields.Add("depends on", depends_on.empty() ? "-" : absl::StrJoin(depends_on, ", "));
  fields.Add("parameters", StructJson(job.parameters()));
  fields.Add("inputs", BlobMapText(job.inputs()));
  fields.Add("outputs", BlobMapText(job.outputs()));
  if (!job.last_error().empty()) fields.Add("last error", job.last_error());
  fields.Add("created", FormatUnixNs(job.created_unix_ns()));
  fields.Add("updated", FormatUnixNs(job.updated_unix_ns()));
  ctx.Out() << fields.Render();
  // Last and indented: a stage's summary can be as long as `a3d inspect --json`.
  if (!job.result_summary().fields().empty()) ctx.Out() << "result summary:\n" << ToJson(job.result_summary());
  return absl::OkStatus();
}

absl::Status JobWatch(const CommandContext& ctx, int64_t job_id) {
  ProgressLine bar(ctx.Err(), ctx.err_is_tty);
  std::optional<pb::Job> last;
  rpc::Backoff backoff;
  for (int reconnects = 0;; ++reconnects) {
    const int64_t version_before = last ? last->version() : -1;
    absl::Status status = ReadWatchStream(ctx, job_id, bar, &last);
    if (last && IsFinal(last->state())) break;
    // An OK end before a final state: the server is going away; treat as transient.
    if (status.ok()) status = absl::UnavailableError("the server ended the watch before the job finished");
    if (!last || !rpc::IsTransient(status)) {
      bar.Finish();
      // Before any message the server's own error says it best (not found, unavailable).
      return last ? Annotate(status, fmt::format("watching job {}", job_id)) : status;
    }
    if (last->version() != version_before) reconnects = 0;  // progress: a fresh budget
    if (reconnects >= kMaxWatchReconnects) {
      bar.Finish();
      return Annotate(status, fmt::format("watching job {} (gave up after {} reconnects; it was {})", job_id,
                                          kMaxWatchReconnects, JobStateName(last->state())));
    }
    std::this_thread::sleep_for(backoff.Next());
  }
  bar.Finish();
  return ReportFinalJob(ctx, *last);
}

absl::Status JobCancel(const CommandContext& ctx, int64_t job_id) {
  pb::CancelJobRequest request;
  *request.mutable_id() = MakeId<pb::JobId>(job_id);
  A3D_ASSIGN_OR_RETURN(pb::Job job, Unary(ctx, ctx.server->jobs(), &Stub::CancelJob, request));
  if (ctx.json) {
    PrintJson(ctx, job);
  } else if (job.state() == pb::JOB_STATE_CANCELLED) {
    ctx.Out() << fmt::format("{} cancelled\n", JobTitle(job));
  } else if (IsFinal(job.state())) {
    ctx.Out() << fmt::format("{} had already {}; nothing to cancel\n", JobTitle(job), JobStateName(job.state()));
  } else {
    ctx.Out() << fmt::format("cancel requested for {}: its worker stops at its next heartbeat\n", JobTitle(job));
  }
  return absl::OkStatus();
}

}  // namespace a3d::client
