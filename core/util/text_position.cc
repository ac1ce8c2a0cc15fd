#include "core/util/text_position.h"

#include <algorithm>
#include <cstdlib>

namespace a3d {

int LineOfOffset(std::string_view text, size_t offset) {
  offset = std::min(offset, text.size());
  return 1 + static_cast<int>(std::count(text.begin(), text.begin() + offset, '\n'));
}

int LineOfJsonKey(std::string_view text, const std::vector<std::string>& path) {
  size_t offset = 0;
  int skip = 0;
  for (const std::string& key : path) {
    if (!key.empty() && key.front() == '[') {
      skip = std::atoi(key.c_str() + 1);
      continue;
    }
    const std::string quoted = "\"" + key + "\"";
    for (int k = 0; k <= skip; ++k) {
      offset = text.find(quoted, offset);
      if (offset == std::string_view::npos) return 0;
      offset += quoted.size();
    }
    skip = 0;
  }
  return offset == 0 ? 0 : LineOfOffset(text, offset);
}

}  // namespace a3d
