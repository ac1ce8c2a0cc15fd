#include "tests/support/test_support.h"

#include <cstdlib>
#include <sys/wait.h>
#include <fstream>
#include <random>
#include <sstream>

namespace a3d::testing {
namespace fs = std::filesystem;

TempDir::TempDir() {
  std::random_device seed;
  const fs::path base = fs::temp_directory_path();
  for (int attempt = 0; attempt < 100; ++attempt) {
    fs::path candidate = base / ("a3d_test_" + std::to_string(seed()));
    if (fs::create_directory(candidate)) {
      path_ = candidate;
      return;
    }
  }
  ADD_FAILURE() << "cannot create a temporary directory under " << base;
}

TempDir::~TempDir() {
  std::error_code ignored;
  if (!path_.empty()) fs::remove_all(path_, ignored);
}

std::optional<fs::path> SharedData(std::string_view relative) {
  const char* env = std::getenv("A3D_SHARED_DATA");
  const fs::path root = env ? fs::path(env) : fs::path("../shared/data");
  fs::path full = root / relative;
  if (!fs::exists(full)) return std::nullopt;
  return full;
}

void WriteTextFile(const fs::path& path, std::string_view content) {
  fs::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out.write(content.data(), static_cast<std::streamsize>(content.size()));
  ASSERT_TRUE(out.good()) << "cannot write " << path;
}

std::string ReadTextFile(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

CommandResult RunCommand(const std::string& command) {
  TempDir dir;
  const std::string full = command + " > " + (dir / "out").string() + " 2> " + (dir / "err").string();
  const int status = std::system(full.c_str());
  CommandResult result;
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  result.out = ReadTextFile(dir / "out");
  result.err = ReadTextFile(dir / "err");
  return result;
}

std::string ShellQuote(const fs::path& path) { return "'" + path.string() + "'"; }

void CopyTree(const fs::path& from, const fs::path& to) {
  fs::create_directories(to);
  fs::copy(from, to, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  // Shared data is read-only; copies must be writable so tests can corrupt them.
  for (const auto& entry : fs::recursive_directory_iterator(to)) {
    fs::permissions(entry.path(), fs::perms::owner_write, fs::perm_options::add);
  }
  fs::permissions(to, fs::perms::owner_write, fs::perm_options::add);
}

}  // namespace a3d::testing

// ---------------------------------------------------------------------------- Subprocess

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <unistd.h>

namespace a3d::testing {

std::unique_ptr<Subprocess> Subprocess::Start(const std::vector<std::string>& argv,
                                              const std::filesystem::path& stderr_file,
                                              const std::filesystem::path& stdout_file) {
  auto process = std::unique_ptr<Subprocess>(new Subprocess());
  process->stderr_file_ = stderr_file;
  int pipe_fds[2] = {-1, -1};
  if (stdout_file.empty() && pipe(pipe_fds) != 0) {
    ADD_FAILURE() << "pipe() failed";
    return nullptr;
  }
  std::vector<char*> args;
  for (const std::string& arg : argv) args.push_back(const_cast<char*>(arg.c_str()));
  args.push_back(nullptr);
  const pid_t pid = fork();
  if (pid < 0) {
    ADD_FAILURE() << "fork() failed";
    return nullptr;
  }
  if (pid == 0) {
    const int err = open(stderr_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (err >= 0) dup2(err, STDERR_FILENO);
    if (stdout_file.empty()) {
      dup2(pipe_fds[1], STDOUT_FILENO);
      close(pipe_fds[0]);
      close(pipe_fds[1]);
    } else {
      const int out = open(stdout_file.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      if (out >= 0) dup2(out, STDOUT_FILENO);
    }
    execv(args[0], args.data());
    _exit(127);
  }
  process->pid_ = pid;
  if (stdout_file.empty()) {
    close(pipe_fds[1]);
    process->stdout_fd_ = pipe_fds[0];
  }
  return process;
}

Subprocess::~Subprocess() {
  if (pid_ > 0) {
    kill(pid_, SIGKILL);
    Wait();
  }
  if (stdout_fd_ >= 0) close(stdout_fd_);
}

std::optional<std::string> Subprocess::ReadLine(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (true) {
    const size_t newline = buffer_.find('\n');
    if (newline != std::string::npos) {
      std::string line = buffer_.substr(0, newline);
      buffer_.erase(0, newline + 1);
      return line;
    }
    if (stdout_fd_ < 0) return std::nullopt;
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) return std::nullopt;
    pollfd fd{stdout_fd_, POLLIN, 0};
    if (poll(&fd, 1, static_cast<int>(left.count())) <= 0) continue;
    char chunk[4096];
    const ssize_t n = read(stdout_fd_, chunk, sizeof chunk);
    if (n <= 0) {
      close(stdout_fd_);
      stdout_fd_ = -1;
      continue;
    }
    buffer_.append(chunk, static_cast<size_t>(n));
  }
}

void Subprocess::Signal(int signal_number) {
  if (pid_ > 0) kill(pid_, signal_number);
}

int Subprocess::Wait() {
  if (pid_ <= 0) return -1;
  int status = 0;
  while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
  }
  pid_ = -1;
  if (WIFEXITED(status)) return WEXITSTATUS(status);
  if (WIFSIGNALED(status)) return -WTERMSIG(status);
  return -1;
}

}  // namespace a3d::testing
