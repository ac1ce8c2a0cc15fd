#include "client/a3d_cli.h"

#include <CLI/CLI.hpp>

#include <functional>

#include "absl/strings/numbers.h"
#include "absl/strings/str_join.h"
#include "client/cli_args.h"
#include "client/import_command.h"
#include "client/inspect_command.h"
#include "client/server_commands.h"
#include "core/importers/detect.h"

namespace a3d::client {

namespace {

using Action = std::function<absl::Status(const CommandContext&)>;

constexpr char kLocalGroup[] = "Local commands (files on this machine)";
constexpr char kServerGroup[] = "Server commands (a3d-server over gRPC)";
constexpr char kServerOptions[] = "Server options (for the server commands)";

constexpr char kServerFooter[] =
    "Server options (--server, --token, --token-file, --tls-ca, --json) go before or after the command; "
    "see a3d --help.";

constexpr char kFooter[] = R"(Environment:
  A3D_SERVER      server address when --server is not given (default 127.0.0.1:50051)
  A3D_TOKEN       API token when --token / --token-file are not given
  A3D_TOKEN_FILE  file holding the API token
  A3D_LOG_LEVEL   debug, info, warn, error or off (logs go to stderr)

Examples:
  a3d inspect ~/captures/neon_2024_05_01
  a3d study create shop-a --description "pilot, May 2024"
  a3d upload scan --study 1 ~/captures/scan_01
  a3d upload recording --study 1 --participant P01 ~/captures/neon_2024_05_01
  a3d job watch 2
  a3d stats --study 1

Exit status: 0 success, 1 failure, 2 usage error. `a3d COMMAND --help` shows a command's options;
docs/cli.md lists every command with an example.)";

std::string FormatHelp() {
  return "recording formats: auto, " + absl::StrJoin(RecordingFormatNames(), ", ") + "; scan layouts: scan";
}

std::string RecordingFormatHelp() {
  return "Importer for a non-neutral recording: auto, " + absl::StrJoin(RecordingFormatNames(), ", ");
}

std::string StatesHelp() { return absl::StrJoin(JobStateNames(), "|"); }

class CommandLine {
 public:
  explicit CommandLine(const CliIo& io) : io_(io), app_("a3d: the Attention3D command line. Map where people look onto a metric 3D model: inspect "
                                                         "and convert captures here, and run studies on an a3d-server.", "a3d") {
    app_.require_subcommand(1);
    // Server options may come before or after the command: `a3d study list --json`.
    app_.fallthrough();
    AddGlobalOptions();
    AddLocalCommands();
    AddAccessCommands();
    AddStudyCommands();
    AddCaptureCommands();
    AddUploadCommands();
    AddRoiCommands();
    AddJobCommands();
    AddResultCommands();
    // Set last: CLI11 copies the footer into subcommands created after it.
    app_.footer(kFooter);
  }

  int Run(int argc, const char* const* argv) {
    if (argc <= 1) {
      *io_.out << app_.help();
      return 2;
    }
    try {
      app_.parse(argc, argv);
    } catch (const CLI::ParseError& error) {
      return UsageFailure(error);
    }
    try {
      if (local_) return local_();
      return RunServerCommand();
    } catch (const std::exception& error) {
      // Library code reports errors as Status; this is the last line for a stray exception
      // (e.g. std::filesystem on an unreadable path), so it never aborts.
      *io_.err << "a3d " << command_ << ": error: " << error.what() << "\n";
      return 1;
    }
  }

 private:
  // ---------------------------------------------------------------- structure
  // The command being parsed when `error` came, and its name ("a3d job watch").
  static CLI::App* DeepestParsed(CLI::App* app, std::string* name) {
    *name += app->get_name();
    for (CLI::App* sub : app->get_subcommands()) {
      if (sub->parsed()) {
        *name += " ";
        return DeepestParsed(sub, name);
      }
    }
    return app;
  }

