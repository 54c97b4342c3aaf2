// `dspslam eval loops`: the loops a run closed (stats.json) against the ground-truth trajectory.
#include <spdlog/spdlog.h>

#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "commands.h"
#include "core/error.h"
#include "core/files.h"
#include "eval/loop_metrics.h"
#include "io/trajectory_io.h"

namespace dspslam::cli {
namespace {

struct EvalLoopsArgs {
  std::string gt, stats, json;
  eval::LoopEvalOptions options;
};

std::vector<eval::LoopTimes> ReadLoops(const std::string& path) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(core::ReadFileToString(path));
  } catch (const nlohmann::json::exception& e) {
    core::ThrowInputError(path, std::string("not JSON: ") + e.what());
  }
  if (!j.contains("loops") || !j["loops"].is_array()) {
    core::ThrowInputError(path, "no \"loops\" array (a stats.json of `dspslam run`?)");
  }
  std::vector<eval::LoopTimes> out;
  for (const nlohmann::json& l : j["loops"]) {
    if (!l.contains("t_s") || !l.contains("match_t_s")) {
      core::ThrowInputError(path, "loops[]: needs t_s and match_t_s");
    }
    out.push_back({l["t_s"].get<double>(), l["match_t_s"].get<double>()});
  }
  return out;
}

void RunEvalLoops(const EvalLoopsArgs& args) {
  const io::Trajectory gt = io::ReadTrajectoryTum(args.gt);
  if (gt.empty()) core::ThrowInputError(args.gt, "no poses");
  const eval::LoopReport r = eval::EvaluateLoops(gt, ReadLoops(args.stats), args.options);
  std::printf("Loop evaluation\n  ground truth  %s\n  run stats     %s\n", args.gt.c_str(),
              args.stats.c_str());
  std::printf("  loops closed  %d: %d true, %d false (cameras > %.1f m apart)\n", r.loops,
              r.true_loops, r.false_loops, args.options.true_loop_distance_m);
  std::printf(
      "  revisits      same direction %d, detected %d; opposite direction %d, detected %d\n",
      r.same_direction, r.same_direction_detected, r.opposite, r.opposite_detected);
  const double t0 = static_cast<double>(gt.front().t_ns) * 1e-9;  // times from the start
  for (const eval::Revisit& v : r.revisits) {
    std::printf("    %7.1f - %7.1f s  %-8s %s\n", v.start_s - t0, v.end_s - t0,
                v.same_direction ? "same" : "opposite", v.detected ? "detected" : "-");
  }
  if (args.json.empty()) return;
  nlohmann::ordered_json j;
  j["loops"] = r.loops;
  j["true_loops"] = r.true_loops;
  j["false_loops"] = r.false_loops;
  j["loop_distance_m"] = r.loop_distance_m;
  j["revisits"] = {{"same_direction", r.same_direction},
                   {"same_direction_detected", r.same_direction_detected},
                   {"opposite", r.opposite},
                   {"opposite_detected", r.opposite_detected}};
  j["recall_same_direction"] =
      r.same_direction > 0 ? nlohmann::json(double(r.same_direction_detected) / r.same_direction)
                           : nlohmann::json(nullptr);
  core::WriteFileAtomically(args.json, [&](std::ostream& out) { out << j.dump(2) << "\n"; });
  spdlog::info("wrote {}", args.json);
}

}  // namespace

void AddEvalLoopsCommand(CLI::App* eval) {
  CLI::App* cmd = eval->add_subcommand(
      "loops",
      "Check a run's closed loops against the ground truth: true and false loops, "
      "revisits of the drive found");
  cmd->footer(
      "A loop is true when the ground-truth cameras of its two keyframes were within\n"
      "--true-distance. A revisit is a stretch of the drive within --radius of where the camera\n"
      "was at least --min-gap earlier, same direction when the optical axes differ by less than\n"
      "--max-heading (what a forward camera can recognise), opposite when by more than 180 minus\n"
      "it; it is detected when a true loop closes during it.\n"
      "Example:\n"
      "  dspslam run --sequence out/city --out out/run --loop-closing\n"
      "  dspslam eval loops --gt out/city/groundtruth/poses_tum.txt --stats out/run/stats.json\n");
  auto args = std::make_shared<EvalLoopsArgs>();
  cmd->add_option("--gt", args->gt, "ground-truth camera trajectory (TUM)")->required();
  cmd->add_option("--stats", args->stats, "stats.json of `dspslam run --loop-closing`")->required();
  cmd->add_option("--json", args->json, "also write the numbers as JSON to this file");
  cmd->add_option("--true-distance", args->options.true_loop_distance_m,
                  "largest camera distance of a true loop, m")
      ->capture_default_str();
  cmd->add_option("--radius", args->options.revisit_radius_m, "revisit radius, m")
      ->capture_default_str();
  cmd->add_option("--min-gap", args->options.min_gap_s,
                  "a revisit returns at least this long after the first pass, s")
      ->capture_default_str();
  cmd->add_option("--max-heading", args->options.max_heading_deg,
                  "same-direction heading tolerance, deg")
      ->capture_default_str();
  cmd->callback([args] {
    try {
      args->options.Check();
    } catch (const std::invalid_argument& e) {
      core::ThrowInputError("dspslam eval loops", e.what());
    }
    RunEvalLoops(*args);
  });
}

}  // namespace dspslam::cli
