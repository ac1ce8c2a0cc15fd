#include "core/features/vocabulary_tree.h"

#include <algorithm>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <string_view>
#include <thread>

#include "absl/strings/str_cat.h"
#include "core/util/file_io.h"
#include "core/util/status.h"

// Training: hierarchical k-means, one tree level at a time. Each node's clustering uses its
// own generator seeded from (seed, level, position in level), so the tree is the same
// whichever thread clusters which node and however many threads there are; within a node the
// threads split the descriptors and add integer sums, which are exact in any order.
//
// Word() descends greedily with the same tie-break (lowest child index) as the final
// assignment of training, so every training descriptor reaches the leaf it was clustered into
// and every word has been seen by at least one training image.
//
// Files are little-endian (static_assert below): a magic, a version, counts, then arrays.

namespace a3d::features {
namespace {

static_assert(std::endian::native == std::endian::little, "file formats assume little-endian");

constexpr int kDescriptorBytes = 128;
constexpr char kVocabularyMagic[8] = {'A', '3', 'D', 'V', 'O', 'C', 'A', 'B'};
constexpr char kDatabaseMagic[8] = {'A', '3', 'D', 'I', 'M', 'G', 'D', 'B'};
constexpr uint32_t kFormatVersion = 1;
// Below this many descriptors a node's k-means runs on one thread: starting threads would
// cost more than the work.
constexpr size_t kMinDescriptorsPerThread = 4096;

// ---- Parallel helpers ----

// Calls `chunk(begin, end, chunk_index)` over [0, n) split into `num_chunks` contiguous
// ranges, on up to `num_chunks` threads (the calling thread runs the first).
template <typename Fn>
void ParallelChunks(size_t n, int num_chunks, Fn&& chunk) {
  num_chunks = std::max(1, std::min<int>(num_chunks, static_cast<int>(n)));
  auto range = [&](int c) { return std::pair(n * c / num_chunks, n * (c + 1) / num_chunks); };
  std::vector<std::thread> threads;
  for (int c = 1; c < num_chunks; ++c) {
    threads.emplace_back([&, c] {
      auto [b, e] = range(c);
      chunk(b, e, c);
    });
  }
  auto [b, e] = range(0);
  chunk(b, e, 0);
  for (std::thread& thread : threads) thread.join();
}

// Calls `item(i)` for every i in [0, n) on `num_threads` threads taking items in turn.
template <typename Fn>
void ParallelItems(size_t n, int num_threads, Fn&& item) {
  std::atomic<size_t> next{0};
  ParallelChunks(static_cast<size_t>(num_threads), num_threads, [&](size_t, size_t, int) {
    for (size_t i = next++; i < n; i = next++) item(i);
  });
}

// ---- k-means on one node ----

int NearestCentre(const uint8_t* descriptor, const uint8_t* centres, int num_centres) {
  int best = 0;
  int best_distance = DescriptorDistanceSquared(descriptor, centres);
  for (int c = 1; c < num_centres; ++c) {
    const int distance = DescriptorDistanceSquared(descriptor, centres + c * kDescriptorBytes);
    if (distance < best_distance) {
      best_distance = distance;
      best = c;
    }
  }
  return best;
}

struct Clustering {
  std::vector<uint8_t> centres;                // 128 bytes per non-empty cluster
  std::vector<std::vector<uint32_t>> members;  // descriptor indices per cluster
};

class NodeKMeans {
 public:
  NodeKMeans(const uint8_t* all_descriptors, const std::vector<uint32_t>& members, int k,
             int num_threads)
      : members_(members), k_(k), n_(members.size()) {
    num_chunks_ =
        static_cast<int>(std::clamp<size_t>(n_ / kMinDescriptorsPerThread, 1, num_threads));
    // A contiguous copy: the members are scattered over the training set.
    local_.resize(n_ * kDescriptorBytes);
    for (size_t i = 0; i < n_; ++i) {
      std::memcpy(Row(i), all_descriptors + static_cast<size_t>(members[i]) * kDescriptorBytes,
                  kDescriptorBytes);
    }
  }

