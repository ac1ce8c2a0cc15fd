#pragma once
// Hermetic test helpers: temporary directories and the optional shared real data.

#include <chrono>
#include <filesystem>
#include <memory>
#include <vector>
#include <optional>
#include <string>
#include <string_view>

#include "gtest/gtest.h"

namespace a3d::testing {

// A fresh directory under the system temp dir, removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(std::string_view name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// ../shared/data (from $A3D_SHARED_DATA, set by ctest) joined with `relative`, or nullopt
// when that path does not exist (a user's fresh clone has no shared data).
std::optional<std::filesystem::path> SharedData(std::string_view relative);

void WriteTextFile(const std::filesystem::path& path, std::string_view content);
std::string ReadTextFile(const std::filesystem::path& path);
// Runs a shell command, capturing stdout and stderr (end-to-end tests of the binaries).
struct CommandResult {
  int exit_code = -1;  // -1 when the process did not exit normally (a crash)
  std::string out;
  std::string err;
};
CommandResult RunCommand(const std::string& command);

// 'path' quoted for the shell.
std::string ShellQuote(const std::filesystem::path& path);

// Copies a directory tree (for making corrupted copies of real samples).
void CopyTree(const std::filesystem::path& from, const std::filesystem::path& to);

// An a3d-sim configuration small enough for end-to-end tests: one pass of the scan at
// 10 Hz, a 2 s recording; a few seconds to generate.
inline constexpr char kTinySimConfig[] = R"({
  "shop": {"room_length_m": 4.0, "shelf_length_m": 2.5, "shelf_levels": 3},
  "scan": {"passes": 1, "speed_m_s": 1.5, "rate_hz": 10},
  "hd": {"rate_hz": 2},
  "etg": {"max_duration_s": 2.0, "video_fps": 12, "targets": 1, "distractors_per_target": 1}
})";

// A child process for end-to-end tests of the servers: stdout is either a pipe read line by
// line (how a test learns the ports a server picked) or a file; stderr goes to a file that
// failure messages can quote. The destructor kills (SIGKILL) and reaps a child still running.
class Subprocess {
 public:
  static std::unique_ptr<Subprocess> Start(const std::vector<std::string>& argv,
                                           const std::filesystem::path& stderr_file,
                                           const std::filesystem::path& stdout_file = {});
  ~Subprocess();
  Subprocess(const Subprocess&) = delete;
  Subprocess& operator=(const Subprocess&) = delete;

  // The next stdout line (without the newline), or nullopt at end of output or when
  // `timeout` passes first (a guard against a hung child, not a synchronization delay).
  std::optional<std::string> ReadLine(std::chrono::milliseconds timeout);
  void Signal(int signal_number);
  // Waits for the exit: the exit code, or -signal when a signal ended it.
  int Wait();
  bool running() const { return pid_ > 0; }
  int pid() const { return pid_; }
  const std::filesystem::path& stderr_file() const { return stderr_file_; }

 private:
  Subprocess() = default;
  int pid_ = -1;
  int stdout_fd_ = -1;
  std::string buffer_;
  std::filesystem::path stderr_file_;
};

}  // namespace a3d::testing

// Skips the current test with a message when shared data `relative` is absent; otherwise
// declares `const std::filesystem::path var` pointing at it.
#define A3D_REQUIRE_SHARED_DATA(var, relative)                                           \
  const auto var##_optional = ::a3d::testing::SharedData(relative);                      \
  if (!var##_optional) GTEST_SKIP() << "shared data '" << relative                       \
                                    << "' not present (set A3D_SHARED_DATA); skipping"; \
  const std::filesystem::path var = *var##_optional
