#include "runner/run_sequence.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <deque>
#include <set>
#include <thread>

#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/files.h"
#include "core/timing.h"
#include "detect/instance_segmenter.h"
#include "io/coco_rle.h"
#include "io/detection_files.h"
#include "io/file_names.h"
#include "io/glb_writer.h"
#include "io/map_file.h"
#include "io/trajectory_io.h"
#include "shape/mesh.h"

namespace dspslam::runner {

io::Settings ResolveSettings(const io::Sequence& sequence,
                             const std::filesystem::path& settings_file) {
  if (settings_file.empty()) return sequence.info().settings;
  io::Settings s = io::ReadSettings(settings_file);
  const camera::CameraOptions& seq_cam = sequence.info().settings.camera;
  if (s.camera.width != seq_cam.width || s.camera.height != seq_cam.height) {
    core::ThrowInputError(settings_file.string() + ": Camera.width/height",
                          std::to_string(s.camera.width) + "x" + std::to_string(s.camera.height) +
                              " but the sequence's images are " + std::to_string(seq_cam.width) +
                              "x" + std::to_string(seq_cam.height));
  }
  if (!s.lidar) s.lidar = sequence.info().settings.lidar;
  return s;
}

cv::Mat LoadMovableMask(const std::filesystem::path& file, const std::vector<std::string>& classes,
                        int width, int height) {
  if (!std::filesystem::exists(file)) return {};
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(core::ReadFileToString(file));
  } catch (const nlohmann::json::exception& e) {
    core::ThrowInputError(file.string(), std::string("not valid JSON: ") + e.what());
  }
  cv::Mat mask(height, width, CV_8U, cv::Scalar(0));
  if (!j.contains("detections") || !j["detections"].is_array()) {
    core::ThrowInputError(file.string() + ": detections", "expected an array");
  }
  for (const nlohmann::json& d : j["detections"]) {
    const std::string cls = d.value("class", "");
    if (std::find(classes.begin(), classes.end(), cls) == classes.end()) continue;
    if (!d.contains("mask")) continue;
    const nlohmann::json& m = d["mask"];
    if (!m.contains("size") || !m.contains("counts") || !m["counts"].is_string()) {
      core::ThrowInputError(file.string() + ": mask",
                            "expected {\"size\": [h, w], \"counts\": \"...\"}");
    }
    const int h = m["size"][0].get<int>(), w = m["size"][1].get<int>();
    if (h != height || w != width) {
      core::ThrowInputError(file.string() + ": mask.size",
                            "[" + std::to_string(h) + ", " + std::to_string(w) +
                                "] differs from the image size [" + std::to_string(height) + ", " +
                                std::to_string(width) + "]");
    }
    const std::optional<io::Rle> rle = io::RleFromString(m["counts"].get<std::string>(), h, w);
    if (!rle) core::ThrowInputError(file.string() + ": mask.counts", "malformed COCO RLE");
    mask.setTo(255, io::DecodeRle(*rle));
  }
  return mask;
}

namespace {

/// The union of the masks of the movable classes (the segmenter gives every instance a mask).
cv::Mat MovableMaskOf(const std::vector<detect::Detection2D>& detections,
                      const std::vector<std::string>& classes, cv::Size size) {
  cv::Mat mask(size, CV_8U, cv::Scalar(0));
  for (const detect::Detection2D& d : detections) {
    if (std::find(classes.begin(), classes.end(), d.cls) == classes.end()) continue;
    if (!d.mask.empty()) mask.setTo(255, d.mask);
  }
  return mask;
}

/// The segmenter when a model is given and something needs it: the object front end without
/// detection files, or the movable masks without mask files.
std::optional<detect::InstanceSegmenter> MakeSegmenter(const RunOptions& options) {
  const bool objects = options.system.objects && options.system.objects->enabled;
  const bool needed =
      (objects && options.detections_dir.empty()) || options.movable_masks_dir.empty();
  if (options.segmenter_model.empty() || !needed) return std::nullopt;
  detect::InstanceSegmenterOptions so;
  so.model = options.segmenter_model;
  if (!options.segmenter_class_names.empty()) so.class_names = options.segmenter_class_names;
  return std::make_optional<detect::InstanceSegmenter>(std::move(so));
}

}  // namespace

