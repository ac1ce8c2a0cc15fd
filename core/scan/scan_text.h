#pragma once
// Text helpers shared by the scan list formats (TUM lists, trajectory.log, ICL pose.txt):
// exact decimal-seconds timestamps, lossless number formatting, and a line splitter.
//
// The formats here have a fixed number of fields per line, so their errors are phrased per
// line in the format's own words ("expected 'timestamp filename'"); DelimitedTable, which
// takes the field count from the first row, cannot say that, hence this small splitter.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace a3d {

// Parses decimal seconds ("1305031102.175304") into nanoseconds without going through a
// double, so 10-digit epoch seconds keep every decimal. Digits beyond the 9th are rounded.
// Exponent forms ("1.3e9") fall back to double parsing. nullopt for anything else,
// non-finite values, or values outside int64 nanoseconds.
std::optional<int64_t> ParseSecondsToNs(std::string_view text);

// Decimal seconds: 6 decimals (TUM's precision) when the value is a whole microsecond,
// else 9, so ParseSecondsToNs(FormatNsAsSeconds(t)) == t for every t.
std::string FormatNsAsSeconds(int64_t timestamp_ns);

// Shortest text that parses back to exactly `value` ("0.1", "1e-08").
std::string FormatDoubleExact(double value);

struct TextLine {
  int line_number = 0;                   // 1-based
  std::vector<std::string_view> fields;  // views into the content passed to SplitTextLines
};

// Non-empty lines of whitespace-separated fields. Lines whose first non-blank character is
// `comment` are skipped ('\0' disables comments); a UTF-8 BOM and '\r' are ignored.
std::vector<TextLine> SplitTextLines(std::string_view content, char comment = '#');

// The fields of `line` joined by single spaces, quoted and shortened for messages.
std::string QuoteLine(const TextLine& line);

// "source:line", the prefix of every message about one line.
std::string WhereLine(std::string_view source, const TextLine& line);

}  // namespace a3d
