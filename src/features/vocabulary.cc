#include "features/vocabulary.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "core/byte_io.h"
#include "core/checksum.h"
#include "core/error.h"
#include "core/files.h"
#include "core/timing.h"
#include "features/matcher.h"

namespace dspslam::features {
namespace {

using Descriptor = std::array<uint8_t, kDescriptorBytes>;

// "\x89DVOC\r\n\x1a": a non-ASCII byte, the name, and CR-LF / Ctrl-Z that reveal text-mode
// mangling (as the decoder files do).
constexpr std::string_view kMagic{
    "\x89"
    "DVOC\r\n\x1a",
    8};
constexpr uint32_t kFormatVersion = 1;
// Far above any useful tree, low enough that a corrupt count cannot exhaust memory.
constexpr uint64_t kMaxNodes = uint64_t{1} << 24;

// ---- checksum and byte I/O ------------------------------------------------------------------

using core::Crc32;  // zlib.crc32 checks a file

using core::ByteReader;  // little-endian, unpadded
using core::ByteWriter;

// ---- deterministic randomness ---------------------------------------------------------------

// SplitMix64: tiny, and its output is fixed by its definition (the standard distributions are
// not), so a vocabulary trained anywhere with the same seed is the same.
class SplitMix64 {
 public:
  explicit SplitMix64(uint64_t seed) : state_(seed) {}
  uint64_t Next() {
    uint64_t z = (state_ += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  /// Uniform in [0, n), n > 0 (the modulo bias is below 2^-40 for the sizes used here).
  uint64_t Below(uint64_t n) { return Next() % n; }

 private:
  uint64_t state_;
};

void CheckDescriptorMatrix(const cv::Mat& descriptors, const char* what) {
  if (descriptors.empty()) return;
  if (descriptors.type() != CV_8U || descriptors.cols != kDescriptorBytes) {
    throw std::invalid_argument(std::string(what) + ": descriptors must be N x 32 CV_8U, got " +
                                std::to_string(descriptors.rows) + " x " +
                                std::to_string(descriptors.cols) + " of type " +
                                std::to_string(descriptors.type()));
  }
}

int Distance(const Descriptor& a, const Descriptor& b) {
  return HammingDistance(a.data(), b.data());
}

// ---- k-majority clustering of one node ------------------------------------------------------

struct Cluster {
  Descriptor centre{};
  std::vector<uint32_t> members;  // indices into the descriptor pool, ascending
};

// Bitwise majority of the members (a bit is set when more than half have it): the binary
// counterpart of the mean, the descriptor with the least total Hamming distance to them.
Descriptor Majority(const std::vector<Descriptor>& pool, const std::vector<uint32_t>& members) {
  std::array<uint32_t, kDescriptorBytes * 8> ones{};
  for (uint32_t m : members) {
    const Descriptor& d = pool[m];
    for (int byte = 0; byte < kDescriptorBytes; ++byte) {
      for (int bit = 0; bit < 8; ++bit) ones[byte * 8 + bit] += (d[byte] >> bit) & 1u;
    }
  }
  Descriptor centre{};
  for (int byte = 0; byte < kDescriptorBytes; ++byte) {
    for (int bit = 0; bit < 8; ++bit) {
      if (2 * ones[byte * 8 + bit] > members.size()) centre[byte] |= uint8_t(1u << bit);
    }
  }
  return centre;
}

// k-means++ seeding: each next centre drawn with probability ∝ squared distance to the nearest
// centre so far. Stops early when every member equals a centre (fewer distinct descriptors
// than k), so the centres are always distinct.
std::vector<Descriptor> SeedCentres(const std::vector<Descriptor>& pool,
                                    const std::vector<uint32_t>& members, int k, SplitMix64& rng) {
  std::vector<Descriptor> centres{pool[members[rng.Below(members.size())]]};
  std::vector<uint64_t> d2(members.size());
  for (size_t j = 0; j < members.size(); ++j) {
    const uint64_t d = Distance(pool[members[j]], centres[0]);
    d2[j] = d * d;
  }
  while (static_cast<int>(centres.size()) < k) {
    const uint64_t total = std::accumulate(d2.begin(), d2.end(), uint64_t{0});
    if (total == 0) break;
    uint64_t r = rng.Below(total);
    size_t pick = 0;
    while (r >= d2[pick]) r -= d2[pick++];
    centres.push_back(pool[members[pick]]);
    for (size_t j = 0; j < members.size(); ++j) {
      const uint64_t d = Distance(pool[members[j]], centres.back());
      d2[j] = std::min(d2[j], d * d);
    }
  }
  return centres;
}

// Nearest centre of each member (ties: the lower centre index).
std::vector<int> Assign(const std::vector<Descriptor>& pool, const std::vector<uint32_t>& members,
                        const std::vector<Descriptor>& centres) {
  std::vector<int> label(members.size());
  for (size_t j = 0; j < members.size(); ++j) {
    int best = std::numeric_limits<int>::max();
    for (size_t c = 0; c < centres.size(); ++c) {
      const int d = Distance(pool[members[j]], centres[c]);
      if (d < best) {
        best = d;
        label[j] = static_cast<int>(c);
      }
    }
  }
  return label;
}

// Members grouped by label; empty groups dropped (a centre that lost all its members).
std::vector<Cluster> Group(const std::vector<uint32_t>& members, const std::vector<int>& label,
                           size_t num_centres) {
  std::vector<Cluster> groups(num_centres);
  for (size_t j = 0; j < members.size(); ++j) groups[label[j]].members.push_back(members[j]);
  std::erase_if(groups, [](const Cluster& g) { return g.members.empty(); });
  return groups;
}

// k-majority (k-means with Hamming distance and majority centres) of one node's descriptors.
std::vector<Cluster> KMajority(const std::vector<Descriptor>& pool,
                               const std::vector<uint32_t>& members, int k, int max_iterations,
                               SplitMix64& rng) {
  std::vector<Descriptor> centres = SeedCentres(pool, members, k, rng);
  std::vector<int> label = Assign(pool, members, centres);
  std::vector<Cluster> clusters;
  for (int it = 0;; ++it) {
    clusters = Group(members, label, centres.size());
    for (Cluster& c : clusters) c.centre = Majority(pool, c.members);
    if (it + 1 >= max_iterations) break;
    std::vector<Descriptor> next(clusters.size());
    for (size_t c = 0; c < clusters.size(); ++c) next[c] = clusters[c].centre;
    std::vector<int> next_label = Assign(pool, members, next);
    // Stable when no member moves (and no centre vanished, which would renumber the labels).
    const bool stable = next.size() == centres.size() && next_label == label;
    centres = std::move(next);
    label = std::move(next_label);
    if (stable) break;
  }
  return clusters;
}

}  // namespace

// ---- options --------------------------------------------------------------------------------

void VocabularyOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("VocabularyOptions: " + what);
  };
  if (branching < 2 || branching > 255) fail("branching must be in [2, 255]");
  if (depth < 1 || depth > 10) fail("depth must be in [1, 10]");
  if (max_iterations < 1) fail("max_iterations must be >= 1");
  if (std::pow(double(branching), double(depth)) > double(kMaxNodes)) {
    fail("branching^depth must be <= 2^24 words (got " + std::to_string(branching) + "^" +
         std::to_string(depth) + ")");
  }
}

// ---- training -------------------------------------------------------------------------------

class Vocabulary::Builder {
 public:
  Builder(const std::vector<cv::Mat>& images, const VocabularyOptions& options)
      : options_(options) {
    options.Check();
    for (const cv::Mat& d : images) {
      CheckDescriptorMatrix(d, "Vocabulary::Train");
      for (int r = 0; r < d.rows; ++r) {
        Descriptor x;
        std::memcpy(x.data(), d.ptr<uint8_t>(r), kDescriptorBytes);
        pool_.push_back(x);
      }
    }
    if (pool_.empty()) throw std::invalid_argument("Vocabulary::Train: no descriptors");
    if (pool_.size() > std::numeric_limits<uint32_t>::max()) {
      throw std::invalid_argument("Vocabulary::Train: more than 2^32 descriptors");
    }
  }

