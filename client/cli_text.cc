#include "client/cli_text.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <ctime>

namespace a3d::client {

Table::Table(std::vector<Column> columns) : columns_(std::move(columns)) {}

void Table::AddRow(std::vector<std::string> cells) {
  cells.resize(columns_.size());
  rows_.push_back(std::move(cells));
}

std::string Table::Render() const {
  std::vector<size_t> widths(columns_.size(), 0);
  for (size_t c = 0; c < columns_.size(); ++c) {
    widths[c] = DisplayWidth(columns_[c].header);
    for (const auto& row : rows_) widths[c] = std::max(widths[c], DisplayWidth(row[c]));
  }
  const auto render_line = [&](const auto& cell_at) {
    std::string line;
    for (size_t c = 0; c < columns_.size(); ++c) {
      const std::string& cell = cell_at(c);
      const std::string padding(widths[c] - DisplayWidth(cell), ' ');
      const bool last = c + 1 == columns_.size();
      if (columns_[c].align == Align::kRight) {
        line += padding + cell;
      } else {
        line += cell;
        if (!last) line += padding;
      }
      if (!last) line += "  ";
    }
    // Trailing blanks of empty last cells help nobody.
    line.erase(line.find_last_not_of(' ') + 1);
    return line + "\n";
  };
  std::string text = render_line([&](size_t c) -> const std::string& { return columns_[c].header; });
  for (const auto& row : rows_) text += render_line([&](size_t c) -> const std::string& { return row[c]; });
  return text;
}

void FieldList::Add(std::string field, std::string value) {
  fields_.emplace_back(std::move(field), std::move(value));
}

std::string FieldList::Render() const {
  size_t width = 0;
  for (const auto& [field, value] : fields_) width = std::max(width, DisplayWidth(field) + 1);
  std::string text;
  for (const auto& [field, value] : fields_) {
    const std::string label = field + ":";
    text += label + std::string(width - DisplayWidth(label) + 2, ' ') + value;
    text.erase(text.find_last_not_of(' ') + 1);
    text += "\n";
  }
  return text;
}

size_t DisplayWidth(std::string_view text) {
  return static_cast<size_t>(
      std::count_if(text.begin(), text.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

std::string Truncate(std::string_view text, size_t max_width) {
  if (DisplayWidth(text) <= max_width) return std::string(text);
  const size_t keep = max_width > 3 ? max_width - 3 : 0;
  size_t points = 0, end = 0;
  for (; end < text.size(); ++end) {
    const bool starts_point = (static_cast<unsigned char>(text[end]) & 0xC0) != 0x80;
    if (starts_point && points++ == keep) break;
  }
  return std::string(text.substr(0, end)) + "...";
}

std::string FormatUnixNs(int64_t unix_ns) {
  if (unix_ns == 0) return "-";
  const std::time_t seconds = static_cast<std::time_t>(unix_ns / 1'000'000'000);
  std::tm utc{};
  gmtime_r(&seconds, &utc);
  char text[32];
  std::strftime(text, sizeof(text), "%Y-%m-%dT%H:%M:%SZ", &utc);
  return text;
}

std::string FormatBytes(int64_t bytes) {
  if (bytes < 1024) return fmt::format("{} B", bytes);
  static const char* kUnits[] = {"KiB", "MiB", "GiB", "TiB"};
  double value = static_cast<double>(bytes);
  int unit = -1;
  while (value >= 1024.0 && unit < 3) {
    value /= 1024.0;
    ++unit;
  }
  return fmt::format("{:.1f} {}", value, kUnits[unit]);
}

std::string FormatDurationNs(int64_t duration_ns) {
  const int64_t ms = duration_ns / 1'000'000;
  if (ms < 1000) return fmt::format("{} ms", ms);
  if (ms < 60'000) return fmt::format("{:.1f} s", static_cast<double>(ms) / 1000.0);
  const int64_t s = ms / 1000;
  if (s < 3600) return fmt::format("{} min {:02} s", s / 60, s % 60);
  return fmt::format("{} h {:02} min", s / 3600, (s % 3600) / 60);
}

namespace {

// Whole percent done; a NaN (a broken server value) counts as 0.
int PercentOf(double fraction) {
  if (!(fraction > 0.0)) return 0;
  return static_cast<int>(std::floor(std::min(fraction, 1.0) * 100.0 + 1e-9));
}

}  // namespace

std::string FormatPercent(double fraction) { return fmt::format("{}%", PercentOf(fraction)); }

std::string RenderProgressBar(double fraction, std::string_view message, int width) {
  width = std::max(width, 1);
  const int filled = std::min(width, PercentOf(fraction) * width / 100);
  std::string line = "[" + std::string(filled, '#') + std::string(width - filled, ' ') + "] ";
  line += fmt::format("{:>4}", FormatPercent(fraction));
  if (!message.empty()) {
    line += " ";
    line += message;
  }
  return line;
}

ProgressLine::ProgressLine(std::ostream& out, bool is_tty, double line_step, int width)
    : out_(out), is_tty_(is_tty), line_step_(line_step), width_(width) {}

ProgressLine::~ProgressLine() { Finish(); }

void ProgressLine::Update(double fraction, std::string_view message) {
  const std::string line = RenderProgressBar(fraction, message, width_);
  if (is_tty_) {
    if (drawn_ && line == last_line_) return;
    // "\033[K" clears what a longer previous line left to the right.
    out_ << '\r' << line << "\033[K" << std::flush;
    drawn_ = true;
  } else {
    const int64_t step = line_step_ > 0.0 ? static_cast<int64_t>(std::floor(PercentOf(fraction) / (line_step_ * 100.0) + 1e-9))
                                          : PercentOf(fraction);
    if (any_line_ && step == last_step_ && message == last_message_) return;
    out_ << line << '\n' << std::flush;
    any_line_ = true;
    last_step_ = step;
    last_message_ = std::string(message);
  }
  last_line_ = line;
}

void ProgressLine::Finish() {
  if (!drawn_) return;
  out_ << '\n' << std::flush;
  drawn_ = false;
}

}  // namespace a3d::client
