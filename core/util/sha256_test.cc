#include "core/util/sha256.h"

#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d {
namespace {

using ::testing::HasSubstr;

// FIPS 180-2 / NIST test vectors.
constexpr char kEmptyHex[] = "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855";
constexpr char kAbcHex[] = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
constexpr char kTwoBlockHex[] =
    "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1";
constexpr char kTwoBlockText[] = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";

TEST(Sha256Test, KnownVectors) {
  EXPECT_EQ(Sha256Hex(""), kEmptyHex);
  EXPECT_EQ(Sha256Hex("abc"), kAbcHex);
  EXPECT_EQ(Sha256Hex(kTwoBlockText), kTwoBlockHex);
}

TEST(Sha256Test, IncrementalMatchesOneShotAndResetsAfterFinish) {
  Sha256 hasher;
  const std::string text = kTwoBlockText;
  for (size_t i = 0; i < text.size(); i += 7) hasher.Update(std::string_view(text).substr(i, 7));
  EXPECT_EQ(hasher.FinishHex(), kTwoBlockHex);
  // Reset: the next message starts from scratch.
  hasher.Update("a");
  hasher.Update("");
  hasher.Update("bc");
  EXPECT_EQ(hasher.FinishHex(), kAbcHex);
  EXPECT_EQ(hasher.FinishHex(), kEmptyHex);
}

TEST(Sha256Test, FileHashStreamsLargerThanOneChunk) {
  testing::TempDir dir;
  std::string content;
  for (int i = 0; i < 300000; ++i) content += static_cast<char>('a' + i % 26) + std::string("0123");
  testing::WriteTextFile(dir / "big.bin", content);  // 1.5 MB: more than one read chunk
  auto hex = Sha256FileHex(dir / "big.bin");
  ASSERT_TRUE(hex.ok()) << hex.status();
  EXPECT_EQ(*hex, Sha256Hex(content));

  testing::WriteTextFile(dir / "empty.bin", "");
  EXPECT_EQ(Sha256FileHex(dir / "empty.bin").value(), kEmptyHex);
}

TEST(Sha256Test, MissingFileErrorNamesIt) {
  testing::TempDir dir;
  auto hex = Sha256FileHex(dir / "absent.bin");
  ASSERT_FALSE(hex.ok());
  EXPECT_EQ(hex.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(std::string(hex.status().message()), HasSubstr("absent.bin"));
}

TEST(Sha256Test, IsSha256Hex) {
  EXPECT_TRUE(IsSha256Hex(kAbcHex));
  EXPECT_FALSE(IsSha256Hex(""));
  EXPECT_FALSE(IsSha256Hex(std::string(kAbcHex).substr(1)));           // 63 chars
  EXPECT_FALSE(IsSha256Hex(std::string(kAbcHex) + "0"));               // 65 chars
  std::string upper = kAbcHex;
  upper[0] = 'B';
  EXPECT_FALSE(IsSha256Hex(upper));                                    // upper case
  std::string slash = kAbcHex;
  slash[10] = '/';
  EXPECT_FALSE(IsSha256Hex(slash));                                    // path characters
}

}  // namespace
}  // namespace a3d