  Clustering Run(int iterations, std::mt19937& rng) {
    SeedPlusPlus(rng);
    assignment_.assign(n_, -1);
    Assign();
    for (int it = 0; it < iterations; ++it) {
      UpdateCentres();
      if (!Assign()) break;  // converged: the centres would not move again
    }
    return Collect();
  }

 private:
  uint8_t* Row(size_t i) { return local_.data() + i * kDescriptorBytes; }
  int num_centres() const { return static_cast<int>(centres_.size() / kDescriptorBytes); }

  // k-means++ (Arthur & Vassilvitskii 2007): each next centre drawn with probability
  // proportional to the squared distance to the nearest centre so far. Stops early when all
  // descriptors coincide with a centre (duplicates), leaving fewer than k clusters.
  void SeedPlusPlus(std::mt19937& rng) {
    std::vector<int> nearest_distance(n_, 0);
    size_t chosen = std::uniform_int_distribution<size_t>(0, n_ - 1)(rng);
    for (int c = 0; c < k_; ++c) {
      AddCentre(Row(chosen));
      if (c + 1 == k_) break;
      const uint8_t* centre = centres_.data() + (centres_.size() - kDescriptorBytes);
      ParallelChunks(n_, num_chunks_, [&](size_t begin, size_t end, int) {
        for (size_t i = begin; i < end; ++i) {
          const int distance = DescriptorDistanceSquared(Row(i), centre);
          if (c == 0 || distance < nearest_distance[i]) nearest_distance[i] = distance;
        }
      });
      int64_t total = 0;
      for (int distance : nearest_distance) total += distance;
      if (total == 0) break;
      int64_t target = std::uniform_int_distribution<int64_t>(0, total - 1)(rng);
      for (chosen = 0; target >= nearest_distance[chosen]; ++chosen) {
        target -= nearest_distance[chosen];
      }
    }
  }

  void AddCentre(const uint8_t* centre) {
    centres_.insert(centres_.end(), centre, centre + kDescriptorBytes);
  }

  // Nearest centre for every descriptor; true when any assignment changed.
  bool Assign() {
    std::vector<char> changed(num_chunks_, 0);
    const int count = num_centres();
    ParallelChunks(n_, num_chunks_, [&](size_t begin, size_t end, int chunk) {
      for (size_t i = begin; i < end; ++i) {
        const int best = NearestCentre(Row(i), centres_.data(), count);
        if (best != assignment_[i]) {
          assignment_[i] = best;
          changed[chunk] = 1;
        }
      }
    });
    return std::find(changed.begin(), changed.end(), 1) != changed.end();
  }

  // Centres = rounded means of their members (integer sums: exact, thread-order free). An
  // empty cluster keeps its centre; Collect() drops it if it stays empty.
  void UpdateCentres() {
    const int count = num_centres();
    std::vector<std::vector<int64_t>> sums(num_chunks_,
                                           std::vector<int64_t>(count * kDescriptorBytes, 0));
    std::vector<std::vector<int64_t>> sizes(num_chunks_, std::vector<int64_t>(count, 0));
    ParallelChunks(n_, num_chunks_, [&](size_t begin, size_t end, int chunk) {
      int64_t* sum = sums[chunk].data();
      for (size_t i = begin; i < end; ++i) {
        const uint8_t* row = Row(i);
        int64_t* target = sum + assignment_[i] * kDescriptorBytes;
        for (int j = 0; j < kDescriptorBytes; ++j) target[j] += row[j];
        ++sizes[chunk][assignment_[i]];
      }
    });
    for (int c = 0; c < count; ++c) {
      int64_t size = 0;
      for (int chunk = 0; chunk < num_chunks_; ++chunk) size += sizes[chunk][c];
      if (size == 0) continue;
      for (int j = 0; j < kDescriptorBytes; ++j) {
        int64_t sum = 0;
        for (int chunk = 0; chunk < num_chunks_; ++chunk)
          sum += sums[chunk][c * kDescriptorBytes + j];
        centres_[c * kDescriptorBytes + j] = static_cast<uint8_t>((sum + size / 2) / size);
      }
    }
  }

