// The transfer client against an in-memory BlobService: uploads resume after a dropped
// stream and verify, re-uploads are free, downloads resume and reject corrupt bytes, and
// folders round-trip as FileTree blobs with the path rules enforced.

#include "proto/rpc/blob_transfer.h"

#include <random>

#include "core/util/sha256.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/rpc/channel.h"
#include "proto/rpc/fake_services.h"
#include "tests/support/test_support.h"

namespace a3d::rpc {
namespace {

namespace fs = std::filesystem;
namespace pb = ::attention3d::v1;
using ::testing::HasSubstr;

std::string RandomBytes(size_t size, uint32_t seed) {
  std::mt19937 rng(seed);
  std::string bytes(size, '\0');
  for (char& c : bytes) c = static_cast<char>(rng() & 0xff);
  return bytes;
}

class BlobTransferTest : public ::testing::Test {
 protected:
  void SetUp() override {
    state_ = std::make_shared<testing::FakeState>();
    state_->token = "secret";
    server_ = std::make_unique<testing::FakeServer>(state_);
    ASSERT_GT(server_->port(), 0);
    ChannelOptions channel_options;
    channel_options.address = server_->address();
    channel_options.token = "secret";
    auto channel = MakeChannel(channel_options);
    ASSERT_TRUE(channel.ok()) << channel.status();
    stub_ = pb::BlobService::NewStub(*channel);
    options_.token = "secret";
    options_.chunk_bytes = 256 * 1024;
  }

  std::shared_ptr<testing::FakeState> state_;
  std::unique_ptr<testing::FakeServer> server_;
  std::unique_ptr<pb::BlobService::Stub> stub_;
  TransferOptions options_;
  testing::TempDir dir_;
};

TEST_F(BlobTransferTest, UploadResumesAfterADroppedStreamAndVerifies) {
  const std::string bytes = RandomBytes(3 * 1024 * 1024 + 17, 1);
  testing::WriteTextFile(dir_ / "video.mp4", bytes);
  state_->fail_upload_stream_after_bytes = 1024 * 1024;
  std::vector<int64_t> progress;
  options_.progress = [&progress](int64_t done, int64_t total) { progress.push_back(done); };
  const auto blob = UploadFile(*stub_, 7, dir_ / "video.mp4", "video/mp4", options_);
  ASSERT_TRUE(blob.ok()) << blob.status();
  EXPECT_EQ(blob->sha256(), Sha256Hex(bytes));
  EXPECT_EQ(blob->size_bytes(), static_cast<int64_t>(bytes.size()));
  EXPECT_EQ(blob->media_type(), "video/mp4");
  std::lock_guard<std::mutex> lock(state_->mutex);
  EXPECT_EQ(state_->blobs.at(blob->sha256()), bytes);
  EXPECT_EQ(state_->upload_streams, 2);  // the dropped one and the resumed one
  // Resumed at the committed offset, not restarted: every byte arrived exactly once.
  EXPECT_EQ(state_->upload_bytes_received, static_cast<int64_t>(bytes.size()));
  EXPECT_EQ(state_->uploads.begin()->second.study_id().value(), 7);
  ASSERT_FALSE(progress.empty());
  EXPECT_EQ(progress.back(), static_cast<int64_t>(bytes.size()));
}

TEST_F(BlobTransferTest, StoredBlobIsNotSentAgain) {
  const std::string bytes = RandomBytes(1000, 2);
  ASSERT_TRUE(UploadBytes(*stub_, 1, bytes, "application/octet-stream", options_).ok());
  const auto again = UploadBytes(*stub_, 1, bytes, "text/csv", options_);
  ASSERT_TRUE(again.ok()) << again.status();
  EXPECT_EQ(again->media_type(), "text/csv");
  std::lock_guard<std::mutex> lock(state_->mutex);
  EXPECT_EQ(state_->upload_streams, 1);
}

TEST_F(BlobTransferTest, EmptyBlobRoundTrips) {
  const auto blob = UploadBytes(*stub_, 1, "", "text/plain", options_);
  ASSERT_TRUE(blob.ok()) << blob.status();
  EXPECT_EQ(blob->sha256(), Sha256Hex(""));
  const auto bytes = DownloadBlobBytes(*stub_, *blob, options_);
  ASSERT_TRUE(bytes.ok()) << bytes.status();
  EXPECT_EQ(*bytes, "");
}

TEST_F(BlobTransferTest, WrongTokenFailsAtOnce) {
  options_.token = "wrong";
  const auto blob = UploadBytes(*stub_, 1, "abc", "text/plain", options_);
  EXPECT_EQ(blob.status().code(), absl::StatusCode::kUnauthenticated);
}

TEST_F(BlobTransferTest, DownloadResumesFromTheOffsetReached) {
  const std::string bytes = RandomBytes(1024 * 1024 + 5, 3);
  const auto blob = UploadBytes(*stub_, 1, bytes, "video/mp4", options_);
  ASSERT_TRUE(blob.ok()) << blob.status();
  state_->fail_download_stream_after_bytes = 300 * 1024;
  ASSERT_TRUE(DownloadBlobToFile(*stub_, *blob, dir_ / "sub/copy.mp4", options_).ok());
  EXPECT_EQ(testing::ReadTextFile(dir_ / "sub/copy.mp4"), bytes);
  EXPECT_EQ(state_->download_streams, 2);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_ / "sub"), fs::directory_iterator()), 1);  // no temp file left
}

