// End-to-end: the `a3d` binary on the real sample recordings and scans in ../shared/data
// and on corrupted copies of them. Checks exit status, stdout JSON and stderr messages.

#include <array>
#include <cstdio>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

using testing::CommandResult;

CommandResult RunA3d(const std::string& arguments) {
  return testing::RunCommand(std::string(A3D_BINARY) + " " + arguments);
}

std::string Quote(const fs::path& path) { return testing::ShellQuote(path); }

nlohmann::json InspectJson(const fs::path& path, const std::string& extra = "") {
  const CommandResult result = RunA3d("inspect --json " + Quote(path) + " " + extra);
  EXPECT_EQ(result.exit_code, 0) << result.err;
  return nlohmann::json::parse(result.out, nullptr, false);
}

TEST(CliInspect, NeonDemo) {
  A3D_REQUIRE_SHARED_DATA(dir, "etg/neon_demo");
  const nlohmann::json j = InspectJson(dir);
  EXPECT_EQ(j["source_format"], "neon");
  EXPECT_EQ(j["gaze"]["count"], 1788);
  EXPECT_EQ(j["gaze"]["valid"], 1788);
  EXPECT_EQ(j["gaze"]["invalid"], 0);
  EXPECT_NEAR(j["gaze"]["duration_s"].get<double>(), 8.963, 1e-3);
  EXPECT_EQ(j["scene_frames"]["count"], 292);
  EXPECT_EQ(j["scene_camera"]["width"], 1600);
  const CommandResult text = RunA3d("inspect " + Quote(dir));
  EXPECT_THAT(text.out, HasSubstr("1788 valid, 0 invalid"));
}

TEST(CliInspect, TobiiGlasses2LiveData) {
  A3D_REQUIRE_SHARED_DATA(dir, "etg/tobii_g2_glassesviewer");
  const nlohmann::json j = InspectJson(dir);
  EXPECT_EQ(j["source_format"], "tobii_g2");
  // recording.json of the sample: rec_et_samples 1424, rec_et_valid_samples 1331.
  EXPECT_EQ(j["gaze"]["count"], 1424);
  EXPECT_EQ(j["gaze"]["valid"], 1331);
  EXPECT_EQ(j["gaze"]["invalid"], 93);
  EXPECT_NEAR(j["gaze"]["duration_s"].get<double>(), 28.723, 1e-3);
}

TEST(CliInspect, GenericGazeTableWithVideo) {
  A3D_REQUIRE_SHARED_DATA(file, "etg/tobii_g2_mobilegazemapping/gazeData_world.tsv");
  const nlohmann::json j = InspectJson(file, "--decode-video");
  EXPECT_EQ(j["source_format"], "generic_table");
  EXPECT_EQ(j["gaze"]["count"], 100);
  EXPECT_EQ(j["gaze"]["valid"], 100);
  EXPECT_EQ(j["video"]["frames"], 50);
  EXPECT_EQ(j["video"]["width"], 1920);
}

TEST(CliInspect, TumListsWithoutImages) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/tum_fr1_xyz_lists");
  const CommandResult result = RunA3d("inspect " + Quote(dir));
  EXPECT_EQ(result.exit_code, 0) << result.err;
  EXPECT_THAT(result.out, HasSubstr("798"));
}

TEST(CliInspect, ImageFolderScan) {
  A3D_REQUIRE_SHARED_DATA(dir, "rgbd/livingroom1_micro");
  const CommandResult result = RunA3d("inspect --json " + Quote(dir));
  ASSERT_EQ(result.exit_code, 0) << result.err;
  EXPECT_THAT(result.out, HasSubstr("211"));
}

TEST(CliInspect, ImportThenInspectTheNeutralCopy) {
  A3D_REQUIRE_SHARED_DATA(dir, "etg/tobii_g2_glassesviewer");
  testing::TempDir out;
  const CommandResult imported = RunA3d("import " + Quote(dir) + " --out " + Quote(out / "neutral"));
  ASSERT_EQ(imported.exit_code, 0) << imported.err;
  const nlohmann::json j = InspectJson(out / "neutral");
  EXPECT_EQ(j["source_format"], "tobii_g2");
  EXPECT_EQ(j["gaze"]["count"], 1424);
  EXPECT_EQ(j["gaze"]["valid"], 1331);
  // A second import into the same folder is refused rather than overwriting silently.
  EXPECT_EQ(RunA3d("import " + Quote(dir) + " --out " + Quote(out / "neutral")).exit_code, 1);
}

TEST(CliInspect, CorruptedCopiesAreRejectedWithAClearMessage) {
  A3D_REQUIRE_SHARED_DATA(neon, "etg/neon_demo");
  testing::TempDir copy;
  testing::CopyTree(neon, copy.path());
  fs::resize_file(copy / "gaze_200hz.raw", 5000);
  const CommandResult truncated = RunA3d("inspect " + Quote(copy.path()));
  EXPECT_EQ(truncated.exit_code, 1);
  EXPECT_THAT(truncated.err, HasSubstr("gaze_200hz.raw: 625 records but gaze_200hz.time has 1788"));
  EXPECT_TRUE(truncated.out.empty());
}

TEST(CliInspect, TruncatedVideoIsRejected) {
  A3D_REQUIRE_SHARED_DATA(dir, "etg/tobii_g2_mobilegazemapping");
  testing::TempDir copy;
  testing::CopyTree(dir, copy.path());
  const auto size = fs::file_size(copy / "worldCamera.mp4");
  fs::resize_file(copy / "worldCamera.mp4", size * 6 / 10);
  const CommandResult result = RunA3d("inspect " + Quote(copy / "gazeData_world.tsv"));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_THAT(result.err, HasSubstr("worldCamera.mp4"));
}

TEST(CliInspect, UsageErrorsAndUnknownInput) {
  EXPECT_EQ(RunA3d("inspect").exit_code, 2);
  testing::TempDir empty;
  const CommandResult result = RunA3d("inspect " + Quote(empty.path()));
  EXPECT_EQ(result.exit_code, 1);
  EXPECT_THAT(result.err, HasSubstr("not a recognised recording"));
  EXPECT_EQ(RunA3d("inspect --format nonsense " + Quote(empty.path())).exit_code, 1);
}

}  // namespace
}  // namespace a3d
