#include "server/service/schema.h"

namespace a3d::server {

namespace {

// Version 1: studies, participants, blobs and uploads, scans, recordings, ROI definitions,
// models, the job queue with its dependency DAG, results, tokens and capture sessions.
// Protobuf-valued columns (*_json) hold protobuf's JSON mapping of the named message.
// Table `rois` held the retired draft ROIs (StudyService CreateRoi/ListRois, removed for
// RoiService); nothing reads or writes it any more. It stays: a released entry is not edited.
constexpr char kSchemaV1[] = R"sql(
CREATE TABLE studies (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL UNIQUE,
  description TEXT NOT NULL DEFAULT '',
  created_unix_ns INTEGER NOT NULL
);
CREATE TABLE participants (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  label TEXT NOT NULL,
  created_unix_ns INTEGER NOT NULL,
  UNIQUE (study_id, label)
);
CREATE TABLE blobs (
  sha256 TEXT PRIMARY KEY,
  size_bytes INTEGER NOT NULL,
  media_type TEXT NOT NULL,
  created_unix_ns INTEGER NOT NULL
);
-- Which studies reference a blob: the access scope of downloads.
CREATE TABLE blob_studies (
  sha256 TEXT NOT NULL REFERENCES blobs(sha256),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  PRIMARY KEY (sha256, study_id)
);
CREATE TABLE uploads (
  id TEXT PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  size_bytes INTEGER NOT NULL,
  sha256 TEXT NOT NULL,
  media_type TEXT NOT NULL,
  state INTEGER NOT NULL,               -- attention3d.v1.UploadState
  created_unix_ns INTEGER NOT NULL,
  updated_unix_ns INTEGER NOT NULL
);
CREATE TABLE scans (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  name TEXT NOT NULL,
  tree_sha256 TEXT NOT NULL REFERENCES blobs(sha256),
  state INTEGER NOT NULL,               -- attention3d.v1.CaptureState
  invalid_reason TEXT NOT NULL DEFAULT '',
  ingest_job_id INTEGER,
  summary_json TEXT NOT NULL DEFAULT '',
  created_unix_ns INTEGER NOT NULL
);
CREATE TABLE recordings (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  participant_id INTEGER NOT NULL REFERENCES participants(id),
  name TEXT NOT NULL,
  tree_sha256 TEXT NOT NULL REFERENCES blobs(sha256),
  state INTEGER NOT NULL,
  invalid_reason TEXT NOT NULL DEFAULT '',
  ingest_job_id INTEGER,
  summary_json TEXT NOT NULL DEFAULT '',
  created_unix_ns INTEGER NOT NULL
);
CREATE TABLE rois (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  name TEXT NOT NULL,
  definition_json TEXT NOT NULL,        -- RoiDefinition
  created_unix_ns INTEGER NOT NULL,
  UNIQUE (study_id, name)
);
CREATE TABLE models (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  scan_id INTEGER NOT NULL REFERENCES scans(id),
  job_id INTEGER,
  model_json TEXT NOT NULL,             -- Model
  created_unix_ns INTEGER NOT NULL
);
CREATE TABLE jobs (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  type TEXT NOT NULL,
  subject_json TEXT NOT NULL,           -- JobSubject
  inputs_json TEXT NOT NULL,            -- map<string, BlobRef> as {"key": BlobRef}
  parameters_json TEXT NOT NULL DEFAULT '{}',
  state INTEGER NOT NULL,               -- attention3d.v1.JobState
  progress_fraction REAL NOT NULL DEFAULT 0,
  progress_message TEXT NOT NULL DEFAULT '',
  attempts INTEGER NOT NULL DEFAULT 0,
  max_attempts INTEGER NOT NULL,
  last_error TEXT NOT NULL DEFAULT '',
  outputs_json TEXT NOT NULL DEFAULT '{}',
  result_summary_json TEXT NOT NULL DEFAULT '{}',
  worker_id TEXT NOT NULL DEFAULT '',
  lease_token TEXT NOT NULL DEFAULT '',
  lease_expires_unix_ns INTEGER NOT NULL DEFAULT 0,
  cancel_requested INTEGER NOT NULL DEFAULT 0,
  created_unix_ns INTEGER NOT NULL,
  updated_unix_ns INTEGER NOT NULL,
  version INTEGER NOT NULL DEFAULT 1
);
CREATE INDEX jobs_by_state ON jobs (state, type, id);
CREATE TABLE job_dependencies (
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  depends_on INTEGER NOT NULL REFERENCES jobs(id),
  PRIMARY KEY (job_id, depends_on)
);
CREATE INDEX job_dependents ON job_dependencies (depends_on);
CREATE TABLE results (
  id INTEGER PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  job_id INTEGER NOT NULL REFERENCES jobs(id),
  kind TEXT NOT NULL,
  subject_json TEXT NOT NULL,
  blob_sha256 TEXT REFERENCES blobs(sha256),
  summary_json TEXT NOT NULL DEFAULT '{}',
  created_unix_ns INTEGER NOT NULL
);
CREATE INDEX results_by_study ON results (study_id, kind);
CREATE TABLE tokens (
  id INTEGER PRIMARY KEY,
  name TEXT NOT NULL,
  secret_sha256 TEXT NOT NULL UNIQUE,   -- the token itself is never stored
  role INTEGER NOT NULL,                -- attention3d.v1.Role
  created_unix_ns INTEGER NOT NULL,
  revoked INTEGER NOT NULL DEFAULT 0
);
CREATE TABLE token_studies (
  token_id INTEGER NOT NULL REFERENCES tokens(id),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  PRIMARY KEY (token_id, study_id)
);
CREATE TABLE capture_sessions (
  id TEXT PRIMARY KEY,
  study_id INTEGER NOT NULL REFERENCES studies(id),
  token_id INTEGER NOT NULL,
  open_json TEXT NOT NULL,              -- CaptureOpen
  committed_seq INTEGER NOT NULL DEFAULT 0,
  finished INTEGER NOT NULL DEFAULT 0,
  response_json TEXT NOT NULL DEFAULT '',  -- the CaptureResponse sent on finish
  created_unix_ns INTEGER NOT NULL,
  updated_unix_ns INTEGER NOT NULL
);
)sql";

// Version 2 (issue 8, docs/rois.md): the ROI definitions of a study (the lab's ids, names and
// part images; roi_definition_sets holds the folder the jobs get as input "definitions"), the
// 3D ROIs of a model (and the manual 3D ROIs a lab drew on it) and the manual 2D polygons of
// a scan.
constexpr char kSchemaV2[] = R"sql(
CREATE TABLE roi_definitions (
  study_id INTEGER NOT NULL REFERENCES studies(id),
  roi_id INTEGER NOT NULL,              -- the lab's id, > 0
  name TEXT NOT NULL,
  roi_json TEXT NOT NULL,               -- Roi
  PRIMARY KEY (study_id, roi_id),
  UNIQUE (study_id, name)
);
CREATE TABLE roi_definition_sets (
  study_id INTEGER PRIMARY KEY REFERENCES studies(id),
  folder_sha256 TEXT NOT NULL REFERENCES blobs(sha256),   -- FileTree: roi_definitions.json + images
  json_sha256 TEXT NOT NULL REFERENCES blobs(sha256),     -- roi_definitions.json
  updated_unix_ns INTEGER NOT NULL
);
CREATE TABLE model_rois (
  model_id INTEGER PRIMARY KEY REFERENCES models(id),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  source INTEGER NOT NULL,              -- attention3d.v1.RoiSource
  job_id INTEGER REFERENCES jobs(id),
  rois_json TEXT NOT NULL,              -- ModelRois
  updated_unix_ns INTEGER NOT NULL
);
CREATE TABLE model_manual_rois (
  model_id INTEGER PRIMARY KEY REFERENCES models(id),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  rois3d_sha256 TEXT NOT NULL REFERENCES blobs(sha256),   -- rois3d.json
  roi_ids_json TEXT NOT NULL,           -- [id, ...]
  updated_unix_ns INTEGER NOT NULL
);
CREATE TABLE scan_roi_polygons (
  scan_id INTEGER PRIMARY KEY REFERENCES scans(id),
  study_id INTEGER NOT NULL REFERENCES studies(id),
  csv_sha256 TEXT NOT NULL REFERENCES blobs(sha256),
  polygons_json TEXT NOT NULL,          -- ScanRoiPolygons
  updated_unix_ns INTEGER NOT NULL
);
)sql";

}  // namespace

const std::vector<std::string>& SchemaMigrations() {
  static const std::vector<std::string> migrations = {kSchemaV1, kSchemaV2};
  return migrations;
}

}  // namespace a3d::server
