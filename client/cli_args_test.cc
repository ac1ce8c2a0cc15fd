#include "client/cli_args.h"

#include <map>

#include "client/server_connection.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::client {
namespace {

using ::testing::HasSubstr;

TEST(ParamsTest, ReadsJsonValuesAndFallsBackToStrings) {
  absl::StatusOr<google::protobuf::Struct> params =
      ParseParams({"threshold=0.5", "frames=12", "fast=true", "list=[1,2]", "name=shelf a", "quoted=\"7\"",
                   "empty=", "eq=a=b"});
  ASSERT_TRUE(params.ok()) << params.status();
  const auto& f = params->fields();
  EXPECT_DOUBLE_EQ(f.at("threshold").number_value(), 0.5);
  EXPECT_DOUBLE_EQ(f.at("frames").number_value(), 12);
  EXPECT_TRUE(f.at("fast").bool_value());
  ASSERT_EQ(f.at("list").list_value().values_size(), 2);
  EXPECT_DOUBLE_EQ(f.at("list").list_value().values(1).number_value(), 2);
  EXPECT_EQ(f.at("name").string_value(), "shelf a");
  EXPECT_EQ(f.at("quoted").string_value(), "7");
  EXPECT_EQ(f.at("empty").string_value(), "");
  EXPECT_EQ(f.at("eq").string_value(), "a=b");  // only the first '=' separates
}

TEST(ParamsTest, RejectsMissingKeysAndDuplicates) {
  for (const std::vector<std::string>& bad : std::vector<std::vector<std::string>>{{"novalue"}, {"=5"}, {"a=1", "a=2"}}) {
    absl::StatusOr<google::protobuf::Struct> params = ParseParams(bad);
    ASSERT_FALSE(params.ok()) << bad[0];
    EXPECT_TRUE(IsUsageError(params.status()));
  }
  EXPECT_THAT(std::string(ParseParams({"a=1", "a=2"}).status().message()), HasSubstr("key 'a' given twice"));
}

TEST(EnumNamesTest, JobStatesRoundTrip) {
  for (const std::string& name : JobStateNames()) {
    absl::StatusOr<pb::JobState> state = ParseJobState(name);
    ASSERT_TRUE(state.ok()) << name;
    EXPECT_EQ(JobStateName(*state), name);
  }
  EXPECT_EQ(*ParseJobState("failed"), pb::JOB_STATE_FAILED);
  const absl::Status bad = ParseJobState("running").status();
  EXPECT_TRUE(IsUsageError(bad));
  EXPECT_THAT(std::string(bad.message()), HasSubstr("want one of queued, leased, succeeded, failed, cancelled"));
  EXPECT_EQ(JobStateName(pb::JOB_STATE_UNSPECIFIED), "unknown(0)");
}

TEST(EnumNamesTest, RolesRoundTrip) {
  for (const std::string& name : RoleNames()) EXPECT_EQ(RoleName(*ParseRole(name)), name);
  EXPECT_EQ(*ParseRole("analyst"), pb::ROLE_ANALYST);
  EXPECT_FALSE(ParseRole("root").ok());
}

TEST(UsageErrorTest, MapsToExitCodeTwo) {
  EXPECT_EQ(ExitCodeFor(absl::OkStatus()), 0);
  EXPECT_EQ(ExitCodeFor(UsageError("bad flag")), 2);
  // The same code without the marker is a server's InvalidArgument: a failure, not usage.
  EXPECT_EQ(ExitCodeFor(absl::InvalidArgumentError("bad flag")), 1);
  EXPECT_EQ(ExitCodeFor(absl::NotFoundError("study 9")), 1);
}

TEST(ErrorTextTest, AddsHintsForTokenAndReachability) {
  EXPECT_EQ(ErrorText("study list", absl::NotFoundError("study 9 not found"), "h:1"),
            "a3d study list: error: study 9 not found\n");
  const std::string unauthenticated = ErrorText("whoami", absl::UnauthenticatedError("unknown token"), "h:1");
  EXPECT_THAT(unauthenticated, HasSubstr("a3d whoami: error: unknown token\n"));
  EXPECT_THAT(unauthenticated, HasSubstr("--token"));
  EXPECT_THAT(unauthenticated, HasSubstr("A3D_TOKEN"));
  EXPECT_THAT(ErrorText("job list", absl::UnavailableError("connection refused"), "10.0.0.5:7000"),
              HasSubstr("no answer from the server at 10.0.0.5:7000"));
  EXPECT_THAT(ErrorText("job list", absl::PermissionDeniedError("study 2"), "h:1"), HasSubstr("a3d whoami"));
}

TEST(ResolveConnectionTest, FlagsBeatEnvironmentBeatsDefaults) {
  testing::TempDir temp;
  testing::WriteTextFile(temp / "token", "from-file\n");
  testing::WriteTextFile(temp / "env-token", "  from-env-file \n");
  std::map<std::string, std::string> env;
  const GetEnvFn getenv = [&env](const std::string& name) -> std::optional<std::string> {
    const auto found = env.find(name);
    if (found == env.end()) return std::nullopt;
    return found->second;
  };

  absl::StatusOr<rpc::ChannelOptions> options = ResolveConnection({}, getenv);
  ASSERT_TRUE(options.ok());
  EXPECT_EQ(options->address, kDefaultServerAddress);
  EXPECT_EQ(options->token, "");

  env["A3D_TOKEN_FILE"] = (temp / "env-token").string();
  EXPECT_EQ(ResolveConnection({}, getenv)->token, "from-env-file");
  env["A3D_TOKEN"] = "from-env";
  env["A3D_SERVER"] = "env-host:1";
  EXPECT_EQ(ResolveConnection({}, getenv)->token, "from-env");
  EXPECT_EQ(ResolveConnection({}, getenv)->address, "env-host:1");

  ConnectionFlags flags;
  flags.token_file = (temp / "token").string();
  flags.server = "flag-host:2";
  EXPECT_EQ(ResolveConnection(flags, getenv)->token, "from-file");
  EXPECT_EQ(ResolveConnection(flags, getenv)->address, "flag-host:2");
  flags.token = "from-flag";
  EXPECT_EQ(ResolveConnection(flags, getenv)->token, "from-flag");

  ConnectionFlags missing;
  missing.token_file = (temp / "nope").string();
  const absl::Status status = ResolveConnection(missing, getenv).status();
  EXPECT_THAT(std::string(status.message()), HasSubstr((temp / "nope").string()));
}

}  // namespace
}  // namespace a3d::client
