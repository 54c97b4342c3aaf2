#include "map/keyframe_database.h"

#include <algorithm>
#include <stdexcept>
#include <string>

namespace dspslam::map {

void KeyframeQueryOptions::Check() const {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("KeyframeQueryOptions: " + what);
  };
  if (max_results < 1) fail("max_results must be >= 1");
  if (!(min_score >= 0.0 && min_score <= 1.0)) fail("min_score must be in [0, 1]");
  if (!(min_ratio_to_best >= 0.0 && min_ratio_to_best <= 1.0)) {
    fail("min_ratio_to_best must be in [0, 1]");
  }
  if (min_shared_words < 1) fail("min_shared_words must be >= 1");
}

void KeyframeDatabase::Add(KeyframeId id, features::BowVector bow) {
  if (id == kNoId) throw std::invalid_argument("KeyframeDatabase::Add: kNoId");
  const bool sorted = std::adjacent_find(bow.begin(), bow.end(), [](const auto& a, const auto& b) {
                        return a.first >= b.first;
                      }) == bow.end();
  if (!sorted) {
    throw std::invalid_argument("KeyframeDatabase::Add: BowVector not sorted by unique word ids");
  }
  const std::lock_guard lock(mutex_);
  EraseLocked(id);
  for (const auto& [word, weight] : bow) inverted_[word].push_back({id, weight});
  bows_.emplace(id, std::move(bow));
}

void KeyframeDatabase::Erase(KeyframeId id) {
  const std::lock_guard lock(mutex_);
  EraseLocked(id);
}

void KeyframeDatabase::EraseLocked(KeyframeId id) {
  const auto it = bows_.find(id);
  if (it == bows_.end()) return;
  for (const auto& [word, weight] : it->second) {
    const auto list = inverted_.find(word);
    if (list == inverted_.end()) continue;
    std::erase_if(list->second, [id](const Posting& p) { return p.keyframe == id; });
    if (list->second.empty()) inverted_.erase(list);
  }
  bows_.erase(it);
}

void KeyframeDatabase::Clear() {
  const std::lock_guard lock(mutex_);
  bows_.clear();
  inverted_.clear();
}

std::vector<KeyframeCandidate> KeyframeDatabase::Query(const features::BowVector& bow,
                                                       const KeyframeQueryOptions& options) const {
  options.Check();
  // Σ over shared words of min(query weight, keyframe weight) is the L1 score of two
  // L1-normalised vectors (Vocabulary::Score); words are visited in ascending order, as Score
  // does, so the sums are bit-identical to it.
  std::unordered_map<KeyframeId, KeyframeCandidate> scored;
  {
    const std::lock_guard lock(mutex_);
    for (const auto& [word, weight] : bow) {
      const auto list = inverted_.find(word);
      if (list == inverted_.end()) continue;
      for (const Posting& p : list->second) {
        KeyframeCandidate& c = scored[p.keyframe];
        c.id = p.keyframe;
        c.score += std::min(weight, p.weight);
        ++c.shared_words;
      }
    }
  }
  std::vector<KeyframeCandidate> candidates;
  double best = 0.0;
  for (auto& [id, c] : scored) {
    if (options.exclude.contains(id) || c.shared_words < options.min_shared_words) continue;
    c.score = std::clamp(c.score, 0.0, 1.0);
    if (c.score < options.min_score) continue;
    best = std::max(best, c.score);
    candidates.push_back(c);
  }
  const double threshold = options.min_ratio_to_best * best;
  std::erase_if(candidates,
                [threshold](const KeyframeCandidate& c) { return c.score < threshold; });
  std::sort(candidates.begin(), candidates.end(),
            [](const KeyframeCandidate& a, const KeyframeCandidate& b) {
              return a.score != b.score ? a.score > b.score : a.id < b.id;
            });
  if (static_cast<int>(candidates.size()) > options.max_results) {
    candidates.resize(options.max_results);
  }
  return candidates;
}

bool KeyframeDatabase::Contains(KeyframeId id) const {
  const std::lock_guard lock(mutex_);
  return bows_.contains(id);
}

std::optional<features::BowVector> KeyframeDatabase::Get(KeyframeId id) const {
  const std::lock_guard lock(mutex_);
  const auto it = bows_.find(id);
  if (it == bows_.end()) return std::nullopt;
  return it->second;
}

int KeyframeDatabase::size() const {
  const std::lock_guard lock(mutex_);
  return static_cast<int>(bows_.size());
}

int KeyframeDatabase::KeyframesWithWord(features::WordId word) const {
  const std::lock_guard lock(mutex_);
  const auto it = inverted_.find(word);
  return it == inverted_.end() ? 0 : static_cast<int>(it->second.size());
}

}  // namespace dspslam::map
