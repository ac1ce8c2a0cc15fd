#include "core/features/vocabulary_tree.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <random>
#include <set>
#include <string>

#include "core/util/file_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/support/test_support.h"

namespace a3d::features {
namespace {

using ::testing::HasSubstr;

// Synthetic descriptors: "prototypes" (random SIFT-like byte vectors) stand for distinct
// local appearances; an image is a mixture of a few prototypes, each seen several times
// with pixel noise.
class SyntheticScene {
 public:
  SyntheticScene(int num_prototypes, uint32_t seed) : rng_(seed) {
    std::uniform_int_distribution<int> byte(0, 120);
    prototypes_ = Descriptors(num_prototypes, 128);
    for (Eigen::Index r = 0; r < prototypes_.rows(); ++r) {
      for (int c = 0; c < 128; ++c) prototypes_(r, c) = static_cast<uint8_t>(byte(rng_));
    }
  }

  const Descriptors& prototypes() const { return prototypes_; }

  // A noisy observation of prototype `p` (each byte +- `noise`).
  void Observe(int p, int noise, uint8_t* out) {
    std::uniform_int_distribution<int> jitter(-noise, noise);
    for (int c = 0; c < 128; ++c)
      out[c] = static_cast<uint8_t>(std::clamp(prototypes_(p, c) + jitter(rng_), 0, 255));
  }

  // `counts[p]` observations of each prototype p in the map.
  Descriptors Image(const std::map<int, int>& counts, int noise) {
    int total = 0;
    for (const auto& [p, count] : counts) total += count;
    Descriptors image(total, 128);
    int row = 0;
    for (const auto& [p, count] : counts) {
      for (int i = 0; i < count; ++i) Observe(p, noise, image.row(row++).data());
    }
    return image;
  }

  // A mixture of `num_parts` random prototypes with 5..40 observations each.
  std::map<int, int> RandomMixture(int num_parts) {
    std::map<int, int> counts;
    std::uniform_int_distribution<int> prototype(0, static_cast<int>(prototypes_.rows()) - 1);
    std::uniform_int_distribution<int> count(5, 40);
    while (static_cast<int>(counts.size()) < num_parts) counts[prototype(rng_)] = count(rng_);
    return counts;
  }

 private:
  std::mt19937 rng_;
  Descriptors prototypes_;
};

std::vector<const Descriptors*> Pointers(const std::vector<Descriptors>& images) {
  std::vector<const Descriptors*> pointers;
  for (const Descriptors& image : images) pointers.push_back(&image);
  return pointers;
}

double DenseL1Score(const BowVector& a, const BowVector& b) {
  std::map<uint32_t, double> difference;
  for (const auto& [word, weight] : a) difference[word] += weight;
  for (const auto& [word, weight] : b) difference[word] -= weight;
  double l1 = 0;
  for (const auto& [word, value] : difference) l1 += std::abs(value);
  return 1 - 0.5 * l1;
}

// 20 images over 400 prototypes, a vocabulary of up to 8^3 words trained on them.
class VocabularyTest : public ::testing::Test {
 protected:
  static constexpr int kImages = 20;
  static constexpr int kNoise = 6;

  static void SetUpTestSuite() {
    scene_ = new SyntheticScene(400, 11);
    mixtures_ = new std::vector<std::map<int, int>>();
    images_ = new std::vector<Descriptors>();
    for (int i = 0; i < kImages; ++i) {
      mixtures_->push_back(scene_->RandomMixture(12));
      images_->push_back(scene_->Image(mixtures_->back(), kNoise));
    }
    VocabularyOptions options;
    options.branching = 8;
    options.depth = 3;
    auto tree = VocabularyTree::Train(Pointers(*images_), options);
    ASSERT_TRUE(tree.ok()) << tree.status();
    tree_ = new VocabularyTree(std::move(*tree));
  }
  static void TearDownTestSuite() {
    delete tree_;
    delete images_;
    delete mixtures_;
    delete scene_;
  }

  static int ImageId(int i) { return 1000 - 37 * i; }  // sparse, some negative

  static ImageDatabase Database() {
    ImageDatabase database;
    for (int i = 0; i < kImages; ++i) database.Add(ImageId(i), tree_->Transform((*images_)[i]));
    return database;
  }

  // Image i seen again: the same prototypes with fresh noise and about 20 % fewer views.
  static Descriptors NoisyCopy(int i) {
    std::map<int, int> counts = (*mixtures_)[i];
    for (auto& [p, count] : counts) count = std::max(1, count * 4 / 5);
    return scene_->Image(counts, kNoise);
  }