  // --help (exit 0) as CLI11 prints it; a mistake as "a3d job watch: error: ..." with where
  // to look (a noun without its verb gets the noun's help). Exit status 2.
  int UsageFailure(const CLI::ParseError& error) {
    if (error.get_exit_code() == 0) return app_.exit(error, *io_.out, *io_.err);
    std::string name;
    CLI::App* command = DeepestParsed(&app_, &name);
    const bool needs_verb = command != &app_ && !command->get_subcommands({}).empty() &&
                            std::string(error.what()).find("subcommand") != std::string::npos;
    const std::vector<std::string> unknown = command->remaining();
    if (command == &app_ && !unknown.empty()) {
      const bool option = unknown.front().rfind('-', 0) == 0;
      *io_.err << "a3d: error: unknown " << (option ? "option" : "command") << " '" << unknown.front() << "'\n";
      if (unknown.front() == "roi") {  // the retired `a3d roi add|list` (docs/api.md)
        *io_.err << "  (a3d roi was removed; define ROIs with: a3d roi-definitions upload --study ID FILE.json)\n";
      } else {
        *io_.err << "  (a3d --help lists the commands and options)\n";
      }
    } else if (needs_verb) {
      *io_.err << name << ": which one? (a verb is required)\n\n" << command->help(command->get_parent()->get_name());
    } else {
      *io_.err << name << ": error: " << error.what() << "\n  (" << name << " --help shows the options)\n";
    }
    return 2;
  }

  CLI::App* Noun(const std::string& name, const std::string& help) {
    CLI::App* noun = app_.add_subcommand(name, help);
    noun->group(kServerGroup);
    noun->require_subcommand(1);
    noun->footer(kServerFooter);  // its verbs inherit it
    return noun;
  }

  // A server command: `action` runs after parsing, against the server.
  CLI::App* Verb(CLI::App* parent, const std::string& name, const std::string& help, Action action) {
    CLI::App* verb = parent->add_subcommand(name, help);
    const std::string command = parent == &app_ ? name : parent->get_name() + " " + name;
    verb->group(parent == &app_ ? kServerGroup : "Commands");
    if (parent == &app_) verb->footer(kServerFooter);
    verb->callback([this, command, action = std::move(action)] {
      command_ = command;
      action_ = action;
    });
    return verb;
  }

  // Ids and counts: a positive integer (CLI::PositiveNumber would print its range, 1e308).
  static CLI::Validator Positive() {
    return CLI::Validator(
        [](std::string& text) -> std::string {
          int64_t value = 0;
          if (absl::SimpleAtoi(text, &value) && value > 0) return "";
          return "want a positive integer, got '" + text + "'";
        },
        "");
  }
  // A required positional argument, named in upper case (the usage line shows it).
  template <typename T>
  static CLI::Option* AddPositional(CLI::App* command, const std::string& name, T& value, const std::string& help) {
    return command->add_option(name, value, help)->required()->type_name("");
  }
  static CLI::Option* AddId(CLI::App* command, int64_t& value, const std::string& help) {
    return AddPositional(command, "ID", value, help)->check(Positive());
  }
  CLI::Option* AddStudy(CLI::App* command, bool required = true) {
    CLI::Option* option = command->add_option("--study", study_id_, "Study id")->check(Positive())->type_name("ID");
    if (required) option->required();
    return option;
  }

  void AddGlobalOptions() {
    app_.add_option("--server", flags_.server, "Server address host:port (default: $A3D_SERVER, else 127.0.0.1:50051)")
        ->group(kServerOptions)->type_name("ADDR");
    app_.add_option("--token", flags_.token, "API token (default: $A3D_TOKEN, else the file from --token-file or $A3D_TOKEN_FILE)")
        ->group(kServerOptions)->type_name("T");
    app_.add_option("--token-file", flags_.token_file, "File holding the API token")->group(kServerOptions)->type_name("F");
    app_.add_option("--tls-ca", flags_.tls_ca_file, "PEM file of the CA that signed the server's certificate (enables TLS)")
        ->group(kServerOptions)->type_name("F");
    app_.add_flag("--json", json_, "Print protobuf's JSON mapping (as the REST API) instead of tables")->group(kServerOptions);
  }

