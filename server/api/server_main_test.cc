// The a3d-server program: the listening line with the real ports when started on port 0, the
// bootstrap admin token file, /healthz and an authenticated call over the real service, a
// clean exit on SIGTERM, and the exit status of bad flags.

#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <regex>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <httplib.h>
#include <nlohmann/json.hpp>

#include "tests/support/test_support.h"

namespace {

using ::testing::HasSubstr;

// a3d-server running as a child process, its stdout and stderr on pipes.
class ServerProcess {
 public:
  explicit ServerProcess(const std::string& data_dir) {
    int out[2], err[2];
    EXPECT_EQ(pipe(out), 0);
    EXPECT_EQ(pipe(err), 0);
    pid_ = fork();
    if (pid_ == 0) {
      dup2(out[1], STDOUT_FILENO);
      dup2(err[1], STDERR_FILENO);
      close(out[0]);
      close(err[0]);
      execl(A3D_SERVER_BINARY, A3D_SERVER_BINARY, "--data-dir", data_dir.c_str(), "--grpc-port",
            "0", "--http-port", "0", static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out[1]);
    close(err[1]);
    stdout_ = fdopen(out[0], "r");
    stderr_fd_ = err[0];
  }
  ~ServerProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (stdout_ != nullptr) fclose(stdout_);
    close(stderr_fd_);
  }

  // Blocks until the server prints its first stdout line (or exits).
  std::string ReadLine() {
    char buffer[512] = {};
    if (fgets(buffer, sizeof(buffer), stdout_) == nullptr) return "";
    return buffer;
  }

  // Sends SIGTERM and returns the exit status (-1 if killed by a signal).
  int Terminate() {
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    exited_ = true;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }

  std::string Stderr() {
    std::string text;
    char buffer[4096];
    for (ssize_t n; (n = read(stderr_fd_, buffer, sizeof(buffer))) > 0;) text.append(buffer, n);
    return text;
  }

 private:
  pid_t pid_ = -1;
  bool exited_ = false;
  FILE* stdout_ = nullptr;
  int stderr_fd_ = -1;
};

TEST(ServerMainTest, ListensOnPickedPortsServesAndStopsOnSigterm) {
  a3d::testing::TempDir dir;
  const std::string data_dir = (dir / "data").string();
  ServerProcess server(data_dir);
  const std::string line = server.ReadLine();
  std::smatch match;
  ASSERT_TRUE(std::regex_match(
      line, match, std::regex(R"(a3d-server: listening grpc=127\.0\.0\.1:(\d+) http=127\.0\.0\.1:(\d+)\n)")))
      << "stdout: '" << line << "'";
  const int http_port = std::stoi(match[2]);
  EXPECT_GT(std::stoi(match[1]), 0);

  struct stat token_stat {};
  ASSERT_EQ(stat((dir / "data" / "admin.token").c_str(), &token_stat), 0);
  EXPECT_EQ(token_stat.st_mode & 0777, 0600u);
  std::string token = a3d::testing::ReadTextFile(dir / "data" / "admin.token");
  while (!token.empty() && token.back() == '\n') token.pop_back();
  ASSERT_FALSE(token.empty());

  httplib::Client client("127.0.0.1", http_port);
  httplib::Result health = client.Get("/healthz");
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
  EXPECT_EQ(client.Get("/v1/whoami")->status, 401);
  httplib::Result whoami = client.Get("/v1/whoami", {{"Authorization", "Bearer " + token}});
  ASSERT_EQ(whoami->status, 200) << whoami->body;
  EXPECT_EQ(nlohmann::json::parse(whoami->body)["role"], "ROLE_ADMIN");

  EXPECT_EQ(server.Terminate(), 0);
  EXPECT_THAT(server.Stderr(), HasSubstr("a3d-server: created admin token in " + data_dir + "/admin.token"));

  // A restart on the same data dir keeps the token: no new one is created.
  ServerProcess again(data_dir);
  EXPECT_THAT(again.ReadLine(), HasSubstr("a3d-server: listening"));
  EXPECT_EQ(again.Terminate(), 0);
  EXPECT_THAT(again.Stderr(), ::testing::Not(HasSubstr("created admin token")));
  EXPECT_EQ(a3d::testing::ReadTextFile(dir / "data" / "admin.token"), token + "\n");
}

TEST(ServerMainTest, BadFlagsAndBadDataDirFail) {
  const std::string binary = A3D_SERVER_BINARY;
  a3d::testing::CommandResult usage = a3d::testing::RunCommand(binary + " --grpc-port 0");
  EXPECT_EQ(usage.exit_code, 2);
  EXPECT_THAT(usage.err, HasSubstr("--data-dir"));
  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir / "file", "not a directory");
  a3d::testing::CommandResult bad = a3d::testing::RunCommand(
      binary + " --grpc-port 0 --http-port 0 --data-dir " + a3d::testing::ShellQuote(dir / "file" / "data"));
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_THAT(bad.err, HasSubstr("a3d-server: error:"));
  EXPECT_TRUE(bad.out.empty()) << bad.out;
}

}  // namespace