RunOutput RunSequence(io::Sequence& sequence, const io::Settings& settings,
                      const RunOptions& options) {
  std::optional<detect::InstanceSegmenter> segmenter = MakeSegmenter(options);
  system::SystemOptions so = options.system;
  so.tracking.orb = settings.orb;
  so.mapping.scale_factor = settings.orb.scale_factor;
  std::shared_ptr<const camera::CameraModel> camera = camera::MakeCamera(settings.camera);
  std::optional<map::MapContents> initial;
  if (!options.load_map.empty()) initial = io::ReadMapFile(options.load_map);
  system::System sys(camera, settings.lidar, so, std::move(initial));

  const int total = options.max_frames >= 0
                        ? std::min(options.max_frames, sequence.info().num_frames())
                        : sequence.info().num_frames();
  RunOutput out;
  out.mode = system::ToString(so.mode);
  // Detections of classes the settings do not know are ignored by the object layer: count them,
  // so that a detector's "van" or "Car" is reported instead of silently missing from the map.
  std::set<std::string> known;
  if (so.objects) {
    for (const objects::ClassOptions& c : so.objects->classes) known.insert(c.name);
  }
  auto count_unknown = [&](const auto& detections) {
    if (!so.objects) return;
    for (const auto& d : detections) {
      if (!known.count(d.cls)) ++out.unknown_classes[d.cls];
    }
  };
  sequence.Rewind();
  const int64_t lidar_offset_ns =
      settings.lidar ? std::llround(settings.lidar->time_offset_s * 1e9) : 0;
  const bool realtime = so.mode == system::RunMode::kRealtime;
  std::chrono::steady_clock::time_point wall_start;  // set when playback starts
  std::optional<int64_t> t_first;
  // Realtime playback: each event is handed over at its sensor time (scaled by the speed).
  auto wait_until = [&](int64_t t_ns) {
    if (!realtime) return;
    if (!t_first) t_first = t_ns;
    const auto due =
        wall_start +
        std::chrono::nanoseconds(static_cast<int64_t>((t_ns - *t_first) / options.realtime_speed));
    std::this_thread::sleep_until(due);
  };
  // Preloading: the events up to the last frame fed and the scans up to the next frame.
  std::deque<io::SensorEvent> preloaded;
  if (options.preload) {
    int frames = 0;
    size_t bytes = 0;
    core::Timer timer;
    while (std::optional<io::SensorEvent> event = sequence.Next()) {
      if (options.stop_requested && options.stop_requested()) break;  // fed nothing yet
      if (const auto* frame = std::get_if<io::CameraFrame>(&*event)) {
        if (frames == total) break;
        ++frames;
        bytes += frame->image.total() * frame->image.elemSize();
      }
      preloaded.push_back(std::move(*event));
    }
    spdlog::info("preloaded {} frames ({:.0f} MB of images) and {} scans in {:.1f} s", frames,
                 bytes / 1e6, preloaded.size() - frames, timer.ElapsedMs() / 1e3);
  }
  auto next_event = [&]() -> std::optional<io::SensorEvent> {
    if (!options.preload) return sequence.Next();
    if (preloaded.empty()) return std::nullopt;
    io::SensorEvent event = std::move(preloaded.front());
    preloaded.pop_front();
    return event;
  };
  wall_start = std::chrono::steady_clock::now();
  sys.Start();
  int fed = 0;
  // A frame is handed over only after the scans that may cover its time: a scan stamped up to
  // half a sweep after the image can hold the points measured at the image time (a real sensor
  // delivers a sweep at its end, too). Everything else goes in stream order.
  const int64_t lookahead_ns = settings.lidar ? std::llround(0.5e9 / settings.lidar->rate_hz) : 0;
  std::optional<io::CameraFrame> pending;
  auto hand_over_frame = [&] {
    tracking::FrameInput input;
    input.index = pending->index;
    input.t_ns = pending->t_ns;
    input.image = std::move(pending->image);
    if (input.index >= options.blank_first &&
        input.index < options.blank_first + options.blank_count) {
      input.image = cv::Mat::zeros(input.image.size(), input.image.type());  // a covered lens
    }
    // Files win over the segmenter, for the front end and the movable masks alike.
    const std::vector<detect::Detection2D> segmented =
        segmenter ? segmenter->Detect(input.image) : std::vector<detect::Detection2D>{};
    std::vector<detect::Detection2D> detections;
    if (!options.detections_dir.empty()) {
      const std::string name = io::NumberedFileName(input.index, ".json");
      const std::filesystem::path file = options.detections_dir / name;
      if (std::filesystem::exists(file)) {
        detections = io::ReadDetections2D(file, input.image.cols, input.image.rows);
        count_unknown(detections);
      }
    } else {
      detections = segmented;
    }
    if (!options.movable_masks_dir.empty()) {
      const std::string name = io::NumberedFileName(input.index, ".json");
      input.movable_mask =
          LoadMovableMask(options.movable_masks_dir / name, options.movable_classes,
                          input.image.cols, input.image.rows);
    } else if (segmenter) {
      input.movable_mask = MovableMaskOf(segmented, options.movable_classes, input.image.size());
    }
    pending.reset();
    sys.AddFrame(std::move(input), std::move(detections));
    ++fed;
    if (options.progress && fed % 10 == 0) {
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
      options.progress(sys.frames_done(), total, s);
    }
  };
  while (fed < total) {
    if (options.stop_requested && options.stop_requested()) {
      out.interrupted = true;
      break;
    }
    std::optional<io::SensorEvent> event = next_event();
    if (!event) break;
    if (auto* scan = std::get_if<lidar::LidarScan>(&*event)) {
      const int64_t t_scan = scan->t_ns + lidar_offset_ns;
      if (pending && t_scan > pending->t_ns + lookahead_ns) hand_over_frame();
      wait_until(t_scan);
      std::optional<std::vector<detect::Detection3D>> boxes;
      if (!options.detections_3d_dir.empty()) {
        const std::string name = io::NumberedFileName(scan->index, ".json");
        const std::filesystem::path file = options.detections_3d_dir / name;
        boxes = std::filesystem::exists(file) ? io::ReadDetections3D(file)
                                              : std::vector<detect::Detection3D>{};
        count_unknown(*boxes);
      }
      sys.AddScan(std::move(*scan), std::move(boxes));
      continue;
    }
    if (pending) hand_over_frame();
    if (fed >= total) break;
    pending = std::move(std::get<io::CameraFrame>(*event));
    wait_until(pending->t_ns);
  }
  if (pending && fed < total && !out.interrupted) hand_over_frame();
  sys.Stop();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  if (options.progress) options.progress(sys.frames_done(), total, out.wall_s);
  out.frames_total = fed;
  out.frames = sys.Frames();
  out.stats = sys.Stats();
  out.mapping = sys.MappingTimes();
  out.keyframes = sys.map().Keyframes();
  out.points = sys.map().Points();
  out.objects = sys.map().Objects();
  out.object_stats = sys.ObjectStats();
  out.loops = sys.Loops();
  out.global_bas = sys.GlobalBas();
  for (const auto& [cls, n] : out.unknown_classes) {
    std::string names;
    for (const std::string& k : known) names += (names.empty() ? "" : ", ") + k;
    spdlog::warn(
        "{} detections of class '{}' ignored: not a class of the settings ({}; "
        "docs/objects.md says how to add one)",
        n, cls, names);
  }
  if (!options.save_map.empty()) io::WriteMapFile(options.save_map, sys.map().Contents());
  return out;
}

