#pragma once
// Matching two images through the vocabulary tree (ORB-SLAM's search by BoW): only features under
// the same node of the FeatureVectors are compared, so a relocalisation or loop candidate is
// matched in a fraction of the brute-force time and with fewer wrong pairs.
#include <utility>
#include <vector>

#include "features/orb_extractor.h"
#include "features/vocabulary.h"

namespace dspslam::features {

/// Pairs (i, j) of keypoints of `a` and `b` under the same node: best Hamming distance ≤
/// max_distance and below ratio × the second best, only keypoints j with usable_b[j] (e.g. those
/// with a map point), each j at most once (the closer i wins). Ascending j.
std::vector<std::pair<int, int>> MatchByWords(const FeatureSet& a, const FeatureVector& fa,
                                              const FeatureSet& b, const FeatureVector& fb,
                                              const std::vector<bool>& usable_b, int max_distance,
                                              double ratio);

}  // namespace dspslam::features
