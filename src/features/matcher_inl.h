#pragma once
// Template definitions of matcher.h; include matcher.h, not this file.
#include <limits>
#include <ranges>
#include <stdexcept>
#include <utility>
#include <vector>

#include "features/matcher.h"

namespace dspslam::features {

template <typename Candidates>
std::vector<std::pair<int, int>> MatchCandidates(const FeatureSet& a,
                                                 const std::vector<int>& a_indices,
                                                 const FeatureSet& b, Candidates&& candidates,
                                                 const MatcherOptions& options) {
  constexpr int kNone = std::numeric_limits<int>::max();
  for (const int i : a_indices) {
    if (i < 0 || i >= a.size()) throw std::out_of_range("MatchCandidates: bad index into a");
  }
  // One pass over the candidate pairs gives each a its best and second-best b, and each b its
  // best a (the first such a on ties), which the mutual check needs. A tie for an a's best
  // fails the ratio test whichever b comes first, so the candidates' order does not matter.
  std::vector<int> best_b(a_indices.size(), -1), best_d(a_indices.size(), kNone),
      second_d(a_indices.size(), kNone);
  std::vector<int> col_best_a(b.size(), -1), col_best_d(b.size(), kNone);
  for (size_t ia = 0; ia < a_indices.size(); ++ia) {
    const int i = a_indices[ia];
    const uint8_t* da = a.descriptor(i);
    for (const int j : candidates(i)) {
      if (j < 0 || j >= b.size()) throw std::out_of_range("MatchCandidates: bad index into b");
      const int d = HammingDistance(da, b.descriptor(j));
      if (d < best_d[ia]) {
        second_d[ia] = best_d[ia];
        best_d[ia] = d;
        best_b[ia] = j;
      } else if (d < second_d[ia]) {
        second_d[ia] = d;
      }
      if (d < col_best_d[j]) {
        col_best_d[j] = d;
        col_best_a[j] = i;
      }
    }
  }
  std::vector<int> matches(a.size(), -1);
  for (size_t ia = 0; ia < a_indices.size(); ++ia) {
    const int j = best_b[ia];
    if (j < 0 || best_d[ia] > options.tight_distance) continue;
    if (second_d[ia] != kNone &&
        !(best_d[ia] < options.ratio * static_cast<double>(second_d[ia]))) {
      continue;
    }
    if (col_best_a[j] != a_indices[ia]) continue;  // not mutual
    matches[a_indices[ia]] = j;
  }
  if (options.check_orientation) {
    FilterByOrientation(a.keypoints, b.keypoints, options.orientation_bins, &matches);
  }
  std::vector<std::pair<int, int>> pairs;
  std::vector<bool> emitted(a.size(), false);  // a_indices may repeat an index
  for (const int i : a_indices) {
    if (matches[i] >= 0 && !emitted[i]) {
      pairs.emplace_back(i, matches[i]);
      emitted[i] = true;
    }
  }
  return pairs;
}

template <typename Allowed>
std::vector<std::pair<int, int>> MatchConstrained(
    const FeatureSet& a, const std::vector<int>& a_indices, const FeatureSet& b,
    const std::vector<int>& b_indices, Allowed&& allowed, const MatcherOptions& options) {
  // Every b index is checked, also those `allowed` never lets through; MatchCandidates checks
  // the a indices.
  for (const int j : b_indices) {
    if (j < 0 || j >= b.size()) throw std::out_of_range("MatchConstrained: bad index into b");
  }
  return MatchCandidates(
      a, a_indices, b,
      [&](int i) {
        return b_indices | std::views::filter([&allowed, i](int j) { return allowed(i, j); });
      },
      options);
}

}  // namespace dspslam::features
