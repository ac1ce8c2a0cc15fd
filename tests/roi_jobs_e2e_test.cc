// The ROI jobs through the real service, both front ends on loopback ports 0 and the worker's
// lease loop (workers/lease_loop.h), with stand-in stages for detect-rois and project-rois
// (the real ones bind in workers/stage.cc): the definitions uploaded and refused over REST,
// what each stage finds in its job folder (the definitions as a folder with
// roi_definitions.json and the images, the detections as project-rois' polygons, the model's
// trajectory and the fused mesh), the model's 3D ROIs recorded from project-rois' outputs,
// listed and edited over REST.
#include <filesystem>
#include <fstream>
#include <sstream>

#include <httplib.h>

#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/blob_transfer.h"
#include "proto/rpc/channel.h"
#include "server/api/api_server.h"
#include "server/service/service.h"
#include "tests/support/test_support.h"
#include "workers/lease_loop.h"

namespace a3d {
namespace {

namespace fs = std::filesystem;
namespace pb = ::attention3d::v1;
using json = nlohmann::json;
using ::testing::HasSubstr;

std::string Png(int width, int height) {
  std::vector<uchar> buffer;
  EXPECT_TRUE(cv::imencode(".png", cv::Mat(height, width, CV_8UC3, cv::Scalar(40, 90, 200)), buffer));
  return std::string(buffer.begin(), buffer.end());
}

std::string Read(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream bytes;
  bytes << in.rdbuf();
  return bytes.str();
}

void Write(const fs::path& path, const std::string& bytes) {
  fs::create_directories(path.parent_path());
  std::ofstream(path, std::ios::binary) << bytes;
}

constexpr char kDefinitions[] = R"({"rois": [
  {"id": 1, "name": "Suzanne", "parts": [{"part": 0, "image": "front.png"}, {"part": 1, "image": "img/side.png"}]},
  {"id": 2, "name": "Suzanne-variant", "parts": [{"part": 0, "image": "variant.png"}]}
]})";
constexpr char kDetections[] =
    "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px\n0,1000,1,0,0.9,40,\"1 1 9 1 9 9 1 9\"\n";
constexpr char kRoisJson[] = R"({"rois": [
  {"id": 1, "name": "Suzanne", "faces": 2, "area_m2": 0.02, "centroid_m": [1, 2, 0.5], "components": [{"faces": 2, "area_m2": 0.02, "centroid_m": [1, 2, 0.5]}]},
  {"id": 2, "name": "Suzanne-variant", "faces": 1, "area_m2": 0.01, "centroid_m": [3, 2, 0.5], "components": [{"faces": 1, "area_m2": 0.01, "centroid_m": [3, 2, 0.5]}]}]})";

class RoiJobsEndToEnd : public ::testing::Test {
 protected:
  void SetUp() override {
    server::ServiceOptions options;
    options.data_dir = dir_ / "data";
    std::string bootstrap;
    auto service = server::Service::Open(options, &bootstrap);
    ASSERT_TRUE(service.ok()) << service.status();
    service_ = *std::move(service);
    token_ = bootstrap;
    auto api = server::ApiServer::Start(service_.get(), server::ApiServer::Options());
    ASSERT_TRUE(api.ok()) << api.status();
    api_ = *std::move(api);
    http_ = std::make_unique<httplib::Client>("127.0.0.1", api_->http_port());
    rpc::ChannelOptions channel;
    channel.address = "127.0.0.1:" + std::to_string(api_->grpc_port());
    channel.token = token_;
    auto made = rpc::MakeChannel(channel);
    ASSERT_TRUE(made.ok()) << made.status();
    channel_ = *made;
    blobs_ = pb::BlobService::NewStub(channel_);
  }
  void TearDown() override {
    if (api_) api_->Shutdown();
  }

  httplib::Headers Auth() const { return {{"Authorization", "Bearer " + token_}}; }

  json Call(const std::string& method, const std::string& path, const json& body, int expected_status = 200) {
    httplib::Result result = method == "POST"  ? http_->Post(path, Auth(), body.dump(), "application/json")
                             : method == "PUT" ? http_->Put(path, Auth(), body.dump(), "application/json")
                             : method == "DELETE" ? http_->Delete(path, Auth())
                                                  : http_->Get(path, Auth());
    EXPECT_TRUE(result) << method << " " << path;
    if (!result) return json();
    EXPECT_EQ(result->status, expected_status) << method << " " << path << ": " << result->body;
    return json::parse(result->body, nullptr, false);
  }

  // A folder uploaded with the transfer client, as `a3d` does; its tree as JSON for a body.
  json UploadFolder(const fs::path& folder) {
    rpc::TransferOptions transfer;
    transfer.token = token_;
    auto tree = rpc::UploadTree(*blobs_, study_, folder, transfer);
    EXPECT_TRUE(tree.ok()) << tree.status();
    return {{"sha256", tree->sha256()}, {"sizeBytes", std::to_string(tree->size_bytes())}, {"mediaType", tree->media_type()}};
  }

