// `dspslam eval ...`: evaluation against ground truth. `eval traj` measures a trajectory (ATE,
// RPE, KITTI drift) after association and alignment; `eval objects` measures the object map of a
// run against the simulator's object ground truth (recall, duplicates, pose and shape errors).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <cmath>
#include <iostream>
#include <memory>
#include <string>

#include "cli_checks.h"
#include "commands.h"
#include "core/error.h"
#include "eval/object_metrics.h"
#include "eval/trajectory_report.h"
#include "io/trajectory_io.h"

namespace dspslam::cli {
namespace {

struct EvalTrajArgs {
  std::string gt;
  std::string est;
  std::string align = "se3";
  std::string format = "auto";
  std::string associate = "auto";
  double max_dt_s = 0.01;
  int rpe_delta = 1;
  double rpe_delta_m = 0.0;
  std::vector<std::string> align_like;  ///< EST GT: fit the alignment to this pair instead
  std::string json;
};

io::TrajectoryFormat FormatOf(const std::string& path, const std::string& format) {
  if (format == "auto") return io::GuessTrajectoryFormat(path);
  const auto parsed = io::ParseTrajectoryFormat(format);
  if (!parsed)
    core::ThrowInputError("--format", "expected auto, tum or kitti, got '" + format + "'");
  return *parsed;
}

void RunEvalTraj(const EvalTrajArgs& args) {
  const io::TrajectoryFormat gt_format = FormatOf(args.gt, args.format);
  const io::TrajectoryFormat est_format = FormatOf(args.est, args.format);
  const io::Trajectory gt = io::ReadTrajectory(args.gt, gt_format);
  const io::Trajectory est = io::ReadTrajectory(args.est, est_format);
  if (gt.empty()) core::ThrowInputError(args.gt, "holds no poses (ground truth, --gt)");
  if (est.empty()) core::ThrowInputError(args.est, "holds no poses (estimate, --est)");

  eval::TrajectoryEvalOptions options;
  const bool any_kitti =
      gt_format == io::TrajectoryFormat::kKitti || est_format == io::TrajectoryFormat::kKitti;
  if (args.associate == "auto") {
    options.association =
        any_kitti ? eval::AssociationMode::kIndex : eval::AssociationMode::kTimestamp;
  } else {
    options.association = *eval::ParseAssociationMode(args.associate);  // checked by CLI11
  }
  if (options.association == eval::AssociationMode::kIndex && gt.size() != est.size()) {
    // Pairing line by line is only right when both files have one line per frame.
    core::ThrowInputError(
        "--est " + args.est + " against --gt " + args.gt,
        fmt::format("{} estimated poses against {} ground-truth poses: pairing by line index "
                    "(a KITTI file has no times) needs one line per frame in both (dspslam run "
                    "writes trajectory.kitti so); give TUM files (paired by time) instead",
                    est.size(), gt.size()));
  }
  options.alignment = *eval::ParseAlignmentMode(args.align);  // checked by CLI11
  options.max_dt_ns = static_cast<int64_t>(std::llround(args.max_dt_s * 1e9));
  options.rpe.delta_frames = args.rpe_delta;
  options.rpe.delta_m = args.rpe_delta_m;
  if (!args.align_like.empty()) {
    // The frame of a saved map: the alignment of the run that made it, against its own drive.
    const std::string& ref_est = args.align_like[0];
    const std::string& ref_gt = args.align_like[1];
    const io::Trajectory re = io::ReadTrajectory(ref_est, FormatOf(ref_est, args.format));
    const io::Trajectory rg = io::ReadTrajectory(ref_gt, FormatOf(ref_gt, args.format));
    eval::TrajectoryEvalOptions ref = options;
    try {
      options.given_alignment = eval::EvaluateTrajectory(rg, re, ref).T_gt_est;
    } catch (const core::InputError& e) {
      core::ThrowInputError("--align-like " + ref_est + " " + ref_gt, e.what());
    }
  }

  eval::TrajectoryReport report;
  try {
    report = eval::EvaluateTrajectory(gt, est, options);
  } catch (const core::InputError& e) {
    core::ThrowInputError("--est " + args.est + " against --gt " + args.gt, e.what());
  }
  report.gt_name = args.gt;
  report.est_name = args.est;
  report.gt_format = io::ToString(gt_format);
  report.est_format = io::ToString(est_format);
  std::cout << eval::FormatReportTable(report) << std::flush;
  if (!args.json.empty()) {
    eval::WriteReportJson(report, args.json);
    spdlog::info("wrote {}", args.json);
  }
}

struct EvalObjectsArgs {
  std::string gt;
  std::string est;
  std::string json;
  double radius_m = 2.0;
  double max_range_m = 25.0;
  int min_keyframes = 3;
  int min_pixels = 100;
  double max_dt_s = 0.01;
  int chamfer_samples = 10000;
  bool positions_only = false;
};

void RunEvalObjects(const EvalObjectsArgs& args) {
  eval::ObjectEvalOptions options;
  options.match_radius_m = args.radius_m;
  options.max_range_m = args.max_range_m;
  options.min_keyframes = args.min_keyframes;
  options.min_pixels = args.min_pixels;
  options.max_dt_ns = static_cast<int64_t>(std::llround(args.max_dt_s * 1e9));
  options.chamfer_samples = args.chamfer_samples;
  options.align_with_orientations = !args.positions_only;

  const eval::ObjectGroundTruth gt = eval::ReadObjectGroundTruth(args.gt);
  const eval::ObjectEstimate est = eval::ReadObjectEstimate(args.est);
  eval::ObjectReport report;
  try {
    report = eval::EvaluateObjects(gt, est, options);
  } catch (const core::InputError& e) {
    // Errors about the pair (clocks, alignment) name neither folder; file errors already do.
    const std::string what = e.what();
    if (what.rfind("object evaluation", 0) != 0) throw;
    core::ThrowInputError("--est " + args.est + " against --gt " + args.gt, what);
  }
  report.gt_name = args.gt;
  report.est_name = args.est;
  std::cout << eval::FormatReportTable(report) << std::flush;
  if (!args.json.empty()) {
    eval::WriteReportJson(report, args.json);
    spdlog::info("wrote {}", args.json);
  }
}

void AddEvalObjectsCommand(CLI::App* eval) {
  CLI::App* objects = eval->add_subcommand(
      "objects",
      "Compare a run's object map with the simulator's object ground truth: recall, "
      "duplicates, false positives, class accuracy, position, yaw and shape (Chamfer) errors");
  objects->footer(
      "What it does:\n"
      "  1. aligns the run's SLAM world to the ground-truth world: SE3 fitted to the camera\n"
      "     trajectory (OUT/trajectory.tum against SEQUENCE/groundtruth/poses_tum.txt, paired\n"
      "     by timestamp), using the positions and points 1 m along each camera axis (a straight\n"
      "     drive does not fix the roll from positions alone; --positions-only turns this off);\n"
      "  2. counts the ground-truth objects that the run should have mapped: seen in at least\n"
      "     --min-keyframes keyframes (OUT/keyframes.tum), where seen = at least --min-pixels\n"
      "     pixels in groundtruth/masks/<frame>.png and the centre within --max-range of the\n"
      "     camera;\n"
      "  3. matches estimated and ground-truth objects one-to-one, greedily by the distance of\n"
      "     the box centres on the ground plane, up to --radius;\n"
      "  4. reports recall, duplicate and false-positive rates, class accuracy, centre error,\n"
      "     yaw error (also modulo 180 deg) and the Chamfer distance of the meshes (% of the\n"
      "     ground-truth box diagonal), overall and per class, and a line per estimated object.\n"
      "  Prints a table on stdout; --json writes every number to a file.\n"
      "Example:\n"
      "  dspslam sim --preset demo --out out/demo && dspslam run --sequence out/demo --out "
      "out/run\n"
      "  dspslam eval objects --gt out/demo --est out/run --json out/run/eval_objects.json\n"
      "Definitions and the JSON schema: docs/eval.md.\n");
  auto args = std::make_shared<EvalObjectsArgs>();
  objects
      ->add_option("--gt", args->gt,
                   "sequence folder with groundtruth/ (objects.json, masks/, meshes/, "
                   "poses_tum.txt) and camera0/timestamps.txt")
      ->required()
      ->type_name("SEQUENCE_DIR");
  objects
      ->add_option("--est", args->est,
                   "output folder of `dspslam run` (objects.json, trajectory.tum, keyframes.tum)")
      ->required()
      ->type_name("OUT_DIR");
  objects->add_option("--json", args->json, "also write all numbers as JSON to this file")
      ->type_name("FILE");
  objects
      ->add_option("--radius", args->radius_m,
                   "largest ground-plane distance of the box centres of a match, m")
      ->check(CLI::Range(0.001, 100000.0))
      ->capture_default_str()
      ->type_name("M");
  objects
      ->add_option("--max-range", args->max_range_m,
                   "a keyframe sees a ground-truth object only within this distance, m")
      ->check(CLI::Range(0.001, 100000.0))
      ->capture_default_str()
      ->type_name("M");
  objects
      ->add_option("--min-keyframes", args->min_keyframes,
                   "keyframes that must see a ground-truth object for it to count")
      ->check(Positive())
      ->capture_default_str()
      ->type_name("N");
  objects
      ->add_option("--min-pixels", args->min_pixels,
                   "mask pixels an object needs in a keyframe to be seen there")
      ->check(Positive())
      ->capture_default_str()
      ->type_name("N");
  objects
      ->add_option("--max-dt", args->max_dt_s,
                   "time tolerance pairing estimated and ground-truth camera poses, and "
                   "keyframes with camera frames, s (at most 1e6)")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str()
      ->type_name("SECONDS");
  objects
      ->add_option("--chamfer-samples", args->chamfer_samples,
                   "points sampled on each mesh for the Chamfer distance")
      ->check(CLI::Range(100, 10000000))
      ->capture_default_str()
      ->type_name("N");
  objects->add_flag("--positions-only", args->positions_only,
                    "align on the camera positions alone (like `eval traj --align se3`)");
  objects->callback([args] { RunEvalObjects(*args); });
}

}  // namespace

void AddEvalCommands(CLI::App& app) {
  CLI::App* eval = app.add_subcommand(
      "eval",
      "Evaluate results against ground truth (trajectories: `eval traj`, object maps: `eval "
      "objects`, loop closures: `eval loops`)");
  eval->require_subcommand(1);
  eval->footer(
      "Run `dspslam eval traj --help` for the trajectory metrics and `dspslam eval objects "
      "--help`\n"
      "for the object metrics, with their options.\n");

  CLI::App* traj = eval->add_subcommand(
      "traj", "Compare an estimated trajectory with the ground truth: ATE, RPE and KITTI drift");
  traj->footer(
      "What it does:\n"
      "  1. reads both files: TUM (`t tx ty tz qx qy qz qw`, t in seconds) or KITTI (12 numbers\n"
      "     of the 3x4 matrix [R|t] per line, no times: line i is at i x 0.1 s);\n"
      "  2. pairs the poses: by timestamp (each estimate with the nearest ground-truth pose\n"
      "     within --max-dt, one-to-one, in order) or by line index (KITTI);\n"
      "  3. aligns the estimate to the ground truth by least squares on the paired positions:\n"
      "     se3 (rotation + translation, like evo -a), sim3 (and scale, like evo -as; use it for\n"
      "     monocular runs) or none; or with --align-like EST GT applies the alignment fitted to\n"
      "     another pair (a drive localised in a saved map, in the frame of the mapping run);\n"
      "  4. reports ATE (position error in m and rotation error in deg after alignment: rmse,\n"
      "     mean, median, std, max), RPE (error of the relative motion over --rpe-delta frames\n"
      "     or --rpe-delta-m metres) and the KITTI odometry drift (t_rel in %, r_rel in\n"
      "     deg/100 m, over all segments of 100, 200, ..., 800 m; n/a below 100 m of path).\n"
      "  Prints a table on stdout; --json writes the same numbers to a file.\n"
      "Examples:\n"
      "  dspslam eval traj --gt tests/data/example_gt.tum --est tests/data/example_est.tum "
      "--align sim3\n"
      "  dspslam eval traj --gt 00.txt --est CameraTrajectory_kitti.txt --json report.json\n"
      "  dspslam eval traj --gt drive2/groundtruth/poses_tum.txt --est loc/trajectory.tum \\\n"
      "      --align-like map/trajectory.tum drive1/groundtruth/poses_tum.txt\n"
      "Formulas, association rules and the JSON schema: docs/eval.md.\n");
  auto args = std::make_shared<EvalTrajArgs>();
  traj->add_option("--gt", args->gt, "ground-truth trajectory file (TUM or KITTI)")
      ->required()
      ->type_name("FILE");
  traj->add_option("--est", args->est, "estimated trajectory file (TUM or KITTI)")
      ->required()
      ->type_name("FILE");
  traj->add_option("--align", args->align,
                   "alignment of the estimate before measuring: se3 (rotation + translation), "
                   "sim3 (also scale, for monocular runs) or none")
      ->check(CLI::IsMember({"se3", "sim3", "none"}))
      ->capture_default_str();
  traj->add_option("--align-like", args->align_like,
                   "fit the alignment to another pair, EST GT, and apply it to this one: a drive "
                   "localised in a saved map (run --load-map --localize-only), measured in the "
                   "frame of the run that made the map, EST its trajectory and GT its ground "
                   "truth")
      ->expected(2)
      ->type_name("EST GT");
  traj->add_option("--format", args->format,
                   "file format of both files: auto (8 numbers per line = TUM, 12 = KITTI), tum "
                   "or kitti")
      ->check(CLI::IsMember({"auto", "tum", "kitti"}))
      ->capture_default_str();
  traj->add_option("--associate", args->associate,
                   "pose pairing: auto (index if a file is KITTI, else timestamp), timestamp or "
                   "index")
      ->check(CLI::IsMember({"auto", "timestamp", "index"}))
      ->capture_default_str();
  traj->add_option("--max-dt", args->max_dt_s,
                   "timestamp association: largest time difference in seconds between paired "
                   "poses (each estimate takes the nearest ground-truth pose, one-to-one); at most "
                   "1e6 (nanoseconds must fit 64 bits)")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str()
      ->type_name("SECONDS");
  traj->add_option("--rpe-delta", args->rpe_delta,
                   "RPE step in associated frames (pose k against pose k + N)")
      ->check(Positive())
      ->capture_default_str()
      ->type_name("N");
  traj->add_option("--rpe-delta-m", args->rpe_delta_m,
                   "RPE step as ground-truth path distance in metres (overrides --rpe-delta when "
                   "> 0)")
      ->check(NonNegative())
      ->type_name("METRES");
  traj->add_option("--json", args->json, "also write all numbers as JSON to this file")
      ->type_name("FILE");
  traj->callback([args] { RunEvalTraj(*args); });

  AddEvalObjectsCommand(eval);
  AddEvalLoopsCommand(eval);
  AddEvalDetectionsCommand(eval);
}

}  // namespace dspslam::cli