  Clustering Collect() const {
    const int count = num_centres();
    std::vector<std::vector<uint32_t>> members(count);
    for (size_t i = 0; i < n_; ++i) members[assignment_[i]].push_back(members_[i]);
    Clustering clustering;
    for (int c = 0; c < count; ++c) {
      if (members[c].empty()) continue;
      const uint8_t* centre = centres_.data() + c * kDescriptorBytes;
      clustering.centres.insert(clustering.centres.end(), centre, centre + kDescriptorBytes);
      clustering.members.push_back(std::move(members[c]));
    }
    return clustering;
  }

  const std::vector<uint32_t>& members_;
  const int k_;
  const size_t n_;
  int num_chunks_ = 1;
  std::vector<uint8_t> local_;
  std::vector<uint8_t> centres_;
  std::vector<int> assignment_;
};

absl::Status ValidateVocabularyOptions(const VocabularyOptions& options) {
  if (options.branching < 2 || options.depth < 1 || options.kmeans_iterations < 0 ||
      options.max_training_descriptors < options.branching || options.num_threads < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "vocabulary options out of range: branching ", options.branching, " (>= 2), depth ",
        options.depth, " (>= 1), kmeans_iterations ", options.kmeans_iterations,
        " (>= 0), max_training_descriptors ", options.max_training_descriptors,
        " (>= branching), num_threads ", options.num_threads, " (>= 1)"));
  }
  // Word ids are uint32 and node counts int32: keep branching^depth well inside both.
  if (options.depth * std::log2(options.branching) > 30) {
    return absl::InvalidArgumentError(absl::StrCat("vocabulary of ", options.branching, "^",
                                                   options.depth, " words is too large"));
  }
  return absl::OkStatus();
}

// The training descriptors, contiguous: all rows, or `max` of them drawn uniformly without
// replacement (kept in image order).
std::vector<uint8_t> GatherTrainingSet(const std::vector<const Descriptors*>& images, size_t total,
                                       size_t max, std::mt19937& rng) {
  std::vector<uint32_t> selected;
  if (total > max) {
    std::vector<uint32_t> all(total);
    for (uint32_t i = 0; i < total; ++i) all[i] = i;
    for (size_t i = 0; i < max; ++i) {  // partial Fisher-Yates
      std::swap(all[i], all[std::uniform_int_distribution<size_t>(i, total - 1)(rng)]);
    }
    selected.assign(all.begin(), all.begin() + max);
    std::sort(selected.begin(), selected.end());
  }
  const size_t count = total > max ? max : total;
  std::vector<uint8_t> out(count * kDescriptorBytes);
  size_t global = 0, written = 0, next_selected = 0;
  for (const Descriptors* image : images) {
    for (Eigen::Index r = 0; r < image->rows(); ++r, ++global) {
      if (total > max) {
        if (next_selected == selected.size() || selected[next_selected] != global) continue;
        ++next_selected;
      }
      std::memcpy(out.data() + written++ * kDescriptorBytes, image->row(r).data(),
                  kDescriptorBytes);
    }
  }
  return out;
}

// ---- Binary buffers ----

class ByteWriter {
 public:
  template <typename T>
  void Put(const T& value) {
    PutBytes(&value, sizeof(T));
  }
  void PutBytes(const void* data, size_t size) {
    buffer_.append(static_cast<const char*>(data), size);
  }
  const std::string& buffer() const { return buffer_; }

 private:
  std::string buffer_;
};

// Reads fixed-size fields; every failure is DataLoss naming the file and the field.
class ByteReader {
 public:
  ByteReader(std::string data, const std::filesystem::path& path)
      : data_(std::move(data)), path_(path) {}

  template <typename T>
  absl::Status Get(T* value, std::string_view what) {
    return GetBytes(value, sizeof(T), what);
  }

  absl::Status GetBytes(void* out, size_t size, std::string_view what) {
    if (size > data_.size() - offset_) {
      return Error(absl::StrCat("truncated: ", ToAbsl(what), " needs ", size, " bytes at offset ",
                                offset_, " but the file has ", data_.size()));
    }
    std::memcpy(out, data_.data() + offset_, size);
    offset_ += size;
    return absl::OkStatus();
  }

