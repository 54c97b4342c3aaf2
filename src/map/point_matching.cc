#include "map/point_matching.h"

#include <set>

#include "features/bow_matching.h"

namespace dspslam::map {

void AddKeyframeMatches(const features::FeatureSet& a, const features::FeatureVector& fa,
                        const Keyframe& b, const features::Vocabulary& vocabulary, int max_distance,
                        double ratio, PointMatchMap* matches) {
  features::FeatureVector fb;
  vocabulary.Transform(b.features.descriptors, &fb);
  std::vector<bool> has_point(b.points.size());
  for (std::size_t j = 0; j < has_point.size(); ++j) has_point[j] = b.points[j] != kNoId;
  std::set<PointId> used;
  for (const auto& [i, p] : *matches) used.insert(p);
  for (const auto& [i, j] :
       features::MatchByWords(a, fa, b.features, fb, has_point, max_distance, ratio)) {
    if (!matches->count(i) && used.insert(b.points[j]).second) matches->emplace(i, b.points[j]);
  }
}

PointMatches ResolveMatches(const Map& map, const PointMatchMap& matches,
                            const std::vector<geometry::Vec3>& bearings) {
  std::vector<PointId> ids;
  for (const auto& [i, p] : matches) ids.push_back(p);
  const std::vector<std::optional<PointView>> views = map.GetPointViews(ids);
  PointMatches out;
  std::size_t k = 0;
  for (const auto& [i, p] : matches) {
    const std::optional<PointView>& v = views[k++];
    if (!v || bearings[i].squaredNorm() == 0) continue;
    out.keypoints.push_back(i);
    out.points.push_back(p);
    out.bearings.push_back(bearings[i]);
    out.p_world.push_back(v->p_world);
  }
  return out;
}

}  // namespace dspslam::map
