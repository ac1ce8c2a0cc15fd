// The ingest stage on tiny generated scans and recordings, and on broken copies of them:
// every bad input is an error whose code marks it as bad input and whose message names
// the file or the field.

#include <fstream>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "core/scan/scan_testing.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"
#include "workers/build_model_stage.h"
#include "workers/ingest_stage.h"
#include "workers/stage.h"
#include "workers/thumbnails.h"
#include "workers/workers_testing.h"

namespace a3d::workers {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
namespace fs = std::filesystem;
using json = nlohmann::json;

struct IngestRun {
  absl::StatusOr<StageResult> result;
  std::vector<double> fractions;
};

IngestRun Ingest(const fs::path& input, const fs::path& output, json parameters = json::object(),
           std::function<bool()> cancel = nullptr) {
  fs::create_directories(output);
  IngestRun run;
  StageContext context;
  context.input_dir = input;
  context.output_dir = output;
  context.parameters = std::move(parameters);
  context.progress = Progress([&run](double fraction, std::string_view) { run.fractions.push_back(fraction); },
                              std::move(cancel));
  run.result = RunStage("ingest", context);
  return run;
}

json ReadJson(const fs::path& path) { return json::parse(testing::ReadTextFile(path)); }

// Pixels that are clearly red: the gaze marker (the test clip has none).
int RedPixels(const cv::Mat& image) {
  int count = 0;
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      const cv::Vec3b p = image.at<cv::Vec3b>(y, x);
      count += p[2] > 180 && p[1] < 90 && p[0] < 90;
    }
  }
  return count;
}

std::vector<std::string> OutputNames(const StageResult& result) {
  std::vector<std::string> names;
  for (const auto& [name, path] : result.outputs) names.push_back(name);
  return names;
}

TEST(Thumbnails, EvenlySpacedIndexesAvoidTheEnds) {
  EXPECT_THAT(EvenlySpacedIndexes(8, 4), ElementsAre(1, 3, 5, 7));
  EXPECT_THAT(EvenlySpacedIndexes(100, 4), ElementsAre(12, 37, 62, 87));
  EXPECT_THAT(EvenlySpacedIndexes(2, 4), ElementsAre(0, 1));
  EXPECT_TRUE(EvenlySpacedIndexes(0, 4).empty());
}

TEST(Ingest, ScanGivesSummaryAndThumbnails) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir / "scan", 8);
  const IngestRun run = Ingest(dir / "scan", dir / "out");
  ASSERT_TRUE(run.result.ok()) << run.result.status();
  EXPECT_THAT(OutputNames(*run.result), ElementsAre("summary", "thumbnail_0", "thumbnail_1", "thumbnail_2", "thumbnail_3"));
  const json summary = ReadJson(dir / "out/summary.json");
  EXPECT_EQ(summary["kind"], "scan");
  EXPECT_EQ(summary["root"], ".");
  EXPECT_EQ(summary["layout"], "tum");
  EXPECT_EQ(summary["frames"]["associated"], 8);
  EXPECT_EQ(summary["ingest"]["images_decoded"], 16);
  EXPECT_EQ(summary["ingest"]["thumbnails"][0], "thumbnails/000.jpg");
  EXPECT_EQ(run.result->summary, summary);
  const cv::Mat thumbnail = cv::imread((dir / "out/thumbnails/003.jpg").string());
  ASSERT_FALSE(thumbnail.empty());
  EXPECT_EQ(thumbnail.cols, 320);
  EXPECT_EQ(thumbnail.rows, 240);
  ASSERT_FALSE(run.fractions.empty());
  EXPECT_DOUBLE_EQ(run.fractions.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(run.fractions.begin(), run.fractions.end()));
  EXPECT_THAT(run.result->headline, HasSubstr("8 RGB-D frames"));
}

TEST(Ingest, RecordingDecodesTheVideoAndDrawsGaze) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec");
  const IngestRun run = Ingest(dir / "rec", dir / "out");
  ASSERT_TRUE(run.result.ok()) << run.result.status();
  EXPECT_THAT(OutputNames(*run.result), ElementsAre("summary", "thumbnail_0", "thumbnail_1", "thumbnail_2", "thumbnail_3"));
  const json summary = ReadJson(dir / "out/summary.json");
  EXPECT_EQ(summary["kind"], "recording");
  EXPECT_EQ(summary["source_format"], "test");
  EXPECT_EQ(summary["path"], ".");
  EXPECT_EQ(summary["scene_video"], "scene.mp4");
  EXPECT_EQ(summary["video"]["frames"], 24);
  EXPECT_EQ(summary["video"]["frames_decoded"], true);
  EXPECT_EQ(summary["gaze"]["count"], 60);
  EXPECT_EQ(summary["gaze"]["valid"], 54);
  for (int i = 0; i < 4; ++i) {
    const cv::Mat thumbnail = cv::imread((dir / "out/thumbnails" / ("00" + std::to_string(i) + ".jpg")).string());
    ASSERT_FALSE(thumbnail.empty()) << i;
    EXPECT_EQ(thumbnail.cols, 320);
    EXPECT_EQ(thumbnail.rows, 240);
    EXPECT_GT(RedPixels(thumbnail), 20) << "gaze marker missing on thumbnail " << i;
  }
  EXPECT_DOUBLE_EQ(run.fractions.back(), 1.0);
}

