#include "sim/simulator.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <thread>

#include "core/error.h"
#include "io/file_names.h"
#include "io/sequence_writer.h"
#include "io/trajectory_io.h"
#include "sim/ground_truth.h"
#include "sim/random.h"

namespace dspslam::sim {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

std::string Numbered(int index, const char* ext) { return io::NumberedFileName(index, ext); }

/// Runs tasks one after the other on a background thread, in the order they were pushed
/// (file output overlaps with rendering; the order, hence the output, stays deterministic).
class OutputQueue {
 public:
  explicit OutputQueue(size_t capacity) : capacity_(capacity), thread_([this] { Loop(); }) {}
  ~OutputQueue() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    cv_.notify_all();
    thread_.join();
  }
  OutputQueue(const OutputQueue&) = delete;
  OutputQueue& operator=(const OutputQueue&) = delete;

  /// Blocks while the queue is full; rethrows an error of an earlier task.
  void Push(std::function<void()> task) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [&] { return tasks_.size() < capacity_ || error_; });
    if (error_) std::rethrow_exception(error_);
    tasks_.push_back(std::move(task));
    cv_.notify_all();
  }
  /// Waits until every task ran; rethrows the first error.
  void Drain() {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait(lock, [&] { return (tasks_.empty() && !busy_) || error_; });
    if (error_) std::rethrow_exception(error_);
  }

 private:
  void Loop() {
    std::unique_lock<std::mutex> lock(mutex_);
    for (;;) {
      cv_.wait(lock, [&] { return !tasks_.empty() || closed_; });
      if (tasks_.empty()) return;
      std::function<void()> task = std::move(tasks_.front());
      tasks_.pop_front();
      busy_ = true;
      cv_.notify_all();
      lock.unlock();
      std::exception_ptr error;
      try {
        if (!error_) task();
      } catch (...) {
        error = std::current_exception();
      }
      lock.lock();
      busy_ = false;
      if (error && !error_) error_ = error;
      cv_.notify_all();
    }
  }

  size_t capacity_;
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<std::function<void()>> tasks_;
  bool busy_ = false;
  bool closed_ = false;
  std::exception_ptr error_;
  std::thread thread_;
};

}  // namespace

