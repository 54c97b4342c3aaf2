#pragma once
// The keyframe database of place recognition (DESIGN §2, LoopCloser; ORB-SLAM's KeyFrameDatabase):
// each keyframe's BowVector and an inverted index word → keyframes containing it, so a query
// scores only the keyframes that share a word with it instead of every keyframe of the map.
// One owner API with its own lock (DESIGN §4): the LoopCloser queries while the LocalMapper adds
// and culling erases.
#include <cstdint>
#include <mutex>
#include <optional>
#include <set>
#include <unordered_map>
#include <vector>

#include "features/vocabulary.h"
#include "map/map_types.h"

namespace dspslam::map {

struct KeyframeQueryOptions {
  int max_results = 10;            ///< candidates returned at most (best first)
  double min_score = 0.0;          ///< L1 score a candidate needs at least, in [0, 1]
  double min_ratio_to_best = 0.0;  ///< candidates need ≥ this × the best score, in [0, 1]
  int min_shared_words = 1;        ///< words a candidate must share with the query (≥ 1)
  std::set<KeyframeId> exclude;    ///< never returned (e.g. the query and its covisible ones)

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

struct KeyframeCandidate {
  KeyframeId id = kNoId;
  double score = 0.0;    ///< features::Vocabulary::Score of the query and the keyframe
  int shared_words = 0;  ///< words in both

  bool operator==(const KeyframeCandidate&) const = default;
};

class KeyframeDatabase {
 public:
  /// Adds a keyframe's BowVector (sorted by word, as Vocabulary::Transform gives); a keyframe
  /// already present is replaced. Throws std::invalid_argument for kNoId or an unsorted vector.
  void Add(KeyframeId id, features::BowVector bow);
  /// Removes a keyframe (no-op when absent); it is never returned by a query again.
  void Erase(KeyframeId id);
  void Clear();

  /// Keyframes sharing words with `bow`, scored with the L1 score, filtered by the options,
  /// best first (ties: lower id first), at most max_results. Calls options.Check().
  std::vector<KeyframeCandidate> Query(const features::BowVector& bow,
                                       const KeyframeQueryOptions& options) const;

  bool Contains(KeyframeId id) const;
  /// The stored BowVector of a keyframe (copy), nullopt when absent.
  std::optional<features::BowVector> Get(KeyframeId id) const;
  int size() const;
  /// Keyframes listed under a word (for tests and statistics).
  int KeyframesWithWord(features::WordId word) const;

 private:
  struct Posting {
    KeyframeId keyframe;
    double weight;  ///< the word's weight in that keyframe's BowVector
  };
  void EraseLocked(KeyframeId id);

  mutable std::mutex mutex_;
  std::unordered_map<KeyframeId, features::BowVector> bows_;
  std::unordered_map<features::WordId, std::vector<Posting>> inverted_;
};

}  // namespace dspslam::map
