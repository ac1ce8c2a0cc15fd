#pragma once
// A test fixture for the service layer: a Service on a temporary folder with a fake clock,
// its admin and one study, and helpers that upload blobs and folders and create scans and
// recordings in that study, and lease and complete its jobs (job_inputs_test.cc,
// rois_test.cc).

#include <atomic>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "core/util/sha256.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "server/service/service.h"
#include "tests/support/test_support.h"

namespace a3d::server {

class StudyServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ServiceOptions options;
    options.data_dir = dir_.path() / "data";
    options.now_unix_ns = [this] { return now_ns_ += 1000; };
    std::string bootstrap;
    auto opened = Service::Open(options, &bootstrap);
    ASSERT_TRUE(opened.ok()) << opened.status();
    service_ = std::move(*opened);
    auto admin = service_->Authenticate(bootstrap);
    ASSERT_TRUE(admin.ok()) << admin.status();
    admin_ = *admin;
    pb::CreateStudyRequest study;
    study.set_name("shop");
    auto created = service_->CreateStudy(admin_, study);
    ASSERT_TRUE(created.ok()) << created.status();
    study_ = created->id().value();
  }

  pb::BlobRef Blob(const std::string& bytes, const std::string& media_type = "application/octet-stream") {
    pb::CreateUploadRequest create;
    create.mutable_study_id()->set_value(study_);
    create.set_size_bytes(static_cast<int64_t>(bytes.size()));
    create.set_sha256(Sha256Hex(bytes));
    create.set_media_type(media_type);
    auto upload = service_->CreateUpload(admin_, create);
    EXPECT_TRUE(upload.ok()) << upload.status();
    if (upload->state() != pb::UPLOAD_STATE_COMPLETE) {
      pb::UploadChunk chunk;
      chunk.set_upload_id(upload->upload_id());
      chunk.set_data(bytes);
      upload = service_->AppendUpload(admin_, chunk);
      EXPECT_TRUE(upload.ok()) << upload.status();
    }
    return upload->blob();
  }

  // A folder (path -> bytes; std::map keeps the paths sorted, as a FileTree must be).
  pb::BlobRef Folder(const std::map<std::string, std::string>& files) {
    pb::FileTree tree;
    for (const auto& [path, bytes] : files) {
      pb::TreeEntry* entry = tree.add_entries();
      entry->set_path(path);
      *entry->mutable_blob() = Blob(bytes);
    }
    return Blob(rpc::TreeToJson(tree), rpc::kTreeMediaType);
  }

  // A scan and a recording whose folders differ from every earlier one (uploads_).
  int64_t MakeScan() {
    pb::CreateScanRequest request;
    request.mutable_study_id()->set_value(study_);
    request.set_name("aisle");
    *request.mutable_tree() = Folder({{"rgb.txt", "# scan " + std::to_string(++uploads_) + "\n"}});
    auto scan = service_->CreateScan(admin_, request);
    EXPECT_TRUE(scan.ok()) << scan.status();
    return scan->id().value();
  }

  int64_t MakeRecording() {
    pb::CreateParticipantRequest participant;
    participant.mutable_study_id()->set_value(study_);
    participant.set_label("P" + std::to_string(++uploads_));
    auto created = service_->CreateParticipant(admin_, participant);
    EXPECT_TRUE(created.ok()) << created.status();
    pb::CreateRecordingRequest request;
    request.mutable_study_id()->set_value(study_);
    *request.mutable_participant_id() = created->id();
    *request.mutable_tree() = Folder({{"recording.json", "{\"n\": " + std::to_string(uploads_) + "}"}});
    auto recording = service_->CreateRecording(admin_, request);
    EXPECT_TRUE(recording.ok()) << recording.status();
    return recording->id().value();
  }

  // Leases the next job of any type; nullopt when none is leasable.
  std::optional<pb::LeaseJobResponse> Lease() {
    pb::LeaseJobRequest request;
    request.set_worker_id("w");
    for (const char* type : {"ingest", "build-model", "fuse-mesh", "localize-recording", "map-gaze", "detect-rois",
                             "project-rois"}) {
      request.add_job_types(type);
    }
    auto lease = service_->LeaseJob(admin_, request);
    EXPECT_TRUE(lease.ok()) << lease.status();
    if (!lease.ok() || !lease->leased()) return std::nullopt;
    return *lease;
  }

  // Completes a leased job as succeeded with `outputs`.
  pb::Job Succeed(const pb::LeaseJobResponse& lease, const std::map<std::string, pb::BlobRef>& outputs) {
    pb::CompleteJobRequest request;
    *request.mutable_id() = lease.job().id();
    request.set_lease_token(lease.lease_token());
    request.set_succeeded(true);
    for (const auto& [name, blob] : outputs) (*request.mutable_outputs())[name] = blob;
    auto job = service_->CompleteJob(admin_, request);
    EXPECT_TRUE(job.ok()) << job.status();
    return job.ok() ? *job : pb::Job();
  }

  a3d::testing::TempDir dir_;
  std::atomic<int64_t> now_ns_{1'700'000'000'000'000'000};
  std::unique_ptr<Service> service_;
  Principal admin_;
  int64_t study_ = 0;
  int uploads_ = 0;
};

}  // namespace a3d::server