Simulator::Simulator(SimOptions options) : options_(std::move(options)) {
  const auto t0 = Clock::now();
  options_.Check();
  threads_ = options_.threads > 0
                 ? options_.threads
                 : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  const uint64_t seed = options_.seed;
  world_ = std::make_unique<World>(options_.city, Hash(seed, 1));
  route_ = std::make_unique<Route>(*world_, options_.route, Hash(seed, 2));
  const double route_time = route_->duration();
  duration_ = options_.duration_s > 0 ? options_.duration_s : route_time;
  if (duration_ > route_time + 1e-9) {
    throw std::invalid_argument(
        fmt::format("sim option duration_s = {:g}: expected at most {:.2f} s, the time the route "
                    "(route.nodes = \"{}\") takes; add intersections or shorten duration_s",
                    options_.duration_s, route_time, FormatNodes(options_.route.nodes)));
  }
  camera_ = camera::MakeCamera(options_.camera);
  T_body_cam_ = BodyFromCamera(options_.rig);
  T_body_lidar_ = BodyFromLidar(options_.rig);

  const double fps = options_.camera.fps;
  for (int k = 0;; ++k) {
    const double t = k / fps;
    if (t >= duration_ - 1e-9 && k > 0) break;
    frame_times_.push_back(t);
  }
  // Dropped frames never reach the sequence (the first one always does).
  if (options_.errors.frame_drop > 0) {
    std::vector<double> kept;
    for (size_t k = 0; k < frame_times_.size(); ++k) {
      if (k == 0 || ToUnit(Hash(seed, 0xd40f, k)) >= options_.errors.frame_drop) {
        kept.push_back(frame_times_[k]);
      }
    }
    frame_times_ = std::move(kept);
  }
  // Written stamps: true time plus jitter, clamped so that the frames stay in order.
  const double jitter = std::min(options_.errors.timestamp_jitter_s, 0.4 / (3.0 * fps));
  // Auto-exposure: the gain steps up or down by auto_exposure_step at random times (a Poisson
  // process with mean period auto_exposure_period_s), staying within [0.5, 2].
  const RenderOptions& ro = options_.render;
  double gain = 1.0, next_step = 0.0;
  uint64_t steps = 0;
  auto draw_step = [&] {
    next_step += -ro.auto_exposure_period_s * std::log(1.0 - ToUnit(Hash(seed, 0xae01, steps)));
  };
  draw_step();
  for (size_t k = 0; k < frame_times_.size(); ++k) {
    const double t = frame_times_[k];
    const double j = jitter * std::clamp(HashNormal(Hash(seed, 0x717e, k)), -3.0, 3.0);
    frame_stamps_ns_.push_back(TimeNs(t + j));
    while (ro.auto_exposure_step > 0 && t >= next_step) {
      const bool up = (Hash(seed, 0xae02, steps) & 1) != 0;
      gain = std::clamp(
          gain * (up ? 1.0 + ro.auto_exposure_step : 1.0 / (1.0 + ro.auto_exposure_step)), 0.5,
          2.0);
      ++steps;
      draw_step();
    }
    frame_gains_.push_back(static_cast<float>(gain));
  }
  if (options_.lidar.enabled) {
    for (int j = 0;; ++j) {
      const double t = options_.lidar.start_delay_s + j / options_.lidar.rate_hz;
      if (t > duration_) break;
      if (t >= 0.0) scan_times_.push_back(t);
    }
  }

  objects_ = PlaceObjects(*world_, *route_, duration_, options_.objects, Hash(seed, 3));
  if (objects_.size() > 65535) throw std::invalid_argument("sim: more than 65535 objects");
  BuildObjectMeshes(&objects_, options_.objects, threads_);
  std::vector<const shape::Mesh*> meshes;
  for (const SimObject& o : objects_) meshes.push_back(&o.mesh);
  scene_ = std::make_unique<RayScene>(world_->mesh(), meshes);
  renderer_ = std::make_unique<Renderer>(camera_, options_.render, *world_, objects_, *scene_);
  if (options_.lidar.enabled) {
    lidar_ = std::make_unique<LidarSimulator>(options_.lidar, *world_, objects_, scene_.get(),
                                              *route_, T_body_lidar_, Hash(seed, 4));
  }
  setup_s_ = Seconds(t0, Clock::now());
  size_t triangles = world_->mesh().triangles.size();
  for (const SimObject& o : objects_) triangles += o.mesh.triangles.size();
  spdlog::info(
      "sim: preset {} seed {}: {} objects, {} triangles, {} frames, {} scans, set up in {:.2f} s",
      options_.preset, options_.seed, objects_.size(), triangles, frame_times_.size(),
      scan_times_.size(), setup_s_);
}

Simulator::~Simulator() = default;

int64_t Simulator::TimeNs(double t) const {
  return options_.start_time_ns + static_cast<int64_t>(std::llround(t * 1e9));
}

double Simulator::RouteTime(int64_t t_ns) const {
  return static_cast<double>(t_ns - options_.start_time_ns) * 1e-9;
}

std::vector<geometry::SE3> Simulator::ObjectPoses(double t) const {
  std::vector<geometry::SE3> poses;
  poses.reserve(objects_.size());
  for (const SimObject& o : objects_) poses.push_back(o.PoseAt(t));
  return poses;
}

