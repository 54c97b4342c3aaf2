#include "objects/object_front_end.h"

#include <algorithm>
#include <numbers>
#include <set>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "camera/mask_rectification.h"
#include "core/timing.h"
#include "objects/map_association.h"
#include "objects/mask_rays.h"
#include "objects/matching_2d3d.h"
#include "objects/point_grid.h"
#include "shape/box_init.h"

namespace dspslam::objects {

using geometry::SE3;
using geometry::Vec3;

void FrontEndOptions::Check() const {
  pool.Check();
  detector.Check();
  auto fail = [](const std::string& what) { throw std::invalid_argument("FrontEnd: " + what); };
  if (box_margin_m < 0) fail("box_margin_m must be >= 0");
  if (ground_clearance_m < 0) fail("ground_clearance_m must be >= 0");
  if (!(moving_threshold_m > 0)) fail("moving_threshold_m must be > 0");
  if (!(moving_fraction > 0)) fail("moving_fraction must be > 0");
  if (occupied_min_points < 1) fail("occupied_min_points must be >= 1");
  if (max_points_per_task < 10) fail("max_points_per_task must be >= 10");
  if (refine_every < 1) fail("refine_every must be >= 1");
  if (max_views < 1) fail("max_views must be >= 1");
  if (cull_after_keyframes < 1) fail("cull_after_keyframes must be >= 1");
  if (mesh_resolution < 0) fail("mesh_resolution must be >= 0");
  if (!(mask_fov_deg >= 0 && mask_fov_deg < 180)) fail("mask_fov_deg must be in [0, 180)");
  if (!(mask_turn_deg >= 0 && mask_turn_deg < 90)) fail("mask_turn_deg must be in [0, 90)");
}

ObjectFrontEnd::ObjectFrontEnd(std::shared_ptr<const camera::CameraModel> camera,
                               const SE3& T_cam_lidar, ObjectsOptions objects,
                               const FrontEndOptions& options, map::Map* map)
    : camera_(std::move(camera)),
      T_cam_lidar_(T_cam_lidar),
      registry_(std::move(objects)),
      options_(options),
      map_(map),
      detector_([&] {
        detect::LidarDetectorOptions d = options.detector;
        d.traffic_side = registry_.options().traffic_side;
        return d;
      }()),
      pool_(options.pool) {
  options_.Check();
  // Fisheye masks are rectified into virtual pinholes before the points are projected there
  // (paper, "Object Candidate Generation"); a pinhole camera uses its raw masks directly.
  if (camera_->options().type == camera::CameraType::kKannalaBrandt8) {
    const camera::VirtualPinhole centre =
        options_.mask_fov_deg > 0
            ? camera::VirtualPinhole::ForFieldOfView(camera_, options_.mask_fov_deg,
                                                     camera_->width(), camera_->height())
            : camera::VirtualPinhole(camera_);
    mask_cameras_.push_back(centre);
    if (options_.mask_turn_deg > 0) {
      const double turn = options_.mask_turn_deg * std::numbers::pi / 180;
      mask_cameras_.push_back(centre.Turned(-turn));
      mask_cameras_.push_back(centre.Turned(turn));
    }
  }
}

// The mask camera whose axis is nearest the bearing of `p_cam` (index into mask_cameras_).
static int NearestMaskCamera(const std::vector<camera::VirtualPinhole>& cameras,
                             const Vec3& p_cam) {
  int best = 0;
  double best_z = -2;
  for (size_t c = 0; c < cameras.size(); ++c) {
    const double z = (cameras[c].R_virtual_source() * p_cam.normalized()).z();
    if (z > best_z) {
      best_z = z;
      best = static_cast<int>(c);
    }
  }
  return best;
}

// The mask in each mask camera that `used` marks and whose image holds the mask's box centre
// (empty Mat elsewhere).
static std::vector<cv::Mat> RectifyIntoMaskCameras(
    const detect::Detection2D& d, const std::vector<camera::VirtualPinhole>& cameras,
    const std::vector<bool>& used) {
  std::vector<cv::Mat> out(cameras.size());
  const geometry::Vec2 centre(d.box.x + 0.5 * d.box.width, d.box.y + 0.5 * d.box.height);
  for (size_t c = 0; c < cameras.size(); ++c) {
    if (!used[c]) continue;
    const std::optional<geometry::Vec2> uv = cameras[c].RectifyPoint(centre);
    if (uv && cameras[c].pinhole().InImage(*uv)) {
      out[c] = camera::RectifyMaskByContour(d.mask, cameras[c]);
    }
  }
  return out;
}

// The box frame (x forward, y left, z up after the yaw about the LiDAR's z) in the camera.
static SE3 BoxInCamera(const detect::Detection3D& d, const SE3& T_cam_lidar) {
  const Eigen::AngleAxisd yaw(d.yaw, Vec3::UnitZ());
  return T_cam_lidar * SE3(yaw.toRotationMatrix(), d.centre);
}

// A box of size `dimensions` centred at T_lidar_box (LiDAR frame, z up): Holds() is true for
// points inside it at least `clearance` above its bottom.
struct LidarBox {
  LidarBox(const SE3& T_lidar_box, const Vec3& dimensions, double clearance)
      : T_box_lidar(T_lidar_box.Inverse()),
        centre(T_lidar_box.translation()),
        half(0.5 * dimensions),
        r_sq(half.head<2>().squaredNorm()),
        clearance(clearance) {}
  bool Holds(const Vec3& p) const {
    if ((p - centre).head<2>().squaredNorm() > r_sq) return false;  // cheap test first
    const Vec3 q = T_box_lidar * p;
    return std::abs(q.x()) <= half.x() && std::abs(q.y()) <= half.y() && q.z() <= half.z() &&
           q.z() >= clearance - half.z();
  }
  SE3 T_box_lidar;
  Vec3 centre, half;
  double r_sq, clearance;
};

// Points `box` holds and no box of `others` does; counting stops at `enough`.
static int PointsInBox(const std::vector<Vec3>& points_lidar, const PointGrid& grid,
                       const LidarBox& box, const std::vector<LidarBox>& others, int enough) {
  int n = 0;
  for (int i : grid.Near(box.centre.x(), box.centre.y(), std::sqrt(box.r_sq))) {
    const Vec3& p = points_lidar[i];
    if (!box.Holds(p) ||
        std::ranges::any_of(others, [&](const LidarBox& b) { return b.Holds(p); })) {
      continue;
    }
    if (++n >= enough) break;
  }
  return n;
}

double ObjectFrontEnd::MovingThreshold(const std::string& cls) const {
  return std::min(options_.moving_threshold_m,
                  options_.moving_fraction * registry_.AssociationRadius(cls));
}

void ObjectFrontEnd::ProcessKeyframe(const KeyframeObjectsInput& in) {
  core::Timer timer;
  pool_.Pause();  // Alg. 2: detection has priority over reconstruction
  // 3D candidates: the LiDAR detector on the keyframe's deskewed points, in the LiDAR frame.
  const SE3 T_lidar_cam = T_cam_lidar_.Inverse();
  std::vector<Vec3> points_lidar;
  points_lidar.reserve(in.points_cam.size());
  for (const Vec3& p : in.points_cam) points_lidar.push_back(T_lidar_cam * p);
  std::vector<detect::Detection3D> dets3d;
  const std::vector<detect::Detection3D> raw3d =
      in.detections_3d ? *in.detections_3d : detector_.Detect(points_lidar);
  for (const detect::Detection3D& d : raw3d) {
    if (registry_.Passes(d)) dets3d.push_back(d);
  }
  // Points of each box: the grid cells under its bounding circle, the oriented box test only
  // for the points in the circle. A point in two boxes belongs to the first.
  constexpr double kGridCellM = 1.0;  // a pedestrian's box spans ~2 × 2 cells, a car's ~6 × 6
  const PointGrid grid(points_lidar, kGridCellM);
  std::vector<std::vector<Vec3>> box_points(dets3d.size());
  std::vector<bool> claimed(points_lidar.size(), false);
  for (size_t k = 0; k < dets3d.size(); ++k) {
    const detect::Detection3D& d = dets3d[k];
    const double r = 0.5 * d.dimensions.head<2>().norm() + options_.box_margin_m;
    for (int i : grid.Near(d.centre.x(), d.centre.y(), r)) {
      const Vec3& p = points_lidar[i];
      if (claimed[i] || (p - d.centre).head<2>().squaredNorm() > r * r ||
          !d.Contains(p, options_.box_margin_m)) {
        continue;
      }
      claimed[i] = true;
      // The box is z-up in the LiDAR frame, so the height above its bottom is a z difference.
      const double above_bottom = p.z() - (d.centre.z() - 0.5 * d.dimensions.z());
      if (above_bottom >= options_.ground_clearance_m) box_points[k].push_back(in.points_cam[i]);
    }
  }
  // 2D–3D matching (Alg. 1 line 3) when masks are given.
  std::vector<int> mask_of(dets3d.size(), -1);
  std::vector<detect::Detection2D> dets2d;
  for (const detect::Detection2D& d : in.detections_2d) {
    if (registry_.Passes(d)) dets2d.push_back(d);
  }
  // Fisheye: each box projected into the mask camera nearest its bearing (view_of[k]), each
  // mask rectified into the cameras some box uses and that see it (rectified[j][c]).
  std::vector<std::vector<cv::Mat>> rectified(dets2d.size());
  std::vector<int> view_of(dets3d.size(), 0);
  std::vector<ProjectedDetection3D> projected;
  if (!dets2d.empty() && !dets3d.empty()) {
    std::vector<bool> used(mask_cameras_.size(), false);
    for (size_t k = 0; k < dets3d.size(); ++k) {
      if (mask_cameras_.empty()) {
        projected.push_back({dets3d[k].cls, ProjectToPixels(box_points[k], *camera_)});
        continue;
      }
      const int c = NearestMaskCamera(mask_cameras_, T_cam_lidar_ * dets3d[k].centre);
      view_of[k] = c;
      used[c] = true;
      projected.push_back({dets3d[k].cls,
                           ProjectToPixels(mask_cameras_[c].InVirtualFrame(box_points[k]),
                                           mask_cameras_[c].pinhole()),
                           c});
    }
    std::vector<MaskView> masks = ToMaskViews(dets2d);
    for (size_t j = 0; j < dets2d.size() && !mask_cameras_.empty(); ++j) {
      masks[j].views = rectified[j] = RectifyIntoMaskCameras(dets2d[j], mask_cameras_, used);
    }
    const MatchingResult m = MatchDetections(projected, masks, registry_);
    std::lock_guard lock(stats_mutex_);
    for (const MaskMatch& match : m.matches) {
      mask_of[match.det3d] = match.det2d;
      const int a = dets3d[match.det3d].source_id, b = dets2d[match.det2d].source_id;
      if (a > 0 && b > 0) {
        ++stats_.pairs;
        stats_.wrong_pairs += a != b;
      }
    }
  }
  if (options_.require_mask) {
    // With a 2D detector only matched pairs are valid candidates (Alg. 1 line 3: D_valid).
    std::vector<detect::Detection3D> kept;
    std::vector<std::vector<Vec3>> kept_points;
    std::vector<int> kept_masks, kept_views;
    for (size_t k = 0; k < dets3d.size(); ++k) {
      if (mask_of[k] < 0) {
        spdlog::debug(
            "objects: keyframe {} box {} ({}, source {}) matched no mask: {} points, {} "
            "in the image",
            in.keyframe, k, dets3d[k].cls, dets3d[k].source_id, box_points[k].size(),
            k < projected.size() ? projected[k].pixels.size() : 0);
        continue;
      }
      kept.push_back(std::move(dets3d[k]));
      kept_points.push_back(std::move(box_points[k]));
      kept_masks.push_back(mask_of[k]);
      kept_views.push_back(view_of[k]);
    }
    dets3d = std::move(kept);
    box_points = std::move(kept_points);
    mask_of = std::move(kept_masks);
    view_of = std::move(kept_views);
  }
  // Class-aware map association (Alg. 1 lines 5–10) against this segment's objects.
  std::vector<ObjectCandidate> candidates;
  std::vector<SE3> T_cam_box(dets3d.size());
  for (size_t k = 0; k < dets3d.size(); ++k) {
    T_cam_box[k] = BoxInCamera(dets3d[k], T_cam_lidar_);
    candidates.push_back({dets3d[k].cls, in.T_world_cam * T_cam_box[k].translation(),
                          static_cast<int>(box_points[k].size())});
  }
  std::vector<MapObjectState> states;
  const SE3 T_lidar_world = T_lidar_cam * in.T_world_cam.Inverse();
  for (const map::MapObject& o : map_->Objects()) {
    if (o.segment != in.segment) continue;
    // Occupied: the object's box still holds points of the keyframe, other than those of a
    // same-class candidate it would have moved to. A walking pedestrian (≈ 0.55 m a keyframe on
    // the fisheye preset) overlaps its last box: those points are its own, in its new box, and
    // counting them held it to the footprint gate (±0.3 m), so it became a new object in every
    // keyframe and was culled.
    bool occupied = false;
    if (!o.moving) {
      std::vector<LidarBox> displaced;
      for (size_t k = 0; k < dets3d.size(); ++k) {
        // The moving rule's distance: the candidate is one the object would have moved to.
        if (dets3d[k].cls == o.cls &&
            (o.T_world_obj.translation() - candidates[k].position).norm() >
                MovingThreshold(o.cls)) {
          displaced.emplace_back(T_lidar_cam * T_cam_box[k], dets3d[k].dimensions, 0.0);
        }
      }
      occupied =
          PointsInBox(
              points_lidar, grid,
              LidarBox(T_lidar_world * o.T_world_obj, o.dimensions, options_.ground_clearance_m),
              displaced, options_.occupied_min_points) >= options_.occupied_min_points;
    }
    MapObjectState state{o.id, o.cls, o.T_world_obj.translation(), true};
    if (auto rec = records_.find(o.id); o.moving && rec != records_.end()) {
      // A moving object is looked for where it has gone since it was last seen (constant
      // velocity): a car passing at 2.7 m a keyframe and missed by the detector twice was 8 m
      // from its last box, beyond r_c, and became a second object (fisheye seed 3).
      state.position += rec->second.velocity * (in.frame_index - rec->second.last_frame);
    }
    // The footprint gate is part of the class-aware association; the fixed-radius baseline of
    // the ablation keeps its one radius for every object.
    if (occupied && registry_.options().association == AssociationMode::kClassRadius) {
      const ClassOptions& c = registry_.Get(o.cls);
      state.gate_half_extents = geometry::Vec2(0.5 * c.length_m, 0.5 * c.width_m);
      state.R_world_obj = o.T_world_obj.rotation();
    }
    states.push_back(state);
  }
  const Vec3 up_world = in.T_world_cam.rotation() * Vec3(0, -1, 0);
  const AssociationResult assoc = AssociateWithMap(states, candidates, registry_, up_world);
  pool_.Resume();
  {
    std::lock_guard lock(stats_mutex_);
    stats_.detection_ms.push_back(timer.ElapsedMs());
    stats_.keyframe_points.push_back(static_cast<double>(in.points_cam.size()));
    ++stats_.keyframes;
    stats_.candidates += static_cast<int>(candidates.size());
    stats_.associated += static_cast<int>(assoc.associations.size());
    stats_.created += static_cast<int>(assoc.new_objects.size());
  }

  auto observation_of = [&](int k) {
    map::ObjectObservation ob;
    ob.keyframe = in.keyframe;
    ob.frame_index = in.frame_index;
    ob.num_points = static_cast<int>(box_points[k].size());
    ob.has_mask = mask_of[k] >= 0;
    return ob;
  };
  // Every instance of the frame, for the background rays, per mask camera (built when needed).
  std::vector<cv::Mat> any_mask(std::max<size_t>(1, mask_cameras_.size()));
  auto mask_in_view = [&](int j, int view) -> const cv::Mat& {
    return mask_cameras_.empty() ? dets2d[j].mask : rectified[j][view];
  };
  auto make_task = [&](map::ObjectId id, int k) {
    ObjectRecord& rec = records_[id];
    ReconstructionTask task;
    task.object_id = id;
    task.version = ++rec.version;
    task.cls = dets3d[k].cls;
    task.decoder = registry_.Decoder(task.cls);
    task.optimizer = registry_.OptimizerOptions(task.cls);
    // The L-shape box of the classical LiDAR detector does not know front from back (its yaw
    // is ±180° ambiguous), so the flip check picks the lower energy without the margin that
    // favours the box's own heading. Boxes from a file come from a detector that estimates the
    // heading: the class's margin keeps it unless the flipped fit is clearly better.
    if (!in.detections_3d) task.optimizer.flip_margin = 0.0;
    // The object's recent views (this keyframe's and up to max_views − 1 before), each in its
    // own camera, tied to this keyframe's camera (the task's reference frame): more sides of
    // the object than one view shows, which is what tells its front from its back.
    shape::ShapeObservation obs;
    const std::vector<Vec3>& pts = box_points[k];
    const size_t step = std::max<size_t>(1, pts.size() / options_.max_points_per_task);
    for (size_t i = 0; i < pts.size(); i += step) obs.points.push_back(pts[i]);
    // With a mask, the view's render-term rays too (the paper's mask term); without one the
    // object is fitted by the surface term alone.
    if (mask_of[k] >= 0) {
      const int v = view_of[k];
      const cv::Mat& mask = mask_in_view(mask_of[k], v);
      cv::Mat& any = any_mask[v];
      if (any.empty()) {
        any = cv::Mat::zeros(mask.size(), CV_8U);
        for (size_t j = 0; j < dets2d.size(); ++j) {
          const cv::Mat& m = mask_in_view(static_cast<int>(j), v);
          if (m.size() == any.size()) any.setTo(255, m);
        }
      }
      obs.rays = mask_cameras_.empty() ? MaskRays(pts, mask, any, *camera_, options_.rays)
                                       : MaskRays(pts, mask, any, mask_cameras_[v], options_.rays);
    }
    rec.views.push_back({in.T_world_cam, std::move(obs)});
    while (static_cast<int>(rec.views.size()) > options_.max_views) rec.views.pop_front();
    const SE3 T_ref_world = in.T_world_cam.Inverse();
    for (const auto& [T_world_cam, seen] : rec.views) {
      shape::ShapeObservation view = seen;
      view.T_ref_cam = T_ref_world * T_world_cam;
      task.problem.observations.push_back(std::move(view));
    }
    task.problem.up_ref = Vec3(0, -1, 0);  // the camera's up
    task.box = {T_cam_box[k], dets3d[k].dimensions};
    task.mesh_resolution = options_.mesh_resolution;
    rec.T_world_ref = in.T_world_cam;
    rec.ref_keyframe = in.keyframe;
    rec.observations_since_task = 0;
    return task;
  };
  std::vector<ReconstructionTask> tasks;
  for (const ObjectAssociation& a : assoc.associations) {
    const int k = a.candidate;
    if (const int owner = records_[a.object_id].source_id;
        owner > 0 && dets3d[k].source_id > 0 && owner != dets3d[k].source_id) {
      std::lock_guard lock(stats_mutex_);
      ++stats_.false_associations;
    }
    spdlog::debug(
        "objects: keyframe {} candidate {} ({}, source {}) -> object {} at {:.2f} m, pass {}",
        in.keyframe, k, dets3d[k].cls, dets3d[k].source_id, a.object_id, a.distance, a.pass);
    const map::ObjectObservation obs = observation_of(k);
    std::optional<map::MapObject> object;
    Vec3 previous_position = Vec3::Zero();
    map_->EditObject(a.object_id, [&](map::MapObject& o) {
      previous_position = o.T_world_obj.translation();
      o.observations.push_back(obs);
      // A static object is re-detected within a few decimetres; one that moved farther
      // (MovingThreshold) is moving and must not anchor anything (DESIGN §2).
      if (const double moved = (o.T_world_obj.translation() - candidates[k].position).norm();
          moved > MovingThreshold(o.cls)) {
        if (!o.moving) spdlog::debug("objects: object {} moved {:.2f} m: moving", o.id, moved);
        o.moving = true;
        // It faces the way it moves (x forward): the classical detector's box does not know
        // front from back, and a detector's heading of a passing vehicle is flipped at times.
        const Vec3 motion = candidates[k].position - o.T_world_obj.translation();
        SE3 T_world_box = in.T_world_cam * T_cam_box[k];
        if (T_world_box.rotation().col(0).dot(motion) < 0) {
          const Eigen::AngleAxisd turn(std::numbers::pi, Vec3::UnitZ());
          T_world_box = T_world_box * SE3(turn.toRotationMatrix(), Vec3::Zero());
        }
        o.T_world_obj = T_world_box;
      }
      object = o;
    });
    ObjectRecord& rec = records_[a.object_id];
    if (object && object->moving) {
      rec.velocity = (candidates[k].position - previous_position) /
                     std::max(1, in.frame_index - rec.last_frame);
      map_->EditObject(a.object_id, [&](map::MapObject& o) {
        o.velocity = rec.velocity;  // for tracking (TrackingOptions::moving_box_margin_m)
        o.last_frame = in.frame_index;
      });
    }
    rec.last_frame = in.frame_index;
    if (!object || object->moving || ++rec.observations_since_task < options_.refine_every) {
      continue;
    }
    ReconstructionTask task = make_task(a.object_id, k);
    const bool multi_view_fit =
        static_cast<int>(rec.views.size()) == options_.max_views && !rec.multi_view_fitted;
    if (object->reconstructed && !multi_view_fit) {
      // Later keyframes refine the pose with the code fixed (REFERENCE §5). When the views
      // first reach max_views, pose and shape are optimised again from the current estimate
      // with the flip check, over all of them, until one such fit is in the map: it costs
      // 10–30 refinements (on stress a car's 65 ms against 6 ms), and repeating it for every
      // later task kept the pool busy.
      const SE3 T_ref_obj = in.T_world_cam.Inverse() * object->T_world_obj;
      task.previous_T_obj_ref = shape::NormalisedPose(T_ref_obj, object->scale);
      task.previous_code = object->code;
      // The code stays, so does the normalised mesh: no marching cubes (a 32³ mesh costs more
      // than the refinement itself); integration rescales the object's mesh instead.
      task.mesh_resolution = 0;
    }
    if (!task.previous_T_obj_ref && object->reconstructed) {
      task.box = {in.T_world_cam.Inverse() * object->T_world_obj, object->dimensions};
    }
    tasks.push_back(std::move(task));
  }
  for (int k : assoc.new_objects) {
    if (static_cast<int>(box_points[k].size()) < registry_.Get(dets3d[k].cls).min_points_create) {
      continue;
    }
    // Alg. 2: the object enters the map at once as a placeholder from its 3D box.
    map::MapObject o;
    o.cls = dets3d[k].cls;
    o.segment = in.segment;
    o.T_world_obj = in.T_world_cam * T_cam_box[k];
    o.dimensions = dets3d[k].dimensions;
    o.observations.push_back(observation_of(k));
    const map::ObjectId id = map_->AddObject(std::move(o));
    spdlog::debug("objects: keyframe {} candidate {} ({}, source {}) -> new object {}", in.keyframe,
                  k, dets3d[k].cls, dets3d[k].source_id, id);
    records_[id].created_at = stats_.keyframes;
    records_[id].last_frame = in.frame_index;
    records_[id].source_id = dets3d[k].source_id;
    tasks.push_back(make_task(id, k));
  }
  // Spurious objects (DESIGN §2 "culling"): never seen again since their first keyframe.
  for (const MapObjectState& s : states) {
    auto rec = records_.find(s.id);
    if (rec == records_.end() ||
        stats_.keyframes - rec->second.created_at < options_.cull_after_keyframes) {
      continue;
    }
    const std::optional<map::MapObject> o = map_->GetObject(s.id);
    if (o && o->observations.size() == 1) {
      map_->EraseObject(s.id);
      records_.erase(rec);
      std::lock_guard lock(stats_mutex_);
      ++stats_.culled;
    }
  }
  const auto created = std::chrono::steady_clock::now();
  for (const ReconstructionTask& t : tasks) {
    records_[t.object_id].observed = in.handed_over;
    records_[t.object_id].task_created = created;
  }
  const auto refinements = static_cast<int>(std::ranges::count_if(
      tasks, [](const ReconstructionTask& t) { return t.previous_T_obj_ref.has_value(); }));
  for (ReconstructionTask& t : tasks) pool_.Submit(std::move(t));  // SR: they run here
  {
    std::lock_guard lock(stats_mutex_);
    stats_.refinement_tasks += refinements;
    stats_.object_latency_ms.push_back(timer.ElapsedMs());  // IntegrateResults adds its own
  }
  IntegrateResults();
}

static double MsBetween(std::chrono::steady_clock::time_point a,
                        std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

int ObjectFrontEnd::IntegrateResults() {
  core::Timer timer;
  int applied = 0;
  for (ReconstructionResult& r : pool_.Drain()) {
    auto rec = records_.find(r.object_id);
    const bool current = rec != records_.end() && r.version == rec->second.version;
    {
      std::lock_guard lock(stats_mutex_);
      if (current) {
        const auto now = std::chrono::steady_clock::now();
        stats_.result_latency_ms.push_back(MsBetween(rec->second.observed, now));
        stats_.task_latency_ms.push_back(MsBetween(rec->second.task_created, now));
      }
      stats_.object_compute_ms.push_back(r.compute_ms);
      ++stats_.reconstructions;
    }
    if (!r.ok || !current) continue;  // stale: a newer task of the object is on its way
    if (!r.pose_only && r.views == options_.max_views) rec->second.multi_view_fitted = true;
    const SE3 T_world_obj = rec->second.T_world_ref * r.shape.T_ref_obj();
    const double scale = r.shape.scale;
    map_->EditObject(r.object_id, [&](map::MapObject& o) {
      if (o.moving) return;
      o.T_world_obj = T_world_obj;
      // The measurement for joint BA: the pose in the reference keyframe's camera. Measurements
      // from reconstructions with fewer views are dropped: joint BA averages an object's edges,
      // and the early one- and two-view fits (errors of decimetres along a car's length) pulled
      // the multi-view estimate back (fisheye preset: position median 0.18 → 0.25 m).
      for (map::ObjectObservation& ob : o.observations) {
        if (ob.keyframe == rec->second.ref_keyframe) {
          ob.has_pose = true;
          ob.T_cam_obj = r.shape.T_ref_obj();
          ob.pose_views = r.views;
        } else if (ob.pose_views < r.views) {
          ob.has_pose = false;
        }
      }
      if (r.pose_only) {
        // The code stayed, so did the normalised mesh (none was extracted): rescale it.
        const auto factor = static_cast<float>(scale / o.scale);
        for (Eigen::Vector3f& v : o.mesh_vertices) v *= factor;
      } else {
        o.mesh_vertices.clear();
        for (const Eigen::Vector3f& v : r.mesh.vertices) {
          o.mesh_vertices.push_back(v * static_cast<float>(scale));
        }
        o.mesh_faces = r.mesh.triangles;
      }
      o.code = r.shape.code;
      o.scale = scale;
      o.reconstructed = true;
      o.version = r.version;
    });
    ++applied;
  }
  std::lock_guard lock(stats_mutex_);
  if (!stats_.object_latency_ms.empty()) stats_.object_latency_ms.back() += timer.ElapsedMs();
  return applied;
}

void ObjectFrontEnd::OnMapCorrected(const std::map<map::KeyframeId, SE3>& T_new_old) {
  for (auto& [id, rec] : records_) {
    auto d = T_new_old.find(rec.ref_keyframe);
    if (d == T_new_old.end()) {
      const std::optional<map::MapObject> o = map_->GetObject(id);
      if (!o) continue;
      for (const map::ObjectObservation& ob : o->observations) {
        if ((d = T_new_old.find(ob.keyframe)) != T_new_old.end()) break;
      }
      if (d == T_new_old.end()) continue;
    }
    for (auto& [T_world_cam, seen] : rec.views) T_world_cam = d->second * T_world_cam;
    rec.T_world_ref = d->second * rec.T_world_ref;
    rec.velocity = d->second.rotation() * rec.velocity;
  }
}

int ObjectFrontEnd::MergeDuplicates() {
  const std::vector<map::MapObject> objects = map_->Objects();  // ascending id: older first
  std::set<map::ObjectId> gone;
  int merged = 0;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const map::MapObject& keep = objects[i];
    if (keep.moving || gone.count(keep.id) || !registry_.Find(keep.cls)) continue;
    const double radius = 0.5 * registry_.AssociationRadius(keep.cls);
    const Vec3 up = keep.T_world_obj.rotation().col(2);  // object z is up (DESIGN §5)
    for (std::size_t j = i + 1; j < objects.size(); ++j) {
      const map::MapObject& dup = objects[j];
      if (dup.moving || dup.cls != keep.cls || gone.count(dup.id)) continue;
      if (GroundPlaneDistance(keep.T_world_obj.translation(), dup.T_world_obj.translation(), up) >
          radius) {
        continue;
      }
      map_->EditObject(keep.id, [&](map::MapObject& o) {
        for (const map::ObjectObservation& ob : dup.observations) {
          const bool known = std::any_of(o.observations.begin(), o.observations.end(),
                                         [&](const auto& x) { return x.keyframe == ob.keyframe; });
          if (!known) o.observations.push_back(ob);
        }
        std::sort(o.observations.begin(), o.observations.end(),
                  [](const auto& a, const auto& b) { return a.frame_index < b.frame_index; });
      });
      map_->EraseObject(dup.id);
      gone.insert(dup.id);
      // The views of both passes refit the shape at the next observation.
      ObjectRecord& k = records_[keep.id];
      if (auto d = records_.find(dup.id); d != records_.end()) {
        for (auto& view : d->second.views) k.views.push_back(std::move(view));
        while (static_cast<int>(k.views.size()) > options_.max_views) k.views.pop_front();
        k.last_frame = std::max(k.last_frame, d->second.last_frame);
        records_.erase(d);
      }
      k.multi_view_fitted = false;
      k.observations_since_task = options_.refine_every;
      ++merged;
    }
  }
  std::lock_guard lock(stats_mutex_);
  stats_.merged += merged;
  return merged;
}

void ObjectFrontEnd::Finish() {
  pool_.Stop();
  IntegrateResults();
}

FrontEndStats ObjectFrontEnd::stats() const {
  std::lock_guard lock(stats_mutex_);
  return stats_;
}

}  // namespace dspslam::objects
