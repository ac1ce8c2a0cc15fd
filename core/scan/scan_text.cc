#include "core/scan/scan_text.h"

#include <charconv>
#include <cmath>
#include <limits>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "core/util/delimited_text.h"
#include "core/util/status.h"

namespace a3d {
namespace {

constexpr int64_t kNsPerSecond = 1'000'000'000;
constexpr int64_t kMaxWholeSeconds = std::numeric_limits<int64_t>::max() / kNsPerSecond - 1;

bool IsDigit(char c) { return c >= '0' && c <= '9'; }

// Value of up to 9 fraction digits in ns, rounded half up on the 10th digit.
int64_t FractionToNs(std::string_view digits) {
  int64_t ns = 0;
  for (int i = 0; i < 9; ++i) {
    ns = ns * 10 + (i < static_cast<int>(digits.size()) ? digits[i] - '0' : 0);
  }
  if (digits.size() > 9 && digits[9] >= '5') ++ns;
  return ns;
}

// "[+-]digits[.digits]" with at least one digit; nullopt when `text` is not of that form.
std::optional<int64_t> ParsePlainDecimalSeconds(std::string_view text) {
  bool negative = false;
  if (!text.empty() && (text[0] == '-' || text[0] == '+')) {
    negative = text[0] == '-';
    text.remove_prefix(1);
  }
  const size_t dot = text.find('.');
  const std::string_view whole = text.substr(0, dot);
  const std::string_view fraction = dot == std::string_view::npos ? "" : text.substr(dot + 1);
  if (whole.empty() && fraction.empty()) return std::nullopt;
  for (std::string_view part : {whole, fraction}) {
    for (char c : part) {
      if (!IsDigit(c)) return std::nullopt;
    }
  }
  int64_t seconds = 0;
  for (char c : whole) {
    seconds = seconds * 10 + (c - '0');
    if (seconds > kMaxWholeSeconds) return std::nullopt;
  }
  const int64_t ns = seconds * kNsPerSecond + FractionToNs(fraction);
  return negative ? -ns : ns;
}

}  // namespace

std::optional<int64_t> ParseSecondsToNs(std::string_view text) {
  text = ToStd(absl::StripAsciiWhitespace(ToAbsl(text)));
  if (std::optional<int64_t> exact = ParsePlainDecimalSeconds(text)) return exact;
  // Only exponent forms reach the double fallback; "nan", "inf" and garbage are rejected.
  if (text.find_first_of("eE") == std::string_view::npos) return std::nullopt;
  const std::optional<double> seconds = ParseDouble(text);
  if (!seconds || !std::isfinite(*seconds) ||
      std::abs(*seconds) > static_cast<double>(kMaxWholeSeconds)) {
    return std::nullopt;
  }
  return std::llround(*seconds * 1e9);
}

std::string FormatNsAsSeconds(int64_t timestamp_ns) {
  const bool negative = timestamp_ns < 0;
  // Work on the magnitude; int64 min has none, but is far outside any timestamp we accept.
  const uint64_t magnitude =
      negative ? 0 - static_cast<uint64_t>(timestamp_ns) : static_cast<uint64_t>(timestamp_ns);
  const uint64_t seconds = magnitude / kNsPerSecond;
  const uint64_t fraction_ns = magnitude % kNsPerSecond;
  std::string fraction = std::to_string(fraction_ns);
  fraction.insert(0, 9 - fraction.size(), '0');
  if (fraction_ns % 1000 == 0) fraction.resize(6);
  return absl::StrCat(negative ? "-" : "", seconds, ".", fraction);
}

std::string FormatDoubleExact(double value) {
  char buffer[64];
  const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
  return std::string(buffer, result.ptr);
}

std::vector<TextLine> SplitTextLines(std::string_view content, char comment) {
  std::vector<TextLine> lines;
  if (content.substr(0, 3) == "\xEF\xBB\xBF") content.remove_prefix(3);
  int line_number = 0;
  for (absl::string_view raw : absl::StrSplit(ToAbsl(content), '\n')) {
    ++line_number;
    const std::string_view line = ToStd(absl::StripAsciiWhitespace(raw));
    if (line.empty() || (comment != '\0' && line.front() == comment)) continue;
    TextLine text_line{line_number, {}};
    for (absl::string_view field :
         absl::StrSplit(ToAbsl(line), absl::ByAnyChar(" \t\r"), absl::SkipEmpty())) {
      text_line.fields.push_back(ToStd(field));
    }
    lines.push_back(std::move(text_line));
  }
  return lines;
}

std::string WhereLine(std::string_view source, const TextLine& line) {
  return absl::StrCat(ToAbsl(source), ":", line.line_number);
}

std::string QuoteLine(const TextLine& line) {
  constexpr size_t kMaxChars = 80;
  std::string joined;
  for (std::string_view field : line.fields) {
    absl::StrAppend(&joined, joined.empty() ? "" : " ", ToAbsl(field));
  }
  if (joined.size() > kMaxChars) joined = absl::StrCat(joined.substr(0, kMaxChars), "...");
  return absl::StrCat("\"", joined, "\"");
}

}  // namespace a3d
