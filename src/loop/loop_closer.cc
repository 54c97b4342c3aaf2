#include "loop/loop_closer.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

#include "core/timing.h"
#include "map/point_matching.h"

namespace dspslam::loop {

using geometry::SE3;
using geometry::Vec3;
using map::KeyframeId;
using map::kNoId;
using map::PointId;

void LoopOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("LoopOptions." + what); };
  if (!(min_gap_s >= 0)) fail("min_gap_s must be >= 0");
  if (max_candidates < 1) fail("max_candidates must be >= 1");
  if (consistency < 1) fail("consistency must be >= 1");
  if (group_size < 0) fail("group_size must be >= 0");
  if (max_hamming < 1 || max_hamming > 256) fail("max_hamming must be in [1, 256]");
  if (!(match_ratio > 0 && match_ratio <= 1)) fail("match_ratio must be in (0, 1]");
  if (min_matches < 4 || min_inliers < 4) fail("min_matches and min_inliers must be >= 4");
  if (!(max_angle_rad > 0)) fail("max_angle_rad must be > 0");
  if (!(max_depth_error > 0)) fail("max_depth_error must be > 0");
  if (cooldown_keyframes < 0) fail("cooldown_keyframes must be >= 0");
  if (!(sigma_translation > 0 && sigma_rotation > 0)) fail("sigmas must be > 0");
  if (covisibility_edges < 1) fail("covisibility_edges must be >= 1");
  if (queue_capacity < 1) fail("queue_capacity must be >= 1");
  pose_graph.Check();
  global_ba.Check();
}

