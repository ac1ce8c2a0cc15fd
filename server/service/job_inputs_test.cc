// Inputs a job takes from other jobs' results, resolved when it is leased (job_inputs.cc):
// build-model, fuse-mesh, localize-recording and map-gaze submitted at once, each after the
// one before, get the model, the poses, the mesh and the trajectory their dependencies
// made; a job whose input does not exist fails at lease time saying what to run, and its
// dependents fail with it.
#include <filesystem>

#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "server/service/service.h"
#include "server/service/service_testing.h"
#include "tests/support/test_support.h"

namespace a3d::server {
namespace {

using ::testing::HasSubstr;

class JobInputsTest : public StudyServiceTest {
 protected:
  pb::Job Submit(const std::string& type, int64_t scan, int64_t recording, std::vector<int64_t> after = {}) {
    pb::SubmitJobRequest request;
    request.set_type(type);
    if (scan != 0) request.mutable_subject()->mutable_scan_id()->set_value(scan);
    if (recording != 0) request.mutable_subject()->mutable_recording_id()->set_value(recording);
    for (int64_t id : after) request.add_depends_on()->set_value(id);
    auto job = service_->SubmitJob(admin_, request);
    EXPECT_TRUE(job.ok()) << job.status();
    return job.ok() ? *job : pb::Job();
  }


  // Leases and completes the two ingest jobs the scan and the recording queued.
  void IngestAll() {
    for (int i = 0; i < 2; ++i) {
      const auto lease = Lease();
      ASSERT_TRUE(lease.has_value());
      ASSERT_EQ(lease->job().type(), "ingest");
      Succeed(*lease, {});
    }
  }