  static SyntheticScene* scene_;
  static std::vector<std::map<int, int>>* mixtures_;
  static std::vector<Descriptors>* images_;
  static VocabularyTree* tree_;
};
SyntheticScene* VocabularyTest::scene_ = nullptr;
std::vector<std::map<int, int>>* VocabularyTest::mixtures_ = nullptr;
std::vector<Descriptors>* VocabularyTest::images_ = nullptr;
VocabularyTree* VocabularyTest::tree_ = nullptr;

TEST_F(VocabularyTest, WordCountWithinTheTree) {
  EXPECT_FALSE(tree_->empty());
  EXPECT_GT(tree_->num_words(), 64);  // more than two full levels: the third level split
  EXPECT_LE(tree_->num_words(), 512);
  for (const Descriptors& image : *images_) {
    for (uint32_t word : tree_->Words(image))
      EXPECT_LT(word, static_cast<uint32_t>(tree_->num_words()));
  }
}

TEST_F(VocabularyTest, TransformIsSortedAndL1Normalised) {
  for (const Descriptors& image : *images_) {
    const BowVector bow = tree_->Transform(image);
    ASSERT_FALSE(bow.empty());
    double sum = 0;
    for (size_t e = 0; e < bow.size(); ++e) {
      EXPECT_GT(bow[e].second, 0);
      if (e > 0) {
        EXPECT_LT(bow[e - 1].first, bow[e].first);
      }
      sum += bow[e].second;
    }
    EXPECT_NEAR(sum, 1.0, 1e-5);
  }
  EXPECT_TRUE(tree_->Transform(Descriptors(0, 128)).empty());
}

TEST_F(VocabularyTest, ScoreIsDbow2L1) {
  const BowVector a = tree_->Transform((*images_)[0]);
  const BowVector again = tree_->Transform(NoisyCopy(0));
  EXPECT_NEAR(VocabularyTree::Score(a, a), 1.0, 1e-6);
  EXPECT_GT(VocabularyTree::Score(a, again), 0.6);
  for (int i = 1; i < kImages; ++i) {
    const BowVector b = tree_->Transform((*images_)[i]);
    const double score = VocabularyTree::Score(a, b);
    EXPECT_NEAR(score, DenseL1Score(a, b), 1e-5);
    EXPECT_NEAR(score, VocabularyTree::Score(b, a), 1e-12);
    // Images 0 and i share at most a couple of the 12 prototypes.
    std::set<int> shared;
    for (const auto& [p, count] : (*mixtures_)[i]) {
      if ((*mixtures_)[0].count(p)) shared.insert(p);
    }
    if (shared.empty()) {
      EXPECT_LT(score, 0.1) << "image " << i;
    }
    EXPECT_LT(score, 0.45) << "image " << i;
  }
  EXPECT_EQ(VocabularyTree::Score(a, {}), 0.0);
}

TEST_F(VocabularyTest, QueryFindsTheNoisyCopyFirst) {
  const ImageDatabase database = Database();
  ASSERT_EQ(database.size(), kImages);
  for (int i = 0; i < kImages; ++i) {
    const BowVector query = tree_->Transform(NoisyCopy(i));
    const auto results = database.Query(query, 5);
    ASSERT_FALSE(results.empty());
    EXPECT_EQ(results[0].image_id, ImageId(i)) << "image " << i;
    EXPECT_LE(results.size(), 5u);
    for (size_t r = 0; r < results.size(); ++r) {
      // The inverted file gives exactly the pairwise score.
      EXPECT_DOUBLE_EQ(results[r].score,
                       VocabularyTree::Score(query, *database.Get(results[r].image_id)));
      EXPECT_GT(results[r].score, 0);
      if (r > 0) {
        EXPECT_GE(results[r - 1].score, results[r].score);
      }
    }
  }
  EXPECT_EQ(database.Get(12345), nullptr);
  EXPECT_TRUE(database.Query(tree_->Transform((*images_)[0]), 0).empty());
}

TEST_F(VocabularyTest, AcceptFilterExcludesImages) {
  const ImageDatabase database = Database();
  const BowVector query = tree_->Transform(NoisyCopy(3));
  const auto all = database.Query(query, kImages);
  int calls = 0;
  const auto filtered = database.Query(query, kImages, [&](int id) {
    ++calls;
    return id != ImageId(3);
  });
  ASSERT_FALSE(filtered.empty());
  EXPECT_EQ(all[0].image_id, ImageId(3));
  ASSERT_EQ(filtered.size(), all.size() - 1);
  for (size_t r = 0; r < filtered.size(); ++r) {
    EXPECT_EQ(filtered[r].image_id, all[r + 1].image_id);
    EXPECT_EQ(filtered[r].score, all[r + 1].score);
  }
  EXPECT_LE(calls, kImages);  // once per candidate image, not per shared word
}

TEST(ImageDatabase, TiesBySmallerIdAndReAddReplaces) {
  ImageDatabase database;
  const BowVector a = {{1, 0.5f}, {4, 0.5f}};
  const BowVector b = {{2, 1.0f}};
  database.Add(9, a);
  database.Add(-3, a);
  database.Add(5, b);
  auto results = database.Query(a, 10);
  ASSERT_EQ(results.size(), 2u);  // image 5 shares no word: score 0, not listed
  EXPECT_EQ(results[0].image_id, -3);
  EXPECT_EQ(results[1].image_id, 9);
  EXPECT_DOUBLE_EQ(results[0].score, 1.0);

  database.Add(9, b);  // replaces 9's vector, also in the inverted file
  EXPECT_EQ(database.size(), 3);
  EXPECT_EQ(*database.Get(9), b);
  results = database.Query(a, 10);
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].image_id, -3);
  results = database.Query(b, 1);
  ASSERT_EQ(results.size(), 1u);
  EXPECT_EQ(results[0].image_id, 5);
}