namespace {

core::WorkerPoolOptions WorkerOptions(const LoopOptions& options) {
  options.Check();
  return core::WorkerPoolOptions::OneThread(static_cast<std::size_t>(options.queue_capacity),
                                            "loop closer");
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

}  // namespace

std::map<KeyframeId, SE3> ApplyLoopCorrection(const LoopCorrection& c, map::Map* map,
                                              int* points_fused) {
  std::map<KeyframeId, SE3> delta = map->ApplyCorrection(c.T_world_cam);
  if (c.merge_from >= 0) map->MergeSegments(c.merge_from, c.merge_into);
  int fused = 0;
  const std::vector<PointId> seen = map->KeyframePoints(c.current);
  for (const auto& [keypoint, point] : c.fusions) {
    if (keypoint >= static_cast<int>(seen.size())) break;  // the keyframe was culled
    const PointId own = seen[keypoint];
    if (own == point) continue;
    if (own == kNoId) {
      map->AddObservation(point, c.current, keypoint);
    } else if (!map->FusePoints(point, own)) {
      continue;
    }
    ++fused;
  }
  if (points_fused != nullptr) *points_fused = fused;
  return delta;
}

LoopCloser::LoopCloser(std::shared_ptr<const features::Vocabulary> vocabulary,
                       const LoopOptions& options, map::Map* map, map::KeyframeDatabase* database)
    : vocabulary_(std::move(vocabulary)),
      options_(options),
      map_(map),
      database_(database),
      worker_(WorkerOptions(options), [this](KeyframeId kf) {
        if (std::optional<LoopCorrection> c = ProcessKeyframe(kf); c && on_loop_) {
          correction_pending_ = true;
          on_loop_(std::move(*c));
        }
      }) {
  if (!vocabulary_) throw std::invalid_argument("LoopCloser: no vocabulary");
}

LoopCloser::~LoopCloser() { Stop(); }

void LoopCloser::Start() { worker_.Start(); }

void LoopCloser::Stop() { worker_.Stop(); }

bool LoopCloser::Push(KeyframeId kf) { return worker_.Push(kf); }

void LoopCloser::CorrectionDone() { correction_pending_ = false; }

std::optional<LoopCorrection> LoopCloser::ProcessKeyframe(KeyframeId id) {
  const core::Timer timer;
  const std::optional<map::Keyframe> kf = map_->GetKeyframe(id);
  if (!kf) return std::nullopt;  // culled meanwhile
  features::FeatureVector fv;    // the loop check's matching uses it (computed once here)
  const features::BowVector bow = vocabulary_->Transform(kf->features.descriptors, &fv);
  std::optional<LoopCorrection> loop;
  // While a correction waits to be applied, the map is about to move: detect nothing.
  if (cooldown_ > 0) {
    --cooldown_;
  } else if (!correction_pending_) {
    for (KeyframeId candidate : Candidates(*kf, bow)) {
      if ((loop = Verify(*kf, fv, candidate))) break;
    }
  }
  database_->Add(id, bow);
  if (!loop) return std::nullopt;
  loop->detect_ms = timer.ElapsedMs();
  const core::Timer graph;
  const std::optional<map::Keyframe> match = map_->GetKeyframe(loop->match);
  if (match && match->segment != kf->segment) {
    // Map merge: the whole current segment moves rigidly with its verified keyframe.
    loop->merge_from = kf->segment;
    loop->merge_into = match->segment;
    loop->segment = match->segment;
    const SE3 T_new_old = loop->T_world_cam.at(id) * kf->T_world_cam.Inverse();
    for (const auto& [k, T] : map_->KeyframePoses(kf->segment)) {
      loop->T_world_cam[k] = T_new_old * T;
    }
  } else {
    loop->segment = kf->segment;
    SolvePoseGraph(*kf, &*loop);
  }
  loop->graph_ms = graph.ElapsedMs();
  groups_.clear();  // the next loop starts its consistency from scratch
  cooldown_ = options_.cooldown_keyframes;
  return loop;
}

// Steps 1 and 2: database candidates that score above the keyframe's own neighbours, then the
// consistent ones.
std::vector<KeyframeId> LoopCloser::Candidates(const map::Keyframe& kf,
                                               const features::BowVector& bow) {
  map::KeyframeQueryOptions q;
  q.max_results = options_.max_candidates;
  q.exclude.insert(kf.id);
  double min_neighbour = 1.0;
  for (const auto& [n, shared] : map_->Covisible(kf.id, 1 << 20, 1)) {
    q.exclude.insert(n);
    if (std::optional<features::BowVector> nb = database_->Get(n)) {
      min_neighbour = std::min(min_neighbour, features::Vocabulary::Score(bow, *nb));
    }
  }
  // A place that looks less like the keyframe than its own neighbours do is no revisit.
  q.min_score = min_neighbour < 1.0 ? min_neighbour : 0.0;
  std::vector<Group> groups;
  std::vector<KeyframeId> accepted;
  for (const map::KeyframeCandidate& c : database_->Query(bow, q)) {
    const std::optional<map::Keyframe> ck = map_->GetKeyframe(c.id);
    if (!ck) {
      database_->Erase(c.id);  // culled by the mapper
      continue;
    }
    // Within a segment, a revisit must be older than the gap; an older segment (the map from
    // before a tracking loss) is another map, to be merged as soon as it is recognised.
    if (ck->segment > kf.segment) continue;
    if (ck->segment == kf.segment && (kf.t_ns - ck->t_ns) * 1e-9 < options_.min_gap_s) continue;
    Group g;
    g.members.insert(c.id);
    for (const auto& [n, shared] : map_->Covisible(c.id, options_.group_size, 1)) {
      g.members.insert(n);
    }
    for (const Group& previous : groups_) {
      const bool overlap = std::any_of(g.members.begin(), g.members.end(),
                                       [&](KeyframeId m) { return previous.members.count(m) > 0; });
      if (overlap) g.consistency = std::max(g.consistency, previous.consistency + 1);
    }
    if (g.consistency + 1 >= options_.consistency) accepted.push_back(c.id);
    groups.push_back(std::move(g));
  }
  groups_ = std::move(groups);
  return accepted;
}

// Step 3: matches to the candidate's points (and its best neighbours'), PnP RANSAC on the
// bearings, metric check with the LiDAR depth.
std::optional<LoopCorrection> LoopCloser::Verify(const map::Keyframe& kf,
                                                 const features::FeatureVector& fk,
                                                 KeyframeId candidate) {
  std::vector<KeyframeId> sources = {candidate};
  for (const auto& [n, shared] : map_->Covisible(candidate, 2, 1)) sources.push_back(n);
  map::PointMatchMap matched;
  for (KeyframeId s : sources) {
    if (const std::optional<map::Keyframe> sk = map_->GetKeyframe(s)) {
      map::AddKeyframeMatches(kf.features, fk, *sk, *vocabulary_, options_.max_hamming,
                              options_.match_ratio, &matched);
    }
  }
  if (static_cast<int>(matched.size()) < options_.min_matches) return std::nullopt;
  const map::PointMatches m = map::ResolveMatches(*map_, matched, kf.bearing);
  if (m.size() < options_.min_matches) return std::nullopt;
  const std::vector<int>& keypoints = m.keypoints;
  const std::vector<Vec3>& points = m.p_world;
  const std::vector<PointId>& point_ids = m.points;
  geometry::PnpOptions pnp;
  pnp.max_angle_rad = options_.max_angle_rad;
  pnp.min_inliers = options_.min_inliers;
  pnp.seed = kf.id;  // deterministic per keyframe
  const std::optional<geometry::PnpResult> r = geometry::SolvePnpRansac(m.bearings, points, pnp);
  if (!r) return std::nullopt;
  // The map is metric: the loop pose must also put the inliers at their measured LiDAR depth.
  std::vector<double> depth_errors;
  for (int i : r->inliers) {
    const double z = kf.depth[keypoints[i]];
    if (z > 0) depth_errors.push_back(std::abs((r->T_cam_world * points[i]).z() - z));
  }
  if (static_cast<int>(depth_errors.size()) < options_.min_inliers / 5) return std::nullopt;
  const double depth_error = Median(depth_errors);
  if (depth_error > options_.max_depth_error) return std::nullopt;
  LoopCorrection c;
  c.current = kf.id;
  c.match = candidate;
  c.current_frame = kf.frame_index;
  c.current_t_ns = kf.t_ns;
  if (std::optional<map::Keyframe> ck = map_->GetKeyframe(candidate)) {
    c.match_frame = ck->frame_index;
    c.match_t_ns = ck->t_ns;
  }
  c.matches = m.size();
  c.inliers = static_cast<int>(r->inliers.size());
  c.depth_error_m = depth_error;
  const SE3 T_world_cam = r->T_cam_world.Inverse();
  c.correction_m = (T_world_cam.translation() - kf.T_world_cam.translation()).norm();
  c.correction_deg =
      geometry::RotationAngle(T_world_cam.rotation().transpose() * kf.T_world_cam.rotation()) *
      180.0 / std::numbers::pi;
  c.T_world_cam[kf.id] = T_world_cam;
  for (int i : r->inliers) c.fusions.emplace_back(keypoints[i], point_ids[i]);
  return c;
}

// Step 4: the essential graph of the segment (odometry chain + strong covisibility) and the
// loop edges, the matched keyframe fixed.
void LoopCloser::SolvePoseGraph(const map::Keyframe& kf, LoopCorrection* c) const {
  const SE3 T_world_cur_new = c->T_world_cam.at(kf.id);
  const std::map<KeyframeId, SE3> poses = map_->KeyframePoses(kf.segment);
  const geometry::Mat6 information =
      optim::InformationFromSigmas(options_.sigma_translation, options_.sigma_rotation);
  optim::PoseGraph graph;
  for (const auto& [id, T] : poses) graph.nodes.push_back({id, T, id == c->match});
  auto add_edge = [&](KeyframeId i, KeyframeId j, const SE3& T_i_j) {
    optim::PoseGraphEdge e;
    e.id_i = i;
    e.id_j = j;
    e.T_i_j = T_i_j;
    e.information = information;
    graph.edges.push_back(e);
  };
  KeyframeId previous = kNoId;
  for (const auto& [id, T] : poses) {
    if (previous != kNoId) add_edge(previous, id, poses.at(previous).Inverse() * T);
    previous = id;
    for (const auto& [n, shared] : map_->Covisible(id, 5, options_.covisibility_edges)) {
      if (n > id && poses.count(n)) add_edge(id, n, T.Inverse() * poses.at(n));
    }
  }
  // Loop edges: the current keyframe and its neighbours, carried by the verified pose.
  const SE3& T_world_match = poses.at(c->match);
  const SE3 T_new_old = T_world_cur_new * kf.T_world_cam.Inverse();
  add_edge(c->match, kf.id, T_world_match.Inverse() * T_world_cur_new);
  for (const auto& [n, shared] : map_->Covisible(kf.id, 5, 1)) {
    if (n == c->match || !poses.count(n)) continue;
    add_edge(c->match, n, T_world_match.Inverse() * (T_new_old * poses.at(n)));
  }
  const optim::PoseGraphResult result = optim::OptimizePoseGraph(&graph, options_.pose_graph);
  c->T_world_cam.clear();
  if (!result.usable) {  // keep the verified pose for the current keyframe alone
    c->T_world_cam[kf.id] = T_world_cur_new;
    return;
  }
  for (const optim::PoseGraphNode& n : graph.nodes) c->T_world_cam[n.id] = n.T_world_cam;
}

}  // namespace dspslam::loop