io::Settings Simulator::settings() const {
  io::Settings s;
  s.camera = options_.camera;
  // The calibration as a calibration procedure would have left it: off by the errors.* options
  // in directions drawn from the seed.
  const RigErrorOptions& e = options_.errors;
  const uint64_t seed = options_.seed;
  auto sign = [&](uint64_t k) { return (Hash(seed, 0xca1b, k) & 1) ? 1.0 : -1.0; };
  s.camera.fx *= 1.0 + sign(1) * e.intrinsics_error;
  s.camera.fy *= 1.0 + sign(2) * e.intrinsics_error;
  s.camera.cx += sign(3) * e.principal_point_error_px;
  s.camera.cy += sign(4) * e.principal_point_error_px;
  s.camera.distortion[0] += sign(5) * e.distortion_error;
  if (options_.lidar.enabled) {
    lidar::LidarOptions l;
    auto direction = [&](uint64_t k) {
      return geometry::Vec3(HashNormal(Hash(seed, 0xe871, k, 0)),
                            HashNormal(Hash(seed, 0xe871, k, 1)),
                            HashNormal(Hash(seed, 0xe871, k, 2)))
          .normalized();
    };
    const double angle = e.extrinsic_rotation_deg * 3.14159265358979323846 / 180.0;
    const geometry::SE3 err(Eigen::AngleAxisd(angle, direction(2)).toRotationMatrix(),
                            e.extrinsic_translation_m * direction(1));
    l.T_cam_lidar = err * T_cam_lidar();
    l.time_offset_s = 0.0;
    l.rate_hz = options_.lidar.rate_hz;
    l.min_range = options_.lidar.min_range;
    l.max_range = options_.lidar.max_range;
    s.lidar = l;
  }
  return s;
}

RenderedFrame Simulator::RenderFrame(int index, bool want_depth) {
  RenderedFrame f;
  RenderFrame(index, want_depth, &f);
  return f;
}

void Simulator::RenderFrame(int index, bool want_depth, RenderedFrame* out) {
  const double t = frame_times_.at(index);
  const std::vector<geometry::SE3> poses = ObjectPoses(t);
  Exposure exposure;
  exposure.T_world_cam_first_row = exposure.T_world_cam_last_row = CameraPose(t);
  exposure.gain = frame_gains_.at(index);
  const double readout = options_.render.rolling_shutter_s;
  if (readout > 0) {
    // The frame's time is its middle row's; the rows are read from t - readout / 2 on.
    exposure.rolling = true;
    exposure.T_world_cam_first_row = CameraPose(t - 0.5 * readout);
    exposure.T_world_cam_last_row = CameraPose(t + 0.5 * readout);
    scene_->SetPoses(ObjectPoses(t - 0.5 * readout), ObjectPoses(t + 0.5 * readout));
  } else {
    scene_->SetPoses(poses);
  }
  if (const double e = options_.render.exposure_time_s; e > 0) {
    const geometry::SE3 T_cam_world_mid = CameraPose(t).Inverse();
    exposure.T_mid_open = T_cam_world_mid * CameraPose(t - 0.5 * e);
    exposure.T_mid_close = T_cam_world_mid * CameraPose(t + 0.5 * e);
    exposure.T_world_obj_open = ObjectPoses(t - 0.5 * e);
    exposure.T_world_obj_close = ObjectPoses(t + 0.5 * e);
  }
  renderer_->Render(exposure, poses, Hash(options_.seed, 0xf7a3e, static_cast<uint64_t>(index)),
                    threads_, want_depth, out);
}

lidar::LidarScan Simulator::SimulateScan(int index, std::vector<uint16_t>* labels) {
  if (!lidar_) throw std::logic_error("Simulator::SimulateScan: LiDAR disabled");
  const double t = scan_times_.at(index);
  lidar::LidarScan scan = lidar_->Sweep(t, static_cast<uint64_t>(index), threads_, labels);
  scan.t_ns = TimeNs(t + options_.errors.lidar_time_offset_s);
  scan.index = index;
  return scan;
}

