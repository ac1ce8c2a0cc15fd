#pragma once
// Helpers for the scan tests (compiled into scan_test only): synthetic scans, small
// images, and an assertion for "error names file and line".

#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "core/scan/scan.h"
#include "gtest/gtest.h"

namespace a3d::testing {

// `frame_count` colour images at ~30 Hz from a TUM-like epoch time with ns-precise stamps,
// depth 3.1 ms later, a seeded random trajectory at 100 Hz, and (with_hd) an HD stream.
RgbdScan MakeSyntheticScan(int frame_count, bool with_hd);

// A 16-bit single-channel PNG whose pixels are `value`, except the first `zero_pixels`
// (row-major) which are 0 (no measurement).
void WriteDepthPng(const std::filesystem::path& path, int width, int height, uint16_t value,
                   int zero_pixels = 0);
void WriteGrey8Png(const std::filesystem::path& path, int width, int height);
void WriteColourPng(const std::filesystem::path& path, int width, int height);

// `text` with line `line_number` (1-based) replaced by `replacement`.
std::string ReplaceLine(std::string text, int line_number, std::string_view replacement);

// Expects `status` to have `code` and a message naming `file` (its file name) and, when
// line > 0, "file:line".
void ExpectErrorAt(const absl::Status& status, absl::StatusCode code, std::string_view file,
                   int line);

}  // namespace a3d::testing