  json Submit(const std::string& type, int64_t scan, int64_t recording, const std::vector<int64_t>& after) {
    json body = {{"type", type}};
    if (scan) body["subject"] = {{"scanId", {{"value", std::to_string(scan)}}}};
    if (recording) body["subject"] = {{"recordingId", {{"value", std::to_string(recording)}}}};
    for (int64_t id : after) body["dependsOn"].push_back({{"value", std::to_string(id)}});
    return Call("POST", "/v1/jobs", body);
  }

  static int64_t Id(const json& message) { return std::stoll(message["id"]["value"].get<std::string>()); }

  // The stand-in stages: they check what the job folder holds and write the outputs the
  // server reads (server/README.md), recording what they saw.
  absl::StatusOr<workers::StageResult> RunStage(const std::string& type, const workers::StageContext& context) {
    workers::StageResult result;
    seen_types_.push_back(type);
    const auto input = [&](const std::string& name) -> fs::path {
      const auto it = context.input_files.find(name);
      return it == context.input_files.end() ? fs::path() : it->second;
    };
    if (type == "build-model") {
      Write(context.output_dir / "model" / "model.json", "{}");
      Write(context.output_dir / "trajectory.txt", "# model poses\n");
      result.outputs = {{"model", "model"}, {"trajectory", "trajectory.txt"}};
    } else if (type == "fuse-mesh") {
      seen_["fuse-mesh.trajectory"] = Read(input("trajectory"));
      Write(context.output_dir / "mesh.ply", "ply fused\n");
      result.outputs = {{"mesh", "mesh.ply"}};
    } else if (type == "detect-rois") {
      const fs::path definitions = input("definitions");
      seen_["detect-rois.definitions_is_folder"] = fs::is_directory(definitions) ? "yes" : "no";
      seen_["detect-rois.json"] = Read(definitions / "roi_definitions.json");
      seen_["detect-rois.side"] = Read(definitions / "img" / "side.png");
      seen_["detect-rois.mesh"] = Read(input("mesh"));
      seen_["detect-rois.trajectory"] = Read(input("trajectory"));
      Write(context.output_dir / "detections.csv", kDetections);
      Write(context.output_dir / "rejected.csv", "frame_index,timestamp_ns,roi_id,part,score,inliers,polygon_px,reason\n");
      Write(context.output_dir / "report.json", "{}");
      result.outputs = {{"detections", "detections.csv"}, {"rejected", "rejected.csv"}, {"summary", "report.json"}};
    } else if (type == "project-rois") {
      seen_["project-rois.polygons"] = Read(input("polygons"));
      seen_["project-rois.mesh"] = Read(input("mesh"));
      seen_["project-rois.trajectory"] = Read(input("trajectory"));
      seen_["project-rois.definitions"] = Read(input("definitions") / "roi_definitions.json");
      Write(context.output_dir / "roi_faces.csv", "face_id,roi_id\n0,1\n1,1\n7,2\n");
      Write(context.output_dir / "rois.json", kRoisJson);
      Write(context.output_dir / "mesh_rois.ply", "ply labelled\n");
      Write(context.output_dir / "report.json", "{}");
      result.outputs = {{"roi_faces", "roi_faces.csv"}, {"rois", "rois.json"}, {"mesh_rois", "mesh_rois.ply"},
                        {"summary", "report.json"}};
    }
    return result;
  }

  absl::StatusOr<workers::WorkerStats> RunWorker() {
    workers::WorkerOptions options;
    options.token = token_;
    options.worker_id = "e2e";
    options.once = true;
    options.lease = std::chrono::milliseconds(5000);
    options.work_dir = dir_ / "work";
    fs::create_directories(options.work_dir);
    options.job_types = {"ingest", "build-model", "fuse-mesh", "detect-rois", "project-rois"};
    options.run_stage = [this](const std::string& type, const workers::StageContext& context) {
      return RunStage(type, context);
    };
    workers::StopSignal stop;
    return workers::RunWorker(channel_, options, stop);
  }

  a3d::testing::TempDir dir_;
  std::unique_ptr<server::Service> service_;
  std::unique_ptr<server::ApiServer> api_;
  std::unique_ptr<httplib::Client> http_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<pb::BlobService::Stub> blobs_;
  std::string token_;
  int64_t study_ = 0;
  std::vector<std::string> seen_types_;
  std::map<std::string, std::string> seen_;
};

