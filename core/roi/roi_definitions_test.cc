#include "core/roi/roi_definitions.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "tests/support/test_support.h"

namespace a3d::roi {
namespace {

using ::testing::HasSubstr;

TEST(RoiDefinitionsTest, ReadsWhatItWrites) {
  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir.path() / "front.png", "x");
  a3d::testing::WriteTextFile(dir.path() / "side.png", "x");
  const std::vector<RoiDefinition> written = {
      {4, "cereal", {{0, dir.path() / "front.png"}, {1, dir.path() / "side.png"}}}, {9, "soap", {{0, dir.path() / "side.png"}}}};
  ASSERT_TRUE(WriteRoiDefinitionsJson(written, dir.path() / "roi_definitions.json").ok());
  auto read = ReadRoiDefinitionsJson(dir.path() / "roi_definitions.json");
  ASSERT_TRUE(read.ok()) << read.status();
  ASSERT_EQ(read->size(), 2u);
  EXPECT_EQ((*read)[0].id, 4);
  EXPECT_EQ((*read)[0].name, "cereal");
  ASSERT_EQ((*read)[0].parts.size(), 2u);
  EXPECT_EQ((*read)[0].parts[1].part, 1);
  EXPECT_EQ((*read)[0].parts[1].image, dir.path() / "side.png");
  EXPECT_THAT(a3d::testing::ReadTextFile(dir.path() / "roi_definitions.json"), HasSubstr("\"side.png\""));
}

TEST(RoiDefinitionsTest, BadDefinitionsNameTheRoiAndTheField) {
  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir.path() / "a.png", "x");
  auto error_for = [&](const std::string& text) {
    a3d::testing::WriteTextFile(dir.path() / "d.json", text);
    return std::string(ReadRoiDefinitionsJson(dir.path() / "d.json").status().message());
  };
  EXPECT_THAT(error_for(R"({"rois": [{"id": 0, "name": "a", "parts": [{"image": "a.png"}]}]})"),
              HasSubstr("rois[0]: 'id' must be a positive integer"));
  EXPECT_THAT(error_for(R"({"rois": [{"id": 1, "name": "a", "parts": [{"image": "a.png"}]},
                                     {"id": 1, "name": "b", "parts": [{"image": "a.png"}]}]})"),
              HasSubstr("rois[1] (id 1): id used twice"));
  EXPECT_THAT(error_for(R"({"rois": [{"id": 1, "name": "a", "parts": [{"image": "a.png"}]},
                                     {"id": 2, "name": "a", "parts": [{"image": "a.png"}]}]})"),
              HasSubstr("name 'a' used twice"));
  EXPECT_THAT(error_for(R"({"rois": [{"id": 1, "name": "a", "parts": []}]})"), HasSubstr("'parts' must be a non-empty"));
  EXPECT_THAT(error_for(R"({"rois": [{"id": 3, "name": "a", "parts": [{"image": "missing.png"}]}]})"),
              HasSubstr("rois[0] (id 3): parts[0]: image"));
  EXPECT_THAT(error_for("{"), HasSubstr("not valid JSON"));
}

TEST(RoiDefinitionsTest, OneRoiPerProductOfTheSimulatorsReferences) {
  a3d::testing::TempDir dir;
  a3d::testing::WriteTextFile(dir.path() / "references.json", R"({"references": [
      {"product": "tea", "image": "tea.png", "roi_ids": [3, 9]},
      {"product": "tea-variant1", "image": "tea-variant1.png", "roi_ids": [4]}]})");
  auto defs = RoiDefinitionsFromReferences(dir.path() / "references.json");
  ASSERT_TRUE(defs.ok()) << defs.status();
  ASSERT_EQ(defs->size(), 2u);
  EXPECT_EQ((*defs)[1].id, 2);
  EXPECT_EQ((*defs)[1].name, "tea-variant1");
  EXPECT_EQ((*defs)[1].parts[0].image, dir.path() / "tea-variant1.png");
}

}  // namespace
}  // namespace a3d::roi
