// ROIs through the service (rois.cc, docs/rois.md): a study's definitions uploaded as a folder
// and edited one ROI at a time, validated whole (ids, names, parts, decodable images) and
// never half-written; a model's 3D ROIs recorded from project-rois or uploaded, and edited;
// a scan's manual polygons; the lease-time inputs of detect-rois and project-rois, and
// map-gaze's preference for the ROI-labelled mesh.
#include <filesystem>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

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

// A small PNG whose size tells images apart.
std::string PngBytes(int width, int height) {
  cv::Mat image(height, width, CV_8UC3, cv::Scalar(20, 120, 220));
  std::vector<uchar> buffer;
  EXPECT_TRUE(cv::imencode(".png", image, buffer));
  return std::string(buffer.begin(), buffer.end());
}

constexpr char kTwoRois[] = R"({"rois": [
  {"id": 2, "name": "Suzanne-variant", "parts": [{"part": 0, "image": "variant.png"}]},
  {"id": 1, "name": "Suzanne", "parts": [{"part": 0, "image": "front.png"}, {"part": 1, "image": "side.png"}]}
]})";

class RoisTest : public StudyServiceTest {
 protected:
  std::map<std::string, std::string> TwoRoiFolder() {
    return {{"roi_definitions.json", kTwoRois},
            {"front.png", PngBytes(8, 6)},
            {"side.png", PngBytes(5, 4)},
            {"variant.png", PngBytes(7, 7)},
            {"notes.txt", "not referenced: ignored"}};
  }

  absl::StatusOr<pb::RoiDefinitions> SetDefinitions(const std::map<std::string, std::string>& files) {
    pb::SetRoiDefinitionsRequest request;
    request.mutable_study_id()->set_value(study_);
    *request.mutable_folder() = Folder(files);
    return service_->SetRoiDefinitions(admin_, request);
  }

  pb::RoiDefinitions Definitions() {
    pb::GetRoiDefinitionsRequest request;
    request.mutable_study_id()->set_value(study_);
    auto definitions = service_->GetRoiDefinitions(admin_, request);
    EXPECT_TRUE(definitions.ok()) << definitions.status();
    return *definitions;
  }

  std::string ReadBlob(const pb::BlobRef& blob) {
    pb::DownloadBlobRequest request;
    request.set_sha256(blob.sha256());
    auto reader = service_->OpenBlob(admin_, request);
    EXPECT_TRUE(reader.ok()) << reader.status();
    std::string bytes;
    while (reader.ok()) {
      auto piece = (*reader)->Read(1 << 20);
      EXPECT_TRUE(piece.ok()) << piece.status();
      if (!piece.ok() || piece->empty()) break;
      bytes += *piece;
    }
    return bytes;
  }

  absl::StatusOr<pb::Job> TrySubmit(const std::string& type, int64_t scan, int64_t recording,
                                    std::vector<int64_t> after = {}, const std::string& source = "") {
    pb::SubmitJobRequest request;
    request.set_type(type);
    if (scan != 0) request.mutable_subject()->mutable_scan_id()->set_value(scan);
    if (recording != 0) request.mutable_subject()->mutable_recording_id()->set_value(recording);
    for (int64_t id : after) request.add_depends_on()->set_value(id);
    if (!source.empty()) (*request.mutable_parameters()->mutable_fields())["polygon_source"].set_string_value(source);
    return service_->SubmitJob(admin_, request);
  }

  pb::Job Submit(const std::string& type, int64_t scan, int64_t recording, std::vector<int64_t> after = {},
                 const std::string& source = "") {
    auto job = TrySubmit(type, scan, recording, std::move(after), source);
    EXPECT_TRUE(job.ok()) << job.status();
    return job.ok() ? *job : pb::Job();
  }


  // Leases the next job, which must be `type`, and completes it with `outputs`.
  pb::LeaseJobResponse RunNext(const std::string& type, const std::map<std::string, pb::BlobRef>& outputs) {
    auto lease = Lease();
    EXPECT_TRUE(lease.has_value()) << "no " << type << " job to lease";
    if (!lease) return pb::LeaseJobResponse();
    EXPECT_EQ(lease->job().type(), type);
    Succeed(*lease, outputs);
    return *lease;
  }

  pb::Job Get(int64_t id) {
    pb::GetJobRequest request;
    request.mutable_id()->set_value(id);
    auto job = service_->GetJob(admin_, request);
    EXPECT_TRUE(job.ok()) << job.status();
    return *job;
  }

  // The study's only model after a build-model job on `scan` made it.
  int64_t MakeModel(int64_t scan, const pb::BlobRef& trajectory) {
    Submit("build-model", scan, 0);
    RunNext("build-model", {{"model", Folder({{"model.json", "{\"scan\": " + std::to_string(scan) + "}"}})},
                            {"trajectory", trajectory}});
    pb::ListModelsRequest request;
    request.mutable_study_id()->set_value(study_);
    auto models = service_->ListModels(admin_, request);
    EXPECT_TRUE(models.ok()) << models.status();
    return models->models(models->models_size() - 1).id().value();
  }