  // Guards allocations against a corrupt count before they happen.
  absl::Status CheckRemaining(uint64_t count, size_t element_size, std::string_view what) const {
    if (count > (data_.size() - offset_) / element_size) {
      return Error(absl::StrCat("truncated or corrupt: ", ToAbsl(what), " claims ", count,
                                " entries of ", element_size, " bytes but only ",
                                data_.size() - offset_, " bytes remain"));
    }
    return absl::OkStatus();
  }

  absl::Status CheckHeader(const char (&magic)[8], std::string_view kind) {
    char found[8];
    uint32_t version = 0;
    A3D_RETURN_IF_ERROR(GetBytes(found, sizeof(found), "magic"));
    if (std::memcmp(found, magic, sizeof(found)) != 0) {
      return Error(absl::StrCat("not a ", ToAbsl(kind), " file (bad magic)"));
    }
    A3D_RETURN_IF_ERROR(Get(&version, "version"));
    if (version != kFormatVersion) {
      return Error(absl::StrCat("unsupported ", ToAbsl(kind), " version ", version, " (expected ",
                                kFormatVersion, ")"));
    }
    return absl::OkStatus();
  }

  absl::Status CheckAtEnd() const {
    if (offset_ == data_.size()) return absl::OkStatus();
    return Error(
        absl::StrCat(data_.size() - offset_, " unexpected trailing bytes at offset ", offset_));
  }

  absl::Status Error(std::string_view message) const {
    return absl::DataLossError(absl::StrCat(path_.string(), ": ", ToAbsl(message)));
  }

 private:
  std::string data_;
  size_t offset_ = 0;
  std::filesystem::path path_;
};

template <typename T>
absl::Status GetVector(ByteReader& reader, size_t count, std::vector<T>* out,
                       std::string_view what) {
  A3D_RETURN_IF_ERROR(reader.CheckRemaining(count, sizeof(T), what));
  out->resize(count);
  return reader.GetBytes(out->data(), count * sizeof(T), what);
}

void PutBow(ByteWriter& writer, const BowVector& bow) {
  writer.Put(static_cast<uint32_t>(bow.size()));
  for (const auto& [word, weight] : bow) {
    writer.Put(word);
    writer.Put(weight);
  }
}

bool IsCanonical(const BowVector& bow) {
  const auto out_of_order = [](const auto& a, const auto& b) { return a.first >= b.first; };
  return std::adjacent_find(bow.begin(), bow.end(), out_of_order) == bow.end();
}

// Sorted by word with duplicates summed, as Transform makes them (the database's scores
// rely on the order).
BowVector Canonical(const BowVector& bow) {
  if (IsCanonical(bow)) return bow;
  BowVector sorted = bow;
  std::stable_sort(sorted.begin(), sorted.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  BowVector out;
  for (const auto& entry : sorted) {
    if (!out.empty() && out.back().first == entry.first) {
      out.back().second += entry.second;
    } else {
      out.push_back(entry);
    }
  }
  return out;
}

// 2 * min(a, b) for non-negative weights: DBoW2's |a| + |b| - |a - b|.
double CommonTerm(double a, double b) { return std::abs(a) + std::abs(b) - std::abs(a - b); }

}  // namespace

// ---- VocabularyTree ----

absl::StatusOr<VocabularyTree> VocabularyTree::Train(const std::vector<const Descriptors*>& images,
                                                     const VocabularyOptions& options) {
  A3D_RETURN_IF_ERROR(ValidateVocabularyOptions(options));
  size_t total = 0;
  for (size_t i = 0; i < images.size(); ++i) {
    if (images[i] == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat("training image ", i, " is null"));
    }
    total += static_cast<size_t>(images[i]->rows());
  }
  if (total < static_cast<size_t>(options.branching)) {
    return absl::InvalidArgumentError(
        absl::StrCat("vocabulary training needs at least branching = ", options.branching,
                     " descriptors, got ", total, " from ", images.size(), " images"));
  }
  if (total > UINT32_MAX) {
    return absl::InvalidArgumentError(absl::StrCat("too many training descriptors: ", total));
  }
  std::mt19937 rng(options.seed);
  const std::vector<uint8_t> training =
      GatherTrainingSet(images, total, static_cast<size_t>(options.max_training_descriptors), rng);
  VocabularyTree tree;
  tree.BuildTree(training, options);
  tree.ComputeIdf(images, options.num_threads);
  return tree;
}

