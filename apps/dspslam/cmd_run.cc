// `dspslam run`: SLAM on a recorded sequence (generic folder, KITTI raw, KITTI odometry), in
// offline, realtime or synchronous mode; writes trajectory, keyframes, map points, stats.json.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "camera/camera_model.h"
#include "cli_checks.h"
#include "commands.h"
#include "core/error.h"
#include "core/files.h"
#include "progress.h"
#include "runner/run_sequence.h"
#include "sequence_input.h"

namespace dspslam::cli {
namespace {

// The signal that asked the run to stop (0: none). A signal handler may only store to a
// lock-free atomic; the runner polls it before each event.
std::atomic<int> g_stop_signal{0};
void RequestStop(int signal) { g_stop_signal.store(signal); }

struct RunArgs {
  SequenceInput input;
  std::string settings, out, mode = "offline";
  bool sync = false;
  int max_frames = -1;
  double speed = 1.0;
  bool preload = false;
  bool quiet = false;
  std::string depth_strategy = "rectify";
  std::string movable_masks;
  double virtual_fov_deg = 0;
  bool objects = false;
  std::string detections, detections_3d, matching = "global", association = "class";
  int workers = 2;
  int worker_nice = objects::ReconstructionPoolOptions{}.worker_nice;
  bool no_movable_masks = false;
  bool no_motion_check = false;
  bool moving_boxes = false;
  std::string depth_points = "weighted";
  std::string segmenter;
  std::vector<std::string> segmenter_classes;
  std::vector<std::string> set;  ///< settings overrides, KEY=VALUE
  std::string save_map;
  bool loop_closing = false;
  bool no_global_ba = false;
  bool localize_only = false;
  std::string load_map;
  std::string blank_frames;  ///< FIRST:COUNT
  std::string vocabulary;
};

std::string ProgressText(int done, int total, double elapsed_s) {
  const double fps = elapsed_s > 0 ? done / elapsed_s : 0.0;
  return fmt::format("[run] frame {}/{}  {:.1f} frames/s  {:.1f} s", done, total, fps, elapsed_s);
}

// The folder the default decoder paths (models/<class>.dsdf) resolve against: the working
// directory, else this binary's source tree.
std::filesystem::path FindModelsDir() {
  for (const std::filesystem::path& p :
       {std::filesystem::current_path(), std::filesystem::path(DSPSLAM_SOURCE_DIR)}) {
    if (std::filesystem::exists(p / "models" / "car.dsdf")) return p;
  }
  core::ThrowInputError("--objects", "no decoders found in ./models or " +
                                         std::string(DSPSLAM_SOURCE_DIR) + "/models");
}

void Run(const RunArgs& args) {
  args.input.CheckOne("dspslam run");
  if (args.out.empty()) core::ThrowInputError("--out", "required: the folder to write results to");
  std::unique_ptr<io::Sequence> sequence = args.input.Open("dspslam run");
  const std::string& root = args.input.root();
  std::vector<std::pair<std::string, std::string>> overrides;
  for (const std::string& kv : args.set) {
    const auto eq = kv.find('=');
    if (eq == std::string::npos || eq == 0) {
      core::ThrowInputError("--set " + kv, "expected KEY=VALUE, e.g. ORBextractor.nFeatures=1500");
    }
    overrides.emplace_back(kv.substr(0, eq), kv.substr(eq + 1));
  }
  const io::Settings settings =
      io::OverrideSettings(runner::ResolveSettings(*sequence, args.settings), overrides);
  {
    // A calibration that cannot serve its own image tracks nothing or tracks wrongly: refuse it.
    const std::unique_ptr<camera::CameraModel> model = camera::MakeCamera(settings.camera);
    if (std::optional<std::string> why = camera::CheckServesImage(*model)) {
      core::ThrowInputError(args.settings.empty() ? root : args.settings,
                            "camera calibration (Camera1.fx, fy, cx, cy, k1..k4): " + *why);
    }
  }
  // Tracking starts a map only from LiDAR depth (there is no monocular mode yet): refuse a
  // sequence without it before the run, not after tracking nothing.
  if (!settings.lidar) {
    core::ThrowInputError(root,
                          "no LiDAR calibration (LiDAR.T_cam_lidar in the settings or "
                          "sequence.yaml): the map starts from LiDAR depth");
  }
  if (sequence->info().num_frames() == 0) {
    core::ThrowInputError(root,
                          "has no camera frames (an empty timestamps list?): nothing to track");
  }
  if (sequence->info().num_scans() == 0) {
    core::ThrowInputError(root,
                          "no LiDAR scans (KITTI: velodyne/ or velodyne_points/ "
                          "missing?): the map starts from LiDAR depth");
  }

  runner::RunOptions options;
  auto mode = system::ParseRunMode(args.mode);
  if (!mode) core::ThrowInputError("--mode " + args.mode, "expected offline or realtime");
  options.system.mode = args.sync ? system::RunMode::kSync : *mode;
  if (args.depth_strategy == "rectify") {
    options.system.tracking.depth.strategy = lidar::DepthStrategy::kRectifyKeypoints;
  } else if (args.depth_strategy == "distort") {
    options.system.tracking.depth.strategy = lidar::DepthStrategy::kDistortPoints;
  } else {
    core::ThrowInputError("--depth-strategy " + args.depth_strategy, "expected rectify or distort");
  }
  options.system.tracking.virtual_fov_deg = args.virtual_fov_deg;
  options.system.tracking.reject_moving = !args.no_motion_check;
  options.system.tracking.use_moving_boxes = args.moving_boxes;
  if (args.depth_points == "always") {
    options.system.tracking.depth_point_sigma_scale = 1.0;
  } else if (args.depth_points == "bridge") {
    options.system.tracking.depth_point_sigma_scale = 0.0;
  } else if (args.depth_points != "weighted") {
    core::ThrowInputError("--depth-points " + args.depth_points,
                          "expected weighted, bridge or always");
  }
  if (args.objects || settings.objects) {
    options.system.objects = settings.objects ? *settings.objects : objects::ObjectsOptions{};
    options.system.objects->enabled = true;
    if (options.system.objects->decoder_dir.empty()) {
      options.system.objects->decoder_dir = FindModelsDir();
    }
    options.system.front_end.pool.workers = args.workers;
    if (args.worker_nice < 0 || args.worker_nice > 19) {
      core::ThrowInputError("--worker-nice",
                            "must be in [0, 19], got " + std::to_string(args.worker_nice));
    }
    options.system.front_end.pool.worker_nice = args.worker_nice;
    // The ablations of the paper's two changes against DSP-SLAM's baselines.
    if (args.matching == "per-box") {
      options.system.objects->matching = objects::MatchingMode::kPerBoxBest;
    } else if (args.matching != "global") {
      core::ThrowInputError("--matching " + args.matching, "expected global or per-box");
    }
    if (args.association == "fixed") {
      options.system.objects->association = objects::AssociationMode::kFixedRadius;
    } else if (args.association != "class") {
      core::ThrowInputError("--association " + args.association, "expected class or fixed");
    }
    if (!args.detections_3d.empty()) {
      options.detections_3d_dir = args.detections_3d;
      if (!std::filesystem::is_directory(options.detections_3d_dir)) {
        core::ThrowInputError("--detections-3d " + args.detections_3d, "not a folder");
      }
    }
    if (!args.detections.empty()) {
      options.detections_dir = args.detections;
      options.system.front_end.require_mask = true;
      if (!std::filesystem::is_directory(options.detections_dir)) {
        core::ThrowInputError("--detections " + args.detections, "not a folder");
      }
    }
  }
  if (!args.segmenter.empty()) {
    options.segmenter_model = args.segmenter;
    if (!std::filesystem::is_regular_file(options.segmenter_model)) {
      core::ThrowInputError("--segmenter " + args.segmenter, "no such file");
    }
    options.segmenter_class_names = args.segmenter_classes;
    // The segmenter is the 2D detector of the front end unless detection files are given.
    if (options.system.objects && options.detections_dir.empty()) {
      options.system.front_end.require_mask = true;
    }
    spdlog::info("instance segmentation with {}", args.segmenter);
  } else if (!args.segmenter_classes.empty()) {
    core::ThrowInputError("--segmenter-classes", "needs --segmenter");
  }
  options.max_frames = args.max_frames;
  if (!args.movable_masks.empty()) {
    options.movable_masks_dir = args.movable_masks;
    if (!std::filesystem::is_directory(options.movable_masks_dir)) {
      core::ThrowInputError("--movable-masks " + args.movable_masks, "not a folder");
    }
    spdlog::info("movable-object masks from {}", options.movable_masks_dir.string());
  }
  if (!(args.speed > 0)) core::ThrowInputError("--speed", "must be > 0");
  options.realtime_speed = args.speed;
  options.preload = args.preload;
  options.save_map = args.save_map;
  if (!args.blank_frames.empty()) {
    const std::size_t colon = args.blank_frames.find(':');
    try {
      if (colon == std::string::npos) throw std::invalid_argument("no colon");
      std::size_t used = 0;
      options.blank_first = std::stoi(args.blank_frames.substr(0, colon), &used);
      if (used != colon) throw std::invalid_argument("first");
      const std::string count = args.blank_frames.substr(colon + 1);
      options.blank_count = std::stoi(count, &used);
      if (used != count.size()) throw std::invalid_argument("count");
    } catch (const std::exception&) {
      core::ThrowInputError("--blank-frames " + args.blank_frames,
                            "expected FIRST:COUNT, two integers, e.g. 250:30");
    }
    if (options.blank_first < 0 || options.blank_count < 1) {
      core::ThrowInputError("--blank-frames " + args.blank_frames,
                            "FIRST must be >= 0 and COUNT >= 1");
    }
  }
  if (args.loop_closing || args.localize_only) {
    std::filesystem::path file = args.vocabulary;
    if (file.empty()) {
      for (const std::filesystem::path& root :
           {std::filesystem::current_path(), std::filesystem::path(DSPSLAM_SOURCE_DIR)}) {
        if (std::filesystem::exists(root / "models" / "orb_vocabulary.dbow")) {
          file = root / "models" / "orb_vocabulary.dbow";
          break;
        }
      }
      if (file.empty()) {
        core::ThrowInputError("--loop-closing", "no vocabulary in ./models or " +
                                                    std::string(DSPSLAM_SOURCE_DIR) +
                                                    "/models; give --vocabulary FILE");
      }
    }
    options.system.vocabulary =
        std::make_shared<const features::Vocabulary>(features::Vocabulary::Load(file));
    if (args.loop_closing) {
      options.system.loop = loop::LoopOptions{};
      options.system.loop->global_ba.enabled = !args.no_global_ba;
    }
    spdlog::info("place recognition with the vocabulary {} ({} words)", file.string(),
                 options.system.vocabulary->num_words());
  } else if (!args.vocabulary.empty()) {
    core::ThrowInputError("--vocabulary", "needs --loop-closing or --localize-only");
  }
  if (args.moving_boxes && !options.system.objects) {
    core::ThrowInputError("--moving-boxes",
                          "needs --objects (the boxes come from the object layer)");
  }
  if (args.no_global_ba && !args.loop_closing) {
    core::ThrowInputError("--no-global-ba", "needs --loop-closing");
  }
  if (!args.load_map.empty()) {
    options.load_map = args.load_map;
    spdlog::info("starting from the map {}", args.load_map);
  }
  if (args.localize_only) {
    if (args.load_map.empty()) core::ThrowInputError("--localize-only", "needs --load-map FILE");
    if (args.loop_closing) {
      core::ThrowInputError("--localize-only", "does not change the map: no --loop-closing");
    }
    options.system.tracking.localize_only = true;
  }
  ProgressLine progress;
  if (!args.quiet) {
    options.progress = [&progress](int done, int total, double elapsed_s) {
      progress.Update(ProgressText(done, total, elapsed_s), done >= total);
    };
  }
  spdlog::info("{}: {} frames, {} scans, mode {}", sequence->info().name,
               sequence->info().num_frames(), sequence->info().num_scans(),
               system::ToString(options.system.mode));
  // Checked now, not after the run: the folder must be writable; the results go to OUT.partial
  // and replace OUT as a whole at the end, so a failed or killed run leaves the old result.
  core::ResultFolder result(args.out);
  // SIGINT / SIGTERM: stop feeding, finish the frames fed, write them marked incomplete.
  struct sigaction action {};
  action.sa_handler = RequestStop;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
  options.stop_requested = [] { return g_stop_signal.load() != 0; };
  const runner::RunOutput out = runner::RunSequence(*sequence, settings, options);
  runner::WriteRunOutputs(out, result.path());
  result.Commit();
  const system::SystemStats& s = out.stats;
  std::printf("tracked %d of %d frames (%d dropped, %d lost, %d not initialised), %d segment(s)\n",
              s.frames_tracked, out.frames_total, s.frames_dropped, s.frames_lost,
              s.frames_not_initialised, s.segments);
  std::printf("keyframes %d (inserted %d), map points %d, %.1f frames/s\n", s.keyframes,
              s.keyframes_inserted, s.map_points,
              out.wall_s > 0 ? out.frames.size() / out.wall_s : 0.0);
  std::printf(
      "wrote "
      "%s/{trajectory.tum,trajectory.kitti,keyframes.tum,map_points.ply,map.glb,stats.json%s}\n",
      args.out.c_str(), out.objects.empty() ? "" : ",objects.json,meshes/");
  if (!args.save_map.empty()) std::printf("saved the map to %s\n", args.save_map.c_str());
  if (out.interrupted) {
    const int signal = g_stop_signal.load();
    throw Interrupted(
        fmt::format("interrupted by {} after {} frames: {} holds those "
                    "(stats.json \"complete\": false)",
                    signal == SIGTERM ? "SIGTERM" : "SIGINT", out.frames_total, args.out),
        128 + signal);
  }
  if (s.frames_tracked == 0 && out.frames_total > 0) {
    // The outputs are written (for a look at stats.json), but a run that tracked nothing failed.
    const io::SequenceInfo& info = sequence->info();
    core::ThrowInputError(
        root, fmt::format("no frame was tracked ({} frames, {} scans): check that the camera "
                          "calibration fits the {}x{} images and that the LiDAR scans overlap "
                          "the image (LiDAR.T_cam_lidar, time offset); stats.json has the "
                          "per-frame depth and inlier counts",
                          out.frames_total, info.num_scans(), settings.camera.width,
                          settings.camera.height));
  }
}

}  // namespace

void AddRunCommand(CLI::App& app) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand("run", "Run SLAM on a sequence and write the results");
  args->input.AddOptions(cmd, "Input", "exactly one of");
  cmd->add_option("--settings", args->settings,
                  "ORB-SLAM3 v1.0 settings file (replaces the sequence's calibration)");
  cmd->add_option("--set", args->set,
                  "KEY=VALUE: one settings key (docs/sequence_format.md), e.g. "
                  "ORBextractor.nFeatures=1500 or Class.car.tau_2d=0.6, over the sequence's or "
                  "--settings' value (repeatable)");
  cmd->add_option("--out", args->out, "output folder");
  cmd->add_option("--save-map", args->save_map,
                  "save the map at the end (keyframes, points, objects; docs/map_format.md), "
                  "e.g. OUT/map.dspmap");
  cmd->add_option("--mode", args->mode,
                  "offline (every frame, as fast as possible) or realtime "
                  "(frames at the sensor rate, dropped when tracking is late)")
      ->capture_default_str();
  cmd->add_flag("--sync", args->sync, "run every stage inline in one thread (deterministic)");
  cmd->add_option("--max-frames", args->max_frames, "stop after this many frames")
      ->check(Positive());
  cmd->add_option("--speed", args->speed, "realtime playback speed factor (> 0)")
      ->capture_default_str()
      ->check(Positive());
  cmd->add_flag("--preload", args->preload,
                "decode every image before playback starts, as a camera driver delivers decoded "
                "frames (realtime: the image decoder then does not compete for the cores; "
                "needs the decoded sequence in memory)");
  cmd->add_option("--depth-strategy", args->depth_strategy,
                  "LiDAR depth for keypoints: rectify (keypoints into a virtual pinhole, the "
                  "paper's) or distort (LiDAR points through the lens model)")
      ->capture_default_str();
  cmd->add_option("--blank-frames", args->blank_frames,
                  "FIRST:COUNT: feed these camera frames black (a covered lens; tests tracking "
                  "loss and map merging)");
  cmd->add_option("--load-map", args->load_map,
                  "start from a map saved with --save-map (the run relocalises in it)");
  cmd->add_flag("--localize-only", args->localize_only,
                "with --load-map: track against the map without changing it (no keyframes, no "
                "new segments; lost frames relocalise)");
  cmd->add_flag("--loop-closing", args->loop_closing,
                "recognise revisited places and close loops (bag of words, PnP check, pose graph, "
                "then a global BA in the background)");
  cmd->add_flag("--no-global-ba", args->no_global_ba,
                "with --loop-closing: no global BA after a loop (the pose graph alone)");
  cmd->add_option("--vocabulary", args->vocabulary,
                  "ORB vocabulary for --loop-closing (default: models/orb_vocabulary.dbow; "
                  "dspslam train-vocabulary makes one)");
  cmd->add_flag("--objects", args->objects,
                "map objects (classical LiDAR detector, class decoders from models/; also on when "
                "the settings have Objects.* keys)");
  cmd->add_option("--detections", args->detections,
                  "folder of per-frame 2D detections (<frame>.json, COCO RLE masks) for the "
                  "objects' 2D-3D matching, e.g. a simulated sequence's detections/2d");
  cmd->add_option("--detections-3d", args->detections_3d,
                  "folder of per-scan 3D detections (<scan>.json, LiDAR frame, e.g. a simulated "
                  "sequence's detections/3d) used instead of the classical LiDAR detector");
  cmd->add_option("--matching", args->matching,
                  "2D-3D matching: global (the paper's global greedy, class-consistent) or per-box "
                  "(DSP-SLAM's best mask per box, for the ablation)")
      ->capture_default_str();
  cmd->add_option("--association", args->association,
                  "map association radius: class (r_c per class) or fixed (one 5 m radius, for "
                  "the ablation)")
      ->capture_default_str();
  cmd->add_option("--workers", args->workers,
                  "reconstruction workers (0: synchronous reconstruction in the mapper)")
      ->capture_default_str()
      ->check(CLI::Range(0, 64));
  cmd->add_option("--worker-nice", args->worker_nice,
                  "niceness added to the reconstruction workers (0-19), so that they use the "
                  "cores tracking and mapping leave idle")
      ->capture_default_str();
  cmd->add_option("--virtual-fov", args->virtual_fov_deg,
                  "horizontal field of view (degrees) of the virtual pinhole keypoints are "
                  "rectified into for LiDAR depth (0: automatic, see docs/slam.md)");
  cmd->add_option("--movable-masks", args->movable_masks,
                  "folder of per-frame 2D detections (<frame>.json, COCO RLE masks, e.g. a "
                  "simulated sequence's detections/2d); keypoints on cars, buses, motorcycles "
                  "and pedestrians do not anchor tracking");
  cmd->add_flag("--no-motion-check", args->no_motion_check,
                "keep keypoint tracks whose LiDAR points move against the ego motion (the "
                "detector-free moving-object check, docs/slam.md, is on by default)");
  cmd->add_flag("--moving-boxes", args->moving_boxes,
                "with --objects: the boxes of objects the object layer saw moving, predicted to "
                "each frame, keep keypoints and LiDAR depth out of tracking (off by default: "
                "docs/slam.md)");
  cmd->add_option("--depth-points", args->depth_points,
                  "the last frame's LiDAR depth points in frames with enough map points: weighted "
                  "(their noise counted 4 times larger), bridge (left out, as ORB-SLAM3) or always "
                  "(in full: the tracker before 2026-12-24)")
      ->capture_default_str();
  cmd->add_option("--segmenter", args->segmenter,
                  "YOLO-seg ONNX model (YOLOv8/YOLO11-seg export, opset 12; docs/"
                  "detection_format.md §4) run on every frame: the 2D detections of --objects "
                  "when --detections is not given, and the movable masks when --movable-masks is "
                  "not given");
  cmd->add_option("--segmenter-classes", args->segmenter_classes,
                  "the segmenter model's class names in index order, comma-separated (default: "
                  "the 80 COCO names, person as pedestrian)")
      ->delimiter(',');
  cmd->add_flag("--quiet", args->quiet, "no progress line");
  cmd->footer(
      "Outputs in --out: trajectory.tum (tracked frames), trajectory.kitti (one line per input\n"
      "frame), keyframes.tum, map_points.ply, map.glb, stats.json and, with --objects,\n"
      "objects.json and meshes/ (docs/slam.md, docs/objects.md).\n"
      "Examples:\n"
      "  dspslam sim --preset demo --out out/demo && dspslam run --sequence out/demo --out "
      "out/run\n"
      "  dspslam run --sequence out/demo --out out/run --objects \\\n"
      "      --detections out/demo/detections/2d --detections-3d out/demo/detections/3d\n"
      "  dspslam run --kitti-raw 2011_09_26/2011_09_26_drive_0052_sync --out out/kitti\n"
      "  dspslam run --sequence out/loop --out out/run --loop-closing --save-map out/loop.dspmap\n"
      "  dspslam run --sequence out/loop2 --out out/loc --load-map out/loop.dspmap "
      "--localize-only\n"
      "  dspslam run --sequence out/demo --out out/rt --mode realtime --preload\n"
      "Exit codes: 0 done, 2 bad input or command line (the message names the file, key or\n"
      "option), 1 any other failure.");
  cmd->callback([args] { Run(*args); });
}

}  // namespace dspslam::cli