TEST(Ingest, SubjectKindAndParametersChooseWhatIsRead) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec");
  const IngestRun as_scan = Ingest(dir / "rec", dir / "out1", {{"kind", "scan"}});
  EXPECT_TRUE(IsBadInput(as_scan.result.status())) << as_scan.result.status();
  const IngestRun fewer = Ingest(dir / "rec", dir / "out2", {{"thumbnails", "2"}, {"thumbnail_width_px", 64.0}});
  ASSERT_TRUE(fewer.result.ok()) << fewer.result.status();
  EXPECT_EQ(fewer.result->outputs.size(), 3u);
  EXPECT_EQ(cv::imread((dir / "out2/thumbnails/001.jpg").string()).cols, 64);
  const IngestRun typo = Ingest(dir / "rec", dir / "out3", {{"thumbnail", "2"}});
  EXPECT_EQ(typo.result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(typo.result.status().message()), HasSubstr("unknown parameter 'thumbnail'"));
  const IngestRun wrong_type = Ingest(dir / "rec", dir / "out4", {{"decode_images", "maybe"}});
  EXPECT_THAT(std::string(wrong_type.result.status().message()), HasSubstr("'decode_images' must be true or false"));
}

TEST(Ingest, TruncatedVideoIsDataLoss) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec", {.frames = 40});
  const std::string bytes = testing::ReadTextFile(dir / "rec/scene.mp4");
  testing::WriteTextFile(dir / "rec/scene.mp4", bytes.substr(0, bytes.size() * 6 / 10));
  const IngestRun run = Ingest(dir / "rec", dir / "out");
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kDataLoss) << run.result.status();
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("scene.mp4"));
  EXPECT_TRUE(IsBadInput(run.result.status()));
}

TEST(Ingest, NonMonotonicGazeTimestampsAreRejected) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec");
  // Swap data lines 5 and 6 of gaze.csv (line 1 is the header).
  std::string text = testing::ReadTextFile(dir / "rec/gaze.csv");
  std::vector<std::string> lines;
  for (size_t begin = 0, end; begin < text.size(); begin = end + 1) {
    end = text.find('\n', begin);
    lines.push_back(text.substr(begin, end - begin));
  }
  std::swap(lines[5], lines[6]);
  std::string swapped;
  for (const std::string& line : lines) swapped += line + "\n";
  testing::WriteTextFile(dir / "rec/gaze.csv", swapped);
  const IngestRun run = Ingest(dir / "rec", dir / "out");
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kInvalidArgument) << run.result.status();
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("earlier than the previous"));
}

TEST(Ingest, FrameCountMismatchIsRefusedUnlessAllowed) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec", {.frames = 24, .frame_timestamps = 30});
  const IngestRun run = Ingest(dir / "rec", dir / "out");
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kDataLoss) << run.result.status();
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("decodes to 24 frames but the recording has 30"));
  const IngestRun allowed = Ingest(dir / "rec", dir / "out2", {{"allow_frame_count_mismatch", true}});
  ASSERT_TRUE(allowed.result.ok()) << allowed.result.status();
  EXPECT_FALSE(allowed.result->summary["warnings"].empty());
}

TEST(Ingest, RecordingWithoutValidGazeIsRefused) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec", {.all_gaze_invalid = true});
  const IngestRun run = Ingest(dir / "rec", dir / "out");
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("none of the recording's 60 gaze samples is valid"));
}

TEST(Ingest, RecordingWithoutVideoHasNoThumbnails) {
  testing::TempDir dir;
  testing::WriteTinyRecording(dir / "rec", {.with_video = false});
  const IngestRun run = Ingest(dir / "rec", dir / "out");
  ASSERT_TRUE(run.result.ok()) << run.result.status();
  EXPECT_THAT(OutputNames(*run.result), ElementsAre("summary"));
  EXPECT_EQ(run.result->summary["ingest"]["video_decoded"], false);
}

TEST(Ingest, UndecodableOrMissingScanImagesAreNamed) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir / "scan", 6);
  testing::WriteTextFile(dir / "scan/depth/3.png", "not a png");
  const IngestRun corrupt = Ingest(dir / "scan", dir / "out");
  EXPECT_EQ(corrupt.result.status().code(), absl::StatusCode::kDataLoss) << corrupt.result.status();
  EXPECT_THAT(std::string(corrupt.result.status().message()), HasSubstr("depth/3.png"));
  fs::remove(dir / "scan/depth/3.png");
  const IngestRun missing = Ingest(dir / "scan", dir / "out2");
  EXPECT_EQ(missing.result.status().code(), absl::StatusCode::kNotFound) << missing.result.status();
  EXPECT_THAT(std::string(missing.result.status().message()), HasSubstr("depth/3.png"));
  const IngestRun allowed = Ingest(dir / "scan", dir / "out3", {{"allow_missing_images", "true"}});
  ASSERT_TRUE(allowed.result.ok()) << allowed.result.status();
  EXPECT_EQ(allowed.result->summary["ingest"]["images_decoded"], 11);
}