void VocabularyTree::BuildTree(const std::vector<uint8_t>& training,
                               const VocabularyOptions& options) {
  struct Pending {
    int32_t node;
    std::vector<uint32_t> members;
  };
  const size_t n = training.size() / kDescriptorBytes;
  centres_.assign(kDescriptorBytes, 0);
  first_child_ = {-1};
  child_count_ = {0};
  std::vector<Pending> level(1);
  level[0].node = 0;
  level[0].members.resize(n);
  for (uint32_t i = 0; i < n; ++i) level[0].members[i] = i;

  for (int depth = 0; depth < options.depth && !level.empty(); ++depth) {
    std::vector<Clustering> results(level.size());
    auto cluster = [&](size_t i, int threads) {
      std::seed_seq seed{options.seed, static_cast<uint32_t>(depth), static_cast<uint32_t>(i)};
      std::mt19937 rng(seed);
      results[i] = NodeKMeans(training.data(), level[i].members, options.branching, threads)
                       .Run(options.kmeans_iterations, rng);
    };
    // Few big nodes (the top levels): threads share each node; many nodes: one per thread.
    if (level.size() < 2 * static_cast<size_t>(options.num_threads)) {
      for (size_t i = 0; i < level.size(); ++i) cluster(i, options.num_threads);
    } else {
      ParallelItems(level.size(), options.num_threads, [&](size_t i) { cluster(i, 1); });
    }
    std::vector<Pending> next;
    for (size_t i = 0; i < level.size(); ++i) {
      Clustering& clustering = results[i];
      if (clustering.members.size() < 2) continue;  // all descriptors alike: stays a leaf
      const int32_t node = level[i].node;
      first_child_[node] = static_cast<int32_t>(first_child_.size());
      child_count_[node] = static_cast<int32_t>(clustering.members.size());
      centres_.insert(centres_.end(), clustering.centres.begin(), clustering.centres.end());
      for (std::vector<uint32_t>& members : clustering.members) {
        const int32_t child = static_cast<int32_t>(first_child_.size());
        first_child_.push_back(-1);
        child_count_.push_back(0);
        // Nodes with fewer descriptors than branching cannot be split into `branching` parts.
        if (depth + 1 < options.depth && members.size() >= static_cast<size_t>(options.branching)) {
          next.push_back({child, std::move(members)});
        }
      }
    }
    level = std::move(next);
  }
  word_of_node_.assign(first_child_.size(), -1);
  int32_t words = 0;
  for (size_t node = 0; node < first_child_.size(); ++node) {
    if (first_child_[node] < 0) word_of_node_[node] = words++;
  }
  idf_.assign(words, 0.0f);
}

// idf = log(N / n_w) over the N training images that have descriptors. A word no training
// image contains (impossible for a tree trained here, see the top of the file, but a guard)
// gets log(N), the weight of a word seen once.
void VocabularyTree::ComputeIdf(const std::vector<const Descriptors*>& images, int num_threads) {
  std::vector<std::vector<int>> counts(num_threads, std::vector<int>(idf_.size(), 0));
  ParallelChunks(images.size(), num_threads, [&](size_t begin, size_t end, int chunk) {
    for (size_t i = begin; i < end; ++i) {
      std::vector<uint32_t> words = Words(*images[i]);
      std::sort(words.begin(), words.end());
      words.erase(std::unique(words.begin(), words.end()), words.end());
      for (uint32_t word : words) ++counts[chunk][word];
    }
  });
  const double num_images = static_cast<double>(std::count_if(
      images.begin(), images.end(), [](const Descriptors* d) { return d->rows() > 0; }));
  for (size_t word = 0; word < idf_.size(); ++word) {
    int seen = 0;
    for (const std::vector<int>& chunk_counts : counts) seen += chunk_counts[word];
    idf_[word] = static_cast<float>(std::log(num_images / std::max(seen, 1)));
  }
}

bool VocabularyTree::empty() const { return idf_.empty(); }

int VocabularyTree::num_words() const { return static_cast<int>(idf_.size()); }

