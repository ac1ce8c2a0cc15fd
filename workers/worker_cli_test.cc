// End to end: a3d-sim writes a tiny capture; `a3d-worker run all` ingests its scan and
// recording, builds the model, fuses the mesh, localizes the recording and maps its gaze
// into where a3d-eval reads; `a3d-worker run ingest` runs one stage with parameters; bad
// usage and bad input exit 1 with the reason, and what depends on a failed task is skipped.

#include <string>

#include <nlohmann/json.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;
using json = nlohmann::json;


std::string Worker(const std::string& args) { return std::string(A3D_WORKER_BINARY) + " " + args; }

json ReadJson(const fs::path& path) { return json::parse(testing::ReadTextFile(path)); }

// One TEST: ctest runs each in its own process and the capture is generated once.
TEST(WorkerCli, RunAllRunOneAndRefusals) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "tiny.json", testing::kTinySimConfig);
  const fs::path data = dir / "capture", out = dir / "out";
  const auto sim = testing::RunCommand(std::string(A3D_SIM_BINARY) + " --seed 3 --config " +
                                       testing::ShellQuote(dir / "tiny.json") + " --out " + testing::ShellQuote(data));
  ASSERT_EQ(sim.exit_code, 0) << sim.err;

  const auto all = testing::RunCommand(Worker("run all --data " + testing::ShellQuote(data) + " --out " +
                                              testing::ShellQuote(out)));
  ASSERT_EQ(all.exit_code, 0) << all.out << all.err;
  EXPECT_THAT(all.out, ::testing::ContainsRegex("ingest +scan +ok .*RGB-D frames"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("ingest +recordings/P01 +ok .*video frames decoded"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("build-model +scan +ok .*frames tracked"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("fuse-mesh +scan +ok .*frames fused"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("localize-recording +recordings/P01 +ok .*frames localized"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("map-gaze +recordings/P01 +ok .*gaze samples hit the mesh"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("detect-rois +scan +ok .*detections of"));
  EXPECT_THAT(all.out, ::testing::ContainsRegex("project-rois +scan +ok .*faces in"));
  EXPECT_THAT(all.out, HasSubstr("run all: 9 tasks over 8 stages, 9 succeeded, 0 failed, 0 skipped"));
  // The ROIs where a3d-eval looks for them, and map-gaze on the ROI-labelled mesh.
  EXPECT_TRUE(fs::exists(out / "roi2d" / "detections.csv"));
  EXPECT_TRUE(fs::exists(out / "roi3d" / "auto" / "roi_faces.csv"));
  EXPECT_EQ(ReadJson(out / "gaze" / "P01" / "report.json")["mesh"]["source"],
            (out / "roi3d" / "auto" / "mesh_rois.ply").string());
  // Where a3d-eval looks for the SLAM trajectory and the mesh, and the model beside them.
  EXPECT_TRUE(fs::exists(out / "slam" / "trajectory.txt"));
  EXPECT_TRUE(fs::exists(out / "slam" / "model" / "model.json"));
  EXPECT_TRUE(fs::exists(out / "mesh" / "mesh.ply"));
  EXPECT_TRUE(fs::exists(out / "mesh" / "mesh.glb"));
  EXPECT_EQ(ReadJson(out / "mesh" / "report.json")["poses"], (out / "slam" / "trajectory.txt").string());
  // Where a3d-eval looks for the localized poses and the gaze, localized in OUT/slam/model
  // and cast into OUT/mesh/mesh.ply.
  EXPECT_TRUE(fs::exists(out / "localization" / "P01" / "camera_trajectory.txt"));
  EXPECT_EQ(ReadJson(out / "localization" / "P01" / "report.json")["model"]["source"], (out / "slam" / "model").string());
  for (const char* file : {"gaze_hits.csv", "fixations.csv", "saliency.ply", "saliency_values.csv"}) {
    EXPECT_TRUE(fs::exists(out / "gaze" / "P01" / file)) << file;
  }
  EXPECT_EQ(ReadJson(out / "gaze" / "P01" / "report.json")["trajectory"]["source"],
            (out / "localization" / "P01" / "camera_trajectory.txt").string());
  const json scan = ReadJson(out / "ingest/scan/summary.json");
  EXPECT_EQ(scan["kind"], "scan");
  EXPECT_EQ(scan["colour"]["files"]["present"], scan["colour"]["count"]);
  EXPECT_EQ(scan["ingest"]["decoded_all_images"], true);
  const json recording = ReadJson(out / "ingest/recordings/P01/summary.json");
  EXPECT_EQ(recording["kind"], "recording");
  EXPECT_EQ(recording["video"]["frames"], recording["scene_frames"]["count"]);
  EXPECT_EQ(recording["video"]["frames_decoded"], true);
  for (const char* subject : {"scan", "recordings/P01"}) {
    for (const char* name : {"000.jpg", "003.jpg"}) {
      EXPECT_TRUE(fs::exists(out / "ingest" / subject / "thumbnails" / name)) << subject << " " << name;
    }
  }

  const auto again = testing::RunCommand(Worker("run all --data " + testing::ShellQuote(data) + " --out " +
                                                testing::ShellQuote(out)));
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_THAT(again.err, HasSubstr("already exists"));

  const fs::path one = dir / "one";
  const auto single = testing::RunCommand(Worker("run ingest --input " + testing::ShellQuote(data / "recordings/P01") +
                                                 " --out " + testing::ShellQuote(one) + " --param thumbnails=1"));
  ASSERT_EQ(single.exit_code, 0) << single.err;
  EXPECT_THAT(single.out, HasSubstr("ingest: recording (a3d_sim)"));
  EXPECT_THAT(single.out, HasSubstr("thumbnail_0"));
  EXPECT_FALSE(fs::exists(one / "thumbnails/001.jpg"));

  const auto typo = testing::RunCommand(Worker("run ingest --input " + testing::ShellQuote(data / "scan") + " --out " +
                                               testing::ShellQuote(dir / "typo") + " --param thumbs=1"));
  EXPECT_EQ(typo.exit_code, 1);
  EXPECT_THAT(typo.err, HasSubstr("unknown parameter 'thumbs'"));
  EXPECT_FALSE(fs::exists(dir / "typo"));  // nothing left of a failed run

  // A truncated scene video: the task fails with the file named, the run exits 1.
  testing::CopyTree(data, dir / "broken");
  const std::string video = testing::ReadTextFile(dir / "broken/recordings/P01/scene.mp4");
  testing::WriteTextFile(dir / "broken/recordings/P01/scene.mp4", video.substr(0, video.size() / 2));
  const auto broken = testing::RunCommand(Worker("run all --data " + testing::ShellQuote(dir / "broken") + " --out " +
                                                 testing::ShellQuote(dir / "broken-out")));
  EXPECT_EQ(broken.exit_code, 1);
  EXPECT_THAT(broken.out, ::testing::ContainsRegex("ingest +recordings/P01 +FAILED .*scene.mp4"));
  // ingest scan, build-model, fuse-mesh, detect-rois and project-rois succeed; the
  // recording's later steps are skipped.
  EXPECT_THAT(broken.out, HasSubstr("5 succeeded, 1 failed, 3 skipped"));
  EXPECT_THAT(broken.out, ::testing::ContainsRegex(
                              "localize-recording +recordings/P01 +skipped .*the ingest of recordings/P01 did not succeed"));
  EXPECT_THAT(broken.out, ::testing::ContainsRegex("map-gaze +recordings/P01 +skipped .*no camera trajectory"));
  EXPECT_THAT(broken.out, ::testing::ContainsRegex("study-saliency +study +skipped .*no saliency map"));
  EXPECT_TRUE(fs::exists(dir / "broken-out/ingest/scan/summary.json"));
  EXPECT_FALSE(fs::exists(dir / "broken-out/ingest/recordings/P01"));

  const auto stages = testing::RunCommand(Worker("stages"));
  EXPECT_EQ(stages.exit_code, 0);
  EXPECT_THAT(stages.out, HasSubstr("ingest"));
  const auto no_server = testing::RunCommand(Worker(""));
  EXPECT_EQ(no_server.exit_code, 2);
  EXPECT_THAT(no_server.err, HasSubstr("--server and --token are required"));
}

}  // namespace
}  // namespace a3d
