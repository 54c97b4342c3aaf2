#include "system/system.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include <spdlog/spdlog.h>

#include "core/timing.h"

namespace dspslam::system {

const char* ToString(RunMode mode) {
  switch (mode) {
    case RunMode::kOffline:
      return "offline";
    case RunMode::kRealtime:
      return "realtime";
    case RunMode::kSync:
      return "sync";
  }
  return "?";
}

std::optional<RunMode> ParseRunMode(const std::string& name) {
  if (name == "offline") return RunMode::kOffline;
  if (name == "realtime") return RunMode::kRealtime;
  if (name == "sync") return RunMode::kSync;
  return std::nullopt;
}

void SystemOptions::Check() const {
  tracking.Check();
  mapping.Check();
  if (input_queue_capacity < 1) {
    throw std::invalid_argument("System: input_queue_capacity must be >= 1");
  }
  if (loop) {
    loop->Check();
    if (!vocabulary) throw std::invalid_argument("System: loop closing needs a vocabulary");
  }
  if (tracking.localize_only && !vocabulary) {
    throw std::invalid_argument(
        "System: localize-only tracking needs a vocabulary (relocalisation)");
  }
}

static map::MapOptions MapOptionsFor(const SystemOptions& o) {
  map::MapOptions m;
  m.scale_factor = o.tracking.orb.scale_factor;
  m.num_levels = o.tracking.orb.num_levels;
  return m;
}

static map::MapContents InitialMap(const SystemOptions& o, std::optional<map::MapContents> loaded) {
  if (loaded) return std::move(*loaded);
  map::MapContents c;
  c.options = MapOptionsFor(o);
  return c;
}

namespace {

core::WorkerPoolOptions TrackingLoopOptions(const SystemOptions& options) {
  options.Check();  // before the queue is built from it
  return core::WorkerPoolOptions::OneThread(static_cast<std::size_t>(options.input_queue_capacity),
                                            "tracker");
}

}  // namespace

System::System(std::shared_ptr<const camera::CameraModel> camera,
               std::optional<lidar::LidarOptions> lidar, const SystemOptions& options,
               std::optional<map::MapContents> initial_map)
    : options_(options),
      map_(InitialMap(options, std::move(initial_map))),
      tracker_(camera, lidar, options.tracking, &map_),
      mapper_(camera, options.mapping, &map_),
      tracking_(TrackingLoopOptions(options), [this](Event event) { Handle(std::move(event)); }) {
  lidar_ = lidar;
  if (options_.objects && options_.objects->enabled) {
    if (!lidar) throw std::invalid_argument("System: objects need a LiDAR (the 3D detector)");
    objects::FrontEndOptions fe = options_.front_end;
    if (options_.mode == RunMode::kSync) fe.pool.workers = 0;  // deterministic: inline (SR)
    objects_ = std::make_unique<objects::ObjectFrontEnd>(camera, lidar->T_cam_lidar,
                                                         *options_.objects, fe, &map_);
    mapper_.SetObjectFrontEnd(objects_.get());
  }
  if (options_.vocabulary) {
    // The words of a loaded map's keyframes; new keyframes are added by the loop closer.
    for (const map::Keyframe& kf : map_.Keyframes()) {
      database_.Add(kf.id, options_.vocabulary->Transform(kf.features.descriptors));
    }
    tracker_.SetPlaceRecognition(options_.vocabulary, &database_);
  }
  if (options_.loop && !options_.tracking.localize_only) {
    loop_ =
        std::make_unique<loop::LoopCloser>(options_.vocabulary, *options_.loop, &map_, &database_);
    if (options_.loop->global_ba.enabled) {
      global_ba_ = std::make_unique<loop::GlobalBundleAdjuster>(
          camera, options_.loop->global_ba, options_.mapping.scale_factor, &map_);
      global_ba_->SetResultHandler([this](loop::GlobalBaResult r) {
        std::lock_guard lock(loop_mutex_);
        if (r.stats.aborted) {
          global_bas_.push_back(r.stats);  // nothing to apply
          return;
        }
        pending_ba_ = std::move(r);  // replaces an older one: that is stale now
        loop_waiting_ = true;
      });
    }
    if (options_.mode == RunMode::kSync) {
      // Inline, right after the mapper's keyframe: deterministic, nothing else is running.
      mapper_.SetKeyframeDone([this](map::KeyframeId kf) {
        if (std::optional<loop::LoopCorrection> c = loop_->ProcessKeyframe(kf)) ApplyLoop(*c, true);
      });
    } else {
      mapper_.SetKeyframeDone([this](map::KeyframeId kf) { loop_->Push(kf); });
      // The loop thread only leaves the correction; the tracker thread applies it between
      // frames (a blocking hand-over could wait on the tracker that waits on the mapper).
      loop_->SetLoopHandler([this](loop::LoopCorrection c) {
        std::lock_guard lock(loop_mutex_);
        pending_loop_ = std::move(c);
        loop_waiting_ = true;
      });
    }
  }
  mapper_.SetFrameCounter([this] { return frames_done_.load(); });
}

objects::FrontEndStats System::ObjectStats() const {
  return objects_ ? objects_->stats() : objects::FrontEndStats{};
}

System::~System() { Stop(); }

void System::Start() {
  if (options_.mode == RunMode::kSync) return;
  mapper_.Start();
  if (loop_) loop_->Start();
  if (global_ba_) global_ba_->Start();
  tracking_.Start();
}

void System::AddScan(lidar::LidarScan scan,
                     std::optional<std::vector<detect::Detection3D>> detections) {
  ScanEvent event{std::move(scan), detections.has_value(),
                  detections ? std::move(*detections) : std::vector<detect::Detection3D>{}};
  if (options_.mode == RunMode::kSync) {
    Handle(std::move(event));
  } else {
    tracking_.Push(std::move(event));
  }
}

std::optional<std::vector<detect::Detection3D>> System::BoxesFor(
    const tracking::TrackResult& r) const {
  if (scan_boxes_.empty() || !lidar_) return std::nullopt;
  const auto nearest =
      std::min_element(scan_boxes_.begin(), scan_boxes_.end(), [&](const auto& a, const auto& b) {
        return std::llabs(a.first - r.t_ns) < std::llabs(b.first - r.t_ns);
      });
  // A box seen at the scan time t_s is where the camera at t_s saw it; the camera at the image
  // time sees it through T_cam(t_img)_cam(t_s) = Exp(ξ (t_s − t_img)) (constant velocity).
  const geometry::SE3 T_cimg_cscan = r.motion.Relative((nearest->first - r.t_ns) * 1e-9);
  const geometry::SE3& T_cam_lidar = lidar_->T_cam_lidar;
  const geometry::SE3 T_move = T_cam_lidar.Inverse() * T_cimg_cscan * T_cam_lidar;
  std::vector<detect::Detection3D> out = nearest->second;
  for (detect::Detection3D& d : out) {
    const geometry::SE3 T_box =
        T_move * geometry::SE3(Eigen::AngleAxisd(d.yaw, geometry::Vec3::UnitZ()).toRotationMatrix(),
                               d.centre);
    d.centre = T_box.translation();
    d.yaw = std::atan2(T_box.rotation()(1, 0), T_box.rotation()(0, 0));
  }
  return out;
}

bool System::AddFrame(tracking::FrameInput frame, std::vector<detect::Detection2D> detections) {
  ++frames_received_;
  FrameEvent event{std::move(frame), std::move(detections)};
  if (options_.mode == RunMode::kSync) {
    Handle(std::move(event));
    return true;
  }
  if (options_.mode == RunMode::kRealtime && frames_waiting_.load() > 0) {
    ++frames_dropped_;  // the previous frame has not even started: the tracker is late
    return false;
  }
  ++frames_waiting_;
  tracking_.Push(std::move(event));
  return true;
}

void System::Handle(Event event) {
  if (auto* se = std::get_if<ScanEvent>(&event)) {
    if (se->has_detections && lidar_) {
      const int64_t t = se->scan.t_ns + std::llround(lidar_->time_offset_s * 1e9);
      scan_boxes_.emplace_back(t, std::move(se->detections));
      while (scan_boxes_.size() > 4) scan_boxes_.pop_front();
    }
    tracker_.AddScan(std::move(se->scan));
    return;
  }
  if (loop_waiting_) ApplyPendingLoop(true);
  auto& fe = std::get<FrameEvent>(event);
  if (options_.mode != RunMode::kSync) --frames_waiting_;
  const bool sync = options_.mode == RunMode::kSync;
  if (options_.objects && options_.objects->enabled && options_.tracking.use_moving_boxes) {
    fe.frame.moving_objects = map_.MovingObjects();  // their boxes keep out of tracking
  }
  tracking::TrackResult r = tracker_.Track(fe.frame, sync || mapper_.idle());
  if (r.new_keyframe != map::kNoId) {
    mapping::KeyframeJob job;
    job.keyframe = r.new_keyframe;
    job.points_cam = std::move(r.keyframe_points);
    job.detections_2d = std::move(fe.detections);
    job.frames_at_push = frames_done_.load() + 1;
    job.handed_over = std::chrono::steady_clock::now();
    if (std::optional<std::vector<detect::Detection3D>> boxes = BoxesFor(r)) {
      job.has_detections_3d = true;
      job.detections_3d = std::move(*boxes);
    }
    if (sync) {
      mapper_.ProcessKeyframe(std::move(job));
    } else {
      mapper_.Push(std::move(job));
    }
  }
  {
    std::lock_guard lock(results_mutex_);
    results_.push_back(std::move(r));
  }
  ++frames_done_;
}

void System::Stop() {
  if (stopped_) return;
  stopped_ = true;
  tracking_.Stop();
  mapper_.Stop();
  if (loop_) {
    loop_->Stop();
    ApplyPendingLoop(false);  // nothing runs any more; may request a global BA
  }
  if (global_ba_) {
    global_ba_->Stop();  // finishes the last request: the final map has it
    ApplyPendingLoop(false);
  }
  if (objects_) objects_->Finish();
}

void System::ApplyPendingLoop(bool rebase_tracker) {
  std::optional<loop::LoopCorrection> c;
  std::optional<loop::GlobalBaResult> ba;
  {
    std::lock_guard lock(loop_mutex_);
    c.swap(pending_loop_);
    ba.swap(pending_ba_);
    loop_waiting_ = false;
  }
  if (!c && !ba) return;
  mapper_.PauseAndWait();
  if (c) ApplyLoop(*c, rebase_tracker);  // requests a new global BA: `ba` is stale then
  if (ba) ApplyGlobalBa(std::move(*ba), rebase_tracker);
  mapper_.Resume();
  if (c) loop_->CorrectionDone();
}

void System::ApplyGlobalBa(loop::GlobalBaResult r, bool rebase_tracker) {
  const core::Timer timer;
  loop::GlobalBaStats& s = r.stats;
  s.applied = global_ba_->IsCurrent(r) && !r.solution.T_world_cam.empty();
  if (s.applied) {
    // The copy's keyframes take their solution and what was made meanwhile moves with them
    // (ApplyCorrection); then the copy's points take theirs, and its outliers are dropped.
    const std::map<map::KeyframeId, geometry::SE3> delta =
        map_.ApplyCorrection(r.solution.T_world_cam);
    map_.ApplyWindow({}, r.solution.p_world, r.solution.outliers);
    if (rebase_tracker) tracker_.ApplyMapCorrection(delta);
    if (objects_) objects_->OnMapCorrected(delta);
    s.apply_ms = timer.ElapsedMs();
  }
  spdlog::info("global BA of segment {}: {} keyframes, {} points, {} outliers, {:.0f} ms{}",
               s.segment, s.keyframes, s.points, s.outliers, s.ms,
               s.applied ? "" : " (stale: a newer loop came, not applied)");
  std::lock_guard lock(loop_mutex_);
  global_bas_.push_back(s);
}

void System::ApplyLoop(const loop::LoopCorrection& c, bool rebase_tracker) {
  const core::Timer timer;
  loop::LoopEvent e;
  const std::map<map::KeyframeId, geometry::SE3> delta =
      loop::ApplyLoopCorrection(c, &map_, &e.points_fused);
  std::optional<std::pair<int, int>> merged;
  if (c.merge_from >= 0) merged = std::make_pair(c.merge_from, c.merge_into);
  if (rebase_tracker) tracker_.ApplyMapCorrection(delta, merged);
  e.merge = merged.has_value();
  if (objects_) {
    objects_->OnMapCorrected(delta);
    e.objects_merged = objects_->MergeDuplicates();
  }
  e.current_frame = c.current_frame;
  e.match_frame = c.match_frame;
  e.current_t_ns = c.current_t_ns;
  e.match_t_ns = c.match_t_ns;
  e.inliers = c.inliers;
  e.correction_m = c.correction_m;
  e.correction_deg = c.correction_deg;
  e.detect_ms = c.detect_ms;
  e.graph_ms = c.graph_ms;
  e.apply_ms = timer.ElapsedMs();
  spdlog::info(
      "{}: frame {} ↔ frame {}, {} inliers, moved {:.2f} m / {:.2f}°, {} points fused, {} "
      "objects merged ({:.0f} + {:.0f} + {:.0f} ms)",
      e.merge ? "map segments merged" : "loop closed", e.current_frame, e.match_frame, e.inliers,
      e.correction_m, e.correction_deg, e.points_fused, e.objects_merged, e.detect_ms, e.graph_ms,
      e.apply_ms);
  {
    std::lock_guard lock(loop_mutex_);
    loops_.push_back(e);
  }
  // Step 5: the global BA over the corrected segment (a newer loop aborts a running one).
  if (global_ba_) {
    if (options_.mode == RunMode::kSync) {
      ApplyGlobalBa(global_ba_->Run(c.segment, global_ba_->generation()), rebase_tracker);
    } else {
      global_ba_->Request(c.segment);
    }
  }
}

std::vector<loop::LoopEvent> System::Loops() const {
  std::lock_guard lock(loop_mutex_);
  return loops_;
}

std::vector<loop::GlobalBaStats> System::GlobalBas() const {
  std::lock_guard lock(loop_mutex_);
  return global_bas_;
}

std::vector<FrameRecord> System::Frames() const {
  std::lock_guard lock(results_mutex_);
  std::vector<FrameRecord> out;
  out.reserve(results_.size());
  for (const tracking::TrackResult& r : results_) {
    FrameRecord rec{r, r.T_world_cam};
    if (rec.has_pose() && r.reference != map::kNoId) {
      if (auto T_world_ref = map_.ResolvePose(r.reference))
        rec.T_world_cam = *T_world_ref * r.T_ref_cam;
    }
    out.push_back(std::move(rec));
  }
  return out;
}

SystemStats System::Stats() const {
  SystemStats s;
  s.frames_received = frames_received_;
  s.frames_dropped = frames_dropped_.load();
  std::lock_guard lock(results_mutex_);
  for (const tracking::TrackResult& r : results_) {
    switch (r.state) {
      case tracking::TrackingState::kOk:
      case tracking::TrackingState::kNewSegment:
        ++s.frames_tracked;
        s.segments = std::max(s.segments, r.segment + 1);
        break;
      case tracking::TrackingState::kLost:
        ++s.frames_lost;
        break;
      case tracking::TrackingState::kNotInitialised:
        ++s.frames_not_initialised;
        break;
    }
  }
  s.keyframes = map_.num_keyframes();
  s.keyframes_inserted = map_.keyframes_inserted();
  s.map_points = map_.num_points();
  s.map_segments = map_.num_segments();
  return s;
}

}  // namespace dspslam::system
