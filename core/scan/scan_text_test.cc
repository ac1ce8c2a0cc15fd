#include "core/scan/scan_text.h"

#include <random>

#include "gtest/gtest.h"

namespace a3d {
namespace {

TEST(ParseSecondsToNsTest, KeepsEveryDecimalOfEpochSeconds) {
  // A double holds 1305031102.175304 only to ~0.2 us; the exact parse must not drift.
  EXPECT_EQ(ParseSecondsToNs("1305031102.175304"), 1'305'031'102'175'304'000);
  EXPECT_EQ(ParseSecondsToNs("1305031098.6659"), 1'305'031'098'665'900'000);
  EXPECT_EQ(ParseSecondsToNs("1305031102.123456789"), 1'305'031'102'123'456'789);
  EXPECT_EQ(ParseSecondsToNs("0.000000001"), 1);
  EXPECT_EQ(ParseSecondsToNs("12"), 12'000'000'000);
  EXPECT_EQ(ParseSecondsToNs(".5"), 500'000'000);
  EXPECT_EQ(ParseSecondsToNs("7."), 7'000'000'000);
  EXPECT_EQ(ParseSecondsToNs("-1.5"), -1'500'000'000);
  EXPECT_EQ(ParseSecondsToNs(" 3.25 "), 3'250'000'000);
}

TEST(ParseSecondsToNsTest, RoundsBeyondNanoseconds) {
  EXPECT_EQ(ParseSecondsToNs("1.0000000004"), 1'000'000'000);
  EXPECT_EQ(ParseSecondsToNs("1.0000000005"), 1'000'000'001);
  EXPECT_EQ(ParseSecondsToNs("1.9999999999"), 2'000'000'000);  // carries into the seconds
}

TEST(ParseSecondsToNsTest, AcceptsExponentsAndRejectsGarbage) {
  EXPECT_EQ(ParseSecondsToNs("1.5e3"), 1'500'000'000'000);
  for (const char* bad : {"", "abc", "1.2.3", "1,5", "nan", "inf", "1e", "--1", ".", "0x10",
                          "99999999999999999999", "1e30"}) {
    EXPECT_FALSE(ParseSecondsToNs(bad).has_value()) << "'" << bad << "'";
  }
}

TEST(FormatNsAsSecondsTest, UsesTumPrecisionWhenExact) {
  EXPECT_EQ(FormatNsAsSeconds(1'305'031'102'175'304'000), "1305031102.175304");
  EXPECT_EQ(FormatNsAsSeconds(1'305'031'102'175'304'001), "1305031102.175304001");
  EXPECT_EQ(FormatNsAsSeconds(0), "0.000000");
  EXPECT_EQ(FormatNsAsSeconds(-1'500'000'000), "-1.500000");
}

TEST(FormatNsAsSecondsTest, RoundTripsExactly) {
  std::mt19937_64 rng(42);
  std::uniform_int_distribution<int64_t> timestamps(-2'000'000'000'000'000'000,
                                                    2'000'000'000'000'000'000);
  for (int i = 0; i < 10000; ++i) {
    const int64_t t_ns = timestamps(rng);
    ASSERT_EQ(ParseSecondsToNs(FormatNsAsSeconds(t_ns)), t_ns) << FormatNsAsSeconds(t_ns);
  }
}

TEST(FormatDoubleExactTest, RoundTripsAndStaysShort) {
  EXPECT_EQ(FormatDoubleExact(0.1), "0.1");
  EXPECT_EQ(FormatDoubleExact(-2.0), "-2");
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> values(-10, 10);
  for (int i = 0; i < 1000; ++i) {
    const double value = values(rng);
    EXPECT_EQ(std::stod(FormatDoubleExact(value)), value);
  }
}

TEST(SplitTextLinesTest, SkipsCommentsAndBlankLinesAndKeepsLineNumbers) {
  const std::string content = "\xEF\xBB\xBF# header\n\n1 a\r\n  # indented comment\n2\tb  c\n";
  const std::vector<TextLine> lines = SplitTextLines(content, '#');
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0].line_number, 3);
  EXPECT_EQ(lines[0].fields, (std::vector<std::string_view>{"1", "a"}));
  EXPECT_EQ(lines[1].line_number, 5);
  EXPECT_EQ(lines[1].fields, (std::vector<std::string_view>{"2", "b", "c"}));
  EXPECT_EQ(QuoteLine(lines[1]), "\"2 b c\"");
}

}  // namespace
}  // namespace a3d
