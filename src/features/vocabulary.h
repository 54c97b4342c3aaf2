#pragma once
// A bag of binary words over the 256-bit ORB descriptors, for place recognition (DESIGN §2,
// LoopCloser; the DBoW2 scheme ORB-SLAM uses): a tree of k-majority clusters, each node a
// representative descriptor, the leaves are the words. A descriptor's word is found by walking
// from the root to the nearest child (Hamming distance) at each level. An image becomes a
// TF-IDF weighted, L1-normalised histogram of its words (BowVector); two images compare with the
// L1 score 1 − ½·|v − w|₁. The FeatureVector groups an image's features by the tree node some
// levels above their words, so matching between two images compares only features under the
// same node. The file format is in docs/vocabulary_format.md.
#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include <opencv2/core/mat.hpp>

namespace dspslam::features {

struct VocabularyOptions {
  int branching = 10;  ///< children per node (k of k-majority); DBoW2 / ORB-SLAM use 10
  int depth = 4;       ///< levels below the root: ≤ branching^depth words (10^4; file ~0.5 MB)
  int max_iterations = 10;  ///< k-majority iterations per node (stops earlier when stable)
  uint64_t seed = 0;        ///< seed of the k-means++ seeding; same data and seed → same tree

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

using WordId = uint32_t;
using NodeId = uint32_t;  ///< 0 is the root

/// Word → TF-IDF weight, sorted by ascending word id, each word once, weights > 0 summing to 1
/// (empty when the image had no descriptor with a non-zero weight).
using BowVector = std::vector<std::pair<WordId, double>>;
/// Tree node (at a fixed level) → indices of the descriptor rows under it, ascending.
using FeatureVector = std::map<NodeId, std::vector<int>>;

/// Bytes of a 256-bit descriptor.
inline constexpr int kDescriptorBytes = 32;

class Vocabulary {
 public:
  /// Trains a vocabulary on the descriptors of a set of images (each N × 32 CV_8U, N may be 0).
  /// The IDF weight of a word is log(images / images containing it). Deterministic: the same
  /// input and options give the same tree (ToBytes equal). Calls options.Check(); throws
  /// std::invalid_argument when a matrix has the wrong type or width or no image has features.
  static Vocabulary Train(const std::vector<cv::Mat>& image_descriptors,
                          const VocabularyOptions& options);

  /// The word of one 32-byte descriptor.
  WordId WordOf(const uint8_t* descriptor) const;

  /// The BowVector of an image's descriptors (N × 32 CV_8U, N may be 0; throws
  /// std::invalid_argument otherwise). With `feature_vector`, also fills it with, for each
  /// descriptor, its ancestor `levels_up` levels above the deepest level (ORB-SLAM uses the
  /// equivalent of level 2 from the root: 10² nodes; a word shallower than that level is its own
  /// node). Thread-safe: the vocabulary is immutable.
  BowVector Transform(const cv::Mat& descriptors, FeatureVector* feature_vector = nullptr,
                      int levels_up = 2) const;

  /// L1 score 1 − ½·|a − b|₁ in [0, 1] of two BowVectors (1: same words in the same
  /// proportions, 0: no word in common). Computed as Σ over shared words of min(a_w, b_w),
  /// which equals it for L1-normalised vectors with positive weights.
  static double Score(const BowVector& a, const BowVector& b);

  /// The file's bytes (docs/vocabulary_format.md): magic, version, size, checksum, options,
  /// nodes, weights. Equal vocabularies give equal bytes.
  std::string ToBytes() const;
  /// Parses a vocabulary file's bytes; `where` (usually the file name) starts every message.
  /// Throws core::InputError("<where>: <field>: <what>") for a bad magic, an unsupported
  /// version, a truncated file, a checksum mismatch or an inconsistent tree.
  static Vocabulary FromBytes(std::string_view bytes, const std::string& where);
  /// Writes ToBytes() atomically (no half-written file on failure).
  void Save(const std::filesystem::path& path) const;
  /// Reads a file written by Save; throws core::InputError naming the file (also when missing).
  static Vocabulary Load(const std::filesystem::path& path);

  const VocabularyOptions& options() const { return options_; }
  int num_words() const { return static_cast<int>(word_nodes_.size()); }
  int num_nodes() const { return static_cast<int>(nodes_.size()); }
  /// Images the IDF weights were computed from.
  int num_training_images() const { return num_training_images_; }
  /// IDF weight of a word (≥ 0).
  double Weight(WordId word) const { return weights_.at(word); }
  /// Level of a node: 0 for the root, up to options().depth for a word.
  int LevelOf(NodeId node) const { return nodes_.at(node).level; }
  /// Deepest level of any word (≤ options().depth; less when the data ran out early).
  int max_level() const { return max_level_; }

 private:
  // Nodes are stored breadth first, so each node's children are one contiguous block after it.
  struct Node {
    uint8_t descriptor[kDescriptorBytes] = {};  ///< cluster centre (zero for the root)
    uint32_t first_child = 0;                   ///< index of the first child (when any)
    uint32_t num_children = 0;                  ///< 0 for a word
    int level = 0;
    WordId word = 0;  ///< valid for leaves
    NodeId parent = 0;
  };

  class Builder;

  Vocabulary() = default;
  /// Words numbered leaves-first in node order; levels, parents; after nodes_ are complete.
  void IndexNodes();
  /// Node of the word's path at `level` (the word itself when it is shallower).
  NodeId AncestorAt(NodeId leaf, int level) const;
  NodeId LeafOf(const uint8_t* descriptor) const;

  VocabularyOptions options_;
  std::vector<Node> nodes_;
  std::vector<NodeId> word_nodes_;  ///< word id → leaf node
  std::vector<double> weights_;     ///< word id → IDF weight
  int num_training_images_ = 0;
  int max_level_ = 0;
};

}  // namespace dspslam::features
