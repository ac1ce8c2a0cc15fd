// The `a3d` server commands run in-process (RunA3d, as the binary does) against a fake
// a3d-server on a loopback port: parsing, the calls they make, what they print, and their
// exit codes.

#include <fmt/format.h>
#include <google/protobuf/util/json_util.h>

#include <map>
#include <sstream>

#include "client/a3d_cli.h"
#include "client/fake_a3d_server.h"
#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "tests/support/test_support.h"

namespace a3d::client {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using ::testing::Not;
using testing::FakeA3dServer;
using testing::FakeA3dState;
using testing::kFakeToken;

struct Outcome {
  int exit_code = -1;
  std::string out;
  std::string err;
};

class ServerCommandsTest : public ::testing::Test {
 protected:
  // `a3d --server <fake> --token <token> args...`.
  Outcome A3d(const std::vector<std::string>& args, bool tty = false) {
    std::vector<std::string> argv = {"a3d", "--server", server_.address(), "--token", kFakeToken};
    argv.insert(argv.end(), args.begin(), args.end());
    return Run(argv, tty);
  }
  // `a3d args...` with only `env_` as the environment.
  Outcome Run(const std::vector<std::string>& argv, bool tty = false) {
    std::vector<const char*> pointers;
    for (const std::string& arg : argv) pointers.push_back(arg.c_str());
    std::ostringstream out, err;
    CliIo io;
    io.out = &out;
    io.err = &err;
    io.err_is_tty = tty;
    io.getenv = [this](const std::string& name) -> std::optional<std::string> {
      const auto found = env_.find(name);
      if (found == env_.end()) return std::nullopt;
      return found->second;
    };
    Outcome outcome;
    outcome.exit_code = RunA3d(static_cast<int>(pointers.size()), pointers.data(), io);
    outcome.out = out.str();
    outcome.err = err.str();
    return outcome;
  }

  void AddStudy(const std::string& name) {
    std::lock_guard lock(state_->mutex);
    pb::Study study;
    study.mutable_id()->set_value(static_cast<int64_t>(state_->studies.size()) + 1);
    study.set_name(name);
    state_->studies.push_back(study);
  }

  static pb::Job Job(int64_t id, pb::JobState state, double fraction, const std::string& message) {
    pb::Job job;
    job.mutable_id()->set_value(id);
    job.set_type("ingest");
    job.mutable_subject()->mutable_scan_id()->set_value(3);
    job.set_state(state);
    job.set_progress_fraction(fraction);
    job.set_progress_message(message);
    job.set_attempts(state == pb::JOB_STATE_QUEUED ? 0 : 1);
    job.set_max_attempts(3);
    return job;
  }

