#include "core/importers/importer_test_util.h"

#include <zlib.h>

#include <cstdlib>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "core/util/file_io.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::testing {
namespace fs = std::filesystem;

void WriteGzipFile(const fs::path& path, absl::string_view content) {
  fs::create_directories(path.parent_path());
  gzFile file = gzopen(path.c_str(), "wb");
  ASSERT_NE(file, nullptr) << "cannot create " << path;
  const int written = gzwrite(file, content.data(), static_cast<unsigned>(content.size()));
  EXPECT_EQ(written, static_cast<int>(content.size()));
  EXPECT_EQ(gzclose(file), Z_OK);
}

std::string ReadGzipFile(const fs::path& path) {
  auto content = ReadGzipFileToString(path);
  EXPECT_TRUE(content.ok()) << content.status();
  return content.ok() ? *content : std::string();
}

void TruncateFile(const fs::path& path, double fraction) {
  const auto size = fs::file_size(path);
  fs::resize_file(path, static_cast<std::uintmax_t>(size * fraction));
}

bool MakeTestVideo(const fs::path& path, int width, int height, int fps, int frame_count) {
  if (std::system("command -v ffmpeg > /dev/null 2>&1") != 0) return false;
  const std::string command = absl::StrCat("ffmpeg -v error -y -f lavfi -i testsrc=size=", width,
                                           "x", height, ":rate=", fps, " -frames:v ", frame_count,
                                           " -c:v mpeg4 -pix_fmt yuv420p '", path.string(), "'");
  return std::system(command.c_str()) == 0 && fs::exists(path);
}

int CountValidGaze(const Recording& recording) {
  int count = 0;
  for (const GazeSample& sample : recording.gaze) count += sample.valid ? 1 : 0;
  return count;
}

const ExtraStream* FindStream(const Recording& recording, absl::string_view name) {
  for (const ExtraStream& stream : recording.streams) {
    if (stream.name == name) return &stream;
  }
  return nullptr;
}

std::string ReplaceLine(absl::string_view text, int line_number, absl::string_view replacement) {
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  if (line_number >= 1 && line_number <= static_cast<int>(lines.size())) {
    lines[line_number - 1] = std::string(replacement);
  } else {
    ADD_FAILURE() << "no line " << line_number;
  }
  return absl::StrJoin(lines, "\n");
}

}  // namespace a3d::testing