io::Trajectory TrackedTrajectory(const RunOutput& out) {
  io::Trajectory t;
  for (const system::FrameRecord& f : out.frames) {
    if (f.has_pose()) t.push_back({f.track.t_ns, f.T_world_cam});
  }
  return t;
}

io::Trajectory PerFrameTrajectory(const RunOutput& out) {
  std::vector<const system::FrameRecord*> by_index(static_cast<std::size_t>(out.frames_total));
  for (const system::FrameRecord& f : out.frames) {
    const int i = f.track.frame_index;
    if (i >= 0 && i < out.frames_total) by_index[static_cast<std::size_t>(i)] = &f;
  }
  const auto first = std::find_if(by_index.begin(), by_index.end(),
                                  [](const system::FrameRecord* f) { return f && f->has_pose(); });
  if (first == by_index.end()) return {};
  io::Trajectory t;
  const system::FrameRecord* last = *first;
  for (const system::FrameRecord* f : by_index) {
    if (f && f->has_pose()) last = f;
    // A dropped frame has no record, hence no time: 1 ns after the previous one.
    const int64_t t_ns = f ? f->track.t_ns : (t.empty() ? last->track.t_ns : t.back().t_ns + 1);
    t.push_back({t_ns, last->T_world_cam});
  }
  return t;
}