// A small tree whose leaves each hold whole prototypes: noisy views of a prototype, and the
// prototype itself, always descend to the same word.
TEST(VocabularyTree, WordOfAPrototypeIsStableUnderNoise) {
  SyntheticScene scene(64, 5);
  std::vector<Descriptors> images;
  for (int i = 0; i < 8; ++i) {
    std::map<int, int> counts;
    for (int p = 8 * i; p < 8 * i + 8; ++p) counts[p] = 20;
    images.push_back(scene.Image(counts, 8));
  }
  VocabularyOptions options;
  options.branching = 4;
  options.depth = 2;
  auto tree = VocabularyTree::Train(Pointers(images), options);
  ASSERT_TRUE(tree.ok()) << tree.status();
  EXPECT_GT(tree->num_words(), 8);
  EXPECT_LE(tree->num_words(), 16);
  std::set<uint32_t> prototype_words;
  uint8_t noisy[128];
  for (int p = 0; p < 64; ++p) {
    const uint32_t word = tree->Word(scene.prototypes().row(p).data());
    prototype_words.insert(word);
    for (int trial = 0; trial < 20; ++trial) {
      scene.Observe(p, 8, noisy);
      ASSERT_EQ(tree->Word(noisy), word) << "prototype " << p;
    }
  }
  EXPECT_EQ(static_cast<int>(prototype_words.size()), tree->num_words());
}

TEST(VocabularyTree, SameTreeWithOneOrTwoThreadsAndSubsampling) {
  SyntheticScene scene(300, 21);
  std::vector<Descriptors> images;
  for (int i = 0; i < 40; ++i) images.push_back(scene.Image(scene.RandomMixture(15), 6));
  testing::TempDir dir;
  VocabularyOptions options;
  options.branching = 6;
  options.depth = 3;
  std::string previous;
  for (int threads : {1, 2, 3}) {
    options.num_threads = threads;
    auto tree = VocabularyTree::Train(Pointers(images), options);
    ASSERT_TRUE(tree.ok()) << tree.status();
    const auto path = dir / "tree.bin";
    ASSERT_TRUE(tree->Write(path).ok());
    auto bytes = ReadFileToString(path);
    ASSERT_TRUE(bytes.ok());
    if (!previous.empty()) {
      EXPECT_TRUE(*bytes == previous) << threads << " threads differ";
    }
    previous = *bytes;
  }
  options.max_training_descriptors = 2000;  // about a fifth of the descriptors
  options.num_threads = 2;
  auto subsampled = VocabularyTree::Train(Pointers(images), options);
  ASSERT_TRUE(subsampled.ok()) << subsampled.status();
  EXPECT_GT(subsampled->num_words(), 36);
  const BowVector bow = subsampled->Transform(images[0]);
  EXPECT_NEAR(VocabularyTree::Score(bow, bow), 1.0, 1e-6);
}