  pb::ModelRois ModelRoisOf(int64_t model) {
    pb::ListModelRoisRequest request;
    request.mutable_model_id()->set_value(model);
    auto rois = service_->ListModelRois(admin_, request);
    EXPECT_TRUE(rois.ok()) << rois.status();
    return *rois;
  }

  absl::StatusOr<pb::ModelRois> Replace(int64_t model, const std::string& faces, const std::string& rois) {
    pb::ReplaceModelRoisRequest request;
    request.mutable_model_id()->set_value(model);
    *request.mutable_roi_faces() = Blob(faces, "text/csv");
    *request.mutable_rois() = Blob(rois, "application/json");
    return service_->ReplaceModelRois(admin_, request);
  }

  absl::StatusOr<pb::ScanRoiPolygons> SetPolygons(int64_t scan, const std::string& csv) {
    pb::SetScanRoiPolygonsRequest request;
    request.mutable_scan_id()->set_value(scan);
    *request.mutable_csv() = Blob(csv, "text/csv");
    return service_->SetScanRoiPolygons(admin_, request);
  }
};

constexpr char kRoisJson[] = R"({"rois": [
  {"id": 1, "name": "Suzanne", "faces": 3, "area_m2": 0.02, "centroid_m": [1, 2, 0.5],
   "components": [{"faces": 2, "area_m2": 0.015, "centroid_m": [1, 2, 0.5]}, {"faces": 1, "area_m2": 0.005, "centroid_m": [3, 2, 0.5]}]},
  {"id": 2, "name": "Suzanne-variant", "faces": 1, "area_m2": 0.01, "centroid_m": [4, 2, 0.5], "components": []}
]})";
constexpr char kRoiFaces[] = "face_id,roi_id\n10,1\n11,1\n12,1\n40,2\n";

// ---------------------------------------------------------------------------- definitions

TEST_F(RoisTest, DefinitionsFromAFolderAreStoredWithTheirImagesAndTheFolderTheJobsGet) {
  auto stored = SetDefinitions(TwoRoiFolder());
  ASSERT_TRUE(stored.ok()) << stored.status();
  ASSERT_EQ(stored->rois_size(), 2);
  EXPECT_EQ(stored->rois(0).id().value(), 1) << "listed by id";
  EXPECT_EQ(stored->rois(0).name(), "Suzanne");
  ASSERT_EQ(stored->rois(0).parts_size(), 2);
  EXPECT_EQ(stored->rois(0).parts(1).image(), "side.png");
  EXPECT_EQ(stored->rois(0).parts(1).width(), 5);
  EXPECT_EQ(stored->rois(0).parts(1).height(), 4);
  EXPECT_EQ(stored->rois(0).parts(1).blob().sha256(), Sha256Hex(PngBytes(5, 4)));
  EXPECT_EQ(stored->rois(1).parts(0).width(), 7);

  // The folder: the definitions written by the server and the referenced images only.
  ASSERT_EQ(stored->folder().media_type(), rpc::kTreeMediaType);
  auto tree = rpc::ParseTree(ReadBlob(stored->folder()));
  ASSERT_TRUE(tree.ok()) << tree.status();
  std::vector<std::string> paths;
  for (const pb::TreeEntry& entry : tree->entries()) paths.push_back(entry.path());
  EXPECT_EQ(paths, (std::vector<std::string>{"front.png", "roi_definitions.json", "side.png", "variant.png"}));
  const std::string json = ReadBlob(stored->definitions_json());
  EXPECT_THAT(json, HasSubstr("\"name\": \"Suzanne\""));
  EXPECT_LT(json.find("\"id\": 1"), json.find("\"id\": 2")) << "ROIs by id: " << json;

  pb::GetRoiRequest get;
  get.mutable_study_id()->set_value(study_);
  get.mutable_roi_id()->set_value(2);
  auto roi = service_->GetRoi(admin_, get);
  ASSERT_TRUE(roi.ok()) << roi.status();
  EXPECT_EQ(roi->name(), "Suzanne-variant");
  get.mutable_roi_id()->set_value(9);
  EXPECT_EQ(service_->GetRoi(admin_, get).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(RoisTest, BadDefinitionsAreRefusedNamingTheRoiPartAndFileAndLeaveTheStoredOnes) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const std::string folder_before = Definitions().folder().sha256();
  struct Case {
    std::string json;
    std::string expected;
  };
  const std::vector<Case> cases = {
      {R"({"rois": [{"id": 0, "name": "a", "parts": [{"part": 0, "image": "front.png"}]}]})", "ROI 0 ('a'): the id must be a positive integer"},
      {R"({"rois": [{"id": 1, "name": "a", "parts": [{"part": 0, "image": "front.png"}]},
                    {"id": 1, "name": "b", "parts": [{"part": 0, "image": "side.png"}]}]})", "ROI 1 ('b'): id 1 is used twice"},
      {R"({"rois": [{"id": 1, "name": "", "parts": [{"part": 0, "image": "front.png"}]}]})", "ROI 1: the name is empty"},
      {R"({"rois": [{"id": 1, "name": "a", "parts": [{"part": 0, "image": "front.png"}]},
                    {"id": 2, "name": "a", "parts": [{"part": 0, "image": "side.png"}]}]})", "ROI 2 ('a'): the name 'a' is also ROI 1's"},
      {R"({"rois": [{"id": 1, "name": "a", "parts": []}]})", "ROI 1 ('a'): no parts"},
      {R"({"rois": [{"id": 1, "name": "a", "parts": [{"part": 0, "image": "front.png"}, {"part": 0, "image": "side.png"}]}]})",
       "ROI 1 ('a') part 0: part 0 is listed twice"},
      {R"({"rois": [{"id": 1, "name": "a", "parts": [{"part": 0, "image": "../front.png"}]}]})", "image '../front.png' has a '..' component"},
      {R"({"rois": [{"id": 3, "name": "a", "parts": [{"part": 1, "image": "back.png"}]}]})",
       "roi_definitions.json: ROI 3 ('a') part 1: image 'back.png' is not in the uploaded folder"},
      {R"({"rois": [{"id": 3, "name": "a", "parts": [{"part": 0, "image": "broken.png"}]}]})",
       "ROI 3 ('a') part 0: broken.png: cannot decode image"},
      {R"({"rois": [{"id": "x", "name": "a", "parts": []}]})", "roi_definitions.json: rois[0]: 'id' must be an integer"},
      {R"({"regions": []})", "an array under key 'rois'"},
      {R"({"rois": [)", "roi_definitions.json: not valid JSON"},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.json);
    std::map<std::string, std::string> files = TwoRoiFolder();
    files["roi_definitions.json"] = c.json;
    files["broken.png"] = "this is not a PNG";
    auto refused = SetDefinitions(files);
    EXPECT_EQ(refused.status().code(), absl::StatusCode::kInvalidArgument) << refused.status();
    EXPECT_THAT(std::string(refused.status().message()), HasSubstr(c.expected));
  }
  std::map<std::string, std::string> no_json = TwoRoiFolder();
  no_json.erase("roi_definitions.json");
  EXPECT_THAT(std::string(SetDefinitions(no_json).status().message()), HasSubstr("no roi_definitions.json at its root"));
  // Nothing half-written: the earlier definitions stand.
  const pb::RoiDefinitions after = Definitions();
  EXPECT_EQ(after.rois_size(), 2);
  EXPECT_EQ(after.folder().sha256(), folder_before);
}

