#include "features/bow_matching.h"

#include <map>

#include "features/matcher.h"

namespace dspslam::features {

std::vector<std::pair<int, int>> MatchByWords(const FeatureSet& a, const FeatureVector& fa,
                                              const FeatureSet& b, const FeatureVector& fb,
                                              const std::vector<bool>& usable_b, int max_distance,
                                              double ratio) {
  std::map<int, std::pair<int, int>> best;  // j → (distance, i)
  for (auto ia = fa.begin(), ib = fb.begin(); ia != fa.end() && ib != fb.end();) {
    if (ia->first < ib->first) {
      ++ia;
      continue;
    }
    if (ib->first < ia->first) {
      ++ib;
      continue;
    }
    for (int i : ia->second) {
      int d1 = 257, d2 = 257, j1 = -1;
      for (int j : ib->second) {
        if (!usable_b[j]) continue;
        const int d = HammingDistance(a.descriptor(i), b.descriptor(j));
        if (d < d1) {
          d2 = d1;
          d1 = d;
          j1 = j;
        } else if (d < d2) {
          d2 = d;
        }
      }
      if (j1 < 0 || d1 > max_distance || d1 >= ratio * d2) continue;
      auto [it, fresh] = best.try_emplace(j1, d1, i);
      if (!fresh && d1 < it->second.first) it->second = {d1, i};
    }
    ++ia;
    ++ib;
  }
  std::vector<std::pair<int, int>> out;
  for (const auto& [j, di] : best) out.emplace_back(di.second, j);
  return out;
}

}  // namespace dspslam::features