TEST_F(RoiJobsEndToEnd, DefinitionsOverRestThenDetectAndProjectThroughTheWorkerMakeTheModelsRois) {
  study_ = Id(Call("POST", "/v1/studies", {{"name", "shop"}}));
  const fs::path definitions = dir_ / "definitions";
  Write(definitions / "roi_definitions.json", kDefinitions);
  Write(definitions / "front.png", Png(8, 6));
  Write(definitions / "img" / "side.png", Png(5, 4));
  Write(definitions / "variant.png", Png(7, 7));
  Write(definitions / "bad" / "roi_definitions.json",
        R"({"rois": [{"id": 1, "name": "Suzanne", "parts": [{"part": 0, "image": "front.png"}]}]})");

  // A folder whose definitions name a missing image: 400, naming the ROI, the part and the file.
  const json refused = Call("PUT", "/v1/studies/" + std::to_string(study_) + "/roi-definitions",
                            {{"folder", UploadFolder(definitions / "bad")}}, 400);
  EXPECT_THAT(refused["error"]["message"].get<std::string>(),
              HasSubstr("ROI 1 ('Suzanne') part 0: image 'front.png' is not in the uploaded folder"));
  fs::remove_all(definitions / "bad");
  const json stored = Call("PUT", "/v1/studies/" + std::to_string(study_) + "/roi-definitions",
                           {{"folder", UploadFolder(definitions)}});
  ASSERT_EQ(stored["rois"].size(), 2u) << stored.dump();
  EXPECT_EQ(stored["rois"][0]["parts"][1]["width"], 5);

  Write(dir_ / "scan" / "rgb.txt", "# scan\n");
  const int64_t scan = Id(Call("POST", "/v1/studies/" + std::to_string(study_) + "/scans",
                               {{"name", "aisle"}, {"tree", UploadFolder(dir_ / "scan")}}));
  const int64_t build = Id(Submit("build-model", scan, 0, {}));
  const int64_t fuse = Id(Submit("fuse-mesh", scan, 0, {build}));
  const int64_t detect = Id(Submit("detect-rois", scan, 0, {}));
  const int64_t project = Id(Submit("project-rois", scan, 0, {detect, fuse}));
  auto stats = RunWorker();
  ASSERT_TRUE(stats.ok()) << stats.status();
  EXPECT_EQ(stats->failed, 0);
  EXPECT_EQ(seen_types_, (std::vector<std::string>{"ingest", "build-model", "fuse-mesh", "detect-rois", "project-rois"}));
  const json done = Call("GET", "/v1/jobs/" + std::to_string(project), json());
  EXPECT_EQ(done["state"], "JOB_STATE_SUCCEEDED") << done.dump();

  // What the stages found in their job folders.
  EXPECT_EQ(seen_["detect-rois.definitions_is_folder"], "yes");
  EXPECT_THAT(seen_["detect-rois.json"], HasSubstr("\"name\": \"Suzanne-variant\""));
  EXPECT_EQ(seen_["detect-rois.side"], Png(5, 4));
  // The model and the mesh existed when detect-rois was leased: it gets them to propagate.
  EXPECT_EQ(seen_["detect-rois.mesh"], "ply fused\n");
  EXPECT_EQ(seen_["detect-rois.trajectory"], "# model poses\n");
  EXPECT_EQ(seen_["project-rois.polygons"], kDetections);
  EXPECT_EQ(seen_["project-rois.mesh"], "ply fused\n");
  EXPECT_EQ(seen_["project-rois.trajectory"], "# model poses\n");
  EXPECT_EQ(seen_["project-rois.definitions"], seen_["detect-rois.json"]);

  // The model's ROIs, from project-rois' outputs; one deleted over REST.
  const json models = Call("GET", "/v1/studies/" + std::to_string(study_) + "/models", json());
  ASSERT_EQ(models["models"].size(), 1u);
  const std::string model = models["models"][0]["id"]["value"];
  const json rois = Call("GET", "/v1/models/" + model + "/rois", json());
  EXPECT_EQ(rois["source"], "ROI_SOURCE_AUTO");
  EXPECT_EQ(rois["jobId"]["value"], std::to_string(project));
  ASSERT_EQ(rois["rois"].size(), 2u);
  EXPECT_EQ(rois["rois"][1]["name"], "Suzanne-variant");
  EXPECT_EQ(rois["rois"][0]["faces"], "2");
  EXPECT_TRUE(rois["files"].contains("mesh_rois"));
  const json left = Call("DELETE", "/v1/models/" + model + "/rois/2", json());
  ASSERT_EQ(left["rois"].size(), 1u);
  EXPECT_EQ(left["source"], "ROI_SOURCE_MANUAL");
  EXPECT_FALSE(left["files"].contains("mesh_rois"));
  Call("DELETE", "/v1/models/" + model + "/rois/2", json(), 404);
}

}  // namespace
}  // namespace a3d