TEST_F(RoisTest, OneRoiIsAddedReplacedAndDeletedAndTheFolderFollows) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  pb::PutRoiRequest put;
  put.mutable_study_id()->set_value(study_);
  pb::Roi* roi = put.mutable_roi();
  roi->mutable_id()->set_value(2);
  roi->set_name("Suzanne-blue");
  pb::RoiPart* part = roi->add_parts();
  part->set_part(0);
  part->set_image("blue/front.png");
  *part->mutable_blob() = Blob(PngBytes(9, 3), "image/png");
  auto replaced = service_->PutRoi(admin_, put);
  ASSERT_TRUE(replaced.ok()) << replaced.status();
  ASSERT_EQ(replaced->rois_size(), 2);
  EXPECT_EQ(replaced->rois(1).name(), "Suzanne-blue");
  EXPECT_EQ(replaced->rois(1).parts(0).width(), 9);
  auto tree = rpc::ParseTree(ReadBlob(replaced->folder()));
  ASSERT_TRUE(tree.ok());
  std::vector<std::string> paths;
  for (const pb::TreeEntry& entry : tree->entries()) paths.push_back(entry.path());
  EXPECT_EQ(paths, (std::vector<std::string>{"blue/front.png", "front.png", "roi_definitions.json", "side.png"}))
      << "variant.png left with the ROI that used it";
  EXPECT_THAT(ReadBlob(replaced->definitions_json()), HasSubstr("\"Suzanne-blue\""));

  // A new id is added; the same path with other bytes than another ROI's is refused.
  roi->mutable_id()->set_value(5);
  roi->set_name("Other");
  part->set_image("front.png");
  auto clash = service_->PutRoi(admin_, put);
  EXPECT_EQ(clash.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(clash.status().message()), HasSubstr("name the same file with different contents"));
  part->set_image("other.png");
  *part->mutable_blob() = Blob("not an image");
  auto undecodable = service_->PutRoi(admin_, put);
  EXPECT_THAT(std::string(undecodable.status().message()), HasSubstr("ROI 5 ('Other') part 0: other.png: cannot decode"));
  *part->mutable_blob() = Blob(PngBytes(4, 4));
  auto added = service_->PutRoi(admin_, put);
  ASSERT_TRUE(added.ok()) << added.status();
  EXPECT_EQ(added->rois_size(), 3);
  roi->set_name("Suzanne");  // ROI 1's name
  EXPECT_THAT(std::string(service_->PutRoi(admin_, put).status().message()), HasSubstr("the name 'Suzanne' is also ROI 1's"));

  pb::DeleteRoiRequest remove;
  remove.mutable_study_id()->set_value(study_);
  remove.mutable_roi_id()->set_value(1);
  auto deleted = service_->DeleteRoi(admin_, remove);
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  ASSERT_EQ(deleted->rois_size(), 2);
  EXPECT_EQ(deleted->rois(0).id().value(), 2);
  EXPECT_EQ(service_->DeleteRoi(admin_, remove).status().code(), absl::StatusCode::kNotFound);

  pb::DeleteRoiDefinitionsRequest clear;
  clear.mutable_study_id()->set_value(study_);
  auto cleared = service_->DeleteRoiDefinitions(admin_, clear);
  ASSERT_TRUE(cleared.ok()) << cleared.status();
  EXPECT_EQ(cleared->rois_size(), 0);
  EXPECT_FALSE(cleared->has_folder());
  EXPECT_EQ(Definitions().rois_size(), 0);
}

