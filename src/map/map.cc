#include "map/map.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "features/matcher.h"

namespace dspslam::map {

using geometry::SE3;
using geometry::Vec3;

void MapOptions::Check() const {
  if (!(scale_factor > 1.0)) throw std::invalid_argument("MapOptions.scale_factor must be > 1");
  if (num_levels < 1) throw std::invalid_argument("MapOptions.num_levels must be >= 1");
}

Map::Map(const MapOptions& options) : options_(options) { options_.Check(); }

namespace {

[[noreturn]] void Inconsistent(const std::string& what) {
  throw std::invalid_argument("map contents: " + what);
}

std::string Kf(KeyframeId id) {
  std::string s = "keyframe ";
  s += std::to_string(id);
  return s;
}

std::string Pt(PointId id) {
  std::string s = "point ";
  s += std::to_string(id);
  return s;
}

void CheckKeyframes(const MapContents& c) {
  for (const auto& [id, kf] : c.keyframes) {
    if (kf.id != id || id == kNoId || id >= c.next_keyframe) {
      Inconsistent(Kf(id) + " has id " + std::to_string(kf.id) + " or is not below the counter");
    }
    const std::size_t n = kf.features.keypoints.size();
    if (static_cast<std::size_t>(kf.features.descriptors.rows) != n || kf.depth.size() != n ||
        kf.depth_sigma.size() != n || kf.bearing.size() != n || kf.points.size() != n ||
        kf.movable.size() != n) {
      Inconsistent(Kf(id) + ": per-keypoint arrays differ in length from its keypoints");
    }
    for (std::size_t i = 0; i < n; ++i) {
      const PointId pid = kf.points[i];
      if (pid == kNoId) continue;
      auto p = c.points.find(pid);
      if (p == c.points.end()) Inconsistent(Kf(id) + " refers to missing " + Pt(pid));
      auto o = p->second.observations.find(id);
      if (o == p->second.observations.end() || o->second != static_cast<int>(i)) {
        Inconsistent(Pt(pid) + " does not list its observation by " + Kf(id));
      }
    }
  }
}

void CheckPoints(const MapContents& c) {
  for (const auto& [id, p] : c.points) {
    if (p.id != id || id == kNoId || id >= c.next_point) {
      Inconsistent(Pt(id) + " has id " + std::to_string(p.id) + " or is not below the counter");
    }
    if (p.observations.empty()) Inconsistent(Pt(id) + " has no observations");
    for (const auto& [kf_id, kp] : p.observations) {
      auto k = c.keyframes.find(kf_id);
      if (k == c.keyframes.end() || kp < 0 || kp >= k->second.size() ||
          k->second.points[kp] != id) {
        Inconsistent(Pt(id) + " observed by " + Kf(kf_id) + " which does not point back");
      }
    }
  }
}

void CheckRest(const MapContents& c) {
  for (const auto& [id, e] : c.erased) {
    if (c.keyframes.count(id) || id >= c.next_keyframe || e.parent == kNoId ||
        e.parent >= c.next_keyframe) {
      Inconsistent("erased " + Kf(id) + " is live, unnumbered or has no valid parent");
    }
  }
  for (const auto& [segment, root] : c.segment_roots) {
    if (!c.keyframes.count(root)) {
      Inconsistent("segment " + std::to_string(segment) + " has missing root " + Kf(root));
    }
  }
  for (const auto& [id, o] : c.objects) {
    if (o.id != id || id == kNoId || id >= c.next_object) {
      Inconsistent("object " + std::to_string(id) + " disagrees with its id or the counter");
    }
  }
}

}  // namespace

void CheckContents(const MapContents& contents) {
  contents.options.Check();
  CheckKeyframes(contents);
  CheckPoints(contents);
  CheckRest(contents);
}

Map::Map(MapContents contents) : options_(contents.options) {
  CheckContents(contents);
  keyframes_ = std::move(contents.keyframes);
  points_ = std::move(contents.points);
  erased_ = std::move(contents.erased);
  segment_roots_ = std::move(contents.segment_roots);
  objects_ = std::move(contents.objects);
  next_keyframe_ = contents.next_keyframe;
  next_point_ = contents.next_point;
  next_object_ = contents.next_object;
}

MapContents Map::Contents() const {
  std::lock_guard lock(mutex_);
  MapContents c;
  c.options = options_;
  c.keyframes = keyframes_;
  c.points = points_;
  c.erased = erased_;
  c.segment_roots = segment_roots_;
  c.objects = objects_;
  c.next_keyframe = next_keyframe_;
  c.next_point = next_point_;
  c.next_object = next_object_;
  return c;
}

KeyframeId Map::InsertKeyframe(Keyframe kf, const std::vector<NewPoint>& new_points) {
  std::lock_guard lock(mutex_);
  kf.id = next_keyframe_++;
  kf.points.resize(kf.size(), kNoId);
  const KeyframeId id = kf.id;
  segment_roots_.emplace(kf.segment, id);
  Keyframe& stored = keyframes_.emplace(id, std::move(kf)).first->second;
  for (int i = 0; i < stored.size(); ++i) {
    const PointId pid = stored.points[i];
    if (pid == kNoId) continue;
    stored.points[i] = kNoId;
    auto it = points_.find(pid);
    if (it == points_.end() || it->second.observations.count(id)) continue;
    AddObservationLocked(it->second, stored, i);
  }
  for (const NewPoint& np : new_points) {
    if (np.keypoint < 0 || np.keypoint >= stored.size() || stored.points[np.keypoint] != kNoId) {
      continue;
    }
    MapPoint point;
    point.id = next_point_++;
    point.p_world = np.p_world;
    point.reference = id;
    point.created_keyframes = static_cast<int>(next_keyframe_ - 1);
    point.segment = stored.segment;
    MapPoint& p = points_.emplace(point.id, std::move(point)).first->second;
    AddObservationLocked(p, stored, np.keypoint);
  }
  return id;
}

PointId Map::AddPoint(const Vec3& p_world,
                      const std::vector<std::pair<KeyframeId, int>>& observations) {
  std::lock_guard lock(mutex_);
  std::vector<std::pair<Keyframe*, int>> usable;
  for (const auto& [kf_id, kp] : observations) {
    auto it = keyframes_.find(kf_id);
    if (it == keyframes_.end() || kp < 0 || kp >= it->second.size()) continue;
    if (it->second.points[kp] != kNoId) continue;
    usable.emplace_back(&it->second, kp);
  }
  if (usable.size() < 2) return kNoId;
  MapPoint point;
  point.id = next_point_++;
  point.p_world = p_world;
  point.reference = usable.front().first->id;
  point.created_keyframes = static_cast<int>(next_keyframe_ - 1);
  point.segment = usable.front().first->segment;
  MapPoint& p = points_.emplace(point.id, std::move(point)).first->second;
  for (auto& [kf, kp] : usable) AddObservationLocked(p, *kf, kp);
  return p.id;
}

void Map::AddObservation(PointId point, KeyframeId kf, int keypoint) {
  std::lock_guard lock(mutex_);
  auto p = points_.find(point);
  auto k = keyframes_.find(kf);
  if (p == points_.end() || k == keyframes_.end()) return;
  if (keypoint < 0 || keypoint >= k->second.size() || k->second.points[keypoint] != kNoId) return;
  if (p->second.observations.count(kf)) return;
  AddObservationLocked(p->second, k->second, keypoint);
}

void Map::AddObservationLocked(MapPoint& point, Keyframe& kf, int keypoint) {
  point.observations[kf.id] = keypoint;
  kf.points[keypoint] = point.id;
  UpdatePointLocked(point);
}

void Map::EraseObservation(PointId point, KeyframeId kf) {
  std::lock_guard lock(mutex_);
  auto p = points_.find(point);
  if (p == points_.end()) return;
  auto obs = p->second.observations.find(kf);
  if (obs == p->second.observations.end()) return;
  auto k = keyframes_.find(kf);
  if (k != keyframes_.end()) k->second.points[obs->second] = kNoId;
  p->second.observations.erase(obs);
  if (p->second.observations.empty()) {
    points_.erase(p);
    return;
  }
  if (p->second.reference == kf) p->second.reference = p->second.observations.begin()->first;
  UpdatePointLocked(p->second);
}

void Map::ErasePoint(PointId point) {
  std::lock_guard lock(mutex_);
  ErasePointLocked(point);
}

void Map::ErasePointLocked(PointId id) {
  auto p = points_.find(id);
  if (p == points_.end()) return;
  for (const auto& [kf_id, kp] : p->second.observations) {
    auto k = keyframes_.find(kf_id);
    if (k != keyframes_.end() && k->second.points[kp] == id) k->second.points[kp] = kNoId;
  }
  points_.erase(p);
}

void Map::EraseKeyframe(KeyframeId kf, KeyframeId parent) {
  std::lock_guard lock(mutex_);
  auto k = keyframes_.find(kf);
  auto par = keyframes_.find(parent);
  if (k == keyframes_.end() || par == keyframes_.end() || kf == parent) return;
  erased_[kf] = {parent, par->second.T_world_cam.Inverse() * k->second.T_world_cam};
  for (int i = 0; i < k->second.size(); ++i) {
    const PointId pid = k->second.points[i];
    if (pid == kNoId) continue;
    auto p = points_.find(pid);
    if (p == points_.end()) continue;
    p->second.observations.erase(kf);
    if (p->second.observations.empty()) {
      points_.erase(p);
    } else {
      if (p->second.reference == kf) p->second.reference = p->second.observations.begin()->first;
      UpdatePointLocked(p->second);
    }
  }
  keyframes_.erase(k);
}

void Map::EraseSegment(int segment) {
  std::lock_guard lock(mutex_);
  std::erase_if(points_, [&](const auto& entry) { return entry.second.segment == segment; });
  std::erase_if(keyframes_, [&](const auto& entry) { return entry.second.segment == segment; });
  std::erase_if(objects_, [&](const auto& entry) { return entry.second.segment == segment; });
  segment_roots_.erase(segment);
  // Points of other segments never see these keyframes (segments do not share points).
}

void Map::UpdatePointLocked(MapPoint& point) {
  // Representative descriptor: the view with the least median distance to the others
  // (ORB-SLAM's choice; robust to a few bad views). Replaced, never written in place.
  std::vector<const uint8_t*> descs;
  Vec3 normal = Vec3::Zero();
  for (const auto& [kf_id, kp] : point.observations) {
    const Keyframe& kf = keyframes_.at(kf_id);
    descs.push_back(kf.features.descriptor(kp));
    normal += (point.p_world - kf.T_world_cam.translation()).normalized();
  }
  if (descs.empty()) return;
  int best = 0;
  if (descs.size() > 2) {
    int best_median = 1 << 30;
    for (size_t i = 0; i < descs.size(); ++i) {
      std::vector<int> d;
      for (size_t j = 0; j < descs.size(); ++j) {
        if (i != j) d.push_back(features::HammingDistance(descs[i], descs[j]));
      }
      std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
      if (d[d.size() / 2] < best_median) {
        best_median = d[d.size() / 2];
        best = static_cast<int>(i);
      }
    }
  }
  point.descriptor = cv::Mat(1, 32, CV_8U, const_cast<uint8_t*>(descs[best])).clone();
  if (normal.norm() > 0) point.normal = normal.normalized();
  const Keyframe& ref = keyframes_.at(point.reference);
  const int level = ref.features.keypoints[point.observations.at(point.reference)].octave;
  const double dist = (point.p_world - ref.T_world_cam.translation()).norm();
  point.max_distance = dist * std::pow(options_.scale_factor, level);
  point.min_distance =
      point.max_distance / std::pow(options_.scale_factor, options_.num_levels - 1);
}

std::optional<Keyframe> Map::GetKeyframe(KeyframeId id) const {
  std::lock_guard lock(mutex_);
  auto it = keyframes_.find(id);
  if (it == keyframes_.end()) return std::nullopt;
  return it->second;
}

std::optional<MapPoint> Map::GetPoint(PointId id) const {
  std::lock_guard lock(mutex_);
  auto it = points_.find(id);
  if (it == points_.end()) return std::nullopt;
  return it->second;
}

static PointView ViewOf(const MapPoint& p) {
  return {p.id, p.p_world, p.descriptor, p.normal, p.min_distance, p.max_distance};
}

std::vector<std::optional<PointView>> Map::GetPointViews(const std::vector<PointId>& ids) const {
  std::lock_guard lock(mutex_);
  std::vector<std::optional<PointView>> out(ids.size());
  for (size_t i = 0; i < ids.size(); ++i) {
    auto it = points_.find(ids[i]);
    if (it != points_.end()) out[i] = ViewOf(it->second);
  }
  return out;
}

std::vector<PointId> Map::KeyframePoints(KeyframeId id) const {
  std::lock_guard lock(mutex_);
  auto it = keyframes_.find(id);
  return it == keyframes_.end() ? std::vector<PointId>{} : it->second.points;
}

int Map::TrackedPoints(KeyframeId id, int min_observations) const {
  std::lock_guard lock(mutex_);
  auto it = keyframes_.find(id);
  if (it == keyframes_.end()) return 0;
  int n = 0;
  for (PointId pid : it->second.points) {
    if (pid == kNoId) continue;
    auto p = points_.find(pid);
    if (p != points_.end() && static_cast<int>(p->second.observations.size()) >= min_observations) {
      ++n;
    }
  }
  return n;
}

std::optional<SE3> Map::ResolvePose(KeyframeId id) const {
  std::lock_guard lock(mutex_);
  SE3 T_kf_id;  // accumulated pose of `id` relative to the current chain element
  for (int hops = 0; hops < 100000; ++hops) {
    if (auto it = keyframes_.find(id); it != keyframes_.end()) {
      return it->second.T_world_cam * T_kf_id;
    }
    auto e = erased_.find(id);
    if (e == erased_.end()) return std::nullopt;
    T_kf_id = e->second.T_parent_kf * T_kf_id;
    id = e->second.parent;
  }
  return std::nullopt;
}

std::vector<std::pair<KeyframeId, int>> Map::Covisible(KeyframeId kf, int max_count,
                                                       int min_shared) const {
  std::lock_guard lock(mutex_);
  return CovisibleLocked(kf, max_count, min_shared);
}

static std::vector<std::pair<KeyframeId, int>> SortCounts(const std::map<KeyframeId, int>& counts,
                                                          int max_count, int min_shared) {
  std::vector<std::pair<KeyframeId, int>> out;
  for (const auto& [id, n] : counts) {
    if (n >= min_shared) out.emplace_back(id, n);
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  if (max_count >= 0 && static_cast<int>(out.size()) > max_count) out.resize(max_count);
  return out;
}

std::vector<std::pair<KeyframeId, int>> Map::CovisibleLocked(KeyframeId kf, int max_count,
                                                             int min_shared) const {
  auto it = keyframes_.find(kf);
  if (it == keyframes_.end()) return {};
  std::map<KeyframeId, int> counts;
  for (PointId pid : it->second.points) {
    if (pid == kNoId) continue;
    auto p = points_.find(pid);
    if (p == points_.end()) continue;
    for (const auto& [other, kp] : p->second.observations) {
      if (other != kf) ++counts[other];
    }
  }
  return SortCounts(counts, max_count, min_shared);
}

std::vector<std::pair<KeyframeId, int>> Map::KeyframesObserving(
    const std::vector<PointId>& points) const {
  std::lock_guard lock(mutex_);
  std::map<KeyframeId, int> counts;
  for (PointId pid : points) {
    auto p = points_.find(pid);
    if (p == points_.end()) continue;
    for (const auto& [kf, kp] : p->second.observations) ++counts[kf];
  }
  return SortCounts(counts, -1, 1);
}

std::vector<PointView> Map::PointsOf(const std::vector<KeyframeId>& kfs) const {
  std::lock_guard lock(mutex_);
  std::set<PointId> ids;
  for (KeyframeId kf : kfs) {
    auto it = keyframes_.find(kf);
    if (it == keyframes_.end()) continue;
    for (PointId pid : it->second.points) {
      if (pid != kNoId) ids.insert(pid);
    }
  }
  std::vector<PointView> out;
  out.reserve(ids.size());
  for (PointId pid : ids) {
    auto p = points_.find(pid);
    if (p != points_.end()) out.push_back(ViewOf(p->second));
  }
  return out;
}

double Map::RedundantFraction(KeyframeId id, int min_observers) const {
  std::lock_guard lock(mutex_);
  auto it = keyframes_.find(id);
  if (it == keyframes_.end()) return 0.0;
  const Keyframe& kf = it->second;
  int total = 0, redundant = 0;
  for (int i = 0; i < kf.size(); ++i) {
    auto p = kf.points[i] == kNoId ? points_.end() : points_.find(kf.points[i]);
    if (p == points_.end()) continue;
    ++total;
    const int level = kf.features.keypoints[i].octave;
    int observers = 0;
    for (const auto& [other, kp] : p->second.observations) {
      if (other == id) continue;
      if (keyframes_.at(other).features.keypoints[kp].octave <= level + 1) ++observers;
    }
    if (observers >= min_observers) ++redundant;
  }
  return total > 0 ? double(redundant) / total : 0.0;
}

bool Map::IsSegmentRoot(KeyframeId id) const {
  std::lock_guard lock(mutex_);
  for (const auto& [segment, root] : segment_roots_) {
    if (root == id) return true;
  }
  return false;
}

void Map::IncreaseVisible(const std::vector<PointId>& points) {
  std::lock_guard lock(mutex_);
  for (PointId pid : points) {
    if (auto p = points_.find(pid); p != points_.end()) ++p->second.visible;
  }
}

void Map::IncreaseFound(const std::vector<PointId>& points) {
  std::lock_guard lock(mutex_);
  for (PointId pid : points) {
    if (auto p = points_.find(pid); p != points_.end()) ++p->second.found;
  }
}

Window Map::GetWindow(KeyframeId kf, int max_free, int max_fixed) const {
  std::lock_guard lock(mutex_);
  Window w;
  auto it = keyframes_.find(kf);
  if (it == keyframes_.end()) return w;
  const int segment = it->second.segment;
  w.free_keyframes[kf] = it->second.T_world_cam;
  for (const auto& [id, n] : CovisibleLocked(kf, -1, 1)) {
    if (static_cast<int>(w.free_keyframes.size()) >= max_free) break;
    const Keyframe& other = keyframes_.at(id);
    if (other.segment == segment) w.free_keyframes[id] = other.T_world_cam;
  }
  FillWindowLocked(max_fixed, &w);
  return w;
}

Window Map::SegmentWindow(int segment) const {
  std::lock_guard lock(mutex_);
  Window w;
  for (const auto& [id, kf] : keyframes_) {
    if (kf.segment == segment)
      w.free_keyframes.emplace_hint(w.free_keyframes.end(), id, kf.T_world_cam);
  }
  FillWindowLocked(0, &w);
  return w;
}

void Map::FillWindowLocked(int max_fixed, Window* w) const {
  for (const auto& [id, T] : w->free_keyframes) {
    for (PointId pid : keyframes_.at(id).points) {
      if (pid != kNoId) w->points[pid] = points_.at(pid).p_world;
    }
  }
  // Fixed keyframes: the ones outside the window that see its points most.
  if (max_fixed > 0) {
    std::map<KeyframeId, int> counts;
    for (const auto& [pid, p] : w->points) {
      for (const auto& [other, kp] : points_.at(pid).observations) {
        if (!w->free_keyframes.count(other)) ++counts[other];
      }
    }
    for (const auto& [id, n] : SortCounts(counts, max_fixed, 1)) {
      w->fixed_keyframes[id] = keyframes_.at(id).T_world_cam;
    }
  }
  for (const auto& [pid, p] : w->points) {
    for (const auto& [kf_id, kp] : points_.at(pid).observations) {
      if (!w->free_keyframes.count(kf_id) && !w->fixed_keyframes.count(kf_id)) continue;
      const Keyframe& k = keyframes_.at(kf_id);
      const features::Keypoint& key = k.features.keypoints[kp];
      w->observations.push_back(
          {kf_id, pid, kp, key.uv, key.octave, k.depth[kp], k.depth_sigma[kp]});
    }
  }
}

void Map::ApplyWindow(const std::map<KeyframeId, SE3>& T_world_cam,
                      const std::map<PointId, Vec3>& p_world,
                      const std::vector<std::pair<PointId, KeyframeId>>& outliers) {
  std::lock_guard lock(mutex_);
  for (const auto& [id, T] : T_world_cam) {
    if (auto it = keyframes_.find(id); it != keyframes_.end()) it->second.T_world_cam = T;
  }
  for (const auto& [id, p] : p_world) {
    if (auto it = points_.find(id); it != points_.end()) it->second.p_world = p;
  }
  for (const auto& [pid, kf] : outliers) {
    auto p = points_.find(pid);
    if (p == points_.end()) continue;
    auto obs = p->second.observations.find(kf);
    if (obs == p->second.observations.end()) continue;
    if (auto k = keyframes_.find(kf); k != keyframes_.end()) k->second.points[obs->second] = kNoId;
    p->second.observations.erase(obs);
    if (p->second.observations.empty()) {
      points_.erase(p);
    } else if (p->second.reference == kf) {
      p->second.reference = p->second.observations.begin()->first;
    }
  }
  for (const auto& [id, p] : p_world) {
    if (auto it = points_.find(id); it != points_.end()) UpdatePointLocked(it->second);
  }
}

std::map<KeyframeId, SE3> Map::KeyframePoses(int segment) const {
  std::lock_guard lock(mutex_);
  std::map<KeyframeId, SE3> out;
  for (const auto& [id, kf] : keyframes_) {
    if (kf.segment == segment) out.emplace_hint(out.end(), id, kf.T_world_cam);
  }
  return out;
}

std::map<KeyframeId, SE3> Map::ApplyCorrection(const std::map<KeyframeId, SE3>& T_world_cam) {
  std::lock_guard lock(mutex_);
  std::set<int> segments;
  for (const auto& [id, T] : T_world_cam) {
    if (auto k = keyframes_.find(id); k != keyframes_.end()) segments.insert(k->second.segment);
  }
  // Per live keyframe of those segments: its own correction, else the last one seen by id.
  std::map<KeyframeId, SE3> delta;
  std::map<int, SE3> last;  // segment → correction of its newest corrected keyframe so far
  for (auto& [id, kf] : keyframes_) {
    if (!segments.count(kf.segment)) continue;
    auto it = T_world_cam.find(id);
    if (it != T_world_cam.end()) last[kf.segment] = it->second * kf.T_world_cam.Inverse();
    auto l = last.find(kf.segment);
    const SE3 d = l != last.end() ? l->second : SE3();
    delta.emplace_hint(delta.end(), id, d);
    kf.T_world_cam = d * kf.T_world_cam;
  }
  for (auto& [id, p] : points_) {
    auto d = delta.find(p.reference);
    if (d == delta.end() && !p.observations.empty()) d = delta.find(p.observations.begin()->first);
    if (d == delta.end()) continue;
    p.p_world = d->second * p.p_world;
    p.normal = d->second.rotation() * p.normal;  // distances to the views are unchanged
  }
  for (auto& [id, o] : objects_) {
    for (const ObjectObservation& ob : o.observations) {
      auto d = delta.find(ob.keyframe);
      if (d == delta.end()) continue;
      o.T_world_obj = d->second * o.T_world_obj;
      o.velocity = d->second.rotation() * o.velocity;
      break;
    }
  }
  return delta;
}

bool Map::FusePoints(PointId keep, PointId drop) {
  std::lock_guard lock(mutex_);
  auto k = points_.find(keep);
  auto d = points_.find(drop);
  if (keep == drop || k == points_.end() || d == points_.end()) return false;
  const std::map<KeyframeId, int> moved = d->second.observations;
  const int visible = d->second.visible, found = d->second.found;
  ErasePointLocked(drop);
  for (const auto& [kf_id, kp] : moved) {
    auto kf = keyframes_.find(kf_id);
    if (kf == keyframes_.end() || k->second.observations.count(kf_id)) continue;
    if (kf->second.points[kp] != kNoId) continue;
    AddObservationLocked(k->second, kf->second, kp);
  }
  k->second.visible += visible;
  k->second.found += found;
  return true;
}

void Map::MergeSegments(int from, int into) {
  std::lock_guard lock(mutex_);
  if (from == into) return;
  for (auto& [id, kf] : keyframes_) {
    if (kf.segment == from) kf.segment = into;
  }
  for (auto& [id, p] : points_) {
    if (p.segment == from) p.segment = into;
  }
  for (auto& [id, o] : objects_) {
    if (o.segment == from) o.segment = into;
  }
  segment_roots_.erase(from);
}

int Map::max_segment() const {
  std::lock_guard lock(mutex_);
  return segment_roots_.empty() ? -1 : segment_roots_.rbegin()->first;
}

int Map::num_segments() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(segment_roots_.size());
}

ObjectId Map::AddObject(MapObject object) {
  std::lock_guard lock(mutex_);
  object.id = next_object_++;
  const ObjectId id = object.id;
  objects_.emplace(id, std::move(object));
  return id;
}

bool Map::EditObject(ObjectId id, const std::function<void(MapObject&)>& edit) {
  std::lock_guard lock(mutex_);
  auto it = objects_.find(id);
  if (it == objects_.end()) return false;
  edit(it->second);
  return true;
}

void Map::EraseObject(ObjectId id) {
  std::lock_guard lock(mutex_);
  objects_.erase(id);
}

std::optional<MapObject> Map::GetObject(ObjectId id) const {
  std::lock_guard lock(mutex_);
  auto it = objects_.find(id);
  if (it == objects_.end()) return std::nullopt;
  return it->second;
}

std::vector<MapObject> Map::Objects() const {
  std::lock_guard lock(mutex_);
  std::vector<MapObject> out;
  for (const auto& [id, o] : objects_) out.push_back(o);
  return out;
}

std::vector<MovingObject> Map::MovingObjects() const {
  std::lock_guard lock(mutex_);
  std::vector<MovingObject> out;
  for (const auto& [id, o] : objects_) {
    if (o.moving)
      out.push_back({id, o.segment, o.T_world_obj, o.dimensions, o.velocity, o.last_frame});
  }
  return out;
}

int Map::num_objects() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(objects_.size());
}

std::vector<KeyframeId> Map::KeyframeIds() const {
  std::lock_guard lock(mutex_);
  std::vector<KeyframeId> out;
  for (const auto& [id, kf] : keyframes_) out.push_back(id);
  return out;
}

std::vector<Keyframe> Map::Keyframes() const {
  std::lock_guard lock(mutex_);
  std::vector<Keyframe> out;
  for (const auto& [id, kf] : keyframes_) out.push_back(kf);
  return out;
}

std::vector<MapPoint> Map::Points() const {
  std::lock_guard lock(mutex_);
  std::vector<MapPoint> out;
  for (const auto& [id, p] : points_) out.push_back(p);
  return out;
}

int Map::num_keyframes() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(keyframes_.size());
}

int Map::num_points() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(points_.size());
}

int Map::keyframes_inserted() const {
  std::lock_guard lock(mutex_);
  return static_cast<int>(next_keyframe_ - 1);
}

}  // namespace dspslam::map