TEST(Ingest, ScanImageOfAnotherSizeIsRefused) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir / "scan", 6);
  testing::WriteColourPng(dir / "scan/rgb/4.png", 40, 30);
  const IngestRun run = Ingest(dir / "scan", dir / "out");
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kInvalidArgument) << run.result.status();
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("rgb/4.png: 40x30"));
}

TEST(Ingest, FolderThatIsNeitherIsRefusedWithWhatWasLookedFor) {
  testing::TempDir dir;
  testing::WriteTextFile(dir / "junk/readme.txt", "hello");
  const IngestRun run = Ingest(dir / "junk", dir / "out");
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("neither an ETG recording"));
  EXPECT_THAT(std::string(run.result.status().message()), HasSubstr("recording.json"));
}

TEST(Ingest, CancelStopsTheStage) {
  testing::TempDir dir;
  testing::WriteTinyScan(dir / "scan", 4);
  const IngestRun run = Ingest(dir / "scan", dir / "out", json::object(), [] { return true; });
  EXPECT_EQ(run.result.status().code(), absl::StatusCode::kCancelled);
  EXPECT_FALSE(IsBadInput(run.result.status()));
}

TEST(Stages, RegistryAndUnknownStage) {
  EXPECT_THAT(StageNames(), ElementsAre("ingest", "build-model", "fuse-mesh", "detect-rois", "project-rois",
                                       "localize-recording", "map-gaze", "study-saliency"));
  testing::TempDir dir;
  fs::create_directories(dir / "in");
  StageContext context;
  context.input_dir = dir / "in";
  context.output_dir = dir.path();
  EXPECT_THAT(std::string(RunStage("localise", context).status().message()), HasSubstr("unknown stage 'localise'"));
  context.input_dir = dir / "absent";
  EXPECT_EQ(RunStage("ingest", context).status().code(), absl::StatusCode::kNotFound);
}

TEST(Ingest, RealTobiiSampleWithoutVideo) {
  A3D_REQUIRE_SHARED_DATA(sample, "etg/tobii_g2_glassesviewer");
  testing::TempDir dir;
  const IngestRun run = Ingest(sample, dir / "out");
  ASSERT_TRUE(run.result.ok()) << run.result.status();
  EXPECT_EQ(run.result->summary["kind"], "recording");
  EXPECT_EQ(run.result->summary["gaze"]["valid"], 1331);
}

TEST(Ingest, RealTumListsWithoutImages) {
  A3D_REQUIRE_SHARED_DATA(sample, "rgbd/tum_fr1_xyz_lists");
  testing::TempDir dir;
  const IngestRun refused = Ingest(sample, dir / "out");
  EXPECT_EQ(refused.result.status().code(), absl::StatusCode::kNotFound);
  const IngestRun run = Ingest(sample, dir / "out2", {{"allow_missing_images", "true"}, {"kind", "scan"}});
  ASSERT_TRUE(run.result.ok()) << run.result.status();
  EXPECT_EQ(run.result->summary["kind"], "scan");
  EXPECT_GT(run.result->summary["frames"]["associated"].get<int>(), 700);
}

}  // namespace
}  // namespace a3d::workers

namespace a3d::workers {
namespace {

TEST(BuildModelStage, ParametersAreCheckedByName) {
  EXPECT_TRUE(ModelBuilderOptionsFromParameters(nlohmann::json::object()).ok());
  absl::StatusOr<slam::ModelBuilderOptions> options =
      ModelBuilderOptionsFromParameters({{"loop_closure", "false"}, {"max_features", 800},
                                         {"associate_across_passes", false}, {"global_ba_iterations", 12}});
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_FALSE(options->loop_closure);
  EXPECT_EQ(options->sift.max_features, 800);
  EXPECT_FALSE(options->associate_across_passes);
  EXPECT_EQ(options->global_ba_iterations, 12);
  const absl::Status typo = ModelBuilderOptionsFromParameters({{"loop_closer", true}}).status();
  EXPECT_EQ(typo.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(typo.message()), ::testing::HasSubstr("loop_closer"));
  const absl::Status range = ModelBuilderOptionsFromParameters({{"max_features", 5}}).status();
  EXPECT_THAT(std::string(range.message()), ::testing::HasSubstr("'max_features' must be in [100, 20000], got 5"));
}

TEST(BuildModelStage, RefusesARecording) {
  testing::TempDir dir;
  std::filesystem::create_directories(dir.path() / "in");
  std::filesystem::create_directories(dir.path() / "out");
  StageContext context{dir.path() / "in", dir.path() / "out", nlohmann::json::object(), "recording", {}, {}};
  const absl::Status status = RunStage("build-model", context).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), ::testing::HasSubstr("build-model works on a scan, not a recording"));
}

}  // namespace
}  // namespace a3d::workers