TEST_F(RoisTest, DefinitionsNeedAnAnalystOfTheStudyToChange) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  pb::CreateStudyRequest other;
  other.set_name("other");
  const int64_t other_study = service_->CreateStudy(admin_, other)->id().value();
  pb::CreateTokenRequest token;
  token.set_name("analyst-of-other");
  token.set_role(pb::ROLE_ANALYST);
  token.add_study_ids()->set_value(other_study);
  const Principal outsider = *service_->Authenticate(service_->CreateToken(admin_, token)->token());
  pb::DeleteRoiDefinitionsRequest clear;
  clear.mutable_study_id()->set_value(study_);
  EXPECT_EQ(service_->DeleteRoiDefinitions(outsider, clear).status().code(), absl::StatusCode::kPermissionDenied);
  pb::GetRoiDefinitionsRequest get;
  get.mutable_study_id()->set_value(study_);
  EXPECT_EQ(service_->GetRoiDefinitions(outsider, get).status().code(), absl::StatusCode::kPermissionDenied);
  EXPECT_EQ(Definitions().rois_size(), 2);
}

// ---------------------------------------------------------------------------- 3D ROIs of a model

TEST_F(RoisTest, ModelRoisAreReplacedCheckedAndDeletedOneOrAll) {
  const int64_t scan = MakeScan();
  RunNext("ingest", {});
  const int64_t model = MakeModel(scan, Blob("# model poses\n"));
  EXPECT_EQ(ModelRoisOf(model).rois_size(), 0);
  EXPECT_EQ(ModelRoisOf(model).source(), pb::ROI_SOURCE_UNSPECIFIED);

  auto replaced = Replace(model, kRoiFaces, kRoisJson);
  ASSERT_TRUE(replaced.ok()) << replaced.status();
  EXPECT_EQ(replaced->source(), pb::ROI_SOURCE_MANUAL);
  EXPECT_EQ(replaced->scan_id().value(), scan);
  ASSERT_EQ(replaced->rois_size(), 2);
  EXPECT_EQ(replaced->rois(0).faces(), 3);
  EXPECT_EQ(replaced->rois(0).components_size(), 2);
  EXPECT_DOUBLE_EQ(replaced->rois(1).centroid_m(0), 4.0);
  EXPECT_TRUE(replaced->files().count("roi_faces"));

  // Files that disagree are refused, naming what.
  EXPECT_THAT(std::string(Replace(model, "face_id,roi_id\n10,1\n11,1\n40,2\n", kRoisJson).status().message()),
              HasSubstr("rois.json: ROI 1 has faces 3 but roi_faces.csv labels 2"));
  EXPECT_THAT(std::string(Replace(model, "face_id,roi_id\n10,1\n11,1\n12,1\n40,2\n41,7\n", kRoisJson).status().message()),
              HasSubstr("roi_faces.csv labels 1 faces with ROI 7, which rois.json does not list"));
  EXPECT_THAT(std::string(Replace(model, "face_id,roi_id\n10,1\n10,1\n", kRoisJson).status().message()),
              HasSubstr("face 10 is labelled twice"));
  // With definitions, an ROI they do not have is refused.
  ASSERT_TRUE(SetDefinitions({{"roi_definitions.json", R"({"rois": [{"id": 1, "name": "Suzanne", "parts": [{"part": 0, "image": "f.png"}]}]})"},
                              {"f.png", PngBytes(3, 3)}}).ok());
  EXPECT_THAT(std::string(Replace(model, kRoiFaces, kRoisJson).status().message()),
              HasSubstr("rois.json: ROI 2 is not among the ROI definitions of study"));
  EXPECT_EQ(ModelRoisOf(model).rois_size(), 2) << "the refused uploads changed nothing";

  pb::DeleteModelRoiRequest remove;
  remove.mutable_model_id()->set_value(model);
  remove.mutable_roi_id()->set_value(1);
  auto deleted = service_->DeleteModelRoi(admin_, remove);
  ASSERT_TRUE(deleted.ok()) << deleted.status();
  ASSERT_EQ(deleted->rois_size(), 1);
  EXPECT_EQ(deleted->rois(0).id().value(), 2);
  EXPECT_EQ(ReadBlob(deleted->files().at("roi_faces")), "face_id,roi_id\n40,2\n");
  EXPECT_THAT(ReadBlob(deleted->files().at("rois")), ::testing::Not(HasSubstr("\"Suzanne\"")));
  EXPECT_EQ(service_->DeleteModelRoi(admin_, remove).status().code(), absl::StatusCode::kNotFound);

  pb::DeleteModelRoisRequest clear;
  clear.mutable_model_id()->set_value(model);
  auto cleared = service_->DeleteModelRois(admin_, clear);
  ASSERT_TRUE(cleared.ok()) << cleared.status();
  EXPECT_EQ(cleared->rois_size(), 0);
  EXPECT_TRUE(cleared->files().empty());
  pb::ListModelRoisRequest missing;
  missing.mutable_model_id()->set_value(99);
  EXPECT_EQ(service_->ListModelRois(admin_, missing).status().code(), absl::StatusCode::kNotFound);
}