  // Breadth first: node i's members are split into its children, appended as one block. Each
  // node draws from its own stream (seed, node index), so no node depends on how far another's
  // iterations went.
  std::vector<Node> BuildTree() const {
    std::vector<Node> nodes(1);
    std::vector<std::vector<uint32_t>> members(1);
    members[0].resize(pool_.size());
    std::iota(members[0].begin(), members[0].end(), 0u);
    const core::Timer timer;
    for (size_t i = 0; i < nodes.size(); ++i) {
      // Training a large vocabulary takes minutes: say when each level is done.
      if (i > 0 && nodes[i].level != nodes[i - 1].level) {
        spdlog::info("vocabulary: level {} of {} split, {} nodes so far, {:.1f} s",
                     nodes[i - 1].level, options_.depth, nodes.size(), timer.ElapsedMs() / 1000.0);
      }
      const std::vector<uint32_t> own = std::move(members[i]);
      members[i] = {};
      if (nodes[i].level >= options_.depth || own.empty()) continue;
      SplitMix64 rng(options_.seed ^ (0x9e3779b97f4a7c15ull * (i + 1)));
      std::vector<Cluster> clusters =
          KMajority(pool_, own, options_.branching, options_.max_iterations, rng);
      // A node whose descriptors are all equal stays a word; the root always gets children so
      // that every word is below level 0.
      if (clusters.size() < 2 && i != 0) continue;
      nodes[i].first_child = static_cast<uint32_t>(nodes.size());
      nodes[i].num_children = static_cast<uint32_t>(clusters.size());
      const int level = nodes[i].level + 1;
      for (Cluster& c : clusters) {
        Node child;
        std::memcpy(child.descriptor, c.centre.data(), kDescriptorBytes);
        child.level = level;
        child.parent = static_cast<NodeId>(i);
        nodes.push_back(child);
        members.push_back(std::move(c.members));
      }
    }
    return nodes;
  }