  // ---------------------------------------------------------------- local commands
  void AddLocalCommands() {
    CLI::App* inspect = app_.add_subcommand("inspect", "Print what a scan folder or ETG recording holds");
    inspect->group(kLocalGroup);
    AddPositional(inspect, "PATH", inspect_.path, "Scan folder, recording folder or gaze file");
    inspect->add_flag("--json", inspect_.json, "Print JSON instead of text");
    inspect->add_option("--format", inspect_.format, FormatHelp())->default_val("auto");
    inspect->add_option("--video", inspect_video_, "Scene video to use with the gaze data");
    inspect->add_flag("--decode-video", inspect_.decode_video, "Decode every video frame (exact count; slower on long videos)");
    inspect->callback([this] {
      command_ = "inspect";
      local_ = [this] {
        if (!inspect_video_.empty()) inspect_.video_path = inspect_video_;
        inspect_.json = inspect_.json || json_;
        return Report(cli::RunInspect(inspect_));
      };
    });

    CLI::App* import = app_.add_subcommand("import", "Convert a device recording into the neutral format");
    import->group(kLocalGroup);
    AddPositional(import, "PATH", import_.path, "Recording folder or gaze file");
    import->add_option("--out", import_.out, "Output folder (must not exist unless --overwrite)")->required();
    import->add_option("--format", import_.format, FormatHelp())->default_val("auto");
    import->add_option("--video", import_video_, "Scene video to use with the gaze data");
    import->add_flag("--overwrite", import_.overwrite, "Replace an existing output folder");
    import->add_flag("--no-copy-video", no_copy_video_, "Reference the scene video instead of copying it");
    import->callback([this] {
      command_ = "import";
      local_ = [this] {
        if (!import_video_.empty()) import_.video_path = import_video_;
        import_.copy_video = !no_copy_video_;
        return Report(cli::RunImport(import_));
      };
    });
  }

  int Report(const absl::StatusOr<std::string>& result) {
    if (!result.ok()) {
      *io_.err << "a3d " << command_ << ": error: " << result.status().message() << "\n";
      return 1;
    }
    *io_.out << *result << std::flush;
    return 0;
  }

  // ---------------------------------------------------------------- server commands
  void AddAccessCommands() {
    Verb(&app_, "whoami", "Show the token in use: its name, role and studies",
         [](const CommandContext& ctx) { return WhoAmI(ctx); });

    CLI::App* token = Noun("token", "Manage API tokens (admin)");
    CLI::App* create = Verb(token, "create", "Create a token; its secret is printed once",
                            [this](const CommandContext& ctx) { return TokenCreate(ctx, token_); });
    AddPositional(create, "NAME", token_.name, "A name to recognise the token by, e.g. tablet-1");
    create->add_option("--role", token_.role, "What the token may do")->required()->check(CLI::IsMember(RoleNames()))
        ->type_name(absl::StrJoin(RoleNames(), "|"));
    create->add_option("--study", token_.study_ids, "Study the token is limited to (repeatable; none: every study)")
        ->allow_extra_args(false)->check(Positive())->type_name("ID");
    Verb(token, "list", "List tokens", [](const CommandContext& ctx) { return TokenList(ctx); });
    CLI::App* revoke = Verb(token, "revoke", "Revoke a token (it stops working at once)",
                            [this](const CommandContext& ctx) { return TokenRevoke(ctx, id_); });
    AddId(revoke, id_, "Token id");
  }

