#include "client/cli_text.h"

#include <cmath>
#include <sstream>

#include "gtest/gtest.h"

namespace a3d::client {
namespace {

TEST(TableTest, AlignsColumnsAndRightAlignsNumbers) {
  Table table({{"ID", Table::Align::kRight}, {"NAME"}, {"STATE"}});
  table.AddRow({"1", "shop-a", "ready"});
  table.AddRow({"12", "a-much-longer-name", "registered"});
  EXPECT_EQ(table.Render(),
            "ID  NAME                STATE\n"
            " 1  shop-a              ready\n"
            "12  a-much-longer-name  registered\n");
  EXPECT_EQ(table.rows(), 2u);
}

TEST(TableTest, CountsUtf8CodePointsAndFillsMissingCells) {
  Table table({{"LABEL"}, {"N", Table::Align::kRight}, {"NOTE"}});
  table.AddRow({"Jürgen", "3"});       // NOTE missing: printed empty, no trailing blanks
  table.AddRow({"P01", "10", "ok"});
  EXPECT_EQ(table.Render(),
            "LABEL    N  NOTE\n"
            "Jürgen   3\n"
            "P01     10  ok\n");
}

TEST(FieldListTest, AlignsValues) {
  FieldList fields;
  fields.Add("id", "7");
  fields.Add("ingest job", "12");
  fields.Add("empty", "");
  EXPECT_EQ(fields.Render(),
            "id:          7\n"
            "ingest job:  12\n"
            "empty:\n");
}

TEST(TextTest, TruncatesWithEllipsis) {
  EXPECT_EQ(Truncate("short", 10), "short");
  EXPECT_EQ(Truncate("0123456789abc", 10), "0123456...");
  EXPECT_EQ(Truncate("äöüäöüäöüäöü", 5), "äö...");
  EXPECT_EQ(DisplayWidth("äöü"), 3u);
}

TEST(TextTest, FormatsTimesSizesAndDurations) {
  EXPECT_EQ(FormatUnixNs(0), "-");
  EXPECT_EQ(FormatUnixNs(int64_t{1714557600} * 1'000'000'000 + 123), "2024-05-01T10:00:00Z");
  EXPECT_EQ(FormatBytes(512), "512 B");
  EXPECT_EQ(FormatBytes(1536), "1.5 KiB");
  EXPECT_EQ(FormatBytes(int64_t{3} << 30), "3.0 GiB");
  EXPECT_EQ(FormatDurationNs(850'000'000), "850 ms");
  EXPECT_EQ(FormatDurationNs(12'340'000'000), "12.3 s");
  EXPECT_EQ(FormatDurationNs(int64_t{245} * 1'000'000'000), "4 min 05 s");
  EXPECT_EQ(FormatDurationNs(int64_t{7380} * 1'000'000'000), "2 h 03 min");
}

TEST(ProgressBarTest, RendersFractionAndMessage) {
  EXPECT_EQ(RenderProgressBar(0.52, "decoding video", 10), "[#####     ]  52% decoding video");
  EXPECT_EQ(RenderProgressBar(0.0, "", 10), "[          ]   0%");
  EXPECT_EQ(RenderProgressBar(1.0, "done", 4), "[####] 100% done");
  // Out-of-range and NaN fractions from a misbehaving server are clamped, not crashed on.
  EXPECT_EQ(RenderProgressBar(1.7, "", 4), "[####] 100%");
  EXPECT_EQ(RenderProgressBar(-0.3, "", 4), "[    ]   0%");
  EXPECT_EQ(RenderProgressBar(std::nan(""), "", 4), "[    ]   0%");
  EXPECT_EQ(FormatPercent(0.999), "99%");
}

TEST(ProgressLineTest, RedrawsInPlaceOnATty) {
  std::ostringstream out;
  {
    ProgressLine line(out, /*is_tty=*/true, 0.0, 10);
    line.Update(0.1, "a");
    line.Update(0.1, "a");   // unchanged: not redrawn
    line.Update(0.5, "b");
  }  // the destructor ends the line
  EXPECT_EQ(out.str(), "\r[#         ]  10% a\033[K\r[#####     ]  50% b\033[K\n");
}

TEST(ProgressLineTest, WritesOneLinePerChangeElsewhere) {
  std::ostringstream out;
  ProgressLine line(out, /*is_tty=*/false, 0.0, 10);
  line.Update(0.10, "decoding");
  line.Update(0.101, "decoding");  // same percent and message: no line
  line.Update(0.20, "decoding");
  line.Update(0.20, "writing");
  line.Finish();
  EXPECT_EQ(out.str(),
            "[#         ]  10% decoding\n"
            "[##        ]  20% decoding\n"
            "[##        ]  20% writing\n");
}

TEST(ProgressLineTest, StepsKeepNonTtyLogsShort) {
  std::ostringstream out;
  ProgressLine line(out, /*is_tty=*/false, /*line_step=*/0.25, 4);
  for (int i = 0; i <= 100; ++i) line.Update(i / 100.0, "uploading");
  // 0%, 25%, 50%, 75%, 100%: five lines for a hundred updates.
  EXPECT_EQ(out.str(),
            "[    ]   0% uploading\n"
            "[#   ]  25% uploading\n"
            "[##  ]  50% uploading\n"
            "[### ]  75% uploading\n"
            "[####] 100% uploading\n");
}

}  // namespace
}  // namespace a3d::client