  const std::vector<Descriptor>& pool() const { return pool_; }

 private:
  VocabularyOptions options_;
  std::vector<Descriptor> pool_;
};

Vocabulary Vocabulary::Train(const std::vector<cv::Mat>& image_descriptors,
                             const VocabularyOptions& options) {
  const Builder builder(image_descriptors, options);
  Vocabulary voc;
  voc.options_ = options;
  voc.nodes_ = builder.BuildTree();
  voc.IndexNodes();

  // IDF from the words the images actually get (the walk down the tree, which can differ from
  // the cluster a descriptor was trained in when a centre moved in the last iteration).
  std::vector<int> images_with_word(voc.num_words(), 0);
  std::vector<int> last_image(voc.num_words(), -1);
  int images = 0;
  for (const cv::Mat& d : image_descriptors) {
    if (d.rows == 0) continue;
    for (int r = 0; r < d.rows; ++r) {
      const WordId w = voc.WordOf(d.ptr<uint8_t>(r));
      if (last_image[w] != images) {
        last_image[w] = images;
        ++images_with_word[w];
      }
    }
    ++images;
  }
  voc.num_training_images_ = images;
  voc.weights_.resize(voc.num_words());
  for (int w = 0; w < voc.num_words(); ++w) {
    // A word no training image reaches is at least as rare as one seen once.
    const int n = std::max(images_with_word[w], 1);
    voc.weights_[w] = std::log(double(images) / double(n));
  }
  return voc;
}

void Vocabulary::IndexNodes() {
  word_nodes_.clear();
  max_level_ = 0;
  for (size_t i = 0; i < nodes_.size(); ++i) {
    Node& n = nodes_[i];
    if (i > 0) n.level = nodes_[n.parent].level + 1;
    for (uint32_t c = 0; c < n.num_children; ++c) nodes_[n.first_child + c].parent = NodeId(i);
    if (n.num_children == 0) {
      n.word = static_cast<WordId>(word_nodes_.size());
      word_nodes_.push_back(static_cast<NodeId>(i));
      max_level_ = std::max(max_level_, n.level);
    }
  }
}

// ---- lookup ---------------------------------------------------------------------------------

NodeId Vocabulary::LeafOf(const uint8_t* descriptor) const {
  NodeId node = 0;
  while (nodes_[node].num_children > 0) {
    const Node& n = nodes_[node];
    NodeId best = n.first_child;
    int best_distance = std::numeric_limits<int>::max();
    for (uint32_t c = 0; c < n.num_children; ++c) {
      const NodeId child = n.first_child + c;
      const int d = HammingDistance(descriptor, nodes_[child].descriptor);
      if (d < best_distance) {
        best_distance = d;
        best = child;
      }
    }
    node = best;
  }
  return node;
}

WordId Vocabulary::WordOf(const uint8_t* descriptor) const {
  return nodes_[LeafOf(descriptor)].word;
}

NodeId Vocabulary::AncestorAt(NodeId leaf, int level) const {
  NodeId node = leaf;
  while (nodes_[node].level > level) node = nodes_[node].parent;
  return node;
}

BowVector Vocabulary::Transform(const cv::Mat& descriptors, FeatureVector* feature_vector,
                                int levels_up) const {
  CheckDescriptorMatrix(descriptors, "Vocabulary::Transform");
  if (levels_up < 0) throw std::invalid_argument("Vocabulary::Transform: levels_up must be >= 0");
  if (feature_vector != nullptr) feature_vector->clear();
  const int feature_level = std::max(0, max_level_ - levels_up);
  std::vector<WordId> words;
  words.reserve(descriptors.rows);
  for (int r = 0; r < descriptors.rows; ++r) {
    const NodeId leaf = LeafOf(descriptors.ptr<uint8_t>(r));
    words.push_back(nodes_[leaf].word);
    if (feature_vector != nullptr) (*feature_vector)[AncestorAt(leaf, feature_level)].push_back(r);
  }
  // Term frequency × IDF; the 1 / N of the frequency cancels in the normalisation.
  std::sort(words.begin(), words.end());
  BowVector bow;
  double total = 0.0;
  for (size_t i = 0; i < words.size();) {
    size_t j = i;
    while (j < words.size() && words[j] == words[i]) ++j;
    const double weight = double(j - i) * weights_[words[i]];
    if (weight > 0.0) {  // a word in every training image says nothing about the place
      bow.emplace_back(words[i], weight);
      total += weight;
    }
    i = j;
  }
  for (auto& [word, weight] : bow) weight /= total;
  return bow;
}

double Vocabulary::Score(const BowVector& a, const BowVector& b) {
  double score = 0.0;
  auto i = a.begin();
  auto j = b.begin();
  while (i != a.end() && j != b.end()) {
    if (i->first < j->first) {
      ++i;
    } else if (j->first < i->first) {
      ++j;
    } else {
      score += std::min(i->second, j->second);
      ++i;
      ++j;
    }
  }
  return std::clamp(score, 0.0, 1.0);  // rounding may pass 1 by an ulp
}

// ---- file -----------------------------------------------------------------------------------

std::string Vocabulary::ToBytes() const {
  ByteWriter w;
  w.Raw(kMagic.data(), kMagic.size());
  w.U32(kFormatVersion);
  const size_t size_pos = w.bytes().size();
  w.U64(0);  // file size, patched below
  w.U32(static_cast<uint32_t>(options_.branching));
  w.U32(static_cast<uint32_t>(options_.depth));
  w.U32(static_cast<uint32_t>(options_.max_iterations));
  w.U64(options_.seed);
  w.U32(static_cast<uint32_t>(num_training_images_));
  w.U32(static_cast<uint32_t>(nodes_.size()));
  for (size_t i = 0; i < nodes_.size(); ++i) {
    w.U8(static_cast<uint8_t>(nodes_[i].num_children));
    if (i > 0) w.Raw(nodes_[i].descriptor, kDescriptorBytes);
  }
  for (double weight : weights_) w.F64(weight);
  w.PatchU64(size_pos, w.bytes().size() + 4);
  const uint32_t checksum = Crc32(w.bytes());
  w.U32(checksum);
  return std::move(w.bytes());
}

Vocabulary Vocabulary::FromBytes(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (bytes.substr(0, kMagic.size()) != kMagic) {
    r.Fail("magic", "not a vocabulary file (the first 8 bytes are not \\x89DVOC\\r\\n\\x1a)");
  }
  char magic[8];
  r.Raw(magic, sizeof(magic), "magic");
  const uint32_t version = r.U32("version");
  if (version != kFormatVersion) {
    r.Fail("version", "unsupported format version " + std::to_string(version) +
                          " (this build reads " + std::to_string(kFormatVersion) + ")");
  }
  const uint64_t size = r.U64("file_size");
  if (bytes.size() < size) {
    r.Fail("file_size", "truncated file: " + std::to_string(bytes.size()) +
                            " bytes, the header says " + std::to_string(size));
  }
  if (bytes.size() > size) {
    r.Fail("file_size", std::to_string(bytes.size() - size) + " unexpected bytes after the end");
  }
  if (size < r.pos() + 4) r.Fail("file_size", "too small (" + std::to_string(size) + " bytes)");
  uint32_t stored = 0;
  for (int i = 0; i < 4; ++i) {
    stored |= uint32_t(static_cast<unsigned char>(bytes[size - 4 + i])) << (8 * i);
  }
  const uint32_t computed = Crc32(bytes.substr(0, size - 4));
  if (stored != computed) {
    std::ostringstream msg;
    msg << "mismatch (stored 0x" << std::hex << stored << ", computed 0x" << computed
        << "): the file is corrupt";
    r.Fail("checksum", msg.str());
  }
  // The checksum holds, so what follows is wrong only if its writer was; still checked, so a
  // bad writer gets a message rather than a crash.
  Vocabulary voc;
  voc.options_.branching = static_cast<int>(r.U32("branching"));
  voc.options_.depth = static_cast<int>(r.U32("depth"));
  voc.options_.max_iterations = static_cast<int>(r.U32("max_iterations"));
  voc.options_.seed = r.U64("seed");
  try {
    voc.options_.Check();
  } catch (const std::invalid_argument& e) {
    r.Fail("options", e.what());
  }
  voc.num_training_images_ = static_cast<int>(r.U32("training_images"));
  const uint32_t num_nodes = r.U32("node_count");
  if (num_nodes < 2 || num_nodes > kMaxNodes) {
    r.Fail("node_count", std::to_string(num_nodes) + " is not in [2, 2^24]");
  }
  voc.nodes_.resize(num_nodes);
  // Children come in one block after their parent, blocks in parent order (breadth first), so
  // the next unassigned node index is all that is needed to rebuild the links.
  uint64_t next_child = 1;
  for (uint32_t i = 0; i < num_nodes; ++i) {
    Node& n = voc.nodes_[i];
    if (i > 0 && i >= next_child) r.Fail("nodes", "node " + std::to_string(i) + " has no parent");
    n.num_children = r.U8("child_count");
    if (i > 0) r.Raw(n.descriptor, kDescriptorBytes, "descriptor");
    if (int(n.num_children) > voc.options_.branching || (i == 0 && n.num_children == 0)) {
      r.Fail("nodes", "node " + std::to_string(i) + " has " + std::to_string(n.num_children) +
                          " children (root: 1 to branching, others at most branching)");
    }
    n.first_child = static_cast<uint32_t>(next_child);
    next_child += n.num_children;
    if (next_child > num_nodes) r.Fail("nodes", "children beyond node_count");
  }
  if (next_child != num_nodes) r.Fail("nodes", "nodes without a parent");
  voc.IndexNodes();
  if (voc.max_level_ > voc.options_.depth) {
    r.Fail("nodes", "tree is " + std::to_string(voc.max_level_) + " levels deep, depth is " +
                        std::to_string(voc.options_.depth));
  }
  voc.weights_.resize(voc.word_nodes_.size());
  for (double& weight : voc.weights_) {
    weight = r.F64("weights");
    if (!std::isfinite(weight) || weight < 0.0) r.Fail("weights", "not finite and >= 0");
  }
  if (r.pos() != size - 4) {
    r.Fail("checksum", "expected at offset " + std::to_string(r.pos()) + ", the file has " +
                           std::to_string(size - 4 - r.pos()) + " more bytes before it");
  }
  return voc;
}

void Vocabulary::Save(const std::filesystem::path& path) const {
  const std::string bytes = ToBytes();
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  });
}

Vocabulary Vocabulary::Load(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    core::ThrowInputError(path.string(), "vocabulary file not found");
  }
  return FromBytes(core::ReadFileToString(path), path.string());
}

}  // namespace dspslam::features