TEST_F(VocabularyTest, WriteReadRoundTrip) {
  testing::TempDir dir;
  ASSERT_TRUE(tree_->Write(dir / "vocabulary.bin").ok());
  auto read = VocabularyTree::Read(dir / "vocabulary.bin");
  ASSERT_TRUE(read.ok()) << read.status();
  EXPECT_EQ(read->num_words(), tree_->num_words());
  for (const Descriptors& image : *images_) {
    EXPECT_EQ(read->Words(image), tree_->Words(image));
    EXPECT_EQ(read->Transform(image), tree_->Transform(image));
  }

  const ImageDatabase database = Database();
  ASSERT_TRUE(database.Write(dir / "database.bin").ok());
  auto read_database = ImageDatabase::Read(dir / "database.bin");
  ASSERT_TRUE(read_database.ok()) << read_database.status();
  EXPECT_EQ(read_database->size(), database.size());
  for (int i = 0; i < kImages; ++i) {
    const BowVector query = read->Transform(NoisyCopy(i));
    const auto expected = database.Query(query, 8);
    const auto actual = read_database->Query(query, 8);
    ASSERT_EQ(actual.size(), expected.size());
    for (size_t r = 0; r < actual.size(); ++r) {
      EXPECT_EQ(actual[r].image_id, expected[r].image_id);
      EXPECT_EQ(actual[r].score, expected[r].score);
    }
  }
}

TEST_F(VocabularyTest, ReadRejectsTruncatedAndForeignFiles) {
  testing::TempDir dir;
  ASSERT_TRUE(tree_->Write(dir / "vocabulary.bin").ok());
  ASSERT_TRUE(Database().Write(dir / "database.bin").ok());
  for (const char* name : {"vocabulary.bin", "database.bin"}) {
    auto bytes = ReadFileToString(dir / name);
    ASSERT_TRUE(bytes.ok());
    for (size_t keep : {size_t{0}, size_t{6}, size_t{14}, bytes->size() / 2, bytes->size() - 1}) {
      const auto path = dir / ("cut_" + std::to_string(keep) + "_" + name);
      ASSERT_TRUE(WriteFileAtomically(path, std::string_view(*bytes).substr(0, keep)).ok());
      const absl::Status status = std::string(name) == "vocabulary.bin"
                                      ? VocabularyTree::Read(path).status()
                                      : ImageDatabase::Read(path).status();
      EXPECT_EQ(status.code(), absl::StatusCode::kDataLoss) << keep << " bytes of " << name;
      EXPECT_THAT(std::string(status.message()), HasSubstr(path.filename().string()));
    }
  }
  // Each reader refuses the other's file, and a missing file is NotFound.
  const auto wrong = VocabularyTree::Read(dir / "database.bin").status();
  EXPECT_EQ(wrong.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(wrong.message()), HasSubstr("bad magic"));
  EXPECT_EQ(ImageDatabase::Read(dir / "vocabulary.bin").status().code(),
            absl::StatusCode::kDataLoss);
  EXPECT_EQ(VocabularyTree::Read(dir / "none.bin").status().code(), absl::StatusCode::kNotFound);

  // A corrupt child index (first node's first child pointing past the nodes) is caught.
  auto bytes = ReadFileToString(dir / "vocabulary.bin");
  ASSERT_TRUE(bytes.ok());
  std::string corrupt = *bytes;
  const int32_t bad_child = 1 << 30;
  std::memcpy(corrupt.data() + 20, &bad_child, sizeof(bad_child));  // header is 8 + 4 + 4 + 4
  ASSERT_TRUE(WriteFileAtomically(dir / "corrupt.bin", corrupt).ok());
  const auto corrupt_status = VocabularyTree::Read(dir / "corrupt.bin").status();
  EXPECT_EQ(corrupt_status.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(std::string(corrupt_status.message()), HasSubstr("inner node 0"));
}

TEST(VocabularyTree, TrainRejectsTooFewDescriptorsAndBadOptions) {
  SyntheticScene scene(4, 1);
  const Descriptors few = scene.Image({{0, 3}, {1, 3}}, 2);  // 6 descriptors
  VocabularyOptions options;                                 // branching 10
  const auto status = VocabularyTree::Train({&few}, options).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("got 6"));
  EXPECT_EQ(VocabularyTree::Train({}, options).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(VocabularyTree::Train({&few, nullptr}, options).status().code(),
            absl::StatusCode::kInvalidArgument);
  options.branching = 1;
  EXPECT_EQ(VocabularyTree::Train({&few}, options).status().code(),
            absl::StatusCode::kInvalidArgument);

  // Identical descriptors cannot be split: a one-word vocabulary, not a failure.
  const Descriptors same = Descriptors::Constant(30, 128, 7);
  options.branching = 4;
  auto tree = VocabularyTree::Train({&same}, options);
  ASSERT_TRUE(tree.ok()) << tree.status();
  EXPECT_EQ(tree->num_words(), 1);

  const VocabularyTree empty;
  EXPECT_TRUE(empty.empty());
  EXPECT_EQ(empty.num_words(), 0);
  EXPECT_TRUE(empty.Transform(same).empty());
}

}  // namespace
}  // namespace a3d::features