SimSummary Simulator::Run(const fs::path& out, const ProgressCallback& progress) {
  const auto t0 = Clock::now();
  io::SequenceWriterOptions wopt;
  wopt.name = options_.preset;
  wopt.overwrite = options_.output.overwrite;
  wopt.jpeg_quality = options_.output.jpeg_quality;
  wopt.compact_scans = options_.output.compact_scans;
  io::SequenceWriter writer(out, settings(), wopt);
  const fs::path root = writer.partial_path();
  const OutputOptions& oo = options_.output;
  std::error_code ec;
  fs::create_directories(root / "groundtruth", ec);
  if (oo.masks) fs::create_directories(root / "groundtruth" / "masks", ec);
  if (oo.meshes) fs::create_directories(root / "groundtruth" / "meshes", ec);
  if (oo.lidar_labels && lidar_) fs::create_directories(root / "groundtruth" / "lidar_labels", ec);
  if (oo.detections) {
    fs::create_directories(root / "detections" / "2d", ec);
    if (lidar_) fs::create_directories(root / "detections" / "3d", ec);
    if (lidar_) fs::create_directories(root / "groundtruth" / "boxes_3d", ec);
  }
  if (ec) core::ThrowInputError(root.string(), "cannot create folders: " + ec.message());

  if (oo.meshes) {
    for (const SimObject& o : objects_) {
      shape::WritePly(o.mesh, root / "groundtruth" / "meshes" / (std::to_string(o.id) + ".ply"));
    }
  }

  const int max_id = objects_.empty() ? 0 : objects_.back().id;
  std::vector<ObjectStats> stats(objects_.size());
  const double path_end = duration_;
  for (size_t k = 0; k < objects_.size(); ++k) {
    const SimObject& o = objects_[k];
    if (!o.motion.moving) {
      stats[k].min_distance =
          route_->DistanceToPath(o.T_world_obj.translation().head<2>(), path_end);
    }
  }

  io::Trajectory cam_traj, lidar_traj;
  std::vector<int64_t> sample_ns;
  std::vector<double> sample_t;
  SimProgress prog;
  prog.frames_total = static_cast<int>(frame_times_.size());
  prog.scans_total = static_cast<int>(scan_times_.size());
  size_t fi = 0, si = 0;
  // Frame buffers in rotation: with at most 2 queued and 1 running output task, the frame
  // rendered 4 frames ago is always written already.
  std::vector<std::shared_ptr<RenderedFrame>> pool(4);
  for (auto& p : pool) p = std::make_shared<RenderedFrame>();
  {
    OutputQueue queue(2);
    while (fi < frame_times_.size() || si < scan_times_.size()) {
      const bool frame = si >= scan_times_.size() ||
                         (fi < frame_times_.size() && frame_times_[fi] <= scan_times_[si]);
      if (frame) {
        const int index = static_cast<int>(fi);
        const double t = frame_times_[fi++];
        const int64_t t_ns = FrameStampNs(index);
        const std::shared_ptr<RenderedFrame>& f = pool[index % pool.size()];
        RenderFrame(index, false, f.get());
        const geometry::SE3 T_world_cam = CameraPose(t);
        queue.Push([&, f, index, t, t_ns, T_world_cam] {
          writer.AddFrame(t_ns, f->image);
          if (oo.masks)
            WriteMask(root / "groundtruth" / "masks" / Numbered(index, ".png"), f->mask);
          const MaskStats ms = ComputeMaskStats(f->mask, max_id);
          for (size_t k = 0; k < objects_.size(); ++k) {
            const int64_t a = ms.area[objects_[k].id];
            if (a >= options_.detector.min_mask_pixels) ++stats[k].frames_visible;
            stats[k].max_pixels = std::max(stats[k].max_pixels, a);
          }
          if (oo.detections) {
            const auto dets = Detect2D(f->mask, ms, objects_, options_.detector,
                                       Hash(options_.seed, 0xde7, static_cast<uint64_t>(index)));
            WriteDetections2D(root / "detections" / "2d" / Numbered(index, ".json"), index, t_ns,
                              f->mask.cols, f->mask.rows, dets);
          }
          cam_traj.push_back({t_ns, T_world_cam});
          sample_ns.push_back(t_ns);
          sample_t.push_back(t);
          ++prog.frames_done;
          if (progress) {
            prog.elapsed_s = Seconds(t0, Clock::now());
            progress(prog);
          }
        });
      } else {
        const int index = static_cast<int>(si);
        const double t = scan_times_[si++];
        auto labels = std::make_shared<std::vector<uint16_t>>();
        auto scan = std::make_shared<lidar::LidarScan>(SimulateScan(index, labels.get()));
        const geometry::SE3 T_world_lidar = LidarPose(t);
        std::vector<geometry::SE3> T_lidar_obj;
        if (oo.detections) {
          const geometry::SE3 T_lidar_world = T_world_lidar.Inverse();
          for (const SimObject& o : objects_) T_lidar_obj.push_back(T_lidar_world * o.PoseAt(t));
        }
        queue.Push([&, scan, labels, index, t, T_world_lidar, T_lidar_obj] {
          writer.AddScan(*scan);
          if (oo.lidar_labels) {
            WriteLabels(root / "groundtruth" / "lidar_labels" / Numbered(index, ".bin"), *labels);
          }
          std::vector<int> count(max_id + 1, 0);
          for (uint16_t l : *labels) ++count[l];
          for (size_t k = 0; k < objects_.size(); ++k) {
            const int c = count[objects_[k].id];
            if (c > 0) ++stats[k].scans_with_points;
            stats[k].max_points = std::max(stats[k].max_points, c);
          }
          if (oo.detections) {
            const auto dets = Detect3D(*labels, objects_, T_lidar_obj, options_.detector,
                                       Hash(options_.seed, 0xde8, static_cast<uint64_t>(index)));
            WriteDetections3D(root / "detections" / "3d" / Numbered(index, ".json"), index,
                              scan->t_ns, dets);
            // The true boxes of the objects the scan sees (as many points as the simulated
            // detector needs, no noise, no misses): what `dspslam eval detections` scores.
            DetectorOptions truth;
            truth.min_points_3d = options_.detector.min_points_3d;
            truth.score_noise = 0.0;
            WriteDetections3D(root / "groundtruth" / "boxes_3d" / Numbered(index, ".json"), index,
                              scan->t_ns, Detect3D(*labels, objects_, T_lidar_obj, truth, 0));
          }
          lidar_traj.push_back({scan->t_ns, T_world_lidar});
          sample_ns.push_back(scan->t_ns);
          sample_t.push_back(t);
          ++prog.scans_done;
          if (progress) {
            prog.elapsed_s = Seconds(t0, Clock::now());
            progress(prog);
          }
        });
      }
    }
    queue.Drain();
  }

  // Moving objects: closest approach over the recording.
  for (size_t k = 0; k < objects_.size(); ++k) {
    const SimObject& o = objects_[k];
    if (!o.motion.moving) continue;
    for (size_t i = 0; i < sample_t.size(); i += 5) {
      stats[k].min_distance =
          std::min(stats[k].min_distance,
                   route_->DistanceToPath(o.PoseAt(sample_t[i]).translation().head<2>(), path_end));
    }
  }
  // Sample times in time order for the trajectories of moving objects.
  std::vector<size_t> order(sample_ns.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return sample_ns[a] < sample_ns[b]; });
  std::vector<int64_t> ns_sorted;
  std::vector<double> t_sorted;
  for (size_t i : order) {
    if (!ns_sorted.empty() && ns_sorted.back() == sample_ns[i]) continue;
    ns_sorted.push_back(sample_ns[i]);
    t_sorted.push_back(sample_t[i]);
  }
  WriteObjectsJson(root / "groundtruth" / "objects.json", objects_, stats, ns_sorted, t_sorted,
                   options_.start_time_ns);
  if (!lidar_traj.empty())
    io::WriteTrajectoryTum(lidar_traj, root / "groundtruth" / "lidar_poses_tum.txt");
  writer.SetGroundTruth(cam_traj);
  writer.Finish();

  SimSummary s;
  s.path = out;
  s.frames = static_cast<int>(frame_times_.size());
  s.scans = static_cast<int>(scan_times_.size());
  s.objects = static_cast<int>(objects_.size());
  s.setup_s = setup_s_;
  s.run_s = Seconds(t0, Clock::now());
  s.frames_per_s = s.run_s > 0 ? s.frames / s.run_s : 0.0;
  s.route_length_m = route_->DistanceAt(duration_);
  s.min_points_near = -1;
  for (size_t k = 0; k < objects_.size(); ++k) {
    if (stats[k].frames_visible > 0) ++s.objects_seen;
    if (stats[k].min_distance <= 30.0) {
      ++s.objects_near;
      if (s.min_points_near < 0 || stats[k].max_points < s.min_points_near)
        s.min_points_near = stats[k].max_points;
    }
  }
  if (s.min_points_near < 0) s.min_points_near = 0;
  spdlog::info(
      "sim: wrote {} ({} frames, {} scans, {} objects, {} seen) in {:.2f} s: {:.1f} frames/s",
      out.string(), s.frames, s.scans, s.objects, s.objects_seen, s.run_s, s.frames_per_s);
  return s;
}

}  // namespace dspslam::sim
