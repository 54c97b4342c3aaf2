// `dspslam detect`: the classical LiDAR detector alone on a sequence's scans, written as KITTI
// label files (camera frame) and as the simulator's 3D JSON (LiDAR frame), so that a user can
// look at what the object layer will get, or check their own detector's files.
// `dspslam eval detections`: 3D boxes against the ground truth (eval/detection_metrics.h).
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "camera/camera_model.h"
#include "commands.h"
#include "core/error.h"
#include "core/files.h"
#include "core/timing.h"
#include "detect/lidar_detector.h"
#include "eval/detection_metrics.h"
#include "io/detection_files.h"
#include "io/file_names.h"
#include "io/sequence.h"
#include "progress.h"
#include "sequence_input.h"

namespace dspslam::cli {
namespace {

namespace fs = std::filesystem;

struct DetectArgs {
  SequenceInput input;
  std::string out;
  int every = 1;
  std::string traffic_side = "right";
  bool quiet = false;
};

void RunDetect(const DetectArgs& args) {
  const std::unique_ptr<io::Sequence> seq = args.input.Open("dspslam detect");
  const io::SequenceInfo& info = seq->info();
  if (!info.settings.lidar || info.num_scans() == 0) {
    core::ThrowInputError(args.out, "the sequence has no LiDAR scans to detect objects in");
  }
  if (args.every < 1) core::ThrowInputError("--every", "must be >= 1");
  const fs::path out = args.out;
  const std::unique_ptr<camera::CameraModel> camera = camera::MakeCamera(info.settings.camera);
  const geometry::SE3 T_cam_lidar = info.settings.lidar->T_cam_lidar;
  detect::LidarDetectorOptions options;
  const std::optional<detect::TrafficSide> side = detect::ParseTrafficSide(args.traffic_side);
  if (!side) {
    core::ThrowInputError("--traffic-side " + args.traffic_side, "expected right, left or none");
  }
  options.traffic_side = *side;
  const detect::LidarDetector detector(options);
  ProgressLine progress;
  core::Timer timer;
  int scans = 0, boxes = 0;
  std::map<std::string, int> per_class;
  for (int s = 0; s < info.num_scans(); s += args.every) {
    const std::vector<detect::Detection3D> found = detector.Detect(seq->ReadScan(s));
    io::WriteDetections3D(out / "3d" / io::NumberedFileName(s, ".json"), found, s,
                          info.scan_times_ns[s]);
    io::WriteKittiLabels(out / "label_2" / io::NumberedFileName(s, ".txt"), found, T_cam_lidar,
                         *camera);
    ++scans;
    boxes += static_cast<int>(found.size());
    for (const detect::Detection3D& d : found) ++per_class[d.cls];
    if (!args.quiet) {
      progress.Update(fmt::format("[detect] scan {}/{}  {} boxes  {:.1f} s", s + 1,
                                  info.num_scans(), boxes, timer.ElapsedMs() * 1e-3),
                      s + args.every >= info.num_scans());
    }
  }
  std::printf("%d scans, %d boxes (", scans, boxes);
  bool first = true;
  for (const auto& [cls, n] : per_class) {
    std::printf("%s%s %d", first ? "" : ", ", cls.c_str(), n);
    first = false;
  }
  std::printf(")\nwrote %s/{3d/*.json (LiDAR frame), label_2/*.txt (KITTI, camera frame)}\n",
              out.string().c_str());
}

struct EvalDetectionsArgs {
  std::string gt, est, json;
  SequenceInput calibration;
  eval::DetectionEvalOptions options;
};

// The box files of a folder by stem (000012.json, 000012.txt): one per frame or scan.
std::map<std::string, fs::path> BoxFiles(const std::string& dir, const std::string& what) {
  if (!fs::is_directory(dir)) core::ThrowInputError(what + " " + dir, "not a folder");
  std::map<std::string, fs::path> files;
  for (const fs::directory_entry& e : fs::directory_iterator(dir)) {
    const std::string ext = e.path().extension().string();
    if (!e.is_regular_file() || (ext != ".json" && ext != ".txt")) continue;
    const auto [it, fresh] = files.emplace(e.path().stem().string(), e.path());
    if (!fresh) {
      core::ThrowInputError(e.path().string(),
                            "two box files for frame " + it->first + " (.json and .txt)");
    }
  }
  if (files.empty()) {
    core::ThrowInputError(what + " " + dir, "no box files (*.json or KITTI *.txt labels)");
  }
  return files;
}

void RunEvalDetections(const EvalDetectionsArgs& args) {
  // KITTI label files are in a camera frame: without a calibration, the camera's axes with the
  // LiDAR's (x forward, y left, z up) at the same origin. IoUs do not depend on the origin, so
  // when both sides are KITTI files that is exact; a calibration is needed only to compare
  // KITTI files with LiDAR-frame JSON.
  geometry::Mat3 R_cam_lidar;
  R_cam_lidar << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  geometry::SE3 T_cam_lidar(R_cam_lidar, geometry::Vec3::Zero());
  if (args.calibration.given()) {
    const std::unique_ptr<io::Sequence> seq = args.calibration.Open("dspslam eval detections");
    if (!seq->info().settings.lidar) {
      core::ThrowInputError("--sequence", "has no LiDAR calibration (LiDAR.T_cam_lidar)");
    }
    T_cam_lidar = seq->info().settings.lidar->T_cam_lidar;
  }
  const std::map<std::string, fs::path> gt = BoxFiles(args.gt, "--gt");
  const std::map<std::string, fs::path> est = BoxFiles(args.est, "--est");
  std::vector<eval::FrameBoxes> frames;
  int missing = 0;
  for (const auto& [stem, path] : gt) {
    eval::FrameBoxes& f = frames.emplace_back();
    f.first = io::ReadDetections3D(path, T_cam_lidar);
    if (auto e = est.find(stem); e != est.end()) {
      f.second = io::ReadDetections3D(e->second, T_cam_lidar);
    } else {
      ++missing;  // nothing detected in that frame
    }
  }
  int unmatched = 0;
  for (const auto& [stem, path] : est) unmatched += !gt.count(stem);
  if (unmatched > 0) {
    spdlog::warn("{} files of --est have no ground truth of the same name and are not scored",
                 unmatched);
  }
  const eval::DetectionReport r = eval::EvaluateDetections(frames, args.options);
  std::printf("Detection evaluation: %d frames (ground truth %s, detections %s", r.frames,
              args.gt.c_str(), args.est.c_str());
  std::printf(missing ? ", %d frames without a detection file)\n" : ")\n", missing);
  std::printf("  %-11s %5s %5s", "class", "gt", "det");
  for (const eval::DetectionScores& s :
       r.classes.empty() ? std::vector<eval::DetectionScores>{} : r.classes.front().scores) {
    std::printf("  %3s@%.2f P / R / AP     ", s.iou_kind == "bev" ? "BEV" : "3D", s.iou);
  }
  std::printf("  yaw error median (axis), flipped\n");
  for (const eval::ClassDetectionReport& c : r.classes) {
    std::printf("  %-11s %5d %5d", c.cls.c_str(), c.ground_truth, c.detections);
    for (const eval::DetectionScores& s : c.scores) {
      std::printf("  %5.3f / %5.3f / %5.3f ", s.precision, s.recall, s.ap);
    }
    std::printf("  %5.1f° (%4.1f°), %4.1f %% of %d\n", c.yaw_error_median_deg,
                c.axis_error_median_deg, 100 * c.flipped_share, c.yaw_pairs);
  }
  if (args.json.empty()) return;
  nlohmann::ordered_json j;
  j["frames"] = r.frames;
  j["frames_without_detections_file"] = missing;
  nlohmann::ordered_json classes = nlohmann::ordered_json::object();
  for (const eval::ClassDetectionReport& c : r.classes) {
    nlohmann::ordered_json e;
    e["ground_truth"] = c.ground_truth;
    e["detections"] = c.detections;
    for (const eval::DetectionScores& s : c.scores) {
      e[fmt::format("{}_{:.2f}", s.iou_kind, s.iou)] = {
          {"tp", s.tp},         {"fp", s.fp}, {"fn", s.fn}, {"precision", s.precision},
          {"recall", s.recall}, {"ap", s.ap}};
    }
    e["yaw"] = {{"pairs", c.yaw_pairs},
                {"error_median_deg", c.yaw_error_median_deg},
                {"axis_error_median_deg", c.axis_error_median_deg},
                {"flipped_share", c.flipped_share}};
    classes[c.cls] = std::move(e);
  }
  j["classes"] = std::move(classes);
  core::WriteFileAtomically(args.json, [&](std::ostream& out) { out << j.dump(2) << "\n"; });
  spdlog::info("wrote {}", args.json);
}

}  // namespace

void AddDetectCommand(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand(
      "detect",
      "Run the classical LiDAR 3D detector alone on a sequence's scans and write its boxes "
      "(KITTI labels and JSON)");
  auto args = std::make_shared<DetectArgs>();
  args->input.AddOptions(cmd, "input", "the sequence (exactly one)");
  cmd->add_option("--out", args->out, "folder for 3d/<scan>.json and label_2/<scan>.txt")
      ->required();
  cmd->add_option("--every", args->every, "every N-th scan only")->capture_default_str();
  cmd->add_option("--traffic-side", args->traffic_side,
                  "right, left or none: vehicles beyond the road's centre line face the other "
                  "way (the settings key Objects.traffic_side for `run`)")
      ->capture_default_str();
  cmd->add_flag("--quiet", args->quiet, "no progress line");
  cmd->footer(
      "Boxes are written per scan: 3d/<scan>.json in the LiDAR frame (the simulator's\n"
      "detections/3d format, what `dspslam run --detections-3d` reads) and label_2/<scan>.txt\n"
      "as KITTI labels in the camera frame (only the boxes the camera sees; score last).\n"
      "Examples:\n"
      "  dspslam detect --kitti-raw ../shared/data/kitti_raw_0052_78 --out out/det\n"
      "  dspslam eval detections --gt SEQ/groundtruth/boxes_3d --est out/det/3d\n");
  cmd->callback([args] { RunDetect(*args); });
}

void AddEvalDetectionsCommand(CLI::App* eval) {
  CLI::App* cmd = eval->add_subcommand(
      "detections",
      "Score 3D boxes against the ground truth: precision, recall and AP at BEV and 3D IoU per "
      "class, heading error");
  auto args = std::make_shared<EvalDetectionsArgs>();
  cmd->add_option("--gt", args->gt,
                  "folder of ground-truth box files, one per frame (JSON in the LiDAR frame, e.g. "
                  "a simulated sequence's groundtruth/boxes_3d, or KITTI label_2 *.txt)")
      ->required();
  cmd->add_option("--est", args->est, "folder of detection files of the same names and formats")
      ->required();
  args->calibration.AddOptions(cmd, "calibration",
                               "optional: the sequence whose calibration KITTI label files are in");
  cmd->add_option("--iou", args->options.iou_thresholds, "IoU thresholds, BEV and 3D")
      ->delimiter(',')
      ->capture_default_str();
  cmd->add_option("--json", args->json, "also write the numbers as JSON to this file");
  cmd->footer(
      "Per class, detections are matched greedily by descending score, each to the unmatched\n"
      "ground-truth box it overlaps most; a match at IoU >= the threshold is a true positive.\n"
      "P and R count every detection (no score threshold); AP is KITTI's 40-point interpolated\n"
      "average precision. No difficulty levels: every ground-truth box counts. The heading error\n"
      "is over the pairs matched at BEV IoU >= 0.5, in [0, 180] degrees; the axis error takes it\n"
      "modulo 180 (front and back alike); flipped counts pairs turned by more than 90 degrees.\n"
      "Example:\n"
      "  dspslam eval detections --gt SEQ/groundtruth/boxes_3d --est SEQ/detections/3d\n");
  cmd->callback([args] {
    for (double t : args->options.iou_thresholds) {
      if (!(t > 0 && t <= 1)) core::ThrowInputError("--iou", "thresholds must be in (0, 1]");
    }
    RunEvalDetections(*args);
  });
}

}  // namespace dspslam::cli
