#include "objects/map_association.h"

#include <algorithm>
#include <stdexcept>
#include <tuple>

#include "objects/class_registry.h"

namespace dspslam::objects {

double GroundPlaneDistance(const geometry::Vec3& a, const geometry::Vec3& b,
                           const geometry::Vec3& up) {
  const double n = up.norm();
  if (!(n > 0.0)) throw std::invalid_argument("GroundPlaneDistance: up must not be zero");
  const geometry::Vec3 u = up / n;
  const geometry::Vec3 d = a - b;
  return (d - d.dot(u) * u).norm();
}

AssociationResult AssociateWithMap(const std::vector<MapObjectState>& objects,
                                   const std::vector<ObjectCandidate>& candidates,
                                   const ClassRegistry& registry, const geometry::Vec3& up_world) {
  AssociationResult result;
  const int nc = static_cast<int>(candidates.size());
  // Candidates that may be associated: known class, enough points (REFERENCE §5: ≥ 25).
  std::vector<bool> open(nc, false);
  for (int k = 0; k < nc; ++k) {
    const ClassOptions* c = registry.Find(candidates[k].cls);
    open[k] = c != nullptr && candidates[k].num_points >= c->min_points_associate;
    if (!open[k]) result.dropped.push_back(k);
  }
  std::vector<bool> object_done(objects.size(), false);
  // One-to-one, same class, within the object's radius, closest pairs first (globally, so that
  // no object order is favoured: an object visited early must not take a neighbour's candidate
  // when its own was not detected) among the objects `eligible` admits.
  auto associate = [&](int pass, auto eligible) {
    std::vector<std::tuple<double, std::size_t, int>> pairs;  // distance, object, candidate
    for (std::size_t m = 0; m < objects.size(); ++m) {
      const MapObjectState& o = objects[m];
      if (object_done[m] || !eligible(o) || !registry.Has(o.cls)) continue;
      const bool gated = o.gate_half_extents.x() > 0 && o.gate_half_extents.y() > 0;
      const double radius = registry.AssociationRadius(o.cls);
      for (int k = 0; k < nc; ++k) {
        if (!open[k] || candidates[k].cls != o.cls) continue;
        const double d = GroundPlaneDistance(o.position, candidates[k].position, up_world);
        if (gated) {
          const geometry::Vec3 q =
              o.R_world_obj.transpose() * (candidates[k].position - o.position);
          if (std::abs(q.x()) > o.gate_half_extents.x() ||
              std::abs(q.y()) > o.gate_half_extents.y())
            continue;
        } else if (d >= radius) {
          continue;
        }
        pairs.emplace_back(d, m, k);
      }
    }
    std::sort(pairs.begin(), pairs.end());
    for (const auto& [d, m, k] : pairs) {
      if (object_done[m] || !open[k]) continue;
      result.associations.push_back({objects[m].id, k, d, pass});
      object_done[m] = true;
      open[k] = false;
    }
  };
  // First pass (Alg. 1 lines 5–10): the tracked objects and their nearest candidates.
  associate(1, [](const MapObjectState& o) { return o.tracked; });
  // Second pass: the remaining candidates against the whole map (objects seen again after a
  // tracking loss or a loop).
  if (registry.options().second_pass) associate(2, [](const MapObjectState&) { return true; });

  // Alg. 1 lines 11–13: the rest become new objects, if they have enough points (≥ 50).
  for (int k = 0; k < nc; ++k) {
    if (!open[k]) continue;
    if (candidates[k].num_points >= registry.Get(candidates[k].cls).min_points_create) {
      result.new_objects.push_back(k);
    } else {
      result.dropped.push_back(k);
    }
  }
  std::sort(result.dropped.begin(), result.dropped.end());
  return result;
}

}  // namespace dspslam::objects