namespace {

nlohmann::ordered_json SummaryJson(const std::vector<double>& values) {
  const core::Summary s = core::Summarize(values);
  return {{"count", s.count},   {"mean", s.mean}, {"std", s.stddev},
          {"median", s.median}, {"p95", s.p95},   {"max", s.max}};
}

nlohmann::ordered_json StatsJson(const RunOutput& out) {
  using nlohmann::ordered_json;
  std::vector<double> orb, depth, motion, local, kf, total;
  int lost = 0, new_segments = 0;
  for (const system::FrameRecord& f : out.frames) {
    const tracking::StageTimes& t = f.track.times;
    orb.push_back(t.orb_ms);
    depth.push_back(t.depth_ms);
    motion.push_back(t.motion_ms);
    local.push_back(t.local_map_ms);
    kf.push_back(t.keyframe_ms);
    total.push_back(t.total_ms);
    if (f.track.state == tracking::TrackingState::kLost) ++lost;
    if (f.track.state == tracking::TrackingState::kNewSegment) ++new_segments;
  }
  std::vector<double> m_cull, m_tri, m_ba, m_kcull, m_total;
  for (const mapping::MappingTimes& m : out.mapping) {
    m_cull.push_back(m.cull_points_ms);
    m_tri.push_back(m.triangulate_ms);
    m_ba.push_back(m.ba_ms);
    m_kcull.push_back(m.cull_keyframes_ms);
    m_total.push_back(m.total_ms);
  }
  const system::SystemStats& s = out.stats;
  ordered_json j;
  j["mode"] = out.mode;
  j["complete"] = !out.interrupted;  // false: stopped by SIGINT / SIGTERM, the frames it had
  if (!out.unknown_classes.empty()) j["unknown_detection_classes"] = out.unknown_classes;
  j["frames"] = {{"fed", out.frames_total},
                 {"dropped", s.frames_dropped},
                 {"tracked", s.frames_tracked},
                 {"lost", s.frames_lost},
                 {"not_initialised", s.frames_not_initialised},
                 {"new_segments", new_segments}};
  j["segments"] = s.segments;
  j["map_segments"] = s.map_segments;
  j["keyframes"] = {{"inserted", s.keyframes_inserted}, {"kept", s.keyframes}};
  j["map_points"] = s.map_points;
  j["loops_closed"] = out.loops.size();
  j["loops"] = ordered_json::array();
  for (const loop::LoopEvent& e : out.loops) {
    j["loops"].push_back({{"frame", e.current_frame},
                          {"match_frame", e.match_frame},
                          {"merge", e.merge},
                          {"t_s", static_cast<double>(e.current_t_ns) * 1e-9},
                          {"match_t_s", static_cast<double>(e.match_t_ns) * 1e-9},
                          {"inliers", e.inliers},
                          {"correction_m", e.correction_m},
                          {"correction_deg", e.correction_deg},
                          {"points_fused", e.points_fused},
                          {"objects_merged", e.objects_merged},
                          {"detect_ms", e.detect_ms},
                          {"graph_ms", e.graph_ms},
                          {"apply_ms", e.apply_ms}});
  }
  j["global_ba"] = ordered_json::array();
  for (const loop::GlobalBaStats& g : out.global_bas) {
    j["global_ba"].push_back({{"segment", g.segment},
                              {"keyframes", g.keyframes},
                              {"points", g.points},
                              {"observations", g.observations},
                              {"outliers", g.outliers},
                              {"aborted", g.aborted},
                              {"applied", g.applied},
                              {"converged", g.converged},
                              {"initial_cost", g.initial_cost},
                              {"final_cost", g.final_cost},
                              {"ms", g.ms},
                              {"apply_ms", g.apply_ms}});
  }
  j["wall_s"] = out.wall_s;
  j["fps"] = out.wall_s > 0 ? out.frames.size() / out.wall_s : 0.0;
  j["tracking_ms"] = {{"orb", SummaryJson(orb)},
                      {"depth", SummaryJson(depth)},
                      {"motion_model", SummaryJson(motion)},
                      {"local_map", SummaryJson(local)},
                      {"keyframe", SummaryJson(kf)},
                      {"total", SummaryJson(total)}};
  j["mapping_ms"] = {{"cull_points", SummaryJson(m_cull)},
                     {"triangulate", SummaryJson(m_tri)},
                     {"local_ba", SummaryJson(m_ba)},
                     {"cull_keyframes", SummaryJson(m_kcull)},
                     {"total", SummaryJson(m_total)}};
  ordered_json per_frame = ordered_json::array();
  for (const system::FrameRecord& f : out.frames) {
    per_frame.push_back({{"index", f.track.frame_index},
                         {"state", tracking::ToString(f.track.state)},
                         {"segment", f.track.segment},
                         {"features", f.track.num_features},
                         {"depth", f.track.num_depth},
                         {"inliers", f.track.num_inliers},
                         {"moving", f.track.num_moving},
                         {"in_moving_boxes", f.track.num_in_moving_boxes},
                         {"keyframe", f.track.new_keyframe != map::kNoId},
                         {"ms", f.track.times.total_ms}});
  }
  j["per_frame"] = std::move(per_frame);
  if (!out.objects.empty() || out.object_stats.keyframes > 0) {
    // The paper's efficiency columns (REFERENCE §1 "Efficiency table").
    const objects::FrontEndStats& o = out.object_stats;
    int reconstructed = 0;
    for (const map::MapObject& m : out.objects) reconstructed += m.reconstructed;
    std::vector<double> obj_ms, latency_frames;
    for (const mapping::MappingTimes& m : out.mapping) {
      obj_ms.push_back(m.objects_ms);
      latency_frames.push_back(m.latency_frames);
    }
    j["objects"] = {{"map_objects", out.objects.size()},
                    {"reconstructed", reconstructed},
                    {"keyframes", o.keyframes},
                    {"candidates", o.candidates},
                    {"associated", o.associated},
                    {"created", o.created},
                    {"culled", o.culled},
                    {"pairs_2d3d", o.pairs},
                    {"wrong_pairs_2d3d", o.wrong_pairs},
                    {"false_associations", o.false_associations},
                    {"reconstructions", o.reconstructions},
                    {"refinement_tasks", o.refinement_tasks},
                    {"keyframe_lidar_points", SummaryJson(o.keyframe_points)},
                    {"detection_ms", SummaryJson(o.detection_ms)},
                    {"object_latency_ms", SummaryJson(o.object_latency_ms)},
                    {"result_latency_ms", SummaryJson(o.result_latency_ms)},
                    {"task_latency_ms", SummaryJson(o.task_latency_ms)},
                    {"object_compute_ms", SummaryJson(o.object_compute_ms)},
                    {"mapper_objects_ms", SummaryJson(obj_ms)},
                    {"keyframe_ba_latency_frames", SummaryJson(latency_frames)}};
  }
  return j;
}

}  // namespace