  void AddStudyCommands() {
    CLI::App* study = Noun("study", "Create, list and show studies");
    CLI::App* create = Verb(study, "create", "Create a study",
                            [this](const CommandContext& ctx) { return StudyCreate(ctx, name_, description_); });
    AddPositional(create, "NAME", name_, "Study name, e.g. shop-a");
    create->add_option("--description", description_, "Free text shown in lists")->type_name("D");
    Verb(study, "list", "List the studies the token may see", [](const CommandContext& ctx) { return StudyList(ctx); });
    CLI::App* show = Verb(study, "show", "Show a study and how many participants, scans, recordings and ROIs it has",
                          [this](const CommandContext& ctx) { return StudyShow(ctx, id_); });
    AddId(show, id_, "Study id");

    CLI::App* participant = Noun("participant", "Add and list a study's participants");
    CLI::App* add = Verb(participant, "add", "Add a participant",
                         [this](const CommandContext& ctx) { return ParticipantAdd(ctx, study_id_, name_); });
    AddStudy(add);
    AddPositional(add, "LABEL", name_, "Participant label, e.g. P01 (no personal data)");
    CLI::App* list = Verb(participant, "list", "List a study's participants",
                          [this](const CommandContext& ctx) { return ParticipantList(ctx, study_id_); });
    AddStudy(list);

    CLI::App* model = Noun("model", "List a study's 3D models");
    CLI::App* model_list = Verb(model, "list", "List a study's models (built from scans by build_model jobs)",
                                [this](const CommandContext& ctx) { return ModelList(ctx, study_id_); });
    AddStudy(model_list);
  }

  void AddCaptureCommands() {
    CLI::App* scan = Noun("scan", "List and show uploaded RGB-D scans");
    CLI::App* list = Verb(scan, "list", "List a study's scans", [this](const CommandContext& ctx) { return ScanList(ctx, study_id_); });
    AddStudy(list);
    CLI::App* show = Verb(scan, "show", "Show a scan with its ingest summary",
                          [this](const CommandContext& ctx) { return ScanShow(ctx, id_); });
    AddId(show, id_, "Scan id");

    CLI::App* recording = Noun("recording", "List and show uploaded ETG recordings");
    CLI::App* rlist = Verb(recording, "list", "List a study's recordings",
                           [this](const CommandContext& ctx) { return RecordingList(ctx, study_id_); });
    AddStudy(rlist);
    CLI::App* rshow = Verb(recording, "show", "Show a recording with its ingest summary",
                           [this](const CommandContext& ctx) { return RecordingShow(ctx, id_); });
    AddId(rshow, id_, "Recording id");
  }

  void AddUploadCommands() {
    CLI::App* upload = Noun("upload", "Upload scans, recordings and files (resumable, checksum-verified)");
    CLI::App* scan = Verb(upload, "scan", "Upload a scan folder (TUM layout) and queue its ingest job",
                          [this](const CommandContext& ctx) {
                            upload_scan_.study_id = study_id_;
                            upload_scan_.dir = path_;
                            upload_scan_.name = name_;
                            return UploadScan(ctx, upload_scan_);
                          });
    AddStudy(scan);
    AddPositional(scan, "DIR", path_, "Scan folder (TUM layout)");
    scan->add_option("--name", name_, "Scan name (default: the folder's name)")->type_name("N");

    CLI::App* recording = Verb(upload, "recording",
                               "Upload an ETG recording (neutral, or any device format `a3d import` reads: converted "
                               "first) and queue its ingest job",
                               [this](const CommandContext& ctx) {
                                 upload_recording_.study_id = study_id_;
                                 upload_recording_.path = path_;
                                 upload_recording_.name = name_;
                                 return UploadRecording(ctx, upload_recording_);
                               });
    AddStudy(recording);
    recording->add_option("--participant", upload_recording_.participant, "Participant label (added when missing)")
        ->required()->type_name("LABEL");
    AddPositional(recording, "DIR", path_, "Recording folder or gaze file");
    recording->add_option("--name", name_, "Recording name (default: the folder's name)")->type_name("N");
    recording->add_option("--format", upload_recording_.format, RecordingFormatHelp())->default_val("auto")->type_name("FORMAT");

    CLI::App* file = Verb(upload, "file", "Upload one file and print its blob reference (e.g. an ROI reference image)",
                          [this](const CommandContext& ctx) {
                            upload_file_.study_id = study_id_;
                            upload_file_.file = path_;
                            return UploadFile(ctx, upload_file_);
                          });
    AddStudy(file);
    AddPositional(file, "FILE", path_, "File to upload");
    file->add_option("--media-type", upload_file_.media_type, "Media type (default: from the extension)")->type_name("T");

    CLI::App* blob = Noun("blob", "Download blobs by checksum");
    CLI::App* get = Verb(blob, "get", "Download a blob by its SHA-256",
                         [this](const CommandContext& ctx) { return BlobGet(ctx, sha256_, out_); });
    AddPositional(get, "SHA256", sha256_, "The blob's SHA-256 (64 hex digits)");
    get->add_option("--out", out_, "File to write")->required()->type_name("FILE");
  }