TEST_F(BlobTransferTest, CorruptStoredBytesAreDataLossAndLeaveNoFile) {
  const std::string bytes = RandomBytes(5000, 4);
  const auto blob = UploadBytes(*stub_, 1, bytes, "text/plain", options_);
  ASSERT_TRUE(blob.ok()) << blob.status();
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    state_->blobs[blob->sha256()][100] ^= 0x55;
  }
  const absl::Status status = DownloadBlobToFile(*stub_, *blob, dir_ / "copy.txt", options_);
  EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss) << status;
  EXPECT_THAT(std::string(status.message()), HasSubstr(blob->sha256()));
  EXPECT_TRUE(fs::is_empty(dir_.path()));
  pb::BlobRef bad = *blob;
  bad.set_sha256("not-a-sha");
  EXPECT_EQ(DownloadBlobBytes(*stub_, bad, options_).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(BlobTransferTest, TreeRoundTripSkipsHiddenFiles) {
  testing::WriteTextFile(dir_ / "up/recording.json", "{}");
  testing::WriteTextFile(dir_ / "up/streams/eda.csv", "timestamp_ns,eda_uS\n1,2\n");
  testing::WriteTextFile(dir_ / "up/empty.txt", "");
  testing::WriteTextFile(dir_ / "up/scene.mp4", RandomBytes(700 * 1024, 5));
  testing::WriteTextFile(dir_ / "up/.DS_Store", "hidden");
  testing::WriteTextFile(dir_ / "up/.git/config", "hidden");
  const auto tree = UploadTree(*stub_, 1, dir_ / "up", options_);
  ASSERT_TRUE(tree.ok()) << tree.status();
  EXPECT_EQ(tree->media_type(), kTreeMediaType);
  const auto json = DownloadBlobBytes(*stub_, *tree, options_);
  ASSERT_TRUE(json.ok());
  const auto parsed = ParseTree(*json);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  std::vector<std::string> paths;
  for (const auto& entry : parsed->entries()) paths.push_back(entry.path());
  EXPECT_THAT(paths, ::testing::ElementsAre("empty.txt", "recording.json", "scene.mp4", "streams/eda.csv"));
  EXPECT_EQ(parsed->entries(2).blob().media_type(), "video/mp4");

  ASSERT_TRUE(DownloadTree(*stub_, *tree, dir_ / "down", options_).ok());
  for (const std::string& path : paths) {
    EXPECT_EQ(testing::ReadTextFile(dir_ / "down" / path), testing::ReadTextFile(dir_ / "up" / path)) << path;
  }
  EXPECT_FALSE(fs::exists(dir_ / "down/.DS_Store"));
  const absl::Status again = DownloadTree(*stub_, *tree, dir_ / "down", options_);
  EXPECT_EQ(again.code(), absl::StatusCode::kAlreadyExists);
  // A blob that is not a tree is refused before anything is written.
  pb::BlobRef not_tree = parsed->entries(1).blob();
  EXPECT_EQ(DownloadTree(*stub_, not_tree, dir_ / "down2", options_).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_FALSE(fs::exists(dir_ / "down2"));
}

TEST_F(BlobTransferTest, FailedTreeDownloadLeavesNothing) {
  testing::WriteTextFile(dir_ / "up/a.txt", "a");
  testing::WriteTextFile(dir_ / "up/b.txt", "b");
  const auto tree = UploadTree(*stub_, 1, dir_ / "up", options_);
  ASSERT_TRUE(tree.ok()) << tree.status();
  {
    std::lock_guard<std::mutex> lock(state_->mutex);
    state_->blobs.erase(Sha256Hex("b"));
  }
  const absl::Status status = DownloadTree(*stub_, *tree, dir_ / "down", options_);
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound) << status;
  EXPECT_THAT(std::string(status.message()), ::testing::StartsWith("file tree entry 'b.txt': "));
  std::vector<std::string> left;
  for (const auto& entry : fs::directory_iterator(dir_.path())) left.push_back(entry.path().filename().string());
  EXPECT_THAT(left, ::testing::ElementsAre("up"));
}

std::string TreeJson(const std::vector<std::string>& paths) {
  pb::FileTree tree;
  for (const std::string& path : paths) {
    pb::TreeEntry* entry = tree.add_entries();
    entry->set_path(path);
    entry->mutable_blob()->set_sha256(Sha256Hex(path));
  }
  return TreeToJson(tree);
}

TEST(FileTree, PathRulesAreEnforced) {
  EXPECT_TRUE(ParseTree(TreeJson({"a/b.txt", "a/c.txt", "d"})).ok());
  const std::vector<std::pair<std::vector<std::string>, std::string>> bad = {
      {{"../etc/passwd"}, "'..' component"},
      {{"a/./b"}, "'.' component"},
      {{"a//b"}, "empty path component"},
      {{"/abs"}, "absolute path"},
      {{"a\\b"}, "backslash"},
      {{""}, "empty path"},
      {{"b", "a"}, "sorted and unique"},
      {{"a", "a"}, "sorted and unique"},
      {{"a", "a/b"}, "is a file and also a folder"},
  };
  for (const auto& [paths, message] : bad) {
    const auto tree = ParseTree(TreeJson(paths));
    EXPECT_EQ(tree.status().code(), absl::StatusCode::kInvalidArgument) << paths[0];
    EXPECT_THAT(std::string(tree.status().message()), HasSubstr(message)) << paths[0];
  }
  EXPECT_THAT(std::string(ParseTree(R"({"entries": [{"path": "a", "blob": {"sha256": "xyz"}}]})").status().message()),
              HasSubstr("not 64 lower-case hex"));
  EXPECT_FALSE(ParseTree("{not json").ok());
  EXPECT_FALSE(ParseTree(R"({"entries": [], "extra": 1})").ok());
}

TEST(FileTree, MediaTypes) {
  EXPECT_EQ(MediaTypeForPath("scene.MP4"), "video/mp4");
  EXPECT_EQ(MediaTypeForPath("thumbnails/000.jpg"), "image/jpeg");
  EXPECT_EQ(MediaTypeForPath("summary.json"), "application/json");
  EXPECT_EQ(MediaTypeForPath("gaze ps1.raw"), "application/octet-stream");
}

}  // namespace
}  // namespace a3d::rpc
