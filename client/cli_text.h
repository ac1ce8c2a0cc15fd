#pragma once
// Text output of the `a3d` server commands: aligned tables, times, sizes, and the progress
// bar drawn on stderr while uploading or watching a job. No terminal library: a TTY gets
// the bar redrawn in place with '\r', anything else one line per change.

#include <cstdint>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace a3d::client {

// Columns separated by two spaces, each as wide as its widest cell (counted in UTF-8 code
// points); right-aligned columns are for numbers. The last column is not padded.
class Table {
 public:
  enum class Align { kLeft, kRight };
  struct Column {
    std::string header;
    Align align = Align::kLeft;
  };

  explicit Table(std::vector<Column> columns);
  // `cells` must have one entry per column (missing ones print empty, extra ones are dropped).
  void AddRow(std::vector<std::string> cells);
  size_t rows() const { return rows_.size(); }
  // Header line, then one line per row, each ending in '\n'.
  std::string Render() const;

 private:
  std::vector<Column> columns_;
  std::vector<std::vector<std::string>> rows_;
};

// "field: value" lines with the values aligned (the `show` commands).
class FieldList {
 public:
  void Add(std::string field, std::string value);
  std::string Render() const;

 private:
  std::vector<std::pair<std::string, std::string>> fields_;
};

// Number of code points in UTF-8 `text` (display width for the scripts labels use).
size_t DisplayWidth(std::string_view text);
// At most `max_width` code points: longer text ends in "...".
std::string Truncate(std::string_view text, size_t max_width);

// "2024-05-01T10:00:00Z" (UTC); "-" for 0.
std::string FormatUnixNs(int64_t unix_ns);
// "512 B", "1.5 KiB", "3.2 MiB", "1.0 GiB".
std::string FormatBytes(int64_t bytes);
// "850 ms", "12.3 s", "4 min 05 s", "2 h 03 min".
std::string FormatDurationNs(int64_t duration_ns);
// "52%": the floor of fraction * 100, clamped to [0, 100].
std::string FormatPercent(double fraction);

// "[#####     ]  52% decoding video": `width` cells of '#' for the done part (floor), the
// percentage right-aligned in 4 characters, then the message when there is one.
std::string RenderProgressBar(double fraction, std::string_view message, int width = 30);

// One progress bar on a stream. On a TTY each Update redraws the line in place; otherwise
// a line is written only when the message changes or the fraction crosses the next
// multiple of `line_step` (0: any change of the printed percentage), so logs stay short.
class ProgressLine {
 public:
  ProgressLine(std::ostream& out, bool is_tty, double line_step = 0.0, int width = 30);
  ~ProgressLine();  // Finish()
  ProgressLine(const ProgressLine&) = delete;
  ProgressLine& operator=(const ProgressLine&) = delete;

  void Update(double fraction, std::string_view message);
  // Ends a TTY line with '\n' (so what follows starts on its own line). Idempotent.
  void Finish();

 private:
  std::ostream& out_;
  bool is_tty_;
  double line_step_;
  int width_;
  bool drawn_ = false;      // a TTY line is on screen without its '\n'
  bool any_line_ = false;   // something was printed (non-TTY)
  std::string last_line_;
  std::string last_message_;
  int64_t last_step_ = -1;
};

}  // namespace a3d::client