// ---------------------------------------------------------------------------- manual polygons of a scan

TEST_F(RoisTest, ManualPolygonsOfAScanAreCheckedStoredAndDeleted) {
  const int64_t scan = MakeScan();
  auto stored = SetPolygons(scan,
                            "frame_index,timestamp_ns,roi_id,polygon_px\n"
                            "0,1000,1,\"10 10 50 10 50 40 10 40\"\n"
                            "0,1000,2,\"60 10 90 10 90 40\"\n"
                            "3,4000,1,\"12 10 52 10 52 40 12 40\"\n");
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->polygons(), 3);
  EXPECT_EQ(stored->frames(), 2);
  ASSERT_EQ(stored->roi_ids_size(), 2);
  EXPECT_EQ(stored->roi_ids(1).value(), 2);

  EXPECT_THAT(std::string(SetPolygons(scan, "frame_index,timestamp_ns,roi_id,polygon_px\n0,1000,1,\"10 10 50\"\n").status().message()),
              HasSubstr("polygons CSV:2: polygon_px has 3 numbers"));
  EXPECT_THAT(std::string(SetPolygons(scan, "frame_index,timestamp_ns,roi_id\n0,1000,1\n").status().message()),
              HasSubstr("polygon_px"));
  EXPECT_THAT(std::string(SetPolygons(scan, "frame_index,timestamp_ns,roi_id,polygon_px,part\n0,1,1,\"1 1 2 2 3 x\",0\n").status().message()),
              HasSubstr("'x' is not a finite number"));
  ASSERT_TRUE(SetDefinitions({{"roi_definitions.json", R"({"rois": [{"id": 1, "name": "a", "parts": [{"part": 0, "image": "f.png"}]}]})"},
                              {"f.png", PngBytes(3, 3)}}).ok());
  EXPECT_THAT(std::string(SetPolygons(scan, "frame_index,timestamp_ns,roi_id,polygon_px\n0,1000,2,\"1 1 5 1 5 5\"\n").status().message()),
              HasSubstr("roi_id 2 is not among the ROI definitions of study"));

  pb::GetScanRoiPolygonsRequest get;
  get.mutable_scan_id()->set_value(scan);
  auto got = service_->GetScanRoiPolygons(admin_, get);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->polygons(), 3) << "refused uploads changed nothing";
  pb::DeleteScanRoiPolygonsRequest remove;
  remove.mutable_scan_id()->set_value(scan);
  ASSERT_TRUE(service_->DeleteScanRoiPolygons(admin_, remove).ok());
  auto gone = service_->GetScanRoiPolygons(admin_, get);
  EXPECT_EQ(gone.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(gone.status().message()), HasSubstr("a3d roi-polygons upload --scan"));
}

// ---------------------------------------------------------------------------- lease-time inputs

TEST_F(RoisTest, DetectRoisWithoutDefinitionsFailsAtLeaseSayingHowToUploadThem) {
  const int64_t scan = MakeScan();
  RunNext("ingest", {});
  EXPECT_EQ(TrySubmit("detect-rois", 0, MakeRecording()).status().code(), absl::StatusCode::kInvalidArgument)
      << "works on a scan";
  RunNext("ingest", {});
  const pb::Job detect = Submit("detect-rois", scan, 0);
  const pb::Job project = Submit("project-rois", scan, 0, {detect.id().value()});
  EXPECT_FALSE(Lease().has_value());
  const pb::Job failed = Get(detect.id().value());
  EXPECT_EQ(failed.state(), pb::JOB_STATE_FAILED);
  EXPECT_EQ(failed.attempts(), 0);
  const std::string study = std::to_string(study_);
  EXPECT_EQ(failed.last_error(), "no ROI definitions in study " + study +
                                     ": upload them with `a3d roi-definitions upload --study " + study + " FILE.json`");
  EXPECT_EQ(Get(project.id().value()).state(), pb::JOB_STATE_FAILED);

  // Uploaded: the next one gets the folder, as a tree (the worker downloads a folder).
  auto definitions = SetDefinitions(TwoRoiFolder());
  ASSERT_TRUE(definitions.ok()) << definitions.status();
  const pb::Job again = Submit("detect-rois", scan, 0);
  EXPECT_EQ(again.inputs().at("definitions").sha256(), definitions->folder().sha256()) << "known at submit";
  auto lease = Lease();
  ASSERT_TRUE(lease.has_value());
  EXPECT_EQ(lease->job().inputs().at("definitions").sha256(), definitions->folder().sha256());
  EXPECT_EQ(lease->job().inputs().at("definitions").media_type(), rpc::kTreeMediaType);
  EXPECT_TRUE(lease->job().inputs().count("tree"));
  EXPECT_FALSE(lease->job().inputs().count("mesh")) << "no model or mesh yet: detect-rois runs without propagation";
  EXPECT_FALSE(lease->job().inputs().count("trajectory"));
}

