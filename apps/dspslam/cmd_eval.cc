// `dspslam eval ...`: evaluation against ground truth. `eval traj` measures a trajectory (ATE,
// RPE, KITTI drift) after association and alignment; `eval objects` will join it later.
#include <spdlog/spdlog.h>

#include <cmath>
#include <iostream>
#include <memory>
#include <string>

#include "commands.h"
#include "core/error.h"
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
  std::string json;
};

io::TrajectoryFormat FormatOf(const std::string& path, const std::string& format) {
  if (format == "auto") return io::GuessTrajectoryFormat(path);
  const auto parsed = io::ParseTrajectoryFormat(format);
  if (!parsed) core::ThrowInputError("--format", "expected auto, tum or kitti, got '" + format + "'");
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
    options.association = any_kitti ? eval::AssociationMode::kIndex
                                    : eval::AssociationMode::kTimestamp;
  } else {
    options.association = *eval::ParseAssociationMode(args.associate);  // checked by CLI11
  }
  options.alignment = *eval::ParseAlignmentMode(args.align);  // checked by CLI11
  options.max_dt_ns = static_cast<int64_t>(std::llround(args.max_dt_s * 1e9));
  options.rpe.delta_frames = args.rpe_delta;
  options.rpe.delta_m = args.rpe_delta_m;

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

}  // namespace

void AddEvalCommands(CLI::App& app) {
  CLI::App* eval = app.add_subcommand(
      "eval", "Evaluate results against ground truth (trajectories: `eval traj`)");
  eval->require_subcommand(1);
  eval->footer(
      "Run `dspslam eval traj --help` for the trajectory metrics and their options.\n");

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
      "     monocular runs) or none;\n"
      "  4. reports ATE (position error in m and rotation error in deg after alignment: rmse,\n"
      "     mean, median, std, max), RPE (error of the relative motion over --rpe-delta frames\n"
      "     or --rpe-delta-m metres) and the KITTI odometry drift (t_rel in %, r_rel in\n"
      "     deg/100 m, over all segments of 100, 200, ..., 800 m; n/a below 100 m of path).\n"
      "  Prints a table on stdout; --json writes the same numbers to a file.\n"
      "Examples:\n"
      "  dspslam eval traj --gt tests/data/example_gt.tum --est tests/data/example_est.tum "
      "--align sim3\n"
      "  dspslam eval traj --gt 00.txt --est CameraTrajectory_kitti.txt --json report.json\n"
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
                   "poses (each estimate takes the nearest ground-truth pose, one-to-one)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str()
      ->type_name("SECONDS");
  traj->add_option("--rpe-delta", args->rpe_delta,
                   "RPE step in associated frames (pose k against pose k + N)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str()
      ->type_name("N");
  traj->add_option("--rpe-delta-m", args->rpe_delta_m,
                   "RPE step as ground-truth path distance in metres (overrides --rpe-delta when "
                   "> 0)")
      ->check(CLI::NonNegativeNumber)
      ->type_name("METRES");
  traj->add_option("--json", args->json, "also write all numbers as JSON to this file")
      ->type_name("FILE");
  traj->callback([args] { RunEvalTraj(*args); });
}

}  // namespace dspslam::cli