uint32_t VocabularyTree::Word(const uint8_t* descriptor) const {
  if (empty()) return 0;
  int32_t node = 0;
  while (first_child_[node] >= 0) {
    const int32_t first = first_child_[node];
    node = first + NearestCentre(descriptor,
                                 centres_.data() + static_cast<size_t>(first) * kDescriptorBytes,
                                 child_count_[node]);
  }
  return static_cast<uint32_t>(word_of_node_[node]);
}

std::vector<uint32_t> VocabularyTree::Words(const Descriptors& descriptors) const {
  std::vector<uint32_t> words(static_cast<size_t>(descriptors.rows()));
  for (Eigen::Index r = 0; r < descriptors.rows(); ++r) words[r] = Word(descriptors.row(r).data());
  return words;
}

// Term frequency times idf, L1-normalised. The tf denominator cancels in the normalisation.
// Words with idf 0 (in every training image) carry no weight and are left out; an image
// made only of such words gives an empty vector, which scores 0 against everything.
BowVector VocabularyTree::Transform(const Descriptors& descriptors) const {
  BowVector bow;
  if (empty()) return bow;
  std::vector<uint32_t> words = Words(descriptors);
  std::sort(words.begin(), words.end());
  double total = 0;
  for (size_t i = 0; i < words.size();) {
    size_t end = i;
    while (end < words.size() && words[end] == words[i]) ++end;
    const double weight = static_cast<double>(end - i) * idf_[words[i]];
    if (weight > 0) {
      bow.emplace_back(words[i], static_cast<float>(weight));
      total += weight;
    }
    i = end;
  }
  for (auto& entry : bow) entry.second = static_cast<float>(entry.second / total);
  return bow;
}

// For L1-normalised vectors 1 - 0.5 |a - b|_1 = 0.5 * sum over common words of
// (|a_w| + |b_w| - |a_w - b_w|), so only common words are visited.
double VocabularyTree::Score(const BowVector& a, const BowVector& b) {
  double sum = 0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (ia->first < ib->first) {
      ++ia;
    } else if (ib->first < ia->first) {
      ++ib;
    } else {
      sum += CommonTerm(ia->second, ib->second);
      ++ia;
      ++ib;
    }
  }
  return std::clamp(0.5 * sum, 0.0, 1.0);
}

// Layout: magic, version, uint32 node count, uint32 word count, per node int32 first child,
// int32 child count, int32 word; node centres (128 bytes each); float idf per word.
absl::Status VocabularyTree::Write(const std::filesystem::path& path) const {
  ByteWriter writer;
  writer.PutBytes(kVocabularyMagic, sizeof(kVocabularyMagic));
  writer.Put(kFormatVersion);
  writer.Put(static_cast<uint32_t>(first_child_.size()));
  writer.Put(static_cast<uint32_t>(idf_.size()));
  for (size_t node = 0; node < first_child_.size(); ++node) {
    writer.Put(first_child_[node]);
    writer.Put(child_count_[node]);
    writer.Put(word_of_node_[node]);
  }
  writer.PutBytes(centres_.data(), centres_.size());
  writer.PutBytes(idf_.data(), idf_.size() * sizeof(float));
  return WriteFileAtomically(path, writer.buffer());
}

absl::StatusOr<VocabularyTree> VocabularyTree::Read(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(std::string data, ReadFileToString(path));
  ByteReader reader(std::move(data), path);
  A3D_RETURN_IF_ERROR(reader.CheckHeader(kVocabularyMagic, "vocabulary"));
  uint32_t num_nodes = 0, num_words = 0;
  A3D_RETURN_IF_ERROR(reader.Get(&num_nodes, "node count"));
  A3D_RETURN_IF_ERROR(reader.Get(&num_words, "word count"));
  if (num_nodes == 0 || num_words == 0 || num_words > num_nodes || num_nodes > INT32_MAX) {
    return reader.Error(
        absl::StrCat("inconsistent sizes: ", num_nodes, " nodes, ", num_words, " words"));
  }
  A3D_RETURN_IF_ERROR(
      reader.CheckRemaining(num_nodes, 3 * sizeof(int32_t) + kDescriptorBytes, "nodes"));
  VocabularyTree tree;
  tree.first_child_.resize(num_nodes);
  tree.child_count_.resize(num_nodes);
  tree.word_of_node_.resize(num_nodes);
  for (uint32_t node = 0; node < num_nodes; ++node) {
    const std::string field = absl::StrCat("node ", node);
    A3D_RETURN_IF_ERROR(reader.Get(&tree.first_child_[node], field));
    A3D_RETURN_IF_ERROR(reader.Get(&tree.child_count_[node], field));
    A3D_RETURN_IF_ERROR(reader.Get(&tree.word_of_node_[node], field));
  }
  A3D_RETURN_IF_ERROR(
      GetVector(reader, size_t{num_nodes} * kDescriptorBytes, &tree.centres_, "centres"));
  A3D_RETURN_IF_ERROR(GetVector(reader, num_words, &tree.idf_, "idf"));
  A3D_RETURN_IF_ERROR(reader.CheckAtEnd());
  if (std::string error = tree.StructureError(); !error.empty()) return reader.Error(error);
  return tree;
}

