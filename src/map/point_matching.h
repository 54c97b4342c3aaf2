#pragma once
// A frame's keypoints matched to the map points of keyframes through the vocabulary tree, and
// the result in the form PnP takes: what relocalisation (Tracker) and the loop check
// (LoopCloser) both do before their pose estimate.
#include <map>
#include <vector>

#include "features/orb_extractor.h"
#include "features/vocabulary.h"
#include "map/map.h"

namespace dspslam::map {

/// Keypoint of the frame → map point.
using PointMatchMap = std::map<int, PointId>;

/// Adds the matches of the frame's features (`fa`, its FeatureVector) to the map points of
/// keyframe `b` (features::MatchByWords: same vocabulary node, distance ≤ max_distance, ratio
/// test). A keypoint or a point already in `matches` keeps its match, so with several keyframes
/// the first one called wins.
void AddKeyframeMatches(const features::FeatureSet& a, const features::FeatureVector& fa,
                        const Keyframe& b, const features::Vocabulary& vocabulary, int max_distance,
                        double ratio, PointMatchMap* matches);

/// The matches whose points still exist and whose keypoint has a bearing, in keypoint order.
struct PointMatches {
  std::vector<int> keypoints;
  std::vector<PointId> points;
  std::vector<geometry::Vec3> bearings;  ///< the frame's, camera frame
  std::vector<geometry::Vec3> p_world;   ///< the points'
  int size() const { return static_cast<int>(keypoints.size()); }
};
PointMatches ResolveMatches(const Map& map, const PointMatchMap& matches,
                            const std::vector<geometry::Vec3>& bearings);

}  // namespace dspslam::map
