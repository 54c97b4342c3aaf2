#include "tracking/tracker.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <set>

#include "core/timing.h"
#include "geometry/pnp.h"
#include "map/point_matching.h"
#include "optim/pose_only.h"
#include "tracking/moving_boxes.h"

namespace dspslam::tracking {

using geometry::SE3;
using geometry::Vec2;
using geometry::Vec3;
using map::kNoId;
using map::PointId;

const char* ToString(TrackingState state) {
  switch (state) {
    case TrackingState::kNotInitialised:
      return "not_initialised";
    case TrackingState::kOk:
      return "ok";
    case TrackingState::kNewSegment:
      return "new_segment";
    case TrackingState::kLost:
      return "lost";
  }
  return "?";
}

struct Tracker::FrameData {
  int index = 0;
  int64_t t_ns = 0;
  features::FeatureSet features;
  std::vector<Vec3> bearing;  // unit ray per keypoint (zero when the model has none)
  std::vector<lidar::KeypointDepth> depth;
  std::vector<bool> movable;
  // Per keypoint track (TrackingOptions::reject_moving): the world point of its first depth,
  // and whether it has moved off it.
  std::vector<Vec3> anchor;
  std::vector<bool> has_anchor;
  std::vector<bool> moving;
  std::vector<PointId> points;  // matched map point, or kNoId
  std::vector<Vec3> p_world;    // matched position (map point or last frame's depth point)
  std::vector<bool> matched;
  double depth_point_sigma_scale = 1.0;  // of the last frame's depth points (see the options)
  SE3 T_world_cam;
  std::optional<features::FeatureGrid> grid;
  bool deskewed = false;         // LiDAR points were moved to the image time with a known motion
  std::vector<Vec3> points_cam;  // those LiDAR points (camera frame)

