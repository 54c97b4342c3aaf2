#include "system/system.h"

#include <algorithm>
#include <stdexcept>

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
}

static map::MapOptions MapOptionsFor(const SystemOptions& o) {
  map::MapOptions m;
  m.scale_factor = o.tracking.orb.scale_factor;
  m.num_levels = o.tracking.orb.num_levels;
  return m;
}

System::System(std::shared_ptr<const camera::CameraModel> camera,
               std::optional<lidar::LidarOptions> lidar, const SystemOptions& options)
    : options_(options),
      map_(MapOptionsFor(options)),
      tracker_(camera, std::move(lidar), options.tracking, &map_),
      mapper_(camera, options.mapping, &map_),
      queue_(options.input_queue_capacity) {
  options_.Check();
  if (options_.objects && options_.objects->enabled) {
    if (!lidar) throw std::invalid_argument("System: objects need a LiDAR (the 3D detector)");
    objects::FrontEndOptions fe = options_.front_end;
    if (options_.mode == RunMode::kSync) fe.pool.workers = 0;  // deterministic: inline (SR)
    objects_ = std::make_unique<objects::ObjectFrontEnd>(camera, lidar->T_cam_lidar,
                                                         *options_.objects, fe, &map_);
    mapper_.SetObjectFrontEnd(objects_.get());
  }
  mapper_.SetFrameCounter([this] { return frames_done_.load(); });
}

objects::FrontEndStats System::ObjectStats() const {
  return objects_ ? objects_->stats() : objects::FrontEndStats{};
}

System::~System() { Stop(); }

void System::Start() {
  if (options_.mode == RunMode::kSync || thread_.joinable()) return;
  mapper_.Start();
  thread_ = std::thread([this] { Run(); });
}

void System::AddScan(lidar::LidarScan scan) {
  if (options_.mode == RunMode::kSync) {
    Handle(std::move(scan));
  } else {
    queue_.Push(std::move(scan));
  }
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
  queue_.Push(std::move(event));
  return true;
}

void System::Run() {
  while (std::optional<Event> event = queue_.Pop()) Handle(std::move(*event));
}

void System::Handle(Event event) {
  if (auto* scan = std::get_if<lidar::LidarScan>(&event)) {
    tracker_.AddScan(std::move(*scan));
    return;
  }
  auto& fe = std::get<FrameEvent>(event);
  if (options_.mode != RunMode::kSync) --frames_waiting_;
  const bool sync = options_.mode == RunMode::kSync;
  tracking::TrackResult r = tracker_.Track(fe.frame, sync || mapper_.idle());
  if (r.new_keyframe != map::kNoId) {
    mapping::KeyframeJob job{r.new_keyframe, std::move(r.keyframe_points), std::move(fe.detections),
                             frames_done_.load() + 1};
    if (sync) {
      mapper_.ProcessKeyframe(job);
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
  queue_.Close();
  if (thread_.joinable()) thread_.join();
  mapper_.Stop();
  if (objects_) objects_->Finish();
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
  return s;
}

}  // namespace dspslam::system