  std::map<std::string, std::string> env_;
  std::shared_ptr<FakeA3dState> state_ = std::make_shared<FakeA3dState>();
  FakeA3dServer server_{state_};
};

TEST_F(ServerCommandsTest, StudyCreateThenListAndShow) {
  Outcome created = A3d({"study", "create", "shop-a", "--description", "pilot, May"});
  ASSERT_EQ(created.exit_code, 0) << created.err;
  EXPECT_EQ(created.out, "created study 1 'shop-a'\n");
  {
    std::lock_guard lock(state_->mutex);
    ASSERT_EQ(state_->studies.size(), 1u);
    EXPECT_EQ(state_->studies[0].description(), "pilot, May");
  }
  ASSERT_EQ(A3d({"study", "create", "warehouse"}).exit_code, 0);

  Outcome list = A3d({"study", "list"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_THAT(list.out, HasSubstr("ID  NAME       CREATED"));
  EXPECT_THAT(list.out, HasSubstr(" 1  shop-a     "));
  EXPECT_THAT(list.out, HasSubstr("pilot, May"));
  EXPECT_THAT(list.out, HasSubstr(" 2  warehouse  "));

  // Global options also work after the command; --json prints the JSON mapping.
  Outcome json = A3d({"study", "show", "1", "--json"});
  ASSERT_EQ(json.exit_code, 0) << json.err;
  pb::Study study;
  ASSERT_TRUE(google::protobuf::util::JsonStringToMessage(json.out, &study).ok()) << json.out;
  EXPECT_EQ(study.name(), "shop-a");

  {
    std::lock_guard lock(state_->mutex);
    state_->roi_definitions[2].add_rois()->set_name("cereal_a");
  }
  Outcome show = A3d({"study", "show", "2"});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_THAT(show.out, HasSubstr("name:          warehouse\n"));
  EXPECT_THAT(show.out, HasSubstr("rois:          1\n"));  // RoiService's definitions

  Outcome missing = A3d({"study", "show", "9"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(missing.err, "a3d study show: error: study 9 not found\n");
}

TEST_F(ServerCommandsTest, WrongTokenGetsAHint) {
  Outcome outcome = Run({"a3d", "--server", server_.address(), "--token", "nope", "study", "list"});
  EXPECT_EQ(outcome.exit_code, 1);
  EXPECT_THAT(outcome.err, HasSubstr("a3d study list: error: missing or unknown API token\n"));
  EXPECT_THAT(outcome.err, HasSubstr("hint: pass an API token with --token"));

  // The token may come from the environment (A3D_SERVER / A3D_TOKEN) instead of flags.
  env_["A3D_SERVER"] = server_.address();
  env_["A3D_TOKEN"] = kFakeToken;
  Outcome from_env = Run({"a3d", "whoami"});
  ASSERT_EQ(from_env.exit_code, 0) << from_env.err;
  EXPECT_THAT(from_env.out, HasSubstr("bootstrap-admin"));
  EXPECT_THAT(from_env.out, HasSubstr("role:     admin"));
}

TEST_F(ServerCommandsTest, UnreachableServerNamesTheAddress) {
  // A port that was just free: the fake shut down, nothing listens there now.
  auto other_state = std::make_shared<FakeA3dState>();
  std::string address;
  {
    FakeA3dServer closed(other_state);
    address = closed.address();
  }
  Outcome outcome = Run({"a3d", "--server", address, "--token", "t", "study", "list"});
  EXPECT_EQ(outcome.exit_code, 1);
  EXPECT_THAT(outcome.err, HasSubstr("a3d study list: error: "));
  EXPECT_THAT(outcome.err, HasSubstr("no answer from the server at " + address));
}

TEST_F(ServerCommandsTest, UploadScanSendsTheFolderAsAVerifiedTree) {
  AddStudy("shop-a");
  a3d::testing::TempDir dir;
  const fs::path scan = dir / "scan_01";
  a3d::testing::WriteTextFile(scan / "rgb.txt", "0.0 rgb/0.png\n");
  a3d::testing::WriteTextFile(scan / "rgb" / "0.png", std::string(20000, 'c'));
  a3d::testing::WriteTextFile(scan / "depth" / "0.png", std::string(9000, 'd'));
  a3d::testing::WriteTextFile(scan / ".DS_Store", "hidden files stay home");

  Outcome outcome = A3d({"upload", "scan", "--study", "1", scan.string()});
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_THAT(outcome.out, HasSubstr("scan 1 'scan_01' uploaded to study 1"));
  EXPECT_THAT(outcome.out, HasSubstr("ingest job 101 queued; follow it with: a3d job watch 101"));
  // Not a TTY: whole lines, ending at 100%.
  EXPECT_THAT(outcome.err, HasSubstr("] 100% uploading " + scan.string()));
  EXPECT_THAT(outcome.err, Not(HasSubstr("\r")));

  std::lock_guard lock(state_->mutex);
  ASSERT_EQ(state_->scans.size(), 1u);
  const pb::BlobRef tree_ref = state_->scans[0].tree();
  EXPECT_EQ(tree_ref.media_type(), rpc::kTreeMediaType);
  ASSERT_TRUE(state_->blobs.count(tree_ref.sha256()));
  absl::StatusOr<pb::FileTree> tree = rpc::ParseTree(state_->blobs[tree_ref.sha256()]);
  ASSERT_TRUE(tree.ok()) << tree.status();
  ASSERT_EQ(tree->entries_size(), 3);  // .DS_Store skipped
  EXPECT_EQ(tree->entries(0).path(), "depth/0.png");
  EXPECT_EQ(tree->entries(1).path(), "rgb.txt");
  EXPECT_EQ(tree->entries(2).path(), "rgb/0.png");
  for (const pb::TreeEntry& entry : tree->entries()) {
    const std::string expected = a3d::testing::ReadTextFile(scan / entry.path());
    EXPECT_EQ(state_->blobs[entry.blob().sha256()], expected) << entry.path();
  }
}

TEST_F(ServerCommandsTest, UploadScanChecksTheStudyFirst) {
  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir / "scan" / "rgb.txt", "x");
  Outcome outcome = A3d({"upload", "scan", "--study", "9", (dir / "scan").string()});
  EXPECT_EQ(outcome.exit_code, 1);
  EXPECT_EQ(outcome.err, "a3d upload scan: error: study 9 not found\n");
  std::lock_guard lock(state_->mutex);
  EXPECT_TRUE(state_->uploads.empty());

  Outcome no_folder = A3d({"upload", "scan", "--study", "9", (dir / "absent").string()});
  EXPECT_EQ(no_folder.exit_code, 1);
  EXPECT_THAT(no_folder.err, HasSubstr((dir / "absent").string() + ": no such scan folder"));
}

TEST_F(ServerCommandsTest, UploadRecordingConvertsADeviceExportAndAddsTheParticipant) {
  AddStudy("shop-a");
  a3d::testing::TempDir dir;
  const fs::path export_dir = dir / "cloud_export";
  // A minimal Pupil Cloud export (core/importers/pupil_cloud_csv_test.cc has the layout).
  std::string gaze =
      "section id,recording id,timestamp [ns],gaze x [px],gaze y [px],worn,fixation id,blink id,azimuth [deg],"
      "elevation [deg]\n";
  for (int i = 0; i < 10; ++i) gaze += fmt::format("s,r,{},{},{},1,,,0,0\n", 1000 + 5'000'000 * i, 800 + i, 600 - i);
  a3d::testing::WriteTextFile(export_dir / "gaze.csv", gaze);
  a3d::testing::WriteTextFile(export_dir / "world_timestamps.csv",
                              "section id,recording id,timestamp [ns]\ns,r,0\ns,r,33333333\ns,r,66666666\n");
  a3d::testing::WriteTextFile(export_dir / "scene_camera.json",
                              R"({"camera_matrix": [[888.41, 0.0, 805.10], [0.0, 888.36, 618.64], [0.0, 0.0, 1.0]],
                                  "dist_coefs": [[-0.1302, 0.1085, 0.0001, -0.0002, 0.0000, 0.1697, 0.0522, 0.0249]]})");

  Outcome outcome = A3d({"upload", "recording", "--study", "1", "--participant", "P01", export_dir.string()});
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_THAT(outcome.err, HasSubstr("converting " + export_dir.string() + " (pupil_cloud)"));
  EXPECT_THAT(outcome.err, HasSubstr("added participant 1 'P01' to study 1"));
  EXPECT_THAT(outcome.out, HasSubstr("recording 1 'cloud_export' of participant P01 uploaded to study 1"));
  EXPECT_THAT(outcome.out, HasSubstr("ingest job 201 queued"));
  {
    std::lock_guard lock(state_->mutex);
    ASSERT_EQ(state_->recordings.size(), 1u);
    EXPECT_EQ(state_->recordings[0].participant_id().value(), 1);
    absl::StatusOr<pb::FileTree> tree = rpc::ParseTree(state_->blobs[state_->recordings[0].tree().sha256()]);
    ASSERT_TRUE(tree.ok()) << tree.status();
    std::vector<std::string> paths;
    for (const pb::TreeEntry& entry : tree->entries()) paths.push_back(entry.path());
    EXPECT_THAT(paths, ::testing::Contains("recording.json"));  // the neutral format, not the export
    EXPECT_THAT(paths, ::testing::Contains("gaze.csv"));
    EXPECT_THAT(paths, Not(::testing::Contains("world_timestamps.csv")));
  }

  // A second upload for the same participant finds it instead of adding another.
  Outcome again = A3d({"upload", "recording", "--study", "1", "--participant", "P01", export_dir.string(), "--name", "take2"});
  ASSERT_EQ(again.exit_code, 0) << again.err;
  EXPECT_THAT(again.err, Not(HasSubstr("added participant")));
  std::lock_guard lock(state_->mutex);
  EXPECT_EQ(state_->participants.size(), 1u);
  EXPECT_EQ(state_->recordings.at(1).name(), "take2");
}

TEST_F(ServerCommandsTest, JobWatchEndsWithExitZeroWhenTheJobSucceeds) {
  {
    std::lock_guard lock(state_->mutex);
    state_->watch_scripts[7] = {Job(7, pb::JOB_STATE_QUEUED, 0, ""), Job(7, pb::JOB_STATE_LEASED, 0.25, "decoding video"),
                                Job(7, pb::JOB_STATE_LEASED, 0.52, "decoding video"),
                                Job(7, pb::JOB_STATE_LEASED, 0.52, "decoding video"),  // no visible change
                                Job(7, pb::JOB_STATE_SUCCEEDED, 0.9, "")};
  }
  Outcome outcome = A3d({"job", "watch", "7"});
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_EQ(outcome.err,
            "[                              ]   0% queued, waiting for a worker\n"
            "[#######                       ]  25% decoding video\n"
            "[###############               ]  52% decoding video\n"
            "[##############################] 100% succeeded\n");
  EXPECT_THAT(outcome.out, HasSubstr("job 7 (ingest, scan 3) succeeded"));
}

TEST_F(ServerCommandsTest, JobWatchRedrawsInPlaceOnATty) {
  {
    std::lock_guard lock(state_->mutex);
    state_->watch_scripts[7] = {Job(7, pb::JOB_STATE_LEASED, 0.5, "decoding video"), Job(7, pb::JOB_STATE_SUCCEEDED, 1, "")};
  }
  Outcome outcome = A3d({"job", "watch", "7"}, /*tty=*/true);
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_EQ(outcome.err,
            "\r[###############               ]  50% decoding video\033[K"
            "\r[##############################] 100% succeeded\033[K\n");
}

TEST_F(ServerCommandsTest, JobWatchExitsOneWithTheErrorWhenTheJobFails) {
  pb::Job failed = Job(8, pb::JOB_STATE_FAILED, 0.4, "checking timestamps");
  failed.set_last_error("gaze.csv line 12: timestamp_ns goes backwards");
  {
    std::lock_guard lock(state_->mutex);
    state_->watch_scripts[8] = {Job(8, pb::JOB_STATE_LEASED, 0.4, "checking timestamps"), failed};
  }
  Outcome outcome = A3d({"job", "watch", "8"});
  EXPECT_EQ(outcome.exit_code, 1);
  EXPECT_THAT(outcome.err, HasSubstr("]  40% failed\n"));
  EXPECT_THAT(outcome.err, HasSubstr("a3d job watch: error: job 8 (ingest, scan 3) failed after 1 attempt(s): "
                                     "gaze.csv line 12: timestamp_ns goes backwards\n"));
  EXPECT_EQ(outcome.out, "");

  pb::Job cancelled = Job(9, pb::JOB_STATE_CANCELLED, 0.1, "");
  {
    std::lock_guard lock(state_->mutex);
    state_->watch_scripts[9] = {cancelled};
  }
  Outcome cancelled_outcome = A3d({"job", "watch", "9"});
  EXPECT_EQ(cancelled_outcome.exit_code, 1);
  EXPECT_THAT(cancelled_outcome.err, HasSubstr("a3d job watch: error: job 9 (ingest, scan 3) was cancelled\n"));

  Outcome unknown = A3d({"job", "watch", "99"});
  EXPECT_EQ(unknown.exit_code, 1);
  EXPECT_EQ(unknown.err, "a3d job watch: error: job 99 not found\n");
}

TEST_F(ServerCommandsTest, JobSubmitSendsSubjectDependenciesAndParameters) {
  Outcome outcome = A3d({"job", "submit", "localize", "--recording", "4", "--after", "12", "--after", "13", "--param",
                         "max_error_px=4.5", "--param", "method=pnp"});
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_THAT(outcome.out, HasSubstr("submitted job 51 (localize, recording 4): queued"));
  std::lock_guard lock(state_->mutex);
  ASSERT_EQ(state_->submitted.size(), 1u);
  const pb::SubmitJobRequest& request = state_->submitted[0];
  EXPECT_EQ(request.subject().recording_id().value(), 4);
  ASSERT_EQ(request.depends_on_size(), 2);
  EXPECT_EQ(request.depends_on(1).value(), 13);
  EXPECT_DOUBLE_EQ(request.parameters().fields().at("max_error_px").number_value(), 4.5);
  EXPECT_EQ(request.parameters().fields().at("method").string_value(), "pnp");
}

TEST_F(ServerCommandsTest, JobListFiltersAndJobShowEndsWithTheSummary) {
  const pb::BlobRef summary_blob = state_->AddBlob("{}", "application/json");  // takes the mutex itself
  {
    std::lock_guard lock(state_->mutex);
    pb::Job ok = Job(1, pb::JOB_STATE_SUCCEEDED, 1.0, "done");
    ok.mutable_study_id()->set_value(1);
    (*ok.mutable_result_summary()->mutable_fields())["frames"].set_number_value(211);
    (*ok.mutable_outputs())["summary"] = summary_blob;
    pb::Job bad = Job(2, pb::JOB_STATE_FAILED, 0.3, "reading gaze");
    bad.mutable_study_id()->set_value(1);
    bad.set_last_error("gaze.csv line 3: x_px is NaN on a valid sample");
    pb::Job other = Job(3, pb::JOB_STATE_QUEUED, 0, "");
    other.mutable_study_id()->set_value(2);
    state_->jobs = {ok, bad, other};
  }
  Outcome failed = A3d({"job", "list", "--study", "1", "--state", "failed"});
  ASSERT_EQ(failed.exit_code, 0) << failed.err;
  EXPECT_EQ(failed.out,
            "ID  STUDY  TYPE    SUBJECT  STATE   PROGRESS  ATTEMPTS  UPDATED  MESSAGE\n"
            " 2      1  ingest  scan 3   failed       30%       1/3  -        gaze.csv line 3: x_px is NaN on a valid sample\n");
  Outcome none = A3d({"job", "list", "--study", "2", "--state", "failed"});
  EXPECT_EQ(none.out, "no jobs failed in study 2\n");

  Outcome show = A3d({"job", "show", "1"});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_THAT(show.out, HasSubstr("state:       succeeded\n"));
  EXPECT_THAT(show.out, HasSubstr("outputs:     summary " + Sha256Hex("{}").substr(0, 12) + " (2 B)\n"));
  EXPECT_THAT(show.out, HasSubstr("result summary:\n{\n \"frames\": 211\n}\n"));
  EXPECT_TRUE(show.out.size() > 2 && show.out.substr(show.out.size() - 2) == "}\n") << show.out;
}

TEST_F(ServerCommandsTest, UsageMistakesExitTwo) {
  const std::vector<std::vector<std::string>> kMistakes = {
      {"job", "submit", "ingest"},                                   // no subject
      {"job", "submit", "ingest", "--scan", "1", "--recording", "2"},  // two subjects
      {"job", "submit", "ingest", "--scan", "1", "--param", "novalue"},
      {"job", "list", "--state", "running"},
      {"token", "create", "tablet", "--role", "root"},
      {"study"},                                                       // noun without verb
      {"study", "show", "x"},
      {"nonsense"},
  };
  for (const auto& args : kMistakes) {
    Outcome outcome = A3d(args);
    EXPECT_EQ(outcome.exit_code, 2) << args[0] << " " << (args.size() > 1 ? args[1] : "") << ": " << outcome.err;
  }
  // The messages say what is wrong and where to look.
  EXPECT_EQ(A3d({"nonsense"}).err, "a3d: error: unknown command 'nonsense'\n  (a3d --help lists the commands and options)\n");
  Outcome retired = A3d({"roi", "add", "--study", "1", "shelf"});
  EXPECT_EQ(retired.exit_code, 2);
  EXPECT_EQ(retired.err,
            "a3d: error: unknown command 'roi'\n"
            "  (a3d roi was removed; define ROIs with: a3d roi-definitions upload --study ID FILE.json)\n");
  EXPECT_EQ(A3d({"job", "watch", "x"}).err,
            "a3d job watch: error: ID: want a positive integer, got 'x'\n  (a3d job watch --help shows the options)\n");
  EXPECT_THAT(A3d({"job", "submit", "ingest"}).err,
              HasSubstr("a3d job submit: error: give exactly one of --scan ID, --recording ID, --study ID"));
  std::lock_guard lock(state_->mutex);
  EXPECT_TRUE(state_->submitted.empty());
}

TEST_F(ServerCommandsTest, StatsSaysClearlyWhenThereAreNoneAndPrintsATable) {
  AddStudy("shop-a");
  Outcome empty = A3d({"stats", "--study", "1"});
  ASSERT_EQ(empty.exit_code, 0) << empty.err;
  EXPECT_EQ(empty.out, "no AOI statistics yet: no analytics job has produced any in study 1\n");

  {
    std::lock_guard lock(state_->mutex);
    pb::Roi* roi = state_->roi_definitions[1].add_rois();
    roi->mutable_id()->set_value(3);
    roi->set_name("cereal_a");
    state_->statistics.add_source_jobs()->set_value(40);
    for (const char* participant : {"P01", "P02"}) {
      pb::AoiStatistic* row = state_->statistics.add_statistics();
      row->set_roi("3");
      row->set_participant(participant);
      row->set_fixation_count(participant[2] == '1' ? 12 : 3);
      row->set_dwell_count(2);
      row->set_total_dwell_ms(1530.25);
      row->set_has_first_fixation(participant[2] == '1');
      row->set_first_fixation_ms(812.5);
    }
  }
  Outcome table = A3d({"stats", "--study", "1"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_EQ(table.out,
            "ROI           PARTICIPANT  FIXATIONS  DWELLS  TOTAL DWELL MS  FIRST FIXATION MS\n"
            "3 (cereal_a)  P01                 12       2          1530.2              812.5\n"
            "3 (cereal_a)  P02                  3       2          1530.2                  -\n");
  // --roi takes a name too; --participant filters on the server.
  Outcome filtered = A3d({"stats", "--study", "1", "--roi", "cereal_a", "--participant", "P02"});
  ASSERT_EQ(filtered.exit_code, 0) << filtered.err;
  EXPECT_THAT(filtered.out, HasSubstr("P02"));
  EXPECT_THAT(filtered.out, Not(HasSubstr("P01")));
}

TEST_F(ServerCommandsTest, ResultFetchDownloadsAFolderResult) {
  AddStudy("shop-a");
  a3d::testing::TempDir dir;
  const fs::path source = dir / "thumbs";
  a3d::testing::WriteTextFile(source / "a.txt", "first");
  a3d::testing::WriteTextFile(source / "sub" / "b.txt", std::string(10000, 'b'));
  // Store the folder as a tree, as a worker's output would be.
  pb::FileTree tree;
  for (const char* path : {"a.txt", "sub/b.txt"}) {
    pb::TreeEntry* entry = tree.add_entries();
    entry->set_path(path);
    *entry->mutable_blob() = state_->AddBlob(a3d::testing::ReadTextFile(source / path), "text/plain");
  }
  const pb::BlobRef tree_ref = state_->AddBlob(rpc::TreeToJson(tree), rpc::kTreeMediaType);
  {
    std::lock_guard lock(state_->mutex);
    pb::Result result;
    result.mutable_id()->set_value(5);
    result.mutable_study_id()->set_value(1);
    result.mutable_job_id()->set_value(101);
    result.set_kind("thumbnail");
    *result.mutable_blob() = tree_ref;
    state_->results.push_back(result);
  }
  Outcome list = A3d({"result", "list", "--study", "1"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_THAT(list.out, HasSubstr("thumbnail"));
  EXPECT_THAT(list.out, HasSubstr(tree_ref.sha256().substr(0, 12)));

  // Without --study the result is searched for in every study.
  Outcome fetch = A3d({"result", "fetch", "5", "--out", (dir / "fetched").string()});
  ASSERT_EQ(fetch.exit_code, 0) << fetch.err;
  EXPECT_THAT(fetch.out, HasSubstr("wrote result 5 (thumbnail, job 101) to " + (dir / "fetched").string() + " (folder)"));
  EXPECT_EQ(a3d::testing::ReadTextFile(dir / "fetched" / "a.txt"), "first");
  EXPECT_EQ(a3d::testing::ReadTextFile(dir / "fetched" / "sub" / "b.txt"), std::string(10000, 'b'));

  Outcome missing = A3d({"result", "fetch", "6", "--study", "1", "--out", (dir / "x").string()});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_EQ(missing.err, "a3d result fetch: error: result 6 not found in study 1\n");

  // `blob get` fetches one blob by checksum.
  const std::string sha = tree.entries(0).blob().sha256();
  Outcome blob = A3d({"blob", "get", sha, "--out", (dir / "a_copy.txt").string()});
  ASSERT_EQ(blob.exit_code, 0) << blob.err;
  EXPECT_EQ(a3d::testing::ReadTextFile(dir / "a_copy.txt"), "first");
}

TEST_F(ServerCommandsTest, TokenCreatePrintsTheSecretOnce) {
  Outcome outcome = A3d({"token", "create", "tablet-1", "--role", "capture", "--study", "1", "--study", "2"});
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_EQ(outcome.out, "created token 2 'tablet-1': role capture, studies 1,2\nsecret: a3d_generated_secret\n");
  EXPECT_THAT(outcome.err, HasSubstr("shown only now"));
  std::lock_guard lock(state_->mutex);
  ASSERT_EQ(state_->token_requests.size(), 1u);
  EXPECT_EQ(state_->token_requests[0].role(), pb::ROLE_CAPTURE);
  EXPECT_EQ(state_->token_requests[0].study_ids_size(), 2);
}

TEST_F(ServerCommandsTest, HelpGroupsLocalAndServerCommands) {
  Outcome help = Run({"a3d", "--help"});
  EXPECT_EQ(help.exit_code, 0);
  EXPECT_THAT(help.out, HasSubstr("Local commands"));
  EXPECT_THAT(help.out, HasSubstr("Server commands"));
  EXPECT_THAT(help.out, HasSubstr("inspect"));
  EXPECT_THAT(help.out, HasSubstr("upload"));
  EXPECT_THAT(help.out, HasSubstr("--server"));
  EXPECT_THAT(help.out, HasSubstr("A3D_TOKEN_FILE"));
  // A noun without its verb shows the noun's verbs.
  Outcome no_verb = Run({"a3d", "study"});
  EXPECT_EQ(no_verb.exit_code, 2);
  EXPECT_THAT(no_verb.err, HasSubstr("a3d study: which one? (a verb is required)"));
  EXPECT_THAT(no_verb.err, HasSubstr("create"));
  EXPECT_THAT(no_verb.err, HasSubstr("show"));
  Outcome job_help = Run({"a3d", "job", "--help"});
  EXPECT_EQ(job_help.exit_code, 0);
  EXPECT_THAT(job_help.out, HasSubstr("watch"));
  EXPECT_THAT(job_help.out, HasSubstr("cancel"));
}

// ---------------------------------------------------------------------------- ROIs (issue 8)

TEST_F(ServerCommandsTest, RoiDefinitionsUploadSendsTheJsonAndItsImagesAsOneFolder) {
  AddStudy("shop-a");
  a3d::testing::TempDir dir;
  const std::string json =
      R"({"rois": [{"id": 1, "name": "Suzanne", "parts": [{"part": 0, "image": "img/front.png"}, {"part": 1, "image": "side.png"}]},
                   {"id": 2, "name": "Suzanne-variant", "parts": [{"part": 0, "image": "side.png"}]}]})";
  a3d::testing::WriteTextFile(dir / "shelf.json", json);
  fs::create_directories(dir / "img");
  a3d::testing::WriteTextFile(dir / "img" / "front.png", "front image bytes");
  a3d::testing::WriteTextFile(dir / "side.png", "side image bytes");
  a3d::testing::WriteTextFile(dir / "unrelated.bin", "not named by the JSON");
  Outcome outcome = A3d({"roi-definitions", "upload", "--study", "1", (dir / "shelf.json").string()});
  ASSERT_EQ(outcome.exit_code, 0) << outcome.err;
  EXPECT_THAT(outcome.out, HasSubstr("stored 2 ROI definitions (2 images) in study 1\n"));
  EXPECT_THAT(outcome.out, HasSubstr("Suzanne-variant"));
  std::lock_guard lock(state_->mutex);
  ASSERT_EQ(state_->roi_definitions.count(1), 1u);
  const pb::RoiDefinitions& stored = state_->roi_definitions[1];
  auto tree = rpc::ParseTree(state_->blobs[stored.folder().sha256()]);
  ASSERT_TRUE(tree.ok()) << tree.status();
  std::vector<std::string> paths;
  for (const pb::TreeEntry& entry : tree->entries()) paths.push_back(entry.path());
  EXPECT_EQ(paths, (std::vector<std::string>{"img/front.png", "roi_definitions.json", "side.png"}))
      << "the JSON under its canonical name, the images at the paths it names, nothing else";
  EXPECT_EQ(state_->blobs[tree->entries(1).blob().sha256()], json);
  EXPECT_EQ(tree->entries(0).blob().sha256(), Sha256Hex("front image bytes"));
  EXPECT_EQ(stored.rois(0).parts(1).blob().sha256(), Sha256Hex("side image bytes"));
}

TEST_F(ServerCommandsTest, RoiDefinitionsUploadNamesAMissingImageAndSendsNothing) {
  AddStudy("shop-a");
  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir / "defs.json",
                              R"({"rois": [{"id": 1, "name": "a", "parts": [{"part": 0, "image": "gone.png"}]}]})");
  Outcome outcome = A3d({"roi-definitions", "upload", "--study", "1", (dir / "defs.json").string()});
  EXPECT_EQ(outcome.exit_code, 1);
  EXPECT_THAT(outcome.err, HasSubstr("a3d roi-definitions upload: error: "));
  EXPECT_THAT(outcome.err, HasSubstr("image 'gone.png'"));
  EXPECT_THAT(outcome.err, HasSubstr("does not exist"));
  std::lock_guard lock(state_->mutex);
  EXPECT_TRUE(state_->roi_definitions.empty());
  EXPECT_TRUE(state_->uploads.empty());
}

TEST_F(ServerCommandsTest, RoiDefinitionsListAndDeleteOneOrAll) {
  AddStudy("shop-a");
  Outcome empty = A3d({"roi-definitions", "list", "--study", "1"});
  ASSERT_EQ(empty.exit_code, 0) << empty.err;
  EXPECT_EQ(empty.out, "no ROI definitions in study 1 (upload them: a3d roi-definitions upload --study 1 FILE.json)\n");
  {
    std::lock_guard lock(state_->mutex);
    pb::RoiDefinitions& definitions = state_->roi_definitions[1];
    definitions.mutable_study_id()->set_value(1);
    for (int id : {1, 2}) {
      pb::Roi* roi = definitions.add_rois();
      roi->mutable_id()->set_value(id);
      roi->set_name(id == 1 ? "Suzanne" : "Suzanne-variant");
      pb::RoiPart* part = roi->add_parts();
      part->set_image(id == 1 ? "front.png" : "variant.png");
      part->set_width(640);
      part->set_height(480);
    }
  }
  Outcome table = A3d({"roi-definitions", "list", "--study", "1"});
  ASSERT_EQ(table.exit_code, 0) << table.err;
  EXPECT_EQ(table.out,
            "ID  NAME             PARTS  IMAGES\n"
            " 1  Suzanne              1  0: front.png (640x480)\n"
            " 2  Suzanne-variant      1  0: variant.png (640x480)\n");
  for (const std::vector<std::string>& args :
       {std::vector<std::string>{"roi-definitions", "delete", "--study", "1"},
        std::vector<std::string>{"roi-definitions", "delete", "--study", "1", "2", "--all"}}) {
    Outcome usage = A3d(args);
    EXPECT_EQ(usage.exit_code, 2);
    EXPECT_THAT(usage.err, HasSubstr("give exactly one of ROI_ID or --all"));
  }
  Outcome one = A3d({"roi-definitions", "delete", "--study", "1", "2"});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_EQ(one.out, "deleted ROI definition 2 of study 1; 1 left\n");
  Outcome missing = A3d({"roi-definitions", "delete", "--study", "1", "2"});
  EXPECT_EQ(missing.exit_code, 1);
  EXPECT_THAT(missing.err, HasSubstr("no ROI definition with id 2"));
  Outcome all = A3d({"roi-definitions", "delete", "--study", "1", "--all"});
  ASSERT_EQ(all.exit_code, 0) << all.err;
  std::lock_guard lock(state_->mutex);
  EXPECT_FALSE(state_->roi_definitions.count(1));
}

TEST_F(ServerCommandsTest, RoisListReplaceAndDeleteOnAModel) {
  AddStudy("shop-a");
  {
    std::lock_guard lock(state_->mutex);
    pb::ModelRois& rois = state_->model_rois[4];
    rois.mutable_model_id()->set_value(4);
    rois.mutable_study_id()->set_value(1);
    rois.mutable_scan_id()->set_value(3);
    rois.set_source(pb::ROI_SOURCE_AUTO);
    rois.mutable_job_id()->set_value(12);
    for (int id : {1, 2}) {
      pb::ModelRoi* roi = rois.add_rois();
      roi->mutable_id()->set_value(id);
      roi->set_name(id == 1 ? "Suzanne" : "Suzanne-variant");
      roi->set_faces(id * 100);
      roi->set_area_m2(0.0125 * id);
      for (double c : {1.0, 2.0, 0.5}) roi->add_centroid_m(c * id);
      roi->add_components()->set_faces(id * 100);
    }
  }
  Outcome list = A3d({"rois", "list", "--model", "4"});
  ASSERT_EQ(list.exit_code, 0) << list.err;
  EXPECT_EQ(list.out,
            "model 4 (scan 3): 2 ROIs, source auto (job 12), no labelled mesh\n"
            "ID  NAME             FACES  AREA M2  CENTROID M         COMPONENTS\n"
            " 1  Suzanne            100   0.0125  1.000 2.000 0.500           1\n"
            " 2  Suzanne-variant    200   0.0250  2.000 4.000 1.000           1\n");
  EXPECT_EQ(A3d({"rois", "list", "--model", "5"}).err, "a3d rois list: error: model 5 does not exist\n");

  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir / "roi_faces.csv", "face_id,roi_id\n1,1\n");
  a3d::testing::WriteTextFile(dir / "rois.json", R"({"rois": []})");
  Outcome replace = A3d({"rois", "replace", "--model", "4", "--faces", (dir / "roi_faces.csv").string(), "--rois",
                         (dir / "rois.json").string()});
  ASSERT_EQ(replace.exit_code, 0) << replace.err;
  EXPECT_THAT(replace.out, HasSubstr("source manual"));
  {
    std::lock_guard lock(state_->mutex);
    EXPECT_EQ(state_->last_replace.roi_faces().sha256(), Sha256Hex("face_id,roi_id\n1,1\n"));
    EXPECT_EQ(state_->last_replace.rois().sha256(), Sha256Hex(R"({"rois": []})"));
    EXPECT_TRUE(state_->last_replace.mesh_rois().sha256().empty());
  }
  EXPECT_EQ(A3d({"rois", "replace", "--model", "4", "--rois", (dir / "rois.json").string()}).exit_code, 2)
      << "--faces is required";

  a3d::testing::WriteTextFile(dir / "rois3d.json", R"({"rois": [{"id": 1, "faces": [3, 4]}]})");
  Outcome manual = A3d({"rois", "manual-upload", "--model", "4", (dir / "rois3d.json").string()});
  ASSERT_EQ(manual.exit_code, 0) << manual.err;
  EXPECT_THAT(manual.out, HasSubstr("manual 3D ROIs: 1 (applied by project-rois)\n"));
  {
    std::lock_guard lock(state_->mutex);
    EXPECT_EQ(state_->model_rois[4].manual_rois3d().sha256(), Sha256Hex(R"({"rois": [{"id": 1, "faces": [3, 4]}]})"));
  }
  Outcome manual_gone = A3d({"rois", "manual-delete", "--model", "4"});
  ASSERT_EQ(manual_gone.exit_code, 0) << manual_gone.err;
  EXPECT_EQ(manual_gone.out, "deleted the manual 3D ROIs of model 4\n");

  Outcome one = A3d({"rois", "delete", "--model", "4", "1"});
  ASSERT_EQ(one.exit_code, 0) << one.err;
  EXPECT_THAT(one.out, HasSubstr("deleted ROI 1 of model 4; 1 left"));
  Outcome all = A3d({"rois", "delete", "--model", "4", "--all"});
  ASSERT_EQ(all.exit_code, 0) << all.err;
  EXPECT_EQ(all.out, "deleted every ROI of model 4\n");
  std::lock_guard lock(state_->mutex);
  EXPECT_EQ(state_->model_rois[4].rois_size(), 0);
}

TEST_F(ServerCommandsTest, RoiPolygonsUploadShowAndDelete) {
  AddStudy("shop-a");
  {
    std::lock_guard lock(state_->mutex);
    pb::Scan scan;
    scan.mutable_id()->set_value(3);
    scan.mutable_study_id()->set_value(1);
    state_->scans.push_back(scan);
  }
  a3d::testing::TempDir dir;
  const std::string csv = "frame_index,timestamp_ns,roi_id,polygon_px\n0,1000,1,\"1 1 5 1 5 5\"\n4,5000,1,\"1 1 5 1 5 5\"\n";
  a3d::testing::WriteTextFile(dir / "manual.csv", csv);
  Outcome upload = A3d({"roi-polygons", "upload", "--scan", "3", (dir / "manual.csv").string()});
  ASSERT_EQ(upload.exit_code, 0) << upload.err;
  EXPECT_THAT(upload.out, HasSubstr("polygons:  2\n"));
  {
    std::lock_guard lock(state_->mutex);
    ASSERT_EQ(state_->scan_polygons.count(3), 1u);
    EXPECT_EQ(state_->scan_polygons[3].csv().sha256(), Sha256Hex(csv));
    EXPECT_EQ(state_->blobs[Sha256Hex(csv)], csv);
  }
  EXPECT_EQ(A3d({"roi-polygons", "upload", "--scan", "9", (dir / "manual.csv").string()}).exit_code, 1) << "no scan 9";
  Outcome show = A3d({"roi-polygons", "show", "--scan", "3", "--json"});
  ASSERT_EQ(show.exit_code, 0) << show.err;
  EXPECT_THAT(show.out, HasSubstr("\"polygons\": \"2\""));
  Outcome removed = A3d({"roi-polygons", "delete", "--scan", "3"});
  ASSERT_EQ(removed.exit_code, 0) << removed.err;
  EXPECT_EQ(removed.out, "deleted the 2 manual ROI polygons of scan 3\n");
  EXPECT_EQ(A3d({"roi-polygons", "show", "--scan", "3"}).exit_code, 1);
}

}  // namespace
}  // namespace a3d::client