// A corrupt file must not make Word() index out of range or loop: children lie after their
// parent and inside the node array, every node but the root has exactly one parent, leaves
// and only leaves have words, each word once, idf finite.
std::string VocabularyTree::StructureError() const {
  const int64_t num_nodes = static_cast<int64_t>(first_child_.size());
  std::vector<int> parents(num_nodes, 0);
  std::vector<char> word_used(idf_.size(), 0);
  for (int64_t node = 0; node < num_nodes; ++node) {
    const int64_t first = first_child_[node], count = child_count_[node];
    const int32_t word = word_of_node_[node];
    if (first < 0) {
      if (count != 0 || word < 0 || word >= static_cast<int64_t>(idf_.size()) || word_used[word]) {
        return absl::StrCat("leaf node ", node, " is inconsistent (child count ", count, ", word ",
                            word, " of ", idf_.size(), ")");
      }
      word_used[word] = 1;
      continue;
    }
    if (word != -1 || count < 1 || first <= node || first + count > num_nodes) {
      return absl::StrCat("inner node ", node, " is inconsistent (children ", first, "..+", count,
                          " of ", num_nodes, " nodes, word ", word, ")");
    }
    for (int64_t child = first; child < first + count; ++child) ++parents[child];
  }
  for (int64_t node = 0; node < num_nodes; ++node) {
    if (parents[node] != (node == 0 ? 0 : 1)) {
      return absl::StrCat("node ", node, " has ", parents[node], " parents");
    }
  }
  if (std::find(word_used.begin(), word_used.end(), 0) != word_used.end()) {
    return "some words belong to no leaf";
  }
  for (size_t word = 0; word < idf_.size(); ++word) {
    if (!std::isfinite(idf_[word]) || idf_[word] < 0) {
      return absl::StrCat("idf of word ", word, " is ", idf_[word]);
    }
  }
  return {};
}

// ---- ImageDatabase ----

void ImageDatabase::Add(int image_id, const BowVector& bow) {
  auto [it, inserted] = index_of_id_.emplace(image_id, static_cast<int>(images_.size()));
  const int index = it->second;
  if (inserted) {
    images_.emplace_back(image_id, Canonical(bow));
  } else {  // re-adding an image replaces its vector
    for (const auto& [word, weight] : images_[index].second) {
      auto& postings = inverted_[word];
      postings.erase(std::remove_if(postings.begin(), postings.end(),
                                    [&](const auto& posting) { return posting.first == index; }),
                     postings.end());
    }
    images_[index].second = Canonical(bow);
  }
  for (const auto& [word, weight] : images_[index].second) {
    if (word >= inverted_.size()) inverted_.resize(static_cast<size_t>(word) + 1);
    inverted_[word].emplace_back(index, weight);
  }
}

int ImageDatabase::size() const { return static_cast<int>(images_.size()); }

const BowVector* ImageDatabase::Get(int image_id) const {
  auto it = index_of_id_.find(image_id);
  return it == index_of_id_.end() ? nullptr : &images_[it->second].second;
}