void WriteRunOutputs(const RunOutput& out, const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  const io::Trajectory trajectory = TrackedTrajectory(out);
  io::WriteTrajectoryTum(trajectory, dir / "trajectory.tum");
  io::WriteTrajectoryKitti(PerFrameTrajectory(out), dir / "trajectory.kitti");
  io::Trajectory keyframes;
  for (const map::Keyframe& kf : out.keyframes) keyframes.push_back({kf.t_ns, kf.T_world_cam});
  io::WriteTrajectoryTum(keyframes, dir / "keyframes.tum");
  core::WriteFileAtomically(dir / "map_points.ply", [&](std::ostream& os) {
    os << "ply\nformat ascii 1.0\ncomment DSP-SLAM++ sparse map, world frame, metres\n"
       << "element vertex " << out.points.size() << "\nproperty float x\nproperty float y\n"
       << "property float z\nproperty int observations\nend_header\n";
    char line[96];
    for (const map::MapPoint& p : out.points) {
      std::snprintf(line, sizeof(line), "%.4f %.4f %.4f %d\n", p.p_world.x(), p.p_world.y(),
                    p.p_world.z(), static_cast<int>(p.observations.size()));
      os << line;
    }
  });
  io::WriteGlb(io::SceneFromMap(out.objects, out.keyframes, out.points, trajectory),
               dir / "map.glb");
  if (!out.objects.empty()) {
    nlohmann::ordered_json objects = nlohmann::ordered_json::array();
    for (const map::MapObject& o : out.objects) {
      const geometry::Mat4 T = o.T_world_obj.Matrix();
      nlohmann::ordered_json rows = nlohmann::ordered_json::array();
      for (int r = 0; r < 4; ++r) rows.push_back({T(r, 0), T(r, 1), T(r, 2), T(r, 3)});
      nlohmann::ordered_json obs = nlohmann::ordered_json::array();
      for (const map::ObjectObservation& ob : o.observations) {
        obs.push_back({{"keyframe", ob.keyframe},
                       {"frame", ob.frame_index},
                       {"points", ob.num_points},
                       {"mask", ob.has_mask}});
      }
      nlohmann::ordered_json e = {
          {"id", o.id},
          {"class", o.cls},
          {"state", o.reconstructed ? "reconstructed" : "placeholder"},
          {"T_world_obj", rows},
          {"scale", o.scale},
          {"dimensions", {o.dimensions.x(), o.dimensions.y(), o.dimensions.z()}},
          {"code", std::vector<float>(o.code.data(), o.code.data() + o.code.size())},
          {"observations", obs},
          {"moving", o.moving}};
      if (!o.mesh_faces.empty()) {
        const std::string name =
            "meshes/" + io::NumberedFileName(static_cast<std::int64_t>(o.id), ".ply");
        shape::Mesh mesh;
        mesh.vertices = o.mesh_vertices;
        mesh.triangles = o.mesh_faces;
        std::filesystem::create_directories(dir / "meshes");
        shape::WritePly(mesh, dir / name);
        e["mesh"] = name;
      }
      objects.push_back(std::move(e));
    }
    nlohmann::ordered_json doc = {
        {"format_version", 1},
        {"frame",
         "SLAM world = first tracked camera (x right, y down, z forward); object frames: "
         "DESIGN §5 (x forward, y left, z up); meshes in the metric object frame"},
        {"objects", std::move(objects)}};
    core::WriteFileAtomically(dir / "objects.json",
                              [&](std::ostream& os) { os << doc.dump(1) << "\n"; });
  }
  core::WriteFileAtomically(dir / "stats.json",
                            [&](std::ostream& os) { os << StatsJson(out).dump(2) << "\n"; });
}

}  // namespace dspslam::runner
