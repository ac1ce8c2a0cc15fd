#pragma once
// Line numbers for error messages about text files whose parsers keep no positions
// (nlohmann::json): "camera.json:7: key 'fx' ...".

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace a3d {

// 1-based line of byte `offset` in `text` (clamped to the end).
int LineOfOffset(std::string_view text, size_t offset);

// Line of the JSON key at `path` (e.g. {"hd_camera", "fx"}): each quoted key is searched for
// after the previous one; an element "[k]" makes the search for the next key skip k
// occurrences (arrays of objects that all have that key). A heuristic, enough to point a
// person at the right line; 0 when not found.
int LineOfJsonKey(std::string_view text, const std::vector<std::string>& path);

}  // namespace a3d