  // ROIs (issue 8, docs/rois.md): a study's definitions, a model's 3D ROIs, a scan's manual polygons.
  void AddRoiCommands() {
    CLI::App* definitions = Noun("roi-definitions", "Upload, list and delete a study's ROI definitions (names + reference images)");
    CLI::App* upload = Verb(definitions, "upload",
                            "Upload FILE.json (docs/rois.md) and the images it names; replaces the study's definitions",
                            [this](const CommandContext& ctx) { return RoiDefinitionsUpload(ctx, study_id_, path_); });
    AddStudy(upload);
    AddPositional(upload, "FILE", path_, "roi_definitions.json; image paths are relative to its folder");
    CLI::App* list = Verb(definitions, "list", "List a study's ROI definitions",
                          [this](const CommandContext& ctx) { return RoiDefinitionsList(ctx, study_id_); });
    AddStudy(list);
    CLI::App* remove = Verb(definitions, "delete", "Delete one ROI definition (ROI_ID) or all of them (--all)",
                            [this](const CommandContext& ctx) -> absl::Status {
                              A3D_RETURN_IF_ERROR(OneRoiOrAll());
                              return RoiDefinitionsDelete(ctx, study_id_, id_);
                            });
    AddStudy(remove);
    AddRoiIdOrAll(remove);

    CLI::App* rois = Noun("rois", "List, replace and delete the 3D ROIs of a model");
    CLI::App* rois_list = Verb(rois, "list", "List a model's ROIs: faces, area, centroid, source (auto / manual)",
                               [this](const CommandContext& ctx) { return ModelRoisList(ctx, model_rois_.model_id); });
    AddModel(rois_list);
    CLI::App* replace = Verb(rois, "replace", "Replace a model's ROIs with a manual set (roi_faces.csv + rois.json)",
                             [this](const CommandContext& ctx) {
                               model_rois_.roi_faces = faces_;
                               model_rois_.rois = rois_json_;
                               model_rois_.mesh_rois = mesh_;
                               return ModelRoisReplace(ctx, model_rois_);
                             });
    AddModel(replace);
    replace->add_option("--faces", faces_, "face_id,roi_id CSV (project-rois' roi_faces.csv)")->required()->type_name("FILE");
    replace->add_option("--rois", rois_json_, "rois.json (project-rois' format)")->required()->type_name("FILE");
    replace->add_option("--mesh", mesh_, "The mesh with per-face roi_id (PLY), for map-gaze")->type_name("FILE");
    CLI::App* rois_delete = Verb(rois, "delete", "Delete one ROI of a model (ROI_ID) or all of them (--all)",
                                 [this](const CommandContext& ctx) -> absl::Status {
                                   A3D_RETURN_IF_ERROR(OneRoiOrAll());
                                   return ModelRoisDelete(ctx, model_rois_.model_id, id_);
                                 });
    AddModel(rois_delete);
    AddRoiIdOrAll(rois_delete);
    CLI::App* manual_upload = Verb(rois, "manual-upload",
                                   "Store manual 3D ROIs (rois3d.json: faces, boxes, polygons) for the model's next project-rois",
                                   [this](const CommandContext& ctx) {
                                     return ModelManualRoisUpload(ctx, model_rois_.model_id, path_);
                                   });
    AddModel(manual_upload);
    AddPositional(manual_upload, "FILE", path_, "rois3d.json (docs/rois.md, \"Manual 3D ROIs\")");
    CLI::App* manual_delete = Verb(rois, "manual-delete", "Delete the model's manual 3D ROIs",
                                   [this](const CommandContext& ctx) { return ModelManualRoisDelete(ctx, model_rois_.model_id); });
    AddModel(manual_delete);

    CLI::App* polygons = Noun("roi-polygons", "Upload, show and delete a scan's manual 2D ROI polygons");
    CLI::App* polygons_upload = Verb(polygons, "upload",
                                     "Upload FILE.csv (detections.csv columns); project-rois uses it with --param polygon_source=manual",
                                     [this](const CommandContext& ctx) { return RoiPolygonsUpload(ctx, scan_id_, path_); });
    AddScan(polygons_upload);
    AddPositional(polygons_upload, "FILE", path_, "CSV: frame_index,timestamp_ns,roi_id,polygon_px[,part,score,inliers]");
    CLI::App* polygons_show = Verb(polygons, "show", "Show a scan's manual polygons",
                                   [this](const CommandContext& ctx) { return RoiPolygonsShow(ctx, scan_id_); });
    AddScan(polygons_show);
    CLI::App* polygons_delete = Verb(polygons, "delete", "Delete a scan's manual polygons",
                                     [this](const CommandContext& ctx) { return RoiPolygonsDelete(ctx, scan_id_); });
    AddScan(polygons_delete);
  }
  void AddModel(CLI::App* command) {
    command->add_option("--model", model_rois_.model_id, "Model id (a3d model list)")->check(Positive())->type_name("ID")->required();
  }
  void AddScan(CLI::App* command) {
    command->add_option("--scan", scan_id_, "Scan id")->check(Positive())->type_name("ID")->required();
  }
  void AddRoiIdOrAll(CLI::App* command) {
    command->add_option("ROI_ID", id_, "The ROI's id")->check(Positive())->type_name("");
    command->add_flag("--all", all_, "Every one of them");
  }
  absl::Status OneRoiOrAll() const {
    if ((id_ > 0) == all_) return UsageError("give exactly one of ROI_ID or --all");
    return absl::OkStatus();
  }

