// End-to-end tests of the SLAM backbone through the same pipeline `dspslam run` uses: a
// simulated sequence (ground truth known) in sync, offline and realtime mode, and the real
// KITTI raw frames against an independent LiDAR-only estimate.
#include <gtest/gtest.h>

#include <opencv2/core.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>

#include "camera/camera_model.h"
#include "core/error.h"
#include "core/files.h"
#include "eval/lidar_odometry.h"
#include "eval/loop_metrics.h"
#include "eval/object_metrics.h"
#include "eval/trajectory_report.h"
#include "features/vocabulary.h"
#include "io/map_file.h"
#include "io/trajectory_io.h"
#include "runner/run_sequence.h"
#include "shape/decoder_training.h"
#include "shape/sdf_decoder.h"
#include "sim/ground_truth.h"
#include "sim/presets.h"
#include "sim/simulator.h"
#include "testing/test_support.h"

namespace dspslam {
namespace {

// Simulated sequences shared by the tests of this file (generation takes seconds): the tiny
// preset, and the first seconds of the demo (pinhole) and fisheye presets.
std::filesystem::path SimSequence(const std::string& preset, double duration_s = -1, int seed = 0,
                                  int realism = 0) {
  static testing::TempDir dir;
  static std::map<std::string, std::filesystem::path> made;
  if (seed == 0) seed = preset == "tiny" ? 7 : 1;
  const std::string key = preset + "_" + std::to_string(duration_s) + "_" + std::to_string(seed) +
                          "_r" + std::to_string(realism);
  if (auto it = made.find(key); it != made.end()) return it->second;
  sim::SimOptions o = sim::MakePreset(preset, seed);
  if (realism > 0) sim::ApplyRealism(&o, realism);
  if (duration_s > 0) o.duration_s = duration_s;
  o.threads = 2;
  const std::filesystem::path out = dir.path() / key;
  sim::Simulator(o).Run(out);
  return made[key] = out;
}

const std::filesystem::path& TinySequence() {
  static const std::filesystem::path path = SimSequence("tiny");
  return path;
}

runner::RunOutput RunOn(const std::filesystem::path& root, system::RunMode mode) {
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  runner::RunOptions options;
  options.system.mode = mode;
  return runner::RunSequence(*seq, seq->info().settings, options);
}

runner::RunOutput RunTiny(system::RunMode mode) { return RunOn(TinySequence(), mode); }

// The tolerances: the issue's bar for the demo presets is ATE ≤ 0.5 % of the path and rotation
// ≤ 0.5°. The tiny preset's 416×128 images (f = 150 px against 700 px) are far coarser, so it
// gets twice both margins.
struct Bar {
  double ate_fraction = 0.005;
  double rotation_deg = 0.5;
};
constexpr Bar kTinyBar{0.01, 1.0};

// RMSE of the rotation error after aligning the first poses: short routes are nearly straight,
// so an alignment from positions alone leaves the roll about the path free.
double RotationRmseDeg(const io::Trajectory& gt, const io::Trajectory& est) {
  std::map<int64_t, geometry::SE3> gt_at;
  for (const io::StampedPose& p : gt) gt_at[p.t_ns] = p.T_world_body;
  const geometry::SE3 T_gt_est = gt_at.at(est.front().t_ns) * est.front().T_world_body.Inverse();
  double sum_sq = 0;
  for (const io::StampedPose& p : est) {
    const geometry::Mat3 R =
        gt_at.at(p.t_ns).rotation().transpose() * (T_gt_est * p.T_world_body).rotation();
    sum_sq += std::pow(geometry::RotationAngle(R) * 180 / M_PI, 2);
  }
  return std::sqrt(sum_sq / est.size());
}

void ExpectAccurate(const std::filesystem::path& root, const runner::RunOutput& out,
                    const char* what, const Bar& bar) {
  // Frames before the first LiDAR scan (the sensors start apart) cannot initialise.
  EXPECT_LE(out.stats.frames_not_initialised, 2) << what;
  EXPECT_EQ(out.stats.frames_tracked + out.stats.frames_not_initialised, out.frames_total) << what;
  EXPECT_EQ(out.stats.frames_lost, 0) << what;
  EXPECT_EQ(out.stats.segments, 1) << what;
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  const io::Trajectory& gt = *seq->info().groundtruth;
  const io::Trajectory est = runner::TrackedTrajectory(out);
  const eval::TrajectoryReport r = eval::EvaluateTrajectory(gt, est);
  const double rot = RotationRmseDeg(gt, est);
  std::printf("%s: %zu poses, path %.2f m, ATE %.4f m (%.3f %%), rotation RMSE %.3f deg\n", what,
              r.associated, r.gt_length_m, r.ate.translation_m.rmse,
              100 * r.ate.translation_m.rmse / r.gt_length_m, rot);
  EXPECT_LE(r.ate.translation_m.rmse, bar.ate_fraction * r.gt_length_m) << what;
  EXPECT_LE(rot, bar.rotation_deg) << what;
}

TEST(RunSequence, SyncModeIsAccurateAndDeterministic) {
  const runner::RunOutput a = RunTiny(system::RunMode::kSync);
  ExpectAccurate(TinySequence(), a, "sync", kTinyBar);
  const runner::RunOutput b = RunTiny(system::RunMode::kSync);
  const io::Trajectory ta = runner::TrackedTrajectory(a), tb = runner::TrackedTrajectory(b);
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) {
    EXPECT_EQ(ta[i].T_world_body.Matrix(), tb[i].T_world_body.Matrix()) << "frame " << i;
  }
  EXPECT_EQ(a.stats.map_points, b.stats.map_points);
}

// Preloading decodes the events first and plays the same ones: with a frame limit the same
// frames and scans reach the system, so the deterministic sync mode gives the same trajectory.
TEST(RunSequence, PreloadPlaysTheSameEvents) {
  auto run = [](bool preload) {
    std::unique_ptr<io::Sequence> seq = io::OpenSequence(TinySequence());
    runner::RunOptions options;
    options.system.mode = system::RunMode::kSync;
    options.max_frames = 40;
    options.preload = preload;
    return runner::RunSequence(*seq, seq->info().settings, options);
  };
  const runner::RunOutput a = run(false), b = run(true);
  EXPECT_EQ(b.frames_total, 40);
  const io::Trajectory ta = runner::TrackedTrajectory(a), tb = runner::TrackedTrajectory(b);
  ASSERT_EQ(ta.size(), tb.size());
  ASSERT_GT(ta.size(), 30u);
  for (size_t i = 0; i < ta.size(); ++i) {
    EXPECT_EQ(ta[i].T_world_body.Matrix(), tb[i].T_world_body.Matrix()) << "frame " << i;
  }
  EXPECT_EQ(a.stats.map_points, b.stats.map_points);
}

TEST(RunSequence, OfflineModeIsAccurate) {
  ExpectAccurate(TinySequence(), RunTiny(system::RunMode::kOffline), "offline", kTinyBar);
}

TEST(RunSequence, RealtimeModeIsAccurate) {
  const runner::RunOutput out = RunTiny(system::RunMode::kRealtime);
  EXPECT_EQ(out.stats.frames_dropped + out.stats.frames_tracked + out.stats.frames_not_initialised,
            out.frames_total);
  EXPECT_EQ(out.stats.frames_lost, 0);
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(TinySequence());
  const eval::TrajectoryReport r =
      eval::EvaluateTrajectory(*seq->info().groundtruth, runner::TrackedTrajectory(out));
  EXPECT_LE(r.ate.translation_m.rmse, kTinyBar.ate_fraction * r.gt_length_m);
}

// The first 4 s of the demo (pinhole 1242×375) and fisheye (Kannala-Brandt 1024×768) presets,
// offline: the issue's bar.
TEST(RunSequence, DemoPresetStartIsAccurate) {
  const std::filesystem::path root = SimSequence("demo", 4.0);
  ExpectAccurate(root, RunOn(root, system::RunMode::kOffline), "demo 4 s", Bar{});
}

// Sync mode on the fisheye start, twice: the issue's bar, and bit-identical trajectories (the
// fisheye run once exposed an uninitialised value in the depth look-up that the tiny one did not).
TEST(RunSequence, FisheyePresetStartIsAccurateAndDeterministic) {
  const std::filesystem::path root = SimSequence("fisheye", 4.0);
  const runner::RunOutput a = RunOn(root, system::RunMode::kSync);
  ExpectAccurate(root, a, "fisheye 4 s", Bar{});
  const io::Trajectory ta = runner::TrackedTrajectory(a);
  const io::Trajectory tb = runner::TrackedTrajectory(RunOn(root, system::RunMode::kSync));
  ASSERT_EQ(ta.size(), tb.size());
  for (size_t i = 0; i < ta.size(); ++i) {
    EXPECT_EQ(ta[i].T_world_body.Matrix(), tb[i].T_world_body.Matrix()) << "frame " << i;
  }
}

// The real KITTI clip's failure mode, simulated (docs/simulator.md, the queue preset): creeping in
// slow traffic, the path comes out short when the vehicles moving with the ego anchor tracking,
// and not when the simulated detections' masks keep their keypoints out. Sync mode (the real
// clip's figure), 8 s like the real clip; seed 1 (not one of the reporting seeds).
// The queue carries a tracker along whose last-frame depth points anchor every frame: the path
// came out short without masks (issue 17). With the depth points only bridging frames short of
// map points and the motion check, it holds its length without any detector.
TEST(RunSequence, QueueHoldsItsLengthWithoutMovableMasks) {
  const std::filesystem::path root = SimSequence("queue", 8.0, 1);
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  const io::Trajectory& gt = *seq->info().groundtruth;
  const auto ratio = [&](bool masks, bool before_issue_17) {
    runner::RunOptions options;
    options.system.mode = system::RunMode::kSync;
    if (masks) options.movable_masks_dir = root / "detections" / "2d";
    if (before_issue_17) options.system.tracking.depth_point_sigma_scale = 1.0;
    options.system.tracking.reject_moving = !before_issue_17;
    const runner::RunOutput out = runner::RunSequence(*seq, seq->info().settings, options);
    const eval::TrajectoryReport r = eval::EvaluateTrajectory(gt, runner::TrackedTrajectory(out));
    return r.est_displacement_m / r.gt_displacement_m;
  };
  const double with_masks = ratio(true, false), without = ratio(false, false);
  const double before = ratio(false, true);
  std::printf(
      "queue 8 s: start-to-end ratio %.4f with masks, %.4f without, %.4f without and "
      "with the tracker before issue 17\n",
      with_masks, without, before);
  EXPECT_NEAR(with_masks, 1.0, 0.03);
  EXPECT_NEAR(without, 1.0, 0.03);
  EXPECT_LT(before, 0.95);  // what the change is for: the old tracker is carried along
}

// Loop closing on the loop preset (420 m, ends where it started) at realism 1, seed 1 (the seed
// the loop closer's thresholds were set on), sync mode: the revisit is recognised, the loop is
// true, and the correction takes the drift out; then the same drive with 3 s of black frames in
// the middle: the segment started after the gap is merged into the first at the revisit; then the
// saved map of the first run is loaded and the drive localised in it.
TEST(RunSequence, LoopClosingMapMergeAndLocalisationInASavedMap) {
  const std::filesystem::path root = SimSequence("loop", -1, 1, 1);
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  const io::Trajectory& gt = *seq->info().groundtruth;
  const auto vocabulary = std::make_shared<const features::Vocabulary>(
      features::Vocabulary::Load(testing::SourceDir() / "models" / "orb_vocabulary.dbow"));
  testing::TempDir dir;
  const auto run = [&](bool loops, int blank_count, bool save = false) {
    runner::RunOptions options;
    options.system.mode = system::RunMode::kSync;
    if (loops) {
      options.system.loop = loop::LoopOptions{};
      options.system.vocabulary = vocabulary;
    }
    options.blank_first = 250;
    options.blank_count = blank_count;
    if (save) options.save_map = dir / "loop.dspmap";
    return runner::RunSequence(*seq, seq->info().settings, options);
  };
  const auto report = [&](const runner::RunOutput& out) {
    return eval::EvaluateTrajectory(gt, runner::TrackedTrajectory(out));
  };
  const runner::RunOutput plain = run(false, 0), closed = run(true, 0, true), gap = run(true, 30);
  const eval::TrajectoryReport a = report(plain), b = report(closed), c = report(gap);
  std::printf(
      "loop r1: ATE %.3f -> %.3f m, end %.3f -> %.3f m, %zu loop(s); with a 3 s gap: "
      "ATE %.3f m, end %.3f m, %d map segment(s)\n",
      a.ate.translation_m.rmse, b.ate.translation_m.rmse, a.end_error_m, b.end_error_m,
      closed.loops.size(), c.ate.translation_m.rmse, c.end_error_m, gap.stats.map_segments);
  ASSERT_GE(closed.loops.size(), 1u);
  std::vector<eval::LoopTimes> times;
  for (const loop::LoopEvent& e : closed.loops) {
    times.push_back({e.current_t_ns * 1e-9, e.match_t_ns * 1e-9});
  }
  const eval::LoopReport loops = eval::EvaluateLoops(gt, times);
  EXPECT_EQ(loops.false_loops, 0);
  EXPECT_EQ(loops.same_direction_detected, loops.same_direction);
  EXPECT_LT(b.ate.translation_m.rmse, 0.6 * a.ate.translation_m.rmse);
  EXPECT_LT(b.end_error_m, 0.5 * a.end_error_m);
  // The gap: two segments tracked, one left in the map, and about as good as without the gap.
  EXPECT_EQ(gap.stats.segments, 2);
  EXPECT_EQ(gap.stats.map_segments, 1);
  ASSERT_FALSE(gap.loops.empty());
  EXPECT_TRUE(gap.loops.front().merge);
  EXPECT_LT(c.ate.translation_m.rmse, 2.0 * b.ate.translation_m.rmse);

  // Save → load → localise the same drive: every frame localised, as accurate as the run that
  // made the map, and the map byte for byte unchanged.
  runner::RunOptions localise;
  localise.system.mode = system::RunMode::kSync;
  localise.system.vocabulary = vocabulary;
  localise.system.tracking.localize_only = true;
  localise.load_map = dir / "loop.dspmap";
  localise.save_map = dir / "after.dspmap";
  const runner::RunOutput again = runner::RunSequence(*seq, seq->info().settings, localise);
  const eval::TrajectoryReport d = report(again);
  std::printf("localised %d of %d frames, ATE %.3f m (the mapping run %.3f m)\n",
              again.stats.frames_tracked, again.frames_total, d.ate.translation_m.rmse,
              b.ate.translation_m.rmse);
  EXPECT_GE(again.stats.frames_tracked, again.frames_total - 2);
  EXPECT_EQ(again.stats.keyframes_inserted, closed.stats.keyframes_inserted);
  EXPECT_LT(d.ate.translation_m.rmse, 1.5 * b.ate.translation_m.rmse);
  EXPECT_EQ(core::ReadFileToString(dir / "loop.dspmap"),
            core::ReadFileToString(dir / "after.dspmap"));
}

TEST(RunSequence, WritesOutputs) {
  const runner::RunOutput out = RunTiny(system::RunMode::kSync);
  testing::TempDir dir;
  runner::WriteRunOutputs(out, dir.path() / "out");
  for (const char* f :
       {"trajectory.tum", "trajectory.kitti", "keyframes.tum", "map_points.ply", "stats.json"}) {
    EXPECT_TRUE(std::filesystem::exists(dir.path() / "out" / f)) << f;
  }
  EXPECT_EQ(io::ReadTrajectoryTum(dir.path() / "out" / "trajectory.tum").size(),
            static_cast<size_t>(out.stats.frames_tracked));
}

// Blank frames (a covered lens) lose tracking: the frames are reported lost and a new map segment
// starts when images come back, placed by the motion model, instead of the run failing.
TEST(RunSequence, LostTrackingStartsANewSegment) {
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(TinySequence());
  system::SystemOptions options;
  options.mode = system::RunMode::kSync;
  system::System sys(camera::MakeCamera(seq->info().settings.camera), seq->info().settings.lidar,
                     options);
  const int64_t offset_ns = std::llround(seq->info().settings.lidar->time_offset_s * 1e9);
  std::optional<io::CameraFrame> pending;  // frames wait for the scan that covers them
  auto feed = [&] {
    tracking::FrameInput in{pending->index, pending->t_ns, pending->image, {}, {}};
    if (in.index >= 20 && in.index < 25)
      in.image = cv::Mat::zeros(in.image.size(), in.image.type());
    sys.AddFrame(std::move(in));
    pending.reset();
  };
  while (std::optional<io::SensorEvent> e = seq->Next()) {
    if (auto* scan = std::get_if<lidar::LidarScan>(&*e)) {
      if (pending && scan->t_ns + offset_ns > pending->t_ns + 50'000'000) feed();
      sys.AddScan(std::move(*scan));
    } else {
      if (pending) feed();
      pending = std::get<io::CameraFrame>(*e);
    }
  }
  if (pending) feed();
  sys.Stop();
  const std::vector<system::FrameRecord> frames = sys.Frames();
  ASSERT_EQ(frames.size(), 50u);
  for (int i = 20; i < 25; ++i) {
    EXPECT_EQ(frames[i].track.state, tracking::TrackingState::kLost) << i;
  }
  // A segment needs 100 keypoints with depth; the first frames back may have fewer.
  int restart = 25;
  while (restart < 30 && frames[restart].track.state == tracking::TrackingState::kLost) ++restart;
  ASSERT_LT(restart, 30);
  EXPECT_EQ(frames[restart].track.state, tracking::TrackingState::kNewSegment);
  EXPECT_EQ(frames[restart].track.segment, 1);
  EXPECT_EQ(sys.Stats().segments, 2);
  for (int i = restart + 1; i < 50; ++i) {
    EXPECT_EQ(frames[i].track.state, tracking::TrackingState::kOk) << i;
  }
  // The new segment starts where constant velocity over the 0.2 s gap puts it: at 7.5 m/s on a
  // straight street, within a few tens of centimetres of where the old segment would have been.
  const io::Trajectory& gt = *seq->info().groundtruth;
  const geometry::SE3 T_gt_est = gt[1].T_world_body * frames[1].T_world_cam.Inverse();
  const double jump =
      ((T_gt_est * frames[49].T_world_cam).translation() - gt[49].T_world_body.translation())
          .norm();
  std::printf("lost for 5 frames: end point off by %.3f m after the new segment\n", jump);
  EXPECT_LT(jump, 0.5);
}

// The object layer end to end on the tiny preset (6 objects, 4 seen in >= 3 keyframes within
// 25 m): simulated masks, the classical LiDAR detector, association, reconstruction; then
// `dspslam eval objects`' library against the ground truth. Measured: 4 of 4 found, classes
// right, position median 0.21 m, Chamfer median 1.6 % of the diagonal; the bounds leave one
// object of margin and twice the errors.
TEST(RunSequence, ObjectsOnTinyPreset) {
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(TinySequence());
  runner::RunOptions options;
  options.system.mode = system::RunMode::kSync;
  options.system.objects = objects::ObjectsOptions{};
  options.system.objects->enabled = true;
  options.system.objects->decoder_dir = testing::SourceDir().string();
  options.system.front_end.require_mask = true;
  options.detections_dir = TinySequence() / "detections" / "2d";
  testing::TempDir dir;
  options.save_map = dir / "map.dspmap";
  const runner::RunOutput out = runner::RunSequence(*seq, seq->info().settings, options);
  runner::WriteRunOutputs(out, dir.path() / "out");
  ASSERT_TRUE(std::filesystem::exists(dir.path() / "out" / "objects.json"));
  // The saved map is the run's map: every keyframe pose and object to the bit.
  const map::MapContents saved = io::ReadMapFile(options.save_map);
  ASSERT_EQ(saved.keyframes.size(), out.keyframes.size());
  for (const map::Keyframe& kf : out.keyframes) {
    EXPECT_EQ(saved.keyframes.at(kf.id).T_world_cam.Matrix(), kf.T_world_cam.Matrix());
  }
  EXPECT_EQ(saved.points.size(), out.points.size());
  ASSERT_EQ(saved.objects.size(), out.objects.size());
  for (const map::MapObject& o : out.objects) {
    EXPECT_EQ(saved.objects.at(o.id).code, o.code);
    EXPECT_EQ(saved.objects.at(o.id).mesh_vertices, o.mesh_vertices);
  }
  const eval::ObjectReport r = eval::EvaluateObjects(eval::ReadObjectGroundTruth(TinySequence()),
                                                     eval::ReadObjectEstimate(dir.path() / "out"));
  std::printf(
      "objects: %d counted, %d matched, %d estimated, %d duplicates, position median "
      "%.3f m, Chamfer median %.2f %%\n",
      r.overall.gt_counted, r.overall.matched, r.overall.estimated, r.overall.duplicates,
      r.overall.position_error_m.median, r.overall.chamfer_percent.median);
  ASSERT_GE(r.overall.gt_counted, 3);
  EXPECT_GE(r.overall.matched, r.overall.gt_counted - 1);
  EXPECT_EQ(r.overall.duplicates, 0);
  EXPECT_EQ(r.overall.class_correct, r.overall.matched);
  EXPECT_LE(r.overall.position_error_m.median, 0.45);
  EXPECT_LE(r.overall.chamfer_percent.median, 3.5);
  for (const map::MapObject& o : out.objects) EXPECT_TRUE(o.reconstructed) << o.id;
}

// Sync run options with objects from a simulated sequence's own 2D and 3D detections.
runner::RunOptions SyncObjectsWithSimulatedDetections(const std::filesystem::path& root) {
  runner::RunOptions options;
  options.system.mode = system::RunMode::kSync;
  options.system.objects = objects::ObjectsOptions{};
  options.system.objects->enabled = true;
  options.system.objects->decoder_dir = testing::SourceDir().string();
  options.detections_dir = root / "detections" / "2d";
  options.detections_3d_dir = root / "detections" / "3d";
  return options;
}

// The same on the first 4 s of the demo preset with the simulator's 2D and 3D detections
// (realistic noise: misses, false positives, mask erosion/dilation, box noise, class confusion)
// instead of the classical detector: the issue's setting for its object bars.
TEST(RunSequence, ObjectsOnDemoStartWithSimulatedDetections) {
  const std::filesystem::path root = SimSequence("demo", 4.0);
  runner::RunOptions options = SyncObjectsWithSimulatedDetections(root);
  options.system.front_end.require_mask = true;
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  const runner::RunOutput out = runner::RunSequence(*seq, seq->info().settings, options);
  testing::TempDir dir;
  runner::WriteRunOutputs(out, dir.path() / "out");
  const eval::ObjectReport r = eval::EvaluateObjects(eval::ReadObjectGroundTruth(root),
                                                     eval::ReadObjectEstimate(dir.path() / "out"));
  std::printf(
      "demo 4 s objects: %d counted, %d matched, %d estimated, %d duplicates, %d FP, "
      "position median %.3f m, yaw median %.2f deg, Chamfer median %.2f %%\n",
      r.overall.gt_counted, r.overall.matched, r.overall.estimated, r.overall.duplicates,
      r.overall.false_positives, r.overall.position_error_m.median, r.overall.yaw_error_deg.median,
      r.overall.chamfer_percent.median);
  // Measured: 8 counted, 5 found (on the full 20 s demo: 25 of 26), no duplicates or false
  // positives, classes right, position median 0.32 m, Chamfer median 2.2 %. Bounds: one object
  // and ~40 % of margin.
  ASSERT_GE(r.overall.gt_counted, 6);
  EXPECT_GE(r.overall.matched, 4);
  EXPECT_EQ(r.overall.duplicates, 0);
  EXPECT_LE(r.overall.false_positives, 1);
  EXPECT_EQ(r.overall.class_correct, r.overall.matched);
  EXPECT_LE(r.overall.position_error_m.median, 0.45);
  EXPECT_LE(r.overall.chamfer_percent.median, 3.5);

  // Every object's mesh is its class decoder's zero level for its code, at its scale, also
  // after pose refinements, which extract no mesh but rescale the one the object has.
  ASSERT_GT(out.object_stats.reconstructions, static_cast<int>(out.objects.size()));
  std::map<std::string, shape::SdfDecoder> decoders;
  for (const map::MapObject& o : out.objects) {
    if (!o.reconstructed) continue;
    if (!decoders.contains(o.cls)) {
      decoders.emplace(
          o.cls, shape::SdfDecoder::Load(testing::SourceDir() / "models" / (o.cls + ".dsdf")));
    }
    const shape::Mesh mesh = shape::DecoderMesh(decoders.at(o.cls), o.code, 32);
    ASSERT_EQ(mesh.vertices.size(), o.mesh_vertices.size()) << o.id;
    ASSERT_EQ(mesh.triangles, o.mesh_faces) << o.id;
    float worst = 0;
    for (size_t i = 0; i < mesh.vertices.size(); ++i) {
      worst = std::max(
          worst, (mesh.vertices[i] * static_cast<float>(o.scale) - o.mesh_vertices[i]).norm());
    }
    EXPECT_LE(worst, 1e-5 * o.scale) << o.id << " (" << o.cls << ")";
  }
}

// The first 4 s of the fisheye preset put keyframes 60–100 ms into their LiDAR sweep, where
// the keypoint depth merges one sweep (the previous one ended more than 60 ms before, the next
// has not been delivered). The object layer's points take the previous sweep too, so only the
// keyframes of frames 1 and 2, before the second sweep has begun, bring one sweep (56 k points
// against 110 k). With the keypoint depth's scans, 8 of the 18 keyframes do.
TEST(RunSequence, EveryKeyframeBringsTwoSweepsToTheObjects) {
  const std::filesystem::path root = SimSequence("fisheye", 4.0);
  std::unique_ptr<io::Sequence> seq = io::OpenSequence(root);
  const runner::RunOutput out =
      runner::RunSequence(*seq, seq->info().settings, SyncObjectsWithSimulatedDetections(root));
  const std::vector<double>& points = out.object_stats.keyframe_points;
  ASSERT_GE(points.size(), 10u);
  const double most = *std::max_element(points.begin(), points.end());
  int halved = 0;
  for (double n : points) halved += n < 0.75 * most ? 1 : 0;
  EXPECT_EQ(halved, 2) << points.size() << " keyframes, at most " << most << " points";
}

TEST(LoadMovableMask, UnionOfMovableClassesAndClearErrors) {
  testing::TempDir dir;
  cv::Mat car(40, 60, CV_8U, cv::Scalar(0)), sign(40, 60, CV_8U, cv::Scalar(0)),
      person(40, 60, CV_8U, cv::Scalar(0));
  car(cv::Rect(5, 5, 10, 10)).setTo(1);
  sign(cv::Rect(30, 5, 10, 10)).setTo(1);
  person(cv::Rect(20, 20, 5, 15)).setTo(1);
  auto det = [](const char* cls, const cv::Mat& m) {
    return std::string("{\"class\":\"") + cls + "\",\"score\":0.9,\"mask\":{\"size\":[40,60]," +
           "\"counts\":\"" + sim::RleToString(sim::EncodeRle(m)) + "\"}}";
  };
  const std::filesystem::path file = dir / "000003.json";
  std::ofstream(file) << "{\"detections\":[" << det("car", car) << "," << det("sign", sign) << ","
                      << det("pedestrian", person) << "]}";
  const std::vector<std::string> classes = runner::RunOptions{}.movable_classes;
  const cv::Mat mask = runner::LoadMovableMask(file, classes, 60, 40);
  ASSERT_EQ(mask.size(), cv::Size(60, 40));
  EXPECT_EQ(cv::countNonZero(mask), 100 + 75);  // the car and the pedestrian, not the sign
  EXPECT_EQ(mask.at<uint8_t>(7, 7), 255);
  EXPECT_EQ(mask.at<uint8_t>(7, 33), 0);
  EXPECT_TRUE(runner::LoadMovableMask(dir / "missing.json", classes, 60, 40).empty());
  try {
    runner::LoadMovableMask(file, classes, 80, 40);
    ADD_FAILURE() << "a size mismatch must throw";
  } catch (const core::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("000003.json: mask.size"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "bad.json")
      << "{\"detections\":[{\"class\":\"car\",\"mask\":{\"size\":[40,60],"
      << "\"counts\":\"@@@\"}}]}";
  EXPECT_THROW(runner::LoadMovableMask(dir / "bad.json", classes, 60, 40), core::InputError);
}

// trajectory.kitti has no times, so line i must be input frame i: frames without a pose repeat
// the last pose before them (the first pose before any), a dropped frame included.
TEST(RunOutputs, KittiTrajectoryHasOneLinePerInputFrame) {
  runner::RunOutput out;
  out.frames_total = 6;
  const auto record = [](int index, tracking::TrackingState state, double x) {
    system::FrameRecord f;
    f.track.frame_index = index;
    f.track.t_ns = int64_t{index} * 100'000'000;
    f.track.state = state;
    f.T_world_cam = geometry::SE3(geometry::Mat3::Identity(), geometry::Vec3(x, 0, 0));
    return f;
  };
  using tracking::TrackingState;
  out.frames = {record(0, TrackingState::kNotInitialised, 99), record(1, TrackingState::kOk, 1),
                record(2, TrackingState::kLost, 99), record(3, TrackingState::kNewSegment, 3),
                record(5, TrackingState::kOk, 5)};  // frame 4 dropped (realtime mode)
  const io::Trajectory t = runner::PerFrameTrajectory(out);
  ASSERT_EQ(t.size(), 6u);
  const std::vector<double> expected_x = {1, 1, 1, 3, 3, 5};
  for (std::size_t i = 0; i < t.size(); ++i) {
    EXPECT_EQ(t[i].T_world_body.translation().x(), expected_x[i]) << "line " << i;
    if (i > 0) {
      EXPECT_GT(t[i].t_ns, t[i - 1].t_ns);
    }
  }
  EXPECT_EQ(runner::TrackedTrajectory(out).size(), 3u);  // trajectory.tum: tracked frames only
  out.frames = {record(0, TrackingState::kNotInitialised, 0)};
  EXPECT_TRUE(runner::PerFrameTrajectory(out).empty());  // nothing tracked: nothing to write
}

// The real frames: a slow traffic queue under a bridge, many moving vehicles, ego ~8 m forward.
TEST(RunSequence, KittiRawMatchesLidarOdometry) {
  DSPSLAM_SHARED_DATA_OR_SKIP(root, "kitti_raw_0052_78");
  std::unique_ptr<io::Sequence> seq = io::OpenKittiRaw(root);
  runner::RunOptions options;
  options.system.mode = system::RunMode::kSync;
  const runner::RunOutput out = runner::RunSequence(*seq, seq->info().settings, options);
  EXPECT_EQ(out.stats.frames_tracked, 78);
  EXPECT_EQ(out.stats.segments, 1);

  // Independent LiDAR-only estimate of the same motion, in the camera frame.
  std::vector<std::vector<Eigen::Vector3d>> scans;
  for (int i = 0; i < seq->info().num_scans(); ++i) {
    std::vector<Eigen::Vector3d> pts;
    for (const lidar::LidarPoint& p : seq->ReadScan(i).points) pts.emplace_back(p.x, p.y, p.z);
    scans.push_back(std::move(pts));
  }
  const std::vector<geometry::SE3> T_l0_lk = eval::LidarOdometry(scans, {});
  const geometry::SE3 T_cam_lidar = seq->info().settings.lidar->T_cam_lidar;
  std::vector<geometry::SE3> lidar_cam, slam_cam;
  for (const geometry::SE3& T : T_l0_lk)
    lidar_cam.push_back(T_cam_lidar * T * T_cam_lidar.Inverse());
  const io::Trajectory traj = runner::TrackedTrajectory(out);
  ASSERT_EQ(traj.size(), lidar_cam.size());
  const geometry::SE3 T_c0_world = traj.front().T_world_body.Inverse();
  for (const io::StampedPose& p : traj) slam_cam.push_back(T_c0_world * p.T_world_body);
  const double slam_length = eval::PathLength(slam_cam), lidar_length = eval::PathLength(lidar_cam);
  const double end_error = (slam_cam.back().translation() - lidar_cam.back().translation()).norm();
  std::printf("KITTI raw: SLAM path %.3f m, LiDAR ICP path %.3f m, end point difference %.3f m\n",
              slam_length, lidar_length, end_error);
  std::printf("  SLAM end (%.3f %.3f %.3f), ICP end (%.3f %.3f %.3f) [camera frame of frame 0]\n",
              slam_cam.back().translation().x(), slam_cam.back().translation().y(),
              slam_cam.back().translation().z(), lidar_cam.back().translation().x(),
              lidar_cam.back().translation().y(), lidar_cam.back().translation().z());
  // Issue 17: the end point within 0.1 m of the LiDAR's, the path within 2 % (it was 0.275 m and
  // 4 % before the tracker kept the queue's moving vehicles out).
  EXPECT_NEAR(slam_length, lidar_length, 0.02 * lidar_length);
  EXPECT_LT(end_error, 0.1);
}

}  // namespace
}  // namespace dspslam