// The whole ROI chain submitted at once; project-rois' results become the model's ROIs, and
// map-gaze takes the labelled mesh from then on.
TEST_F(RoisTest, ProjectRoisGetsItsInputsRecordsTheModelRoisAndMapGazeThenTakesTheLabelledMesh) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const int64_t scan = MakeScan();
  const int64_t recording = MakeRecording();
  const pb::Job build = Submit("build-model", scan, 0);
  const pb::Job fuse = Submit("fuse-mesh", scan, 0, {build.id().value()});
  const pb::Job detect = Submit("detect-rois", scan, 0);
  const pb::Job project = Submit("project-rois", scan, 0, {detect.id().value(), fuse.id().value()});
  const pb::Job localize = Submit("localize-recording", 0, recording, {build.id().value()});
  const pb::Job gaze_before = Submit("map-gaze", 0, recording, {localize.id().value(), fuse.id().value()});
  EXPECT_EQ(TrySubmit("project-rois", scan, 0, {}, "sideways").status().code(), absl::StatusCode::kInvalidArgument);
  RunNext("ingest", {});
  RunNext("ingest", {});

  const pb::BlobRef model_poses = Blob("# model poses\n");
  RunNext("build-model", {{"model", Folder({{"model.json", "{}"}})}, {"trajectory", model_poses}});
  const pb::BlobRef mesh = Blob("ply fused mesh");
  RunNext("fuse-mesh", {{"mesh", mesh}});
  const pb::BlobRef detections = Blob("frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px\n");
  // detect-rois gets the model's poses and the mesh (to propagate its detections with).
  auto lease = Lease();
  ASSERT_TRUE(lease.has_value());
  ASSERT_EQ(lease->job().id().value(), detect.id().value());
  EXPECT_EQ(lease->job().inputs().at("trajectory").sha256(), model_poses.sha256());
  EXPECT_EQ(lease->job().inputs().at("mesh").sha256(), mesh.sha256());
  Succeed(*lease, {{"detections", detections}});

  lease = Lease();
  ASSERT_TRUE(lease.has_value());
  ASSERT_EQ(lease->job().id().value(), project.id().value());
  const auto& inputs = lease->job().inputs();
  EXPECT_EQ(inputs.at("trajectory").sha256(), model_poses.sha256());
  EXPECT_EQ(inputs.at("mesh").sha256(), mesh.sha256());
  EXPECT_EQ(inputs.at("polygons").sha256(), detections.sha256());
  EXPECT_EQ(inputs.at("definitions").sha256(), Definitions().folder().sha256());
  const pb::BlobRef mesh_rois = Blob("ply mesh with roi_id per face");
  Succeed(*lease, {{"roi_faces", Blob(kRoiFaces)}, {"rois", Blob(kRoisJson)}, {"mesh_rois", mesh_rois},
                   {"summary", Blob("{}")}});
  pb::ListModelsRequest list;
  list.mutable_study_id()->set_value(study_);
  const int64_t model = service_->ListModels(admin_, list)->models(0).id().value();
  const pb::ModelRois rois = ModelRoisOf(model);
  EXPECT_EQ(rois.source(), pb::ROI_SOURCE_AUTO);
  EXPECT_EQ(rois.job_id().value(), project.id().value());
  ASSERT_EQ(rois.rois_size(), 2);
  EXPECT_EQ(rois.rois(1).name(), "Suzanne-variant");
  EXPECT_EQ(rois.files().at("mesh_rois").sha256(), mesh_rois.sha256());
  EXPECT_TRUE(rois.files().count("report"));

  RunNext("localize-recording", {{"trajectory", Blob("# localized\n")}});
  lease = Lease();
  ASSERT_TRUE(lease.has_value());
  ASSERT_EQ(lease->job().id().value(), gaze_before.id().value());
  EXPECT_EQ(lease->job().inputs().at("mesh").sha256(), mesh_rois.sha256())
      << "the model has ROIs now: the labelled mesh, though the job depends on fuse-mesh";

  // Deleting an ROI drops the labelled mesh (it still carries the ROI): the fused mesh again.
  pb::DeleteModelRoiRequest remove;
  remove.mutable_model_id()->set_value(model);
  remove.mutable_roi_id()->set_value(2);
  ASSERT_TRUE(service_->DeleteModelRoi(admin_, remove).ok());
  EXPECT_EQ(Submit("map-gaze", 0, recording).inputs().at("mesh").sha256(), mesh.sha256());
}