  void AddJobCommands() {
    CLI::App* job = Noun("job", "Submit, list, watch and cancel processing jobs");
    CLI::App* submit = Verb(job, "submit", "Submit a job about a scan, a recording or a whole study",
                            [this](const CommandContext& ctx) {
                              submit_.study_id = study_id_;
                              return JobSubmit(ctx, submit_);
                            });
    AddPositional(submit, "TYPE", submit_.type,
                  "Stage to run: ingest, build-model, fuse-mesh, localize-recording, map-gaze, detect-rois, project-rois");
    submit->add_option("--scan", submit_.scan_id, "The scan the job is about")->check(Positive())->type_name("ID");
    submit->add_option("--recording", submit_.recording_id, "The recording the job is about")
        ->check(Positive())->type_name("ID");
    AddStudy(submit, /*required=*/false)->description("The study the job is about (study-wide jobs)");
    submit->add_option("--after", submit_.after, "Job that must succeed first (repeatable)")
        ->allow_extra_args(false)->check(Positive())->type_name("JOBID");
    submit->add_option("--param", submit_.params, "Stage parameter; VALUE is JSON when it parses as JSON, else a string (repeatable)")
        ->allow_extra_args(false)->type_name("KEY=VALUE");
    submit->add_option("--max-attempts", submit_.max_attempts, "Attempts before the job fails (default: the server's, 3)")
        ->check(Positive())->type_name("N");

    CLI::App* list = Verb(job, "list", "List jobs", [this](const CommandContext& ctx) {
      job_list_.study_id = study_id_;
      return JobList(ctx, job_list_);
    });
    AddStudy(list, /*required=*/false)->description("Only this study's jobs (default: every study the token may see)");
    list->add_option("--state", job_list_.state, "Only jobs in this state")->check(CLI::IsMember(JobStateNames()))
        ->type_name(StatesHelp());
    CLI::App* show = Verb(job, "show", "Show a job: inputs, outputs, parameters, progress, last error",
                          [this](const CommandContext& ctx) { return JobShow(ctx, id_); });
    AddId(show, id_, "Job id");
    CLI::App* watch = Verb(job, "watch",
                           "Follow a job with a progress bar until it ends (exit 0 when it succeeded, 1 when it failed "
                           "or was cancelled)",
                           [this](const CommandContext& ctx) { return JobWatch(ctx, id_); });
    AddId(watch, id_, "Job id");
    CLI::App* cancel = Verb(job, "cancel", "Cancel a job (a running one stops at its worker's next heartbeat)",
                            [this](const CommandContext& ctx) { return JobCancel(ctx, id_); });
    AddId(cancel, id_, "Job id");
  }

