#pragma once
// Bag-of-words image retrieval over SIFT descriptors: a vocabulary tree (Nister & Stewenius
// 2006: hierarchical k-means, `branching`^`depth` leaves = words) with tf-idf weights, and an
// inverted-file image database scored as in DBoW2 (Galvez-Lopez & Tardos 2012: L1 score of
// L1-normalised vectors, 1 = identical). Loop closure and relocalization in the model
// builder, and localization of eye-tracker frames, use it to pick a few candidate keyframes
// instead of matching against the whole map.

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "core/features/features.h"

namespace a3d::features {

// Sparse word histogram: (word id, weight), sorted by word id, weights L1-normalised.
using BowVector = std::vector<std::pair<uint32_t, float>>;

struct VocabularyOptions {
  int branching = 10;
  int depth = 4;                  // up to branching^depth words
  int kmeans_iterations = 8;
  int max_training_descriptors = 200000;  // uniformly subsampled beyond this
  uint32_t seed = 1;              // k-means++ seeding and subsampling
  int num_threads = 2;            // training threads; the trained tree does not depend on it
};

class VocabularyTree {
 public:
  VocabularyTree() = default;

  // Trains on the descriptors of a set of images; the idf of a word is log(N / n_w) over
  // these images (N images, n_w of them containing the word). InvalidArgument when there are
  // fewer descriptors than `branching`.
  static absl::StatusOr<VocabularyTree> Train(const std::vector<const Descriptors*>& images,
                                              const VocabularyOptions& options);

  bool empty() const;
  int num_words() const;

  // The leaf word of one descriptor (greedy descent by L2 distance).
  uint32_t Word(const uint8_t* descriptor) const;
  // Words of every row.
  std::vector<uint32_t> Words(const Descriptors& descriptors) const;
  // tf-idf vector of an image, L1-normalised.
  BowVector Transform(const Descriptors& descriptors) const;

  // DBoW2's L1 score: 1 - 0.5 * |a - b|_1, in [0, 1].
  static double Score(const BowVector& a, const BowVector& b);

  // Binary file with a magic and version; Read checks both and the sizes, naming the file.
  absl::Status Write(const std::filesystem::path& path) const;
  static absl::StatusOr<VocabularyTree> Read(const std::filesystem::path& path);

 private:
  void BuildTree(const std::vector<uint8_t>& training, const VocabularyOptions& options);
  void ComputeIdf(const std::vector<const Descriptors*>& images, int num_threads);
  std::string StructureError() const;  // empty when a read tree is consistent

  // Nodes in breadth-first order, node 0 the root (its centre unused); the children of a
  // node are contiguous. See vocabulary_tree.cc.
  std::vector<uint8_t> centres_;      // node centres, 128 bytes each
  std::vector<int32_t> first_child_;  // per node: index of first child, -1 for a leaf
  std::vector<int32_t> child_count_;
  std::vector<int32_t> word_of_node_; // per node: word id for leaves, -1 otherwise
  std::vector<float> idf_;            // per word
};

struct ImageQueryResult {
  int image_id = 0;
  double score = 0;
};

// Inverted file: word -> (image, weight). Images are added with their BowVector.
class ImageDatabase {
 public:
  void Add(int image_id, const BowVector& bow);
  int size() const;
  const BowVector* Get(int image_id) const;  // nullptr when unknown

  // The `max_results` best-scoring images (score > 0), best first; `accept` (when set)
  // filters image ids before scoring (e.g. to exclude recent keyframes).
  std::vector<ImageQueryResult> Query(const BowVector& bow, int max_results,
                                      const std::function<bool(int image_id)>& accept = {}) const;

  absl::Status Write(const std::filesystem::path& path) const;
  static absl::StatusOr<ImageDatabase> Read(const std::filesystem::path& path);

 private:
  std::vector<std::pair<int, BowVector>> images_;  // in insertion order
  std::unordered_map<int, int> index_of_id_;        // image id -> index into images_
  std::vector<std::vector<std::pair<int, float>>> inverted_;  // word -> (index into images_, weight)
};

}  // namespace a3d::features