// The labelled mesh of another model is in another frame: map-gaze keeps the fused mesh of
// the model its recording was localized in.
TEST_F(RoisTest, MapGazeTakesOnlyTheLabelledMeshOfTheModelTheRecordingWasLocalizedIn) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const int64_t scan_a = MakeScan();
  const int64_t scan_b = MakeScan();
  const int64_t recording = MakeRecording();
  for (int i = 0; i < 3; ++i) RunNext("ingest", {});
  const int64_t model_a = MakeModel(scan_a, Blob("# a\n"));
  Submit("fuse-mesh", scan_a, 0);
  const pb::BlobRef mesh_a = Blob("ply a");
  RunNext("fuse-mesh", {{"mesh", mesh_a}});
  const pb::Job localize = Submit("localize-recording", 0, recording);
  RunNext("localize-recording", {{"trajectory", Blob("# localized in a\n")}});
  MakeModel(scan_b, Blob("# b\n"));
  Submit("fuse-mesh", scan_b, 0);
  RunNext("fuse-mesh", {{"mesh", Blob("ply b")}});
  Submit("detect-rois", scan_b, 0);
  RunNext("detect-rois", {{"detections", Blob("frame_index,timestamp_ns,roi_id,polygon_px\n")}});
  const pb::Job project_b = Submit("project-rois", scan_b, 0);
  const pb::BlobRef mesh_rois_b = Blob("ply b with roi_id");
  RunNext("project-rois", {{"roi_faces", Blob(kRoiFaces)}, {"rois", Blob(kRoisJson)}, {"mesh_rois", mesh_rois_b}});
  EXPECT_TRUE(ModelRoisOf(model_a).files().empty()) << "project-rois on scan b made model b's ROIs";

  EXPECT_EQ(Submit("map-gaze", 0, recording, {localize.id().value()}).inputs().at("mesh").sha256(), mesh_a.sha256());
  // Even a project-rois dependency's labelled mesh is taken only with the model's poses.
  EXPECT_EQ(Submit("map-gaze", 0, recording, {localize.id().value(), project_b.id().value()}).inputs().at("mesh").sha256(),
            mesh_a.sha256());
  // Once model a has a labelled mesh (uploaded by hand here), it is the one.
  pb::ReplaceModelRoisRequest replace;
  replace.mutable_model_id()->set_value(model_a);
  *replace.mutable_roi_faces() = Blob(kRoiFaces);
  *replace.mutable_rois() = Blob(kRoisJson);
  const pb::BlobRef mesh_rois_a = Blob("ply a with roi_id");
  *replace.mutable_mesh_rois() = mesh_rois_a;
  auto replaced = service_->ReplaceModelRois(admin_, replace);
  ASSERT_TRUE(replaced.ok()) << replaced.status();
  EXPECT_EQ(Submit("map-gaze", 0, recording, {localize.id().value()}).inputs().at("mesh").sha256(), mesh_rois_a.sha256());
}

// project-rois' mesh and poses share a frame: a newer model without a mesh does not pair
// its poses with the mesh fused with the older model's.
TEST_F(RoisTest, ProjectRoisPairsTheMeshWithThePosesItWasFusedWith) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const int64_t scan = MakeScan();
  RunNext("ingest", {});
  const pb::BlobRef poses_a = Blob("# a\n");
  MakeModel(scan, poses_a);
  const pb::Job fuse = Submit("fuse-mesh", scan, 0);
  const pb::BlobRef mesh_a = Blob("ply a");
  RunNext("fuse-mesh", {{"mesh", mesh_a}});
  ASSERT_EQ(Get(fuse.id().value()).inputs().at("trajectory").sha256(), poses_a.sha256());
  const pb::BlobRef poses_b = Blob("# b\n");
  MakeModel(scan, poses_b);  // newer, not fused yet
  Submit("detect-rois", scan, 0);
  RunNext("detect-rois", {{"detections", Blob("frame_index,timestamp_ns,roi_id,polygon_px\n")}});

  const pb::Job newest = Submit("project-rois", scan, 0);
  EXPECT_EQ(newest.inputs().at("mesh").sha256(), mesh_a.sha256());
  EXPECT_EQ(newest.inputs().at("trajectory").sha256(), poses_a.sha256()) << "the poses the mesh was fused with";
  const pb::Job after_fuse = Submit("project-rois", scan, 0, {fuse.id().value()});
  EXPECT_EQ(after_fuse.inputs().at("trajectory").sha256(), poses_a.sha256());
  for (const pb::Job& job : {newest, after_fuse}) {  // only their inputs at submit were of interest
    pb::CancelJobRequest cancel;
    *cancel.mutable_id() = job.id();
    ASSERT_TRUE(service_->CancelJob(admin_, cancel).ok());
  }

  Submit("fuse-mesh", scan, 0);
  const pb::BlobRef mesh_b = Blob("ply b");
  RunNext("fuse-mesh", {{"mesh", mesh_b}});
  const pb::Job later = Submit("project-rois", scan, 0);
  EXPECT_EQ(later.inputs().at("mesh").sha256(), mesh_b.sha256());
  EXPECT_EQ(later.inputs().at("trajectory").sha256(), poses_b.sha256());
}