  pb::Job Get(int64_t id) {
    pb::GetJobRequest request;
    request.mutable_id()->set_value(id);
    auto job = service_->GetJob(admin_, request);
    EXPECT_TRUE(job.ok()) << job.status();
    return *job;
  }
};

TEST_F(JobInputsTest, AChainSubmittedAtOnceGetsEachInputWhenLeased) {
  const int64_t scan = MakeScan();
  const int64_t recording = MakeRecording();
  const pb::Job build = Submit("build-model", scan, 0);
  const pb::Job fuse = Submit("fuse-mesh", scan, 0, {build.id().value()});
  const pb::Job localize = Submit("localize-recording", 0, recording, {build.id().value()});
  const pb::Job map = Submit("map-gaze", 0, recording, {localize.id().value(), fuse.id().value()});
  // Nothing exists yet to take inputs from.
  EXPECT_FALSE(fuse.inputs().count("trajectory"));
  EXPECT_FALSE(localize.inputs().count("model"));
  EXPECT_FALSE(map.inputs().count("mesh") || map.inputs().count("trajectory"));
  IngestAll();

  auto leased = Lease();
  ASSERT_TRUE(leased.has_value());
  ASSERT_EQ(leased->job().id().value(), build.id().value());
  const pb::BlobRef model = Folder({{"model.json", "{\"model\": 1}"}});
  const pb::BlobRef model_trajectory = Blob("# model trajectory\n");
  Succeed(*leased, {{"model", model}, {"trajectory", model_trajectory}});

  leased = Lease();
  ASSERT_TRUE(leased.has_value());
  ASSERT_EQ(leased->job().id().value(), fuse.id().value());
  EXPECT_EQ(leased->job().inputs().at("trajectory").sha256(), model_trajectory.sha256());
  EXPECT_EQ(leased->job().inputs().at("tree").sha256(), Get(fuse.id().value()).inputs().at("tree").sha256());
  const pb::BlobRef mesh = Blob("ply mesh of the model");
  Succeed(*leased, {{"mesh", mesh}});

  leased = Lease();
  ASSERT_TRUE(leased.has_value());
  ASSERT_EQ(leased->job().id().value(), localize.id().value());
  EXPECT_EQ(leased->job().inputs().at("model").sha256(), model.sha256());
  EXPECT_EQ(leased->job().inputs().at("model").media_type(), rpc::kTreeMediaType) << "the worker downloads a folder";
  EXPECT_TRUE(leased->job().inputs().count("tree"));
  // What the lease resolved is kept on the job.
  EXPECT_EQ(Get(localize.id().value()).inputs().at("model").sha256(), model.sha256());
  const pb::BlobRef camera_trajectory = Blob("# localized\n");
  Succeed(*leased, {{"trajectory", camera_trajectory}});

  leased = Lease();
  ASSERT_TRUE(leased.has_value());
  ASSERT_EQ(leased->job().id().value(), map.id().value());
  EXPECT_EQ(leased->job().inputs().at("mesh").sha256(), mesh.sha256());
  EXPECT_EQ(leased->job().inputs().at("trajectory").sha256(), camera_trajectory.sha256());
  EXPECT_FALSE(leased->job().inputs().count("free_space")) << "the fuse-mesh job wrote none";

  // Submitted now, everything exists: the inputs are filled at once.
  const pb::Job again = Submit("map-gaze", 0, recording);
  EXPECT_EQ(again.inputs().at("mesh").sha256(), mesh.sha256());
  EXPECT_EQ(again.inputs().at("trajectory").sha256(), camera_trajectory.sha256());
}

// Without a dependency naming it, map-gaze takes the mesh fused with the poses of the model
// its recording was localized in (the same frame), not merely the newest mesh.
TEST_F(JobInputsTest, MapGazeTakesTheMeshOfTheModelTheRecordingWasLocalizedIn) {
  const int64_t scan_a = MakeScan();
  const int64_t scan_b = MakeScan();
  const int64_t recording = MakeRecording();
  for (int i = 0; i < 3; ++i) Succeed(*Lease(), {});  // the ingest jobs
  const pb::BlobRef model_a = Folder({{"model.json", "{\"scan\": \"a\"}"}}), trajectory_a = Blob("# a\n");
  const pb::BlobRef model_b = Folder({{"model.json", "{\"scan\": \"b\"}"}}), trajectory_b = Blob("# b\n");
  Submit("build-model", scan_a, 0);
  Succeed(*Lease(), {{"model", model_a}, {"trajectory", trajectory_a}});
  const pb::Job localize = Submit("localize-recording", 0, recording);
  const auto localize_lease = Lease();
  ASSERT_TRUE(localize_lease.has_value());
  EXPECT_EQ(localize_lease->job().inputs().at("model").sha256(), model_a.sha256());
  const pb::BlobRef localized = Blob("# localized in a\n");
  Succeed(*localize_lease, {{"trajectory", localized}});
  const pb::BlobRef mesh_a = Blob("mesh a"), free_space_a = Blob("free space a");
  Submit("fuse-mesh", scan_a, 0);
  Succeed(*Lease(), {{"mesh", mesh_a}, {"free_space", free_space_a}});
  // Scan b gets a model and a mesh later: newer, but another frame.
  Submit("build-model", scan_b, 0);
  Succeed(*Lease(), {{"model", model_b}, {"trajectory", trajectory_b}});
  Submit("fuse-mesh", scan_b, 0);
  Succeed(*Lease(), {{"mesh", Blob("mesh b")}, {"free_space", Blob("free space b")}});

  Submit("map-gaze", 0, recording, {localize.id().value()});
  const auto map = Lease();
  ASSERT_TRUE(map.has_value());
  EXPECT_EQ(map->job().inputs().at("mesh").sha256(), mesh_a.sha256());
  EXPECT_EQ(map->job().inputs().at("trajectory").sha256(), localized.sha256());
  // The free space of the fuse-mesh job that wrote that mesh, not the newest one.
  ASSERT_TRUE(map->job().inputs().count("free_space"));
  EXPECT_EQ(map->job().inputs().at("free_space").sha256(), free_space_a.sha256());
}

TEST_F(JobInputsTest, WithoutAModelTheJobFailsAtLeaseSayingWhatToRunAndItsDependentsFailToo) {
  const int64_t recording = MakeRecording();
  const pb::Job localize = Submit("localize-recording", 0, recording);
  const pb::Job map = Submit("map-gaze", 0, recording, {localize.id().value()});
  Succeed(*Lease(), {});  // the recording's ingest
  EXPECT_FALSE(Lease().has_value()) << "nothing can run";
  const pb::Job failed = Get(localize.id().value());
  EXPECT_EQ(failed.state(), pb::JOB_STATE_FAILED);
  EXPECT_EQ(failed.attempts(), 0) << "never leased";
  EXPECT_EQ(failed.last_error(), "no model of study " + std::to_string(study_) + ": run build-model first");
  const pb::Job dependent = Get(map.id().value());
  EXPECT_EQ(dependent.state(), pb::JOB_STATE_FAILED);
  EXPECT_THAT(dependent.last_error(), HasSubstr("run build-model first"));

  // map-gaze with nothing to map with: the trajectory is named first.
  const pb::Job lonely = Submit("map-gaze", 0, recording);
  EXPECT_FALSE(Lease().has_value());
  EXPECT_EQ(Get(lonely.id().value()).last_error(),
            "no camera trajectory of recording " + std::to_string(recording) + ": run localize-recording on it first");
}

TEST_F(JobInputsTest, SubjectsAndScanIdAreCheckedAtSubmit) {
  const int64_t scan = MakeScan();
  const int64_t recording = MakeRecording();
  pb::SubmitJobRequest request;
  request.set_type("localize-recording");
  request.mutable_subject()->mutable_scan_id()->set_value(scan);
  auto on_scan = service_->SubmitJob(admin_, request);
  EXPECT_EQ(on_scan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(on_scan.status().message()), HasSubstr("works on a recording"));
  request.mutable_subject()->mutable_recording_id()->set_value(recording);
  (*request.mutable_parameters()->mutable_fields())["scan_id"].set_number_value(999);
  auto unknown_scan = service_->SubmitJob(admin_, request);
  EXPECT_EQ(unknown_scan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(unknown_scan.status().message()), HasSubstr("scan 999 is not a scan of study"));
  // A scan that exists but has no model yet: accepted now, and at lease time it fails
  // naming that scan.
  (*request.mutable_parameters()->mutable_fields())["scan_id"].set_number_value(static_cast<double>(scan));
  auto later = service_->SubmitJob(admin_, request);
  ASSERT_TRUE(later.ok()) << later.status();
  for (int i = 0; i < 2; ++i) Succeed(*Lease(), {});
  EXPECT_FALSE(Lease().has_value());
  EXPECT_EQ(Get(later->id().value()).last_error(),
            "no model of scan " + std::to_string(scan) + ": run build-model on it first");
}

}  // namespace
}  // namespace a3d::server
