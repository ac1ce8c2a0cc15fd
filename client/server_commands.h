#pragma once
// The `a3d` server commands (noun verb), one function each. They talk to a3d-server through
// ctx.server, print tables (or JSON with ctx.json) to ctx.out and progress to ctx.err, and
// return the failure as a Status: a gRPC status as the server sent it, a local error naming
// the file, or a UsageError (cli_args.h) for a bad argument. They never exit the process;
// client/a3d_cli.cc turns the Status into the message and exit code.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "client/server_connection.h"

namespace a3d::client {

// ------------------------------------------------------------------ access (access_commands.cc)
absl::Status WhoAmI(const CommandContext& ctx);

struct TokenCreateArgs {
  std::string name;
  std::string role;                 // admin, capture, analyst, worker
  std::vector<int64_t> study_ids;   // empty: every study (admin and worker only)
};
// Prints the secret once, with a note that it is not shown again.
absl::Status TokenCreate(const CommandContext& ctx, const TokenCreateArgs& args);
absl::Status TokenList(const CommandContext& ctx);
absl::Status TokenRevoke(const CommandContext& ctx, int64_t token_id);

// ------------------------------------------------------------------ studies (study_commands.cc)
absl::Status StudyCreate(const CommandContext& ctx, const std::string& name, const std::string& description);
absl::Status StudyList(const CommandContext& ctx);
absl::Status StudyShow(const CommandContext& ctx, int64_t study_id);
absl::Status ParticipantAdd(const CommandContext& ctx, int64_t study_id, const std::string& label);
absl::Status ParticipantList(const CommandContext& ctx, int64_t study_id);
absl::Status ScanList(const CommandContext& ctx, int64_t study_id);
absl::Status ScanShow(const CommandContext& ctx, int64_t scan_id);
absl::Status RecordingList(const CommandContext& ctx, int64_t study_id);
absl::Status RecordingShow(const CommandContext& ctx, int64_t recording_id);

absl::Status ModelList(const CommandContext& ctx, int64_t study_id);

// ------------------------------------------------------------------ ROIs (roi_commands.cc, docs/rois.md)
// Uploads FILE.json (roi_definitions.json format) with the images it names (relative to its
// folder) as one folder and makes it the study's definitions, replacing any before.
absl::Status RoiDefinitionsUpload(const CommandContext& ctx, int64_t study_id, const std::filesystem::path& json_file);
absl::Status RoiDefinitionsList(const CommandContext& ctx, int64_t study_id);
// One ROI (roi_id > 0) or, with roi_id 0, all of them.
absl::Status RoiDefinitionsDelete(const CommandContext& ctx, int64_t study_id, int64_t roi_id);

absl::Status ModelRoisList(const CommandContext& ctx, int64_t model_id);
struct ModelRoisReplaceArgs {
  int64_t model_id = 0;
  std::filesystem::path roi_faces;  // face_id,roi_id CSV
  std::filesystem::path rois;       // rois.json
  std::filesystem::path mesh_rois;  // optional PLY with per-face roi_id
};
absl::Status ModelRoisReplace(const CommandContext& ctx, const ModelRoisReplaceArgs& args);
absl::Status ModelRoisDelete(const CommandContext& ctx, int64_t model_id, int64_t roi_id);
// The model's manual 3D ROIs (rois3d.json), applied by the next project-rois job.
absl::Status ModelManualRoisUpload(const CommandContext& ctx, int64_t model_id, const std::filesystem::path& rois3d);
absl::Status ModelManualRoisDelete(const CommandContext& ctx, int64_t model_id);

absl::Status RoiPolygonsUpload(const CommandContext& ctx, int64_t scan_id, const std::filesystem::path& csv);
absl::Status RoiPolygonsShow(const CommandContext& ctx, int64_t scan_id);
absl::Status RoiPolygonsDelete(const CommandContext& ctx, int64_t scan_id);

// ------------------------------------------------------------------ transfers (upload_commands.cc)
struct UploadScanArgs {
  int64_t study_id = 0;
  std::filesystem::path dir;   // a scan folder (TUM layout)
  std::string name;            // empty: the folder's name
};
// Uploads the folder as a FileTree and registers the scan; prints its id and ingest job.
absl::Status UploadScan(const CommandContext& ctx, const UploadScanArgs& args);

struct UploadRecordingArgs {
  int64_t study_id = 0;
  std::string participant;     // label; the participant is created when missing
  std::filesystem::path path;  // neutral recording folder, or any format `a3d import` reads
  std::string name;            // empty: the folder's (or file's) name
  std::string format = "auto"; // importer for non-neutral recordings
};
// A non-neutral recording is converted into a temporary neutral folder first.
absl::Status UploadRecording(const CommandContext& ctx, const UploadRecordingArgs& args);

struct UploadFileArgs {
  int64_t study_id = 0;
  std::filesystem::path file;
  std::string media_type;      // empty: from the extension
};
// Prints the BlobRef (for ROI reference images and the like).
absl::Status UploadFile(const CommandContext& ctx, const UploadFileArgs& args);

// Downloads blob `sha256` to `out`.
absl::Status BlobGet(const CommandContext& ctx, const std::string& sha256, const std::filesystem::path& out);
// Downloads the blob of result `result_id` to `out` (a FileTree into a new folder `out`).
// `study_id` 0 searches every study the token may read (the API has no GetResult).
absl::Status ResultFetch(const CommandContext& ctx, int64_t result_id, int64_t study_id,
                         const std::filesystem::path& out);

// ------------------------------------------------------------------ jobs (job_commands.cc)
struct JobSubmitArgs {
  std::string type;                 // stage name, e.g. "ingest"
  int64_t scan_id = 0;              // exactly one of the three subjects
  int64_t recording_id = 0;
  int64_t study_id = 0;
  std::vector<int64_t> after;       // depends_on
  std::vector<std::string> params;  // KEY=VALUE (cli_args.h ParseParams)
  int max_attempts = 0;             // 0: server default
};
absl::Status JobSubmit(const CommandContext& ctx, const JobSubmitArgs& args);

struct JobListArgs {
  int64_t study_id = 0;   // 0: every study the token may see
  std::string state;      // empty: any
};
absl::Status JobList(const CommandContext& ctx, const JobListArgs& args);
absl::Status JobShow(const CommandContext& ctx, int64_t job_id);
// Follows the job (WatchJob) with a progress bar on ctx.err until it ends: OK when it
// succeeded, an error carrying last_error when it failed or was cancelled. Reconnects after
// transient failures once the stream has worked (a server restart).
absl::Status JobWatch(const CommandContext& ctx, int64_t job_id);
absl::Status JobCancel(const CommandContext& ctx, int64_t job_id);

// ------------------------------------------------------------------ results (result_commands.cc)
struct ResultListArgs {
  int64_t study_id = 0;
  std::string kind;       // empty: any
  int64_t job_id = 0;     // 0: any
};
absl::Status ResultList(const CommandContext& ctx, const ResultListArgs& args);

struct StatsArgs {
  int64_t study_id = 0;
  std::string participant;  // label; empty: all
  std::string roi;          // ROI id or name; empty: all
};
absl::Status Stats(const CommandContext& ctx, const StatsArgs& args);

}  // namespace a3d::client
