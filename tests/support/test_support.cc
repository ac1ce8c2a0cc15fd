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
