#include "mapping/local_mapper.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <span>
#include <stdexcept>
#include <string>

#include "core/timing.h"
#include "features/matcher.h"
#include "mapping/epipolar_pencil.h"
#include "optim/map_problem.h"

namespace dspslam::mapping {

using geometry::SE3;
using geometry::Vec2;
using geometry::Vec3;
using map::KeyframeId;
using map::kNoId;
using map::PointId;

void MappingOptions::Check() const {
  ba.Check();
  auto fail = [](const std::string& what) { throw std::invalid_argument("Mapping: " + what); };
  if (ba_free_keyframes < 1 || ba_fixed_keyframes < 0) fail("BA window sizes must be >= 1 / 0");
  if (triangulation_neighbours < 0) fail("triangulation_neighbours must be >= 0");
  if (!(min_parallax_deg > 0)) fail("min_parallax_deg must be > 0");
  if (cull_found_ratio < 0 || cull_found_ratio > 1) fail("cull_found_ratio must be in [0, 1]");
  if (!(keyframe_redundancy > 0 && keyframe_redundancy <= 1)) {
    fail("keyframe_redundancy must be in (0, 1]");
  }
  if (keyframe_redundant_observers < 1) fail("keyframe_redundant_observers must be >= 1");
  if (!(scale_factor > 1)) fail("scale_factor must be > 1");
  if (queue_capacity < 1) fail("queue_capacity must be >= 1");
}

namespace {

core::WorkerPoolOptions InboxOptions(const MappingOptions& options) {
  options.Check();  // before the inbox is built from it
  return core::WorkerPoolOptions::OneThread(static_cast<std::size_t>(options.queue_capacity),
                                            "local mapper");
}

}  // namespace

LocalMapper::LocalMapper(std::shared_ptr<const camera::CameraModel> camera,
                         const MappingOptions& options, map::Map* map)
    : camera_(std::move(camera)),
      options_(options),
      map_(map),
      inbox_(InboxOptions(options), [this](InboxItem item) {
        if (item.keyframe) {
          ProcessKeyframe(std::move(*item.keyframe));
        } else {
          IntegrateObjectResults();
        }
      }) {}

LocalMapper::~LocalMapper() { Stop(); }

void LocalMapper::Start() { inbox_.Start(); }

void LocalMapper::Stop() { inbox_.Stop(); }

bool LocalMapper::Push(KeyframeJob job) {
  return inbox_.Push({std::make_unique<KeyframeJob>(std::move(job))});
}

void LocalMapper::SetObjectFrontEnd(objects::ObjectFrontEnd* front_end) {
  objects_ = front_end;
  if (objects_ != nullptr) {
    // Never blocks a reconstruction worker: when the inbox is full, the keyframes queued there
    // drain the results anyway (ProcessKeyframe integrates them).
    objects_->SetResultCallback([this] { inbox_.TryPush({}); });
  }
}

void LocalMapper::IntegrateObjectResults() {
  if (objects_ != nullptr) objects_->IntegrateResults();
}

std::vector<MappingTimes> LocalMapper::times() const {
  std::lock_guard lock(times_mutex_);
  return times_;
}

void LocalMapper::ProcessKeyframe(KeyframeJob job) {
  const KeyframeId kf = job.keyframe;
  core::Timer total, stage;
  MappingTimes t;
  if (auto k = map_->GetKeyframe(kf)) t.frame_index = k->frame_index;
  t.culled_points = CullRecentPoints(kf);
  t.cull_points_ms = stage.ElapsedMs();
  stage.Restart();
  t.new_points = Triangulate(kf);
  t.triangulate_ms = stage.ElapsedMs();
  stage.Restart();
  if (objects_ != nullptr) {
    // The object front end runs before local BA, as DSP-SLAM's mapper does: the keyframe's new
    // object observations join its own joint BA, and the reconstruction tasks start (AR) without
    // waiting for BA, which is most of a keyframe's mapping time. It gets a snapshot of what it
    // needs; the keyframe may be culled meanwhile without harm.
    if (std::optional<map::Keyframe> k = map_->GetKeyframe(kf)) {
      objects::KeyframeObjectsInput in;
      in.keyframe = kf;
      in.frame_index = k->frame_index;
      in.segment = k->segment;
      in.T_world_cam = k->T_world_cam;
      in.handed_over = job.handed_over;
      in.points_cam = std::move(job.points_cam);  // 2.6 MB a keyframe on the stress preset
      in.detections_2d = std::move(job.detections_2d);
      if (job.has_detections_3d) in.detections_3d = std::move(job.detections_3d);
      objects_->ProcessKeyframe(in);
    } else {
      objects_->IntegrateResults();
    }
  }
  t.objects_ms = stage.ElapsedMs();
  stage.Restart();
  if (options_.local_ba) t.ba_outliers = LocalBundleAdjustment(kf);
  t.ba_ms = stage.ElapsedMs();
  stage.Restart();
  t.culled_keyframes = CullKeyframes(kf);
  t.cull_keyframes_ms = stage.ElapsedMs();
  if (frames_done_) t.latency_frames = std::max(0, frames_done_() - job.frames_at_push);
  t.total_ms = total.ElapsedMs();
  {
    std::lock_guard lock(times_mutex_);
    times_.push_back(t);
  }
  if (keyframe_done_) keyframe_done_(kf);
}

int LocalMapper::CullRecentPoints(KeyframeId kf) {
  // The new keyframe's own depth points join the recent list (ORB-SLAM's recent-point check:
  // points that tracking rarely finds again, or that no other keyframe sees, were bad).
  const std::vector<PointId> ids = map_->KeyframePoints(kf);
  for (PointId id : ids) {
    if (id == kNoId) continue;
    if (auto p = map_->GetPoint(id); p && p->reference == kf && p->observations.size() == 1) {
      recent_.push_back(id);
    }
  }
  const int now = map_->keyframes_inserted();
  int culled = 0;
  std::deque<PointId> keep;
  for (PointId id : recent_) {
    const std::optional<map::MapPoint> p = map_->GetPoint(id);
    if (!p) continue;
    const int age = now - p->created_keyframes;
    const bool rarely_found = p->FoundRatio() < options_.cull_found_ratio;
    const bool unseen =
        age >= 2 && static_cast<int>(p->observations.size()) < options_.cull_min_observations;
    if (rarely_found || unseen) {
      map_->ErasePoint(id);
      ++culled;
    } else if (age < 3) {
      keep.push_back(id);
    }
  }
  recent_ = std::move(keep);
  return culled;
}

int LocalMapper::Triangulate(KeyframeId kf_id) {
  if (options_.triangulation_neighbours == 0) return 0;
  const std::optional<map::Keyframe> kf = map_->GetKeyframe(kf_id);
  if (!kf) return 0;
  auto free_keypoints = [](const map::Keyframe& k) {
    std::vector<int> out;
    for (int i = 0; i < k.size(); ++i) {
      if (k.points[i] == kNoId && k.depth[i] <= 0 && !k.movable[i] && k.bearing[i].norm() > 0.5) {
        out.push_back(i);
      }
    }
    return out;
  };
  const std::vector<int> mine = free_keypoints(*kf);
  if (mine.empty()) return 0;
  const double f = camera_->options().fx;
  const double cos_parallax = std::cos(options_.min_parallax_deg * M_PI / 180.0);
  const SE3& T1 = kf->T_world_cam;
  const Vec3 o1 = T1.translation();
  features::MatcherOptions matcher;
  int created = 0;
  for (const auto& [nb_id, shared] : map_->Covisible(kf_id, options_.triangulation_neighbours)) {
    const std::optional<map::Keyframe> nb = map_->GetKeyframe(nb_id);
    if (!nb || nb->segment != kf->segment) continue;
    const SE3& T2 = nb->T_world_cam;
    const Vec3 o2 = T2.translation();
    const Vec3 baseline = o2 - o1;
    if (baseline.norm() < 0.05) continue;
    const std::vector<int> theirs = free_keypoints(*nb);
    // Epipolar check on bearings: the neighbour's ray must lie in the plane spanned by the
    // baseline and our ray, within a few pixels' angle. Plane normals and the neighbour's world
    // rays are computed once, so the check per candidate pair is one dot product.
    std::vector<Vec3> plane_normal(kf->size(), Vec3::Zero());
    std::vector<int> mine_off_baseline;  // a ray along the baseline spans no plane
    mine_off_baseline.reserve(mine.size());
    for (int i : mine) {
      const Vec3 n = baseline.cross(T1.rotation() * kf->bearing[i]);
      if (n.norm() <= 1e-9) continue;
      plane_normal[i] = n.normalized();
      mine_off_baseline.push_back(i);
    }
    std::vector<Vec3> ray2(nb->size(), Vec3::Zero());
    std::vector<double> tolerance(nb->size(), 0.0);
    for (int j : theirs) {
      ray2[j] = T2.rotation() * nb->bearing[j];
      tolerance[j] = 3.0 * std::pow(options_.scale_factor, nb->features.keypoints[j].octave) / f;
    }
    // Candidates from the pencil, then the exact check: the pairs are those a check of every
    // pair gives, in about half the time (stress preset, sync: 8.9 → 4.9 ms per keyframe).
    EpipolarPencil pencil(baseline, theirs, ray2, tolerance);
    std::vector<int> allowed(theirs.size());  // a ray's candidates are distinct: ≤ theirs
    auto candidates = [&](int i) {
      size_t n = 0;
      pencil.ForEachCandidate(T1.rotation() * kf->bearing[i], [&](int j) {
        if (std::abs(plane_normal[i].dot(ray2[j])) < tolerance[j]) allowed[n++] = j;
      });
      return std::span<const int>(allowed.data(), n);
    };
    for (const auto& [i, j] : features::MatchCandidates(kf->features, mine_off_baseline,
                                                        nb->features, candidates, matcher)) {
      const Vec3 d1 = T1.rotation() * kf->bearing[i];
      const Vec3 d2 = T2.rotation() * nb->bearing[j];
      if (d1.dot(d2) > cos_parallax) continue;
      // Midpoint of the closest points of the two rays.
      const double a = d1.dot(d1), b = d1.dot(d2), c = d2.dot(d2);
      const double d = d1.dot(baseline), e = d2.dot(baseline);
      const double den = a * c - b * b;
      if (std::abs(den) < 1e-12) continue;
      const double s = (d * c - b * e) / den, u = (b * d - a * e) / den;
      if (s <= 0 || u <= 0) continue;
      const Vec3 p = 0.5 * ((o1 + s * d1) + (o2 + u * d2));
      bool ok = true;
      for (const auto& [k, idx] : {std::pair{&*kf, i}, std::pair{&*nb, j}}) {
        const auto uv = camera_->Project(k->T_world_cam.Inverse() * p);
        const double sigma = std::pow(options_.scale_factor, k->features.keypoints[idx].octave);
        if (!uv || (*uv - k->features.keypoints[idx].uv).squaredNorm() > 5.991 * sigma * sigma) {
          ok = false;
        }
      }
      if (!ok) continue;
      if (map_->AddPoint(p, {{kf_id, i}, {nb_id, j}}) != kNoId) ++created;
    }
  }
  return created;
}

int LocalMapper::LocalBundleAdjustment(KeyframeId kf) {
  const map::Window w =
      map_->GetWindow(kf, options_.ba_free_keyframes, options_.ba_fixed_keyframes);
  if (w.free_keyframes.size() < 2 || w.points.empty()) return 0;
  optim::BaProblem problem = optim::ProblemFromWindow(w, options_.scale_factor);
  std::map<KeyframeId, int> kf_index;
  for (size_t i = 0; i < problem.keyframes.size(); ++i) {
    kf_index[problem.keyframes[i].id] = static_cast<int>(i);
  }
  // Joint BA (paper; REFERENCE §5): static reconstructed objects seen by the window's keyframes
  // join with camera–object relative-pose edges; their poses feed back to the map.
  std::map<map::ObjectId, int> object_version;  // results integrated during the solve win
  if (options_.object_edges && objects_ != nullptr) {
    for (const map::MapObject& o : map_->Objects()) {
      if (!o.reconstructed || o.moving) continue;
      const int index = static_cast<int>(problem.objects.size());
      bool added = false;
      for (const map::ObjectObservation& ob : o.observations) {
        auto it = kf_index.find(ob.keyframe);
        if (!ob.has_pose || it == kf_index.end()) continue;
        problem.object_observations.push_back({it->second, index, ob.T_cam_obj});
        added = true;
      }
      if (!added) continue;
      problem.objects.push_back({o.id, o.T_world_obj, false});
      object_version[o.id] = o.version;
    }
  }
  optim::BaOptions ba = options_.ba;
  ba.gauge_fix_first = true;
  // Finished reconstructions are integrated between the solver's iterations, so they do not
  // wait for the BA (it is most of a keyframe's mapping time). An object whose pose a result
  // replaced meanwhile keeps that pose: the BA moved the one it replaced.
  std::function<bool()> integrate;
  if (objects_ != nullptr) {
    integrate = [this] {
      objects_->IntegrateResults();
      return true;
    };
  }
  const optim::BaResult result = optim::SolveBundleAdjustment(*camera_, &problem, ba, integrate);
  for (const optim::BaObject& o : problem.objects) {
    map_->EditObject(o.id, [&](map::MapObject& m) {
      if (!m.moving && m.version == object_version.at(o.id)) m.T_world_obj = o.T_world_obj;
    });
  }
  const optim::WindowSolution solution = optim::SolutionOf(problem);
  map_->ApplyWindow(solution.T_world_cam, solution.p_world, solution.outliers);
  return result.num_outliers;
}

int LocalMapper::CullKeyframes(KeyframeId kf) {
  int culled = 0;
  for (const auto& [id, shared] : map_->Covisible(kf, 20)) {
    if (map_->IsSegmentRoot(id)) continue;
    if (map_->RedundantFraction(id, options_.keyframe_redundant_observers) <=
        options_.keyframe_redundancy) {
      continue;
    }
    // Frames stored relative to the culled keyframe resolve through its best neighbour.
    const auto parent = map_->Covisible(id, 1);
    if (parent.empty()) continue;
    map_->EraseKeyframe(id, parent.front().first);
    ++culled;
  }
  return culled;
}

}  // namespace dspslam::mapping
