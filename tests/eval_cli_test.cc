// End-to-end: the `a3d-eval` binary on a small synthetic data set (the documented
// self-check: ground truth written as results scores perfectly), usage and input errors.

#include <cstdlib>
#include <string>

#include <nlohmann/json.hpp>

#include "core/eval/eval_testing.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

using testing::CommandResult;

CommandResult RunEval(const std::string& arguments) {
  return testing::RunCommand(std::string(A3D_EVAL_BINARY) + " " + arguments);
}

std::string Quote(const fs::path& path) { return testing::ShellQuote(path); }

TEST(CliEval, GroundTruthSelfCheckReportsZeroErrors) {
  testing::TempDir dir;
  testing::WriteTestDataSet(dir / "D");
  const CommandResult write =
      RunEval("--data " + Quote(dir / "D") + " --write-groundtruth-results " + Quote(dir / "OUT"));
  ASSERT_EQ(write.exit_code, 0) << write.err;
  const CommandResult eval = RunEval("--data " + Quote(dir / "D") + " --results " + Quote(dir / "OUT"));
  ASSERT_EQ(eval.exit_code, 0) << eval.err;
  const nlohmann::json report = nlohmann::json::parse(eval.out, nullptr, false);
  ASSERT_FALSE(report.is_discarded()) << eval.out;
  EXPECT_LT(report["slam"]["ate_rmse_m"].get<double>(), 1e-9);
  EXPECT_LT(report["mesh"]["accuracy_m"].get<double>(), 1e-6);
  EXPECT_EQ(report["mesh"]["completeness"], 1.0);
  EXPECT_EQ(report["localization"]["rate"], 1.0);
  EXPECT_LT(report["gaze"]["angular_error_deg_mean"].get<double>(), 1e-6);
  EXPECT_EQ(report["roi2d"]["precision"], 1.0);
  EXPECT_EQ(report["roi2d"]["recall"], 1.0);
  EXPECT_EQ(report["roi2d"]["overlap"], 1.0);
  EXPECT_EQ(report["roi3d"]["overlap_auto"]["mean"], 1.0);
  EXPECT_EQ(report["roi3d"]["overlap_manual"]["mean"], 1.0);
  EXPECT_EQ(report["aoi"]["dwell_count_agreement"], 1.0);
}

TEST(CliEval, UsageAndInputErrors) {
  EXPECT_EQ(RunEval("--data /tmp").exit_code, 2);
  EXPECT_EQ(RunEval("--data /tmp --results a --write-groundtruth-results b").exit_code, 2);
  testing::TempDir dir;
  testing::WriteTestDataSet(dir / "D");
  fs::create_directories(dir / "OUT/slam");
  testing::WriteTextFile(dir / "OUT/slam/trajectory.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0\n");
  const CommandResult bad = RunEval("--data " + Quote(dir / "D") + " --results " + Quote(dir / "OUT"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.err, HasSubstr("trajectory.txt:2:"));
  EXPECT_TRUE(bad.out.empty());
}

}  // namespace
}  // namespace a3d