TEST_F(RoisTest, ManualThreeDRoisOfAModelAreCheckedListedAndGoToProjectRoisWithoutPolygons) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const int64_t scan = MakeScan();
  RunNext("ingest", {});
  const int64_t model = MakeModel(scan, Blob("# poses\n"));
  Submit("fuse-mesh", scan, 0);
  RunNext("fuse-mesh", {{"mesh", Blob("ply")}});
  const auto set = [&](const std::string& json) {
    pb::SetModelManualRoisRequest request;
    request.mutable_model_id()->set_value(model);
    *request.mutable_rois3d() = Blob(json, "application/json");
    return service_->SetModelManualRois(admin_, request);
  };
  EXPECT_THAT(std::string(set(R"({"rois": [{"id": 1, "faces": [3], "box": {"min_m": [0, 0, 0], "max_m": [1, 1, 1]}}]})")
                              .status().message()),
              HasSubstr("rois3d.json: rois[0] (id 1): want exactly one of 'faces', 'box', 'polygon'"));
  EXPECT_THAT(std::string(set(R"({"rois": [{"id": 2, "box": {"min_m": [0, 0, 2], "max_m": [1, 1, 1]}}]})").status().message()),
              HasSubstr("the box is inverted"));
  EXPECT_THAT(std::string(set(R"({"rois": [{"id": 9, "faces": [3]}]})").status().message()),
              HasSubstr("rois3d.json: ROI 9 is not among the ROI definitions of study"));
  const std::string good = R"({"rois": [{"id": 2, "faces": [3, 4]}, {"id": 1, "box": {"min_m": [0, 0, 0], "max_m": [1, 1, 1]}},
                                        {"id": 2, "polygon": {"vertices_m": [[0, 0, 0], [1, 0, 0], [1, 0, 1]], "thickness_m": 0.02}}]})";
  auto stored = set(good);
  ASSERT_TRUE(stored.ok()) << stored.status();
  EXPECT_EQ(stored->manual_rois3d().sha256(), Sha256Hex(good));
  ASSERT_EQ(stored->manual_roi_ids_size(), 2);
  EXPECT_EQ(stored->manual_roi_ids(0).value(), 1);
  EXPECT_EQ(ModelRoisOf(model).manual_rois3d().sha256(), Sha256Hex(good)) << "listed with the model's ROIs";

  // No detections, but manual 3D ROIs: project-rois runs with them.
  Submit("project-rois", scan, 0);
  auto lease = Lease();
  ASSERT_TRUE(lease.has_value());
  EXPECT_EQ(lease->job().inputs().at("rois3d").sha256(), Sha256Hex(good));
  EXPECT_FALSE(lease->job().inputs().count("polygons"));
  Succeed(*lease, {{"roi_faces", Blob(kRoiFaces)}, {"rois", Blob(kRoisJson)}, {"mesh_rois", Blob("ply labelled")}});
  EXPECT_EQ(ModelRoisOf(model).manual_rois3d().sha256(), Sha256Hex(good)) << "project-rois' results keep them";
  EXPECT_EQ(ModelRoisOf(model).rois_size(), 2);

  pb::DeleteModelManualRoisRequest remove;
  remove.mutable_model_id()->set_value(model);
  auto removed = service_->DeleteModelManualRois(admin_, remove);
  ASSERT_TRUE(removed.ok()) << removed.status();
  EXPECT_FALSE(removed->has_manual_rois3d());
  EXPECT_EQ(removed->rois_size(), 2) << "the projected ROIs stay";
  EXPECT_EQ(service_->DeleteModelManualRois(admin_, remove).status().code(), absl::StatusCode::kNotFound);
}

TEST_F(RoisTest, ProjectRoisWithSourceManualTakesTheScansUploadedPolygons) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const int64_t scan = MakeScan();
  RunNext("ingest", {});
  MakeModel(scan, Blob("# poses\n"));
  Submit("fuse-mesh", scan, 0);
  RunNext("fuse-mesh", {{"mesh", Blob("ply")}});

  const pb::Job without = Submit("project-rois", scan, 0, {}, "manual");
  EXPECT_FALSE(Lease().has_value());
  const std::string id = std::to_string(scan);
  EXPECT_EQ(Get(without.id().value()).last_error(),
            "no manual ROI polygons of scan " + id + ": upload them with `a3d roi-polygons upload --scan " + id +
                " FILE.csv` (or submit without polygon_source=manual to use detect-rois' detections)");
  const pb::Job automatic = Submit("project-rois", scan, 0);
  EXPECT_FALSE(Lease().has_value());
  EXPECT_THAT(Get(automatic.id().value()).last_error(), HasSubstr("no ROI detections of scan " + id + ": run detect-rois"));

  auto polygons = SetPolygons(scan, "frame_index,timestamp_ns,roi_id,polygon_px\n0,1000,1,\"10 10 50 10 50 40\"\n");
  ASSERT_TRUE(polygons.ok()) << polygons.status();
  Submit("project-rois", scan, 0, {}, "manual");
  auto lease = Lease();
  ASSERT_TRUE(lease.has_value());
  EXPECT_EQ(lease->job().inputs().at("polygons").sha256(), polygons->csv().sha256());
}

TEST_F(RoisTest, ProjectRoisWithoutAModelOrMeshSaysWhatToRun) {
  ASSERT_TRUE(SetDefinitions(TwoRoiFolder()).ok());
  const int64_t scan = MakeScan();
  RunNext("ingest", {});
  const std::string id = std::to_string(scan);
  const pb::Job no_model = Submit("project-rois", scan, 0);
  EXPECT_FALSE(Lease().has_value());
  EXPECT_EQ(Get(no_model.id().value()).last_error(), "no model of scan " + id + ": run build-model on it first");
  MakeModel(scan, Blob("# poses\n"));
  const pb::Job no_mesh = Submit("project-rois", scan, 0);
  EXPECT_FALSE(Lease().has_value());
  EXPECT_EQ(Get(no_mesh.id().value()).last_error(), "no mesh of scan " + id + ": run fuse-mesh on it first");
}

}  // namespace
}  // namespace a3d::server