  void AddResultCommands() {
    CLI::App* result = Noun("result", "List and fetch job results");
    CLI::App* list = Verb(result, "list", "List a study's results", [this](const CommandContext& ctx) {
      result_list_.study_id = study_id_;
      return ResultList(ctx, result_list_);
    });
    AddStudy(list);
    list->add_option("--kind", result_list_.kind, "Only results of this kind, e.g. ingest_summary")->type_name("K");
    list->add_option("--job", result_list_.job_id, "Only results of this job")->check(Positive())->type_name("ID");
    CLI::App* fetch = Verb(result, "fetch", "Download a result's blob (a folder result into a new folder)",
                           [this](const CommandContext& ctx) { return ResultFetch(ctx, id_, study_id_, out_); });
    AddId(fetch, id_, "Result id");
    fetch->add_option("--out", out_, "File or new folder to write")->required()->type_name("PATH");
    AddStudy(fetch, /*required=*/false)->description("The result's study (default: search every study the token may read)");

    CLI::App* stats = Verb(&app_, "stats", "Print AOI statistics per ROI and participant (fixations, dwells)",
                           [this](const CommandContext& ctx) {
                             stats_.study_id = study_id_;
                             return Stats(ctx, stats_);
                           });
    AddStudy(stats);
    stats->add_option("--participant", stats_.participant, "Only this participant (label)")->type_name("P");
    stats->add_option("--roi", stats_.roi, "Only this ROI (id or name)")->type_name("R");
  }

  int RunServerCommand() {
    const absl::StatusOr<rpc::ChannelOptions> options = ResolveConnection(flags_, io_.getenv ? io_.getenv : ProcessEnvironment());
    if (!options.ok()) {
      *io_.err << ErrorText(command_, options.status(), flags_.server);
      return ExitCodeFor(options.status());
    }
    absl::StatusOr<std::unique_ptr<ServerConnection>> server = ServerConnection::Open(*options);
    if (!server.ok()) {
      *io_.err << ErrorText(command_, server.status(), options->address);
      return 2;  // a malformed --server or --tls-ca is a usage mistake
    }
    CommandContext ctx;
    ctx.server = server->get();
    ctx.out = io_.out;
    ctx.err = io_.err;
    ctx.err_is_tty = io_.err_is_tty;
    ctx.json = json_;
    const absl::Status status = action_(ctx);
    io_.out->flush();
    if (!status.ok()) *io_.err << ErrorText(command_, status, options->address);
    return ExitCodeFor(status);
  }

  const CliIo& io_;
  CLI::App app_;
  ConnectionFlags flags_;
  bool json_ = false;
  std::string command_;
  Action action_;
  std::function<int()> local_;

  // Option storage (one command runs per invocation, so verbs share the simple ones).
  cli::InspectOptions inspect_;
  std::string inspect_video_;
  cli::ImportCommandOptions import_;
  std::string import_video_;
  bool no_copy_video_ = false;
  int64_t id_ = 0;
  int64_t study_id_ = 0;
  std::string name_;
  std::string description_;
  std::string path_;
  std::string sha256_;
  std::string out_;
  TokenCreateArgs token_;
  ModelRoisReplaceArgs model_rois_;
  int64_t scan_id_ = 0;
  bool all_ = false;
  std::string faces_;
  std::string rois_json_;
  std::string mesh_;
  UploadScanArgs upload_scan_;
  UploadRecordingArgs upload_recording_;
  UploadFileArgs upload_file_;
  JobSubmitArgs submit_;
  JobListArgs job_list_;
  ResultListArgs result_list_;
  StatsArgs stats_;
};

}  // namespace

int RunA3d(int argc, const char* const* argv, const CliIo& io) {
  CommandLine command_line(io);
  return command_line.Run(argc, argv);
}

}  // namespace a3d::client