// Scores accumulate word by word in increasing word order, the order Score() visits common
// words in, so a result's score equals VocabularyTree::Score(bow, *Get(id)) exactly.
std::vector<ImageQueryResult> ImageDatabase::Query(const BowVector& bow, int max_results,
                                                   const std::function<bool(int)>& accept) const {
  if (max_results <= 0 || images_.empty()) return {};
  enum : char { kUnknown, kAccepted, kRejected };
  std::vector<char> state(images_.size(), accept ? kUnknown : kAccepted);
  std::vector<double> sums(images_.size(), 0.0);
  BowVector sorted;
  const BowVector* query = &bow;
  if (!IsCanonical(bow)) {
    sorted = Canonical(bow);
    query = &sorted;
  }
  for (const auto& [word, query_weight] : *query) {
    if (word >= inverted_.size()) continue;
    for (const auto& [index, weight] : inverted_[word]) {
      if (state[index] == kUnknown)
        state[index] = accept(images_[index].first) ? kAccepted : kRejected;
      if (state[index] == kAccepted) sums[index] += CommonTerm(query_weight, weight);
    }
  }
  std::vector<ImageQueryResult> results;
  for (size_t index = 0; index < images_.size(); ++index) {
    const double score = std::clamp(0.5 * sums[index], 0.0, 1.0);
    if (state[index] == kAccepted && score > 0) results.push_back({images_[index].first, score});
  }
  const auto better = [](const ImageQueryResult& a, const ImageQueryResult& b) {
    return a.score != b.score ? a.score > b.score : a.image_id < b.image_id;
  };
  const size_t keep = std::min(results.size(), static_cast<size_t>(max_results));
  std::partial_sort(results.begin(), results.begin() + keep, results.end(), better);
  results.resize(keep);
  return results;
}

// Layout: magic, version, uint32 image count, per image int32 id, uint32 entry count and
// (uint32 word, float weight) entries. The inverted file is rebuilt on Read.
absl::Status ImageDatabase::Write(const std::filesystem::path& path) const {
  ByteWriter writer;
  writer.PutBytes(kDatabaseMagic, sizeof(kDatabaseMagic));
  writer.Put(kFormatVersion);
  writer.Put(static_cast<uint32_t>(images_.size()));
  for (const auto& [image_id, bow] : images_) {
    writer.Put(static_cast<int32_t>(image_id));
    PutBow(writer, bow);
  }
  return WriteFileAtomically(path, writer.buffer());
}

absl::StatusOr<ImageDatabase> ImageDatabase::Read(const std::filesystem::path& path) {
  A3D_ASSIGN_OR_RETURN(std::string data, ReadFileToString(path));
  ByteReader reader(std::move(data), path);
  A3D_RETURN_IF_ERROR(reader.CheckHeader(kDatabaseMagic, "image database"));
  uint32_t num_images = 0;
  A3D_RETURN_IF_ERROR(reader.Get(&num_images, "image count"));
  A3D_RETURN_IF_ERROR(reader.CheckRemaining(num_images, 2 * sizeof(uint32_t), "images"));
  ImageDatabase database;
  for (uint32_t i = 0; i < num_images; ++i) {
    const std::string field = absl::StrCat("image ", i);
    int32_t image_id = 0;
    uint32_t num_entries = 0;
    A3D_RETURN_IF_ERROR(reader.Get(&image_id, field));
    A3D_RETURN_IF_ERROR(reader.Get(&num_entries, field));
    A3D_RETURN_IF_ERROR(reader.CheckRemaining(num_entries, 2 * sizeof(uint32_t), field));
    BowVector bow(num_entries);
    for (auto& [word, weight] : bow) {
      A3D_RETURN_IF_ERROR(reader.Get(&word, field));
      A3D_RETURN_IF_ERROR(reader.Get(&weight, field));
      if (!std::isfinite(weight) || weight < 0) {
        return reader.Error(absl::StrCat(field, " (id ", image_id, ") has weight ", weight));
      }
    }
    for (size_t e = 1; e < bow.size(); ++e) {
      if (bow[e].first <= bow[e - 1].first) {
        return reader.Error(
            absl::StrCat(field, " (id ", image_id, ") words not increasing at entry ", e));
      }
    }
    if (database.Get(image_id) != nullptr) {
      return reader.Error(absl::StrCat(field, ": duplicate image id ", image_id));
    }
    database.Add(image_id, bow);
  }
  A3D_RETURN_IF_ERROR(reader.CheckAtEnd());
  return database;
}

}  // namespace a3d::features