  int size() const { return features.size(); }
  // The camera-frame point of keypoint i from its LiDAR depth (z along the optical axis).
  std::optional<Vec3> DepthPoint(int i) const {
    if (!depth[i].valid() || bearing[i].z() <= 1e-6) return std::nullopt;
    return bearing[i] * (depth[i].depth / bearing[i].z());
  }
  // On a movable object's mask or on a track that moves: kept out of tracking and the map.
  bool Excluded(int i) const { return movable[i] || moving[i]; }
  void ClearMatch(int i) {
    matched[i] = false;
    points[i] = kNoId;
  }
};

static std::shared_ptr<const camera::VirtualPinhole> MakeVirtual(
    std::shared_ptr<const camera::CameraModel> camera, double fov_deg) {
  if (fov_deg <= 0) return std::make_shared<camera::VirtualPinhole>(camera);
  return std::make_shared<camera::VirtualPinhole>(
      camera::VirtualPinhole::ForFieldOfView(camera, fov_deg, camera->width(), camera->height()));
}

// The angle one pixel spans at the image centre: turns a keypoint's pixel noise into the
// lateral noise of its 3D point for any camera model.
static double RadiansPerPixel(const camera::CameraModel& camera) {
  const Vec2 c(0.5 * (camera.width() - 1), 0.5 * (camera.height() - 1));
  const auto a = camera.Unproject(c), b = camera.Unproject(c + Vec2(1, 0));
  if (!a || !b) return 1e-3;
  return std::acos(std::clamp(a->normalized().dot(b->normalized()), -1.0, 1.0));
}

Tracker::Tracker(std::shared_ptr<const camera::CameraModel> camera,
                 std::optional<lidar::LidarOptions> lidar, const TrackingOptions& options,
                 map::Map* map)
    : camera_(std::move(camera)),
      lidar_(std::move(lidar)),
      options_(options),
      map_(map),
      extractor_(options.orb),
      virtual_(MakeVirtual(camera_, options.virtual_fov_deg)),
      depth_(virtual_, options.depth) {
  options_.Check();
  rad_per_px_ = RadiansPerPixel(*camera_);
  next_segment_ = map_->max_segment() + 1;  // a loaded map keeps its segments
  if (lidar_) {
    lidar_->Check();
    scans_.emplace(options_.scans, lidar_->time_offset_s);
  }
}

std::vector<Vec3> Tracker::KeyframePoints(int64_t t_image_ns,
                                          std::vector<Vec3> depth_points) const {
  if (!scans_) return depth_points;
  // The object layer's points: the sweeps within ScanBufferOptions::keyframe_max_time_gap_s
  // (two at every sweep phase), where the keypoint depth used the tighter max_time_gap_s.
  const std::vector<const lidar::LidarScan*> wide = scans_->SelectForKeyframe(t_image_ns);
  if (wide == scans_->Select(t_image_ns)) return depth_points;
  std::vector<Vec3> points;
  for (const lidar::LidarScan* scan : wide) {
    lidar::DeskewToImage(*scan, scans_->offset_ns(), lidar_->T_cam_lidar, motion_, t_image_ns,
                         lidar_->min_range, lidar_->max_range, &points);
  }
  return points;
}

void Tracker::AddScan(lidar::LidarScan scan) {
  if (scans_) scans_->Add(std::move(scan));
}

void Tracker::ExtractAndAssociate(const FrameInput& input, const SE3& predicted, FrameData* f,
                                  TrackResult* r) {
  core::Timer timer;
  f->features = extractor_.Extract(input.image);
  const int n = f->size();
  r->times.orb_ms = timer.ElapsedMs();
  timer.Restart();

  f->bearing.assign(n, Vec3::Zero());
  f->movable.assign(n, false);
  std::vector<Vec2> raw(n);
  std::vector<std::optional<Vec2>> rectified(n);
  const bool masks = options_.ignore_movable && !input.movable_mask.empty();
  for (int i = 0; i < n; ++i) {
    raw[i] = f->features.keypoints[i].uv;
    if (auto b = camera_->Unproject(raw[i])) f->bearing[i] = *b;
    rectified[i] = virtual_->RectifyPoint(raw[i]);
    if (masks) {
      const int u = std::clamp(int(std::lround(raw[i].x())), 0, input.movable_mask.cols - 1);
      const int v = std::clamp(int(std::lround(raw[i].y())), 0, input.movable_mask.rows - 1);
      f->movable[i] = input.movable_mask.at<uint8_t>(v, u) != 0;
    }
  }
  // LiDAR points of the scans around the image time, moved to it with the motion estimate.
  std::vector<Vec3> points_cam;
  if (scans_) {
    for (const lidar::LidarScan* scan : scans_->Select(input.t_ns)) {
      lidar::DeskewToImage(*scan, scans_->offset_ns(), lidar_->T_cam_lidar, motion_, input.t_ns,
                           lidar_->min_range, lidar_->max_range, &points_cam);
    }
    f->deskewed = motion_known_;
  }
  // The object layer's moving objects: keypoints whose rays pass through their boxes stay out,
  // and so do the LiDAR points inside them (they would give depth to the keypoints around).
  const std::vector<CameraBox> boxes =
      PredictBoxes(input.moving_objects, input.index, segment_, predicted,
                   options_.moving_box_margin_m, options_.moving_box_max_age_frames);
  bool boxes_used = false;
  if (!boxes.empty()) {
    const auto in_a_box = [&](auto&& test) {
      return std::any_of(boxes.begin(), boxes.end(), test);
    };
    std::vector<bool> hit(n, false);
    for (int i = 0; i < n; ++i) {
      hit[i] = !f->movable[i] && !f->bearing[i].isZero() &&
               in_a_box([&](const CameraBox& b) { return b.HitBy(f->bearing[i]); });
    }
    std::vector<Vec3> outside;
    std::copy_if(
        points_cam.begin(), points_cam.end(), std::back_inserter(outside),
        [&](const Vec3& p) { return !in_a_box([&](const CameraBox& b) { return b.Holds(p); }); });
    f->depth = depth_.Associate(raw, rectified, outside);
    int usable = 0;
    for (int i = 0; i < n; ++i) usable += f->depth[i].valid() && !f->movable[i] && !hit[i];
    // Boxes that would leave too little depth to track are not used in this frame (on the real
    // KITTI clip the classical detector's boxes of the queue hid up to 90 % of the view).
    if ((boxes_used = usable >= options_.min_init_depth_points)) {
      for (int i = 0; i < n; ++i) {
        if (!hit[i]) continue;
        f->movable[i] = true;
        ++r->num_in_moving_boxes;
      }
    }
  }
  if (!boxes_used) f->depth = depth_.Associate(raw, rectified, points_cam);
  f->points_cam = std::move(points_cam);  // all of them: the object layer needs the moving ones
  for (int i = 0; i < n; ++i) {
    if (f->depth[i].valid()) ++r->num_depth;
  }
  r->num_features = n;
  r->times.depth_ms = timer.ElapsedMs();

  f->anchor.assign(n, Vec3::Zero());
  f->has_anchor.assign(n, false);
  f->moving.assign(n, false);
  f->points.assign(n, kNoId);
  f->p_world.assign(n, Vec3::Zero());
  f->matched.assign(n, false);
  f->grid.emplace(f->features.keypoints, camera_->width(), camera_->height());
}

TrackResult Tracker::Track(const FrameInput& input, bool mapper_idle) {
  core::Timer total;
  TrackResult r;
  r.frame_index = input.index;
  r.t_ns = input.t_ns;
  FrameData f;
  f.index = input.index;
  f.t_ns = input.t_ns;
  // Motion model: constant body twist since the last frame with a pose (tracked, or predicted
  // while lost), so a new segment starts where the vehicle should be.
  const bool has_pose = segment_ >= 0;
  const double dt = has_pose ? (input.t_ns - last_.t_ns) * 1e-9 : 0.0;
  const SE3 predicted = has_pose ? last_.T_world_cam * motion_.Relative(dt) : SE3();
  ExtractAndAssociate(input, predicted, &f, &r);

  // Lost (or nothing to track against yet): relocalise in the map when there is a database,
  // else start a segment where the motion model puts the camera (never in localize-only mode).
  const bool had_segment = segment_ >= 0;
  const auto lost = [&](bool was_tracked) {
    last_.valid = false;
    if (!options_.localize_only && StartSegment(input, &f, predicted, &r)) {
      r.state = was_tracked ? TrackingState::kNewSegment : TrackingState::kOk;
    } else {
      r.state = was_tracked ? TrackingState::kLost : TrackingState::kNotInitialised;
      r.T_world_cam = predicted;
      // Keep predicting from the motion model so the next segment starts near the truth.
      last_.T_world_cam = predicted;
      last_.t_ns = input.t_ns;
    }
    r.times.total_ms = total.ElapsedMs();
    return r;
  };
  core::Timer stage;
  bool relocalised = false;
  if (segment_ < 0 || !last_.valid) {
    if (!(relocalised = Relocalise(&f, &r))) return lost(had_segment);
  } else {
    int inliers = TrackLastFrame(&f, predicted);
    r.times.motion_ms = stage.ElapsedMs();
    stage.Restart();
    if (inliers < options_.min_inliers) f.T_world_cam = predicted;  // try the local map anyway
    inliers = TrackLocalMap(&f);
    r.times.local_map_ms = stage.ElapsedMs();
    r.num_inliers = inliers;
    if (options_.localize_only && MapInliers(f) < options_.min_inliers) {
      // Kept only by the depth points (ORB-SLAM's "visual odometry" state in localisation
      // mode): find the map again while the motion is still known.
      FrameData tracked = f;
      if ((relocalised = Relocalise(&f, &r))) {
        inliers = r.num_inliers;
      } else {
        f = std::move(tracked);
      }
    }
    if (inliers < options_.min_inliers && !(relocalised = Relocalise(&f, &r))) return lost(true);
  }

  r.state = TrackingState::kOk;
  r.segment = segment_;
  r.T_world_cam = f.T_world_cam;
  r.num_moving = static_cast<int>(std::count(f.moving.begin(), f.moving.end(), true));
  if (relocalised) {
    motion_ = lidar::CameraMotion{};  // the motion since the loss is unknown
    motion_known_ = false;
  } else {
    motion_ = lidar::CameraMotion::FromPoses(last_.T_world_cam, last_.t_ns, f.T_world_cam, f.t_ns);
    motion_known_ = true;
  }

  if (provisional_ && f.deskewed) {
    // The segment's map was built before the motion was known, from LiDAR points up to half a
    // sweep away from the image time (tens of centimetres at driving speed). Now that this
    // frame's depth is motion-compensated, start the segment again from it, in the same place.
    map_->EraseSegment(segment_);
    --next_segment_;  // the same segment id again
    StartSegment(input, &f, f.T_world_cam, &r);
    r.state = TrackingState::kOk;
    r.times.total_ms = total.ElapsedMs();
    return r;
  }

  stage.Restart();
  ++frames_since_keyframe_;
  if (!options_.localize_only && NeedKeyframe(f, mapper_idle)) {
    r.new_keyframe = InsertKeyframe(input, f);
    reference_ = r.new_keyframe;
    frames_since_keyframe_ = 0;
  }
  r.times.keyframe_ms = stage.ElapsedMs();
  r.reference = reference_;
  if (auto T_world_ref = map_->ResolvePose(reference_)) {
    r.T_ref_cam = T_world_ref->Inverse() * f.T_world_cam;
  }
  Remember(f);
  if (r.new_keyframe != kNoId) {
    // The keyframe's new depth points are map points now; track them as such.
    const std::vector<PointId> ids = map_->KeyframePoints(r.new_keyframe);
    for (size_t i = 0; i < ids.size() && i < last_.points.size(); ++i) {
      if (ids[i] != kNoId) last_.points[i] = ids[i];
    }
  }
  if (r.new_keyframe != kNoId)
    r.keyframe_points = KeyframePoints(input.t_ns, std::move(f.points_cam));
  r.motion = motion_;
  r.times.total_ms = total.ElapsedMs();
  return r;
}

bool Tracker::Relocalise(FrameData* f, TrackResult* r) {
  if (!vocabulary_ || database_ == nullptr || f->size() == 0) return false;
  features::FeatureVector fv;
  const features::BowVector bow = vocabulary_->Transform(f->features.descriptors, &fv);
  map::KeyframeQueryOptions q;
  q.max_results = options_.relocalise_candidates;
  for (const map::KeyframeCandidate& c : database_->Query(bow, q)) {
    const std::optional<map::Keyframe> kf = map_->GetKeyframe(c.id);
    if (!kf) continue;
    map::PointMatchMap matched;
    map::AddKeyframeMatches(f->features, fv, *kf, *vocabulary_, options_.matcher.tight_distance,
                            options_.relocalise_ratio, &matched);
    std::erase_if(matched, [&](const auto& m) { return f->Excluded(m.first); });
    const map::PointMatches m = map::ResolveMatches(*map_, matched, f->bearing);
    if (m.size() < options_.relocalise_min_matches) continue;
    geometry::PnpOptions pnp;
    pnp.max_angle_rad = options_.relocalise_max_angle_rad;
    pnp.min_inliers = options_.relocalise_min_matches;
    pnp.seed = static_cast<uint64_t>(f->index) + 1;
    const std::optional<geometry::PnpResult> res =
        geometry::SolvePnpRansac(m.bearings, m.p_world, pnp);
    if (!res) continue;
    for (int i = 0; i < f->size(); ++i) f->ClearMatch(i);
    for (int n : res->inliers) {
      const int i = m.keypoints[n];
      f->matched[i] = true;
      f->points[i] = m.points[n];
      f->p_world[i] = m.p_world[n];
    }
    f->T_world_cam = res->T_cam_world.Inverse();
    const map::KeyframeId previous = reference_;
    reference_ = c.id;
    const int inliers = TrackLocalMap(f);
    if (inliers >= options_.relocalise_min_inliers) {
      segment_ = kf->segment;
      r->num_inliers = inliers;
      return true;
    }
    reference_ = previous;
  }
  return false;
}

void Tracker::ApplyMapCorrection(const std::map<map::KeyframeId, SE3>& T_new_old,
                                 std::optional<std::pair<int, int>> merged) {
  if (merged && segment_ == merged->first) segment_ = merged->second;
  auto it = T_new_old.find(reference_);
  if (it == T_new_old.end() || !last_.valid) return;
  const SE3& d = it->second;
  last_.T_world_cam = d * last_.T_world_cam;
  for (Vec3& p : last_.p_world) p = d * p;
  for (Vec3& p : last_.anchor) p = d * p;
}

bool Tracker::StartSegment(const FrameInput& input, FrameData* f, const SE3& T_world_cam,
                           TrackResult* r) {
  int usable = 0;
  for (int i = 0; i < f->size(); ++i) {
    if (f->DepthPoint(i) && !f->Excluded(i)) ++usable;
  }
  if (usable < options_.min_init_depth_points) return false;
  segment_ = next_segment_++;
  provisional_ = !f->deskewed;
  std::fill(f->matched.begin(), f->matched.end(), false);
  std::fill(f->points.begin(), f->points.end(), kNoId);
  f->T_world_cam = T_world_cam;
  r->new_keyframe = InsertKeyframe(input, *f);
  r->keyframe_points = KeyframePoints(input.t_ns, f->points_cam);
  reference_ = r->new_keyframe;
  reference_tracked_ = usable;
  frames_since_keyframe_ = 0;
  r->segment = segment_;
  r->T_world_cam = T_world_cam;
  r->reference = reference_;
  r->T_ref_cam = SE3();
  r->num_inliers = usable;
  Remember(*f);
  const std::vector<PointId> ids = map_->KeyframePoints(reference_);
  for (size_t i = 0; i < ids.size() && i < last_.points.size(); ++i) last_.points[i] = ids[i];
  return true;
}

int Tracker::TrackLastFrame(FrameData* f, const SE3& predicted) {
  const SE3 T_cam_world = predicted.Inverse();
  std::vector<Vec2> pred(last_.features.size(),
                         Vec2::Constant(std::numeric_limits<double>::quiet_NaN()));
  for (int i = 0; i < last_.features.size(); ++i) {
    if (!last_.has_position[i]) continue;
    if (auto uv = camera_->Project(T_cam_world * last_.p_world[i]); uv && camera_->InImage(*uv)) {
      pred[i] = *uv;
    }
  }
  auto match = [&](double radius) {
    std::vector<int> m = features::MatchFrames(last_.features, f->features, *f->grid, extractor_,
                                               pred, radius, options_.matcher);
    int count = 0;
    for (int i = 0; i < static_cast<int>(m.size()); ++i) {
      if (m[i] >= 0 && !f->movable[m[i]] && !last_.moving[i]) ++count;
    }
    return std::make_pair(m, count);
  };
  auto [m, count] = match(options_.search_radius_px);
  if (count < 20) std::tie(m, count) = match(2 * options_.search_radius_px);
  for (int i = 0; i < static_cast<int>(m.size()); ++i) {
    const int j = m[i];
    if (j < 0) continue;
    // The track goes on: it keeps its anchor and, once it has moved, stays out.
    f->anchor[j] = last_.anchor[i];
    f->has_anchor[j] = last_.has_anchor[i];
    f->moving[j] = last_.moving[i];
    if (f->moving[j]) f->p_world[j] = last_.p_world[i];  // where to look for it next frame
    if (f->Excluded(j)) continue;
    f->matched[j] = true;
    f->points[j] = last_.points[i];
    f->p_world[j] = last_.p_world[i];
  }
  f->T_world_cam = predicted;
  if (count < 10) return count;
  return Optimise(f);
}

int Tracker::MapInliers(const FrameData& f) {
  int n = 0;
  for (int i = 0; i < f.size(); ++i) n += f.matched[i] && f.points[i] != kNoId;
  return n;
}

int Tracker::Optimise(FrameData* f) {
  std::vector<optim::PoseObservation> obs;
  std::vector<int> index;
  for (int i = 0; i < f->size(); ++i) {
    if (!f->matched[i]) continue;
    optim::PoseObservation o;
    o.p_world = f->p_world[i];
    o.uv = f->features.keypoints[i].uv;
    o.sigma_px = extractor_.SigmaOfLevel(f->features.keypoints[i].octave);
    if (f->depth[i].valid()) {
      o.depth = f->depth[i].depth;
      o.sigma_depth = f->depth[i].sigma;
    }
    if (f->points[i] == kNoId) {  // the last frame's depth point
      o.sigma_px *= f->depth_point_sigma_scale;
      o.sigma_depth *= f->depth_point_sigma_scale;
    }
    obs.push_back(o);
    index.push_back(i);
  }
  if (static_cast<int>(obs.size()) < 6) return 0;
  const optim::PoseOnlyResult result =
      optim::OptimizePose(*camera_, f->T_world_cam.Inverse(), obs, options_.pose);
  f->T_world_cam = result.T_cam_world.Inverse();
  for (size_t k = 0; k < index.size(); ++k) {
    if (!result.inlier[k]) f->ClearMatch(index[k]);
  }
  return result.num_inliers;
}

int Tracker::TrackLocalMap(FrameData* f) {
  // Local keyframes: the ones seeing the frame's tracked points, plus the reference's
  // covisible neighbours (ORB-SLAM's K1 ∪ K2), at most max_local_keyframes.
  std::vector<PointId> tracked;
  for (int i = 0; i < f->size(); ++i) {
    if (f->matched[i] && f->points[i] != kNoId) tracked.push_back(f->points[i]);
  }
  std::vector<map::KeyframeId> local;
  std::set<map::KeyframeId> seen;
  auto add = [&](map::KeyframeId id) {
    if (static_cast<int>(local.size()) < options_.max_local_keyframes && seen.insert(id).second) {
      local.push_back(id);
    }
  };
  const auto observing = map_->KeyframesObserving(tracked);
  for (const auto& [id, n] : observing) add(id);
  add(reference_);
  const size_t first_ring = std::min<size_t>(local.size(), 10);
  for (size_t k = 0; k < first_ring; ++k) {
    for (const auto& [id, n] : map_->Covisible(local[k], 10)) add(id);
  }
  if (!observing.empty()) reference_ = observing.front().first;

  const std::vector<map::PointView> views = map_->PointsOf(local);
  const std::set<PointId> already(tracked.begin(), tracked.end());
  const SE3 T_cam_world = f->T_world_cam.Inverse();
  const Vec3 centre = f->T_world_cam.translation();
  std::vector<features::ProjectedPoint> projected;
  std::vector<const map::PointView*> candidates;
  std::vector<PointId> visible;
  for (const map::PointView& v : views) {
    if (already.count(v.id)) continue;
    const Vec3 p_cam = T_cam_world * v.p_world;
    const auto uv = camera_->Project(p_cam);
    if (!uv || !camera_->InImage(*uv)) continue;
    const Vec3 ray = v.p_world - centre;
    const double dist = ray.norm();
    if (dist < 0.8 * v.min_distance || dist > 1.2 * v.max_distance) continue;
    const double view_cos = ray.dot(v.normal) / dist;
    if (view_cos < 0.5) continue;
    features::ProjectedPoint pp;
    pp.uv = *uv;
    pp.predicted_level = extractor_.PredictLevel(dist, v.max_distance, 0);
    pp.descriptor = v.descriptor.ptr<uint8_t>();
    pp.radius_scale = view_cos > 0.998 ? 1.0 : 1.6;
    projected.push_back(pp);
    candidates.push_back(&v);
    visible.push_back(v.id);
  }
  std::vector<bool> taken(f->size());
  for (int i = 0; i < f->size(); ++i) taken[i] = f->matched[i] || f->Excluded(i);
  const std::vector<int> m =
      features::MatchByProjection(f->features, *f->grid, extractor_, projected,
                                  options_.local_radius_px, options_.matcher, &taken);
  for (size_t k = 0; k < m.size(); ++k) {
    if (m[k] < 0) continue;
    f->matched[m[k]] = true;
    f->points[m[k]] = candidates[k]->id;
    f->p_world[m[k]] = candidates[k]->p_world;
  }
  for (PointId id : tracked) visible.push_back(id);
  // Culling statistics; a map we only localise in stays exactly as loaded.
  if (!options_.localize_only) map_->IncreaseVisible(visible);
  if (MapInliers(*f) >= options_.min_inliers) {
    // The last frame's depth points were placed with the last pose, so they carry its error on
    // to the next frame, and a point on a vehicle creeping with the queue carries the
    // vehicle's motion too (the KITTI clip's path came out 3 % short). In a map that never
    // gains keyframes the chain is worse: a 1.5 % focal error let it drift 16 m while
    // "tracked". ORB-SLAM3 makes such points only when localising. Here, with enough map
    // points, they count less (TrackingOptions::depth_point_sigma_scale: the fisheye's thin
    // periphery still gains from them), and not at all when localising.
    const double scale = options_.localize_only ? 0.0 : options_.depth_point_sigma_scale;
    if (scale > 0) {
      f->depth_point_sigma_scale = scale;
    } else {
      for (int i = 0; i < f->size(); ++i) {
        if (f->matched[i] && f->points[i] == kNoId) f->ClearMatch(i);
      }
    }
  }

  std::vector<std::pair<int, PointId>> map_matches;  // before Optimise drops the outliers
  for (int i = 0; i < f->size(); ++i) {
    if (f->matched[i] && f->points[i] != kNoId) map_matches.emplace_back(i, f->points[i]);
  }
  int inliers = Optimise(f);
  if (inliers >= options_.min_inliers && CheckTrackMotion(f, map_matches) > 0) {
    inliers = Optimise(f);
  }
  std::vector<PointId> found;
  for (int i = 0; i < f->size(); ++i) {
    if (f->matched[i] && f->points[i] != kNoId) found.push_back(f->points[i]);
  }
  if (!options_.localize_only) map_->IncreaseFound(found);
  return inliers;
}

bool Tracker::MovedOff(const FrameData& f, int i, const Vec3& p_cam, const SE3& T_cam_world,
                       const Vec3& p_world) const {
  // The earlier point against the present one, both with their own noise (hence the 2): along
  // the ray the depth's σ, across it the keypoint's pixel noise at this range, plus 2 cm for
  // the poses' own error.
  const Vec3 d = T_cam_world * p_world - p_cam;
  if (d.norm() < options_.moving_min_displacement_m) return false;
  const Vec3 ray = p_cam.normalized();
  const double along = d.dot(ray);
  const double sigma_along = f.depth[i].sigma / std::max(ray.z(), 0.1);
  const double sigma_across = std::hypot(
      extractor_.SigmaOfLevel(f.features.keypoints[i].octave) * rad_per_px_ * p_cam.norm(), 0.02);
  const double chi2 = along * along / (2 * sigma_along * sigma_along) +
                      (d - along * ray).squaredNorm() / (2 * sigma_across * sigma_across);
  return chi2 > options_.moving_chi2;
}

int Tracker::CheckTrackMotion(FrameData* f,
                              const std::vector<std::pair<int, PointId>>& map_matches) {
  const SE3 T_cam_world = f->T_world_cam.Inverse();
  int dropped_inliers = 0;
  auto flag = [&](int i) {
    f->moving[i] = true;
    if (f->matched[i]) {
      f->ClearMatch(i);
      ++dropped_inliers;
    }
  };
  if (options_.reject_moving) {
    // A map point whose keypoint's present LiDAR point lies off it was made on something that
    // has moved since: the keypoint's track is flagged and the point leaves the map.
    std::vector<PointId> moved;
    for (const auto& [i, id] : map_matches) {
      const std::optional<Vec3> p_cam = f->DepthPoint(i);
      // p_world: the map point when it was matched.
      if (f->moving[i] || !p_cam || !MovedOff(*f, i, *p_cam, T_cam_world, f->p_world[i])) continue;
      flag(i);
      moved.push_back(id);
    }
    if (!options_.localize_only) {
      for (PointId id : moved) map_->ErasePoint(id);
    }
  }
  for (int i = 0; i < f->size(); ++i) {
    const std::optional<Vec3> p_cam = f->DepthPoint(i);
    if (f->moving[i] || !p_cam) continue;
    if (!f->has_anchor[i]) {
      f->anchor[i] = f->T_world_cam * *p_cam;
      f->has_anchor[i] = true;
    } else if (options_.reject_moving && MovedOff(*f, i, *p_cam, T_cam_world, f->anchor[i])) {
      flag(i);
    }
  }
  return dropped_inliers;
}

bool Tracker::NeedKeyframe(const FrameData& f, bool mapper_idle) const {
  // ORB-SLAM3's RGB-D rule (REFERENCE §4) with LiDAR depth in place of stereo depth.
  int tracked = 0, close_tracked = 0, close_untracked = 0;
  for (int i = 0; i < f.size(); ++i) {
    const bool is_map_point = f.matched[i] && f.points[i] != kNoId;
    if (is_map_point) ++tracked;
    if (f.depth[i].valid() && f.depth[i].depth < options_.close_depth_m && !f.Excluded(i)) {
      if (f.matched[i]) {
        ++close_tracked;
      } else {
        ++close_untracked;
      }
    }
  }
  // ORB-SLAM counts the reference's points seen by at least 3 keyframes (2 while the map is young).
  const int min_obs = map_->num_keyframes() > 2 ? 3 : 2;
  const int ref_tracked = std::max(1, map_->TrackedPoints(reference_, min_obs));
  const bool need_close = close_tracked < options_.keyframe_min_close_tracked &&
                          close_untracked > options_.keyframe_min_close_untracked;
  const bool c1a = frames_since_keyframe_ >= options_.keyframe_max_frames;
  const bool c1b = mapper_idle;
  const bool c1c = tracked < 0.25 * ref_tracked || need_close;
  const bool c2 =
      (tracked < options_.keyframe_track_ratio * ref_tracked || need_close) && tracked > 15;
  return (c1a || c1b || c1c) && (c2 || c1a);
}

map::KeyframeId Tracker::InsertKeyframe(const FrameInput& input, const FrameData& f) {
  map::Keyframe kf;
  kf.frame_index = input.index;
  kf.t_ns = input.t_ns;
  kf.segment = segment_;
  kf.T_world_cam = f.T_world_cam;
  kf.features = f.features;
  kf.bearing = f.bearing;
  kf.movable = f.movable;
  for (int i = 0; i < f.size(); ++i) kf.movable[i] = f.Excluded(i);
  kf.points.assign(f.size(), kNoId);
  kf.depth.assign(f.size(), 0.0);
  kf.depth_sigma.assign(f.size(), 0.0);
  std::vector<map::NewPoint> fresh;
  for (int i = 0; i < f.size(); ++i) {
    if (f.depth[i].valid()) {
      kf.depth[i] = f.depth[i].depth;
      kf.depth_sigma[i] = f.depth[i].sigma;
    }
    if (f.matched[i] && f.points[i] != kNoId) {
      kf.points[i] = f.points[i];
    } else if (!f.Excluded(i)) {
      if (auto p = f.DepthPoint(i)) fresh.push_back({i, f.T_world_cam * *p});
    }
  }
  return map_->InsertKeyframe(std::move(kf), fresh);
}

void Tracker::Remember(const FrameData& f) {
  last_.valid = true;
  last_.t_ns = f.t_ns;
  last_.T_world_cam = f.T_world_cam;
  last_.features = f.features;
  last_.points.assign(f.size(), kNoId);
  last_.p_world.assign(f.size(), Vec3::Zero());
  last_.has_position.assign(f.size(), false);
  last_.anchor = f.anchor;
  last_.has_anchor = f.has_anchor;
  last_.moving = f.moving;
  for (int i = 0; i < f.size(); ++i) {
    if (f.moving[i]) {
      // Only to find the track again in the next frame (TrackLastFrame keeps it out).
      const std::optional<Vec3> p = f.DepthPoint(i);
      last_.p_world[i] = p ? f.T_world_cam * *p : f.p_world[i];
      last_.has_position[i] = true;
    } else if (f.matched[i]) {
      last_.points[i] = f.points[i];
      last_.p_world[i] = f.p_world[i];
      last_.has_position[i] = true;
    } else if (!f.Excluded(i)) {
      // Depth points of the last frame anchor the next one even when they are not map points
      // (ORB-SLAM's visual-odometry points for RGB-D).
      if (auto p = f.DepthPoint(i)) {
        last_.p_world[i] = f.T_world_cam * *p;
        last_.has_position[i] = true;
      }
    }
  }
}

}  // namespace dspslam::tracking
