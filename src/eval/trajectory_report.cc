#include "eval/trajectory_report.h"

#include <fmt/format.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <numbers>
#include <stdexcept>

#include "core/error.h"
#include "core/files.h"
#include "geometry/so3.h"

namespace dspslam::eval {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;
constexpr const char* kWhere = "trajectory evaluation";

using Json = nlohmann::ordered_json;

Json StatsJson(const core::Summary& s) {
  Json j;
  j["count"] = s.count;
  for (const auto& [key, value] :
       {std::pair{"rmse", s.rmse}, std::pair{"mean", s.mean}, std::pair{"median", s.median},
        std::pair{"std", s.stddev}, std::pair{"min", s.min}, std::pair{"max", s.max}}) {
    if (s.count == 0) {
      j[key] = nullptr;
    } else {
      j[key] = value;
    }
  }
  return j;
}

Json MatrixJson(const Eigen::MatrixXd& M) {
  Json rows = Json::array();
  for (Eigen::Index r = 0; r < M.rows(); ++r) {
    Json row = Json::array();
    for (Eigen::Index c = 0; c < M.cols(); ++c) row.push_back(M(r, c));
    rows.push_back(row);
  }
  return rows;
}

std::string StatsRow(const char* label, const core::Summary& s) {
  if (s.count == 0) return fmt::format("  {:<22}{:>10}\n", label, "n/a");
  return fmt::format("  {:<22}{:>10.4f}{:>10.4f}{:>10.4f}{:>10.4f}{:>10.4f}{:>8}\n", label, s.rmse,
                     s.mean, s.median, s.stddev, s.max, s.count);
}

std::string RpeDeltaText(const RpeOptions& options) {
  if (options.delta_m > 0) return fmt::format("{:g} m", options.delta_m);
  return fmt::format("{} frame{}", options.delta_frames, options.delta_frames == 1 ? "" : "s");
}

}  // namespace

void TrajectoryEvalOptions::Check() const {
  if (max_dt_ns < 0) {
    throw std::invalid_argument("TrajectoryEvalOptions.max_dt_ns must be >= 0, got " +
                                std::to_string(max_dt_ns));
  }
  rpe.Check();
  drift.Check();
}

TrajectoryReport EvaluateTrajectory(const io::Trajectory& gt, const io::Trajectory& est,
                                    const TrajectoryEvalOptions& options) {
  options.Check();
  if (gt.empty()) core::ThrowInputError(kWhere, "the ground truth holds no poses");
  if (est.empty()) core::ThrowInputError(kWhere, "the estimate holds no poses");

  TrajectoryReport report;
  report.gt_poses = gt.size();
  report.est_poses = est.size();
  const Association association = options.association == AssociationMode::kTimestamp
                                      ? AssociateByTimestamp(gt, est, options.max_dt_ns)
                                      : AssociateByIndex(gt, est);
  report.association_mode = association.mode;
  report.max_dt_ns = association.max_dt_ns;
  report.associated = association.pairs.size();
  report.warnings = association.warnings;
  const std::size_t needed = options.alignment == AlignmentMode::kNone ? 2 : 3;
  if (report.associated < needed) {
    core::ThrowInputError(
        kWhere,
        association.mode == AssociationMode::kTimestamp
            ? fmt::format("only {} estimated poses have a ground-truth pose within {:g} s "
                          "(need at least {}); check the tolerance (--max-dt) and that both "
                          "files use the same clock and time unit (seconds)",
                          report.associated, static_cast<double>(options.max_dt_ns) * 1e-9, needed)
            : fmt::format("only {} poses to match by index (need at least {})", report.associated,
                          needed));
  }
  double dt_sum = 0;
  for (const PosePair& pair : association.pairs) {
    const double dt = std::fabs(static_cast<double>(gt[pair.gt].t_ns - est[pair.est].t_ns)) / 1e9;
    dt_sum += dt;
    report.max_abs_dt_s = std::max(report.max_abs_dt_s, dt);
  }
  report.mean_abs_dt_s = dt_sum / static_cast<double>(report.associated);

  report.alignment_mode = options.alignment;
  report.alignment_given = options.given_alignment.has_value();
  const std::optional<geometry::Sim3> T_gt_est =
      options.given_alignment ? options.given_alignment
                              : AlignTrajectories(gt, est, association, options.alignment);
  if (!T_gt_est) {
    core::ThrowInputError(kWhere,
                          fmt::format("cannot align with {}: the {} associated estimated "
                                      "positions lie on one line or one point; use --align none",
                                      ToString(options.alignment), report.associated));
  }
  report.T_gt_est = *T_gt_est;

  const AlignedPairs pairs = MakeAlignedPairs(gt, est, association, report.T_gt_est);
  report.gt_length_m = PathLength(pairs.gt);
  report.est_length_m = PathLength(pairs.est);
  const auto displacement = [](const std::vector<geometry::SE3>& poses) {
    return (poses.back().translation() - poses.front().translation()).norm();
  };
  report.gt_displacement_m = displacement(pairs.gt);
  report.est_displacement_m = displacement(pairs.est);
  report.duration_s = static_cast<double>(pairs.t_ns.back() - pairs.t_ns.front()) / 1e9;
  const geometry::SE3 T_gt_est_start = pairs.gt.front() * pairs.est.front().Inverse();
  report.end_error_m =
      (T_gt_est_start * pairs.est.back().translation() - pairs.gt.back().translation()).norm();
  report.ate = ComputeAte(pairs);
  report.per_pose.reserve(pairs.gt.size());
  for (std::size_t k = 0; k < pairs.gt.size(); ++k) {
    const geometry::SE3 &g = pairs.gt[k], &e = pairs.est[k];
    report.per_pose.push_back(
        {pairs.t_ns[k], g.translation(), e.translation(),
         (g.translation() - e.translation()).norm(),
         geometry::RotationAngle(g.rotation().transpose() * e.rotation()) * kRadToDeg});
  }
  report.rpe = ComputeRpe(pairs, options.rpe);
  report.drift = ComputeKittiDrift(pairs, options.drift);
  return report;
}

Json ToJson(const TrajectoryReport& report) {
  const auto or_null = [](const std::string& text) {
    return text.empty() ? Json(nullptr) : Json(text);
  };
  const auto number_if = [](bool available, double value) {
    return available ? Json(value) : Json(nullptr);
  };
  Json j;
  j["schema"] = "dspslam.eval.traj/1";
  j["ground_truth"] = {{"name", report.gt_name},
                       {"format", or_null(report.gt_format)},
                       {"poses", report.gt_poses},
                       {"path_length_m", report.gt_length_m},
                       {"displacement_m", report.gt_displacement_m}};
  j["estimate"] = {{"name", report.est_name},
                   {"format", or_null(report.est_format)},
                   {"poses", report.est_poses},
                   {"path_length_m", report.est_length_m},
                   {"displacement_m", report.est_displacement_m}};
  j["end_error_m"] = report.end_error_m;
  j["displacement_ratio"] =
      number_if(report.gt_displacement_m > 0, report.est_displacement_m / report.gt_displacement_m);
  const bool by_time = report.association_mode == AssociationMode::kTimestamp;
  j["association"] = {{"mode", ToString(report.association_mode)},
                      {"max_dt_s", number_if(by_time, static_cast<double>(report.max_dt_ns) / 1e9)},
                      {"pairs", report.associated},
                      {"mean_abs_dt_s", report.mean_abs_dt_s},
                      {"max_abs_dt_s", report.max_abs_dt_s},
                      {"duration_s", report.duration_s}};

  const geometry::Sim3& S = report.T_gt_est;
  geometry::Quat q(S.rotation());
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  j["alignment"] = {
      {"mode", ToString(report.alignment_mode)},
      {"given", report.alignment_given},
      {"scale", S.scale()},
      {"rotation_angle_deg", geometry::RotationAngle(S.rotation()) * kRadToDeg},
      {"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}},
      {"translation", {S.translation().x(), S.translation().y(), S.translation().z()}},
      {"rotation", MatrixJson(S.rotation())},
      {"matrix", MatrixJson(S.Matrix())}};

  j["ate"] = {{"translation_m", StatsJson(report.ate.translation_m)},
              {"rotation_deg", StatsJson(report.ate.rotation_deg)},
              {"rmse_percent_of_path",
               number_if(report.gt_length_m > 0,
                         100.0 * report.ate.translation_m.rmse / report.gt_length_m)}};
  Json per_pose = Json::array();
  for (const PoseError& p : report.per_pose) {
    per_pose.push_back({{"t_s", static_cast<double>(p.t_ns) * 1e-9},
                        {"gt", {p.gt.x(), p.gt.y(), p.gt.z()}},
                        {"est", {p.est.x(), p.est.y(), p.est.z()}},
                        {"translation_m", p.translation_m},
                        {"rotation_deg", p.rotation_deg}});
  }
  const bool by_distance = report.rpe.options.delta_m > 0;
  j["rpe"] = {{"delta_unit", by_distance ? "m" : "frames"},
              {"delta", by_distance ? Json(report.rpe.options.delta_m)
                                    : Json(report.rpe.options.delta_frames)},
              {"translation_m", StatsJson(report.rpe.translation_m)},
              {"rotation_deg", StatsJson(report.rpe.rotation_deg)}};

  const DriftResult& d = report.drift;
  Json lengths = Json::array();
  for (const DriftLength& per : d.per_length) {
    lengths.push_back({{"length_m", per.length_m},
                       {"segments", per.segments},
                       {"t_rel_percent", per.t_rel_percent},
                       {"r_rel_deg_per_100m", per.r_rel_deg_per_100m}});
  }
  j["kitti_drift"] = {{"available", d.available},
                      {"reason", d.available ? Json(nullptr) : Json(d.reason)},
                      {"t_rel_percent", number_if(d.available, d.t_rel_percent)},
                      {"r_rel_deg_per_100m", number_if(d.available, d.r_rel_deg_per_100m)},
                      {"segments", d.segments},
                      {"step_frames", d.step_frames},
                      {"lengths", lengths}};
  j["warnings"] = report.warnings;
  j["per_pose"] = std::move(per_pose);  // last: the long part
  return j;
}

void WriteReportJson(const TrajectoryReport& report, const std::filesystem::path& path) {
  const std::string text = ToJson(report).dump(2) + "\n";
  core::WriteFileAtomically(path, [&](std::ostream& out) { out << text; });
}

std::string FormatReportTable(const TrajectoryReport& r) {
  std::string out = "Trajectory evaluation\n";
  const auto name = [](const std::string& n, const std::string& format) {
    std::string text = n.empty() ? std::string("(unnamed)") : n;
    if (!format.empty()) text += " (" + format + ")";
    return text;
  };
  out += fmt::format("  ground truth  {}: {} poses\n", name(r.gt_name, r.gt_format), r.gt_poses);
  out += fmt::format("  estimate      {}: {} poses\n", name(r.est_name, r.est_format), r.est_poses);
  if (r.association_mode == AssociationMode::kTimestamp) {
    out += fmt::format(
        "  association   by timestamp (max dt {:g} ms): {} pairs, |dt| mean {:.3f} ms, max "
        "{:.3f} ms\n",
        static_cast<double>(r.max_dt_ns) * 1e-6, r.associated, r.mean_abs_dt_s * 1e3,
        r.max_abs_dt_s * 1e3);
  } else {
    out += fmt::format("  association   by index: {} pairs\n", r.associated);
  }
  out +=
      fmt::format("  path length   ground truth {:.2f} m, estimate {:.2f} m (aligned), {:.1f} s\n",
                  r.gt_length_m, r.est_length_m, r.duration_s);
  if (r.gt_displacement_m > 0) {
    out += fmt::format(
        "  start to end  ground truth {:.2f} m, estimate {:.2f} m (ratio {:.4f}{})\n",
        r.gt_displacement_m, r.est_displacement_m, r.est_displacement_m / r.gt_displacement_m,
        r.alignment_mode == AlignmentMode::kSim3 ? ", after the Sim3 scale" : "");
  }
  out += fmt::format("  end point     {:.3f} m off when started at the first ground-truth pose\n",
                     r.end_error_m);
  const geometry::Sim3& S = r.T_gt_est;
  const geometry::Vec3 w = geometry::LogSO3(S.rotation());
  const double angle = w.norm();
  const geometry::Vec3 axis = angle > 1e-12 ? geometry::Vec3(w / angle) : geometry::Vec3::UnitZ();
  const geometry::Vec3& t = S.translation();
  const char* mode = r.alignment_mode == AlignmentMode::kNone  ? "none"
                     : r.alignment_mode == AlignmentMode::kSE3 ? "SE3"
                                                               : "Sim3";
  out += fmt::format("  alignment     {}{}: p_gt = s R p_est + t with\n", mode,
                     r.alignment_given ? " (given, fitted to another pair)" : "");
  out += fmt::format(
      "                s = {:.6f}, R = {:.4f} deg about [{:.4f} {:.4f} {:.4f}], "
      "t = [{:.4f} {:.4f} {:.4f}] m\n",
      S.scale(), angle * kRadToDeg, axis.x(), axis.y(), axis.z(), t.x(), t.y(), t.z());
  out += "\n";
  out += fmt::format("  {:<22}{:>10}{:>10}{:>10}{:>10}{:>10}{:>8}\n", "", "rmse", "mean", "median",
                     "std", "max", "pairs");
  out += StatsRow("ATE translation [m]", r.ate.translation_m);
  out += StatsRow("ATE rotation [deg]", r.ate.rotation_deg);
  const std::string delta = RpeDeltaText(r.rpe.options);
  out += StatsRow("RPE translation [m]", r.rpe.translation_m);
  out += StatsRow("RPE rotation [deg]", r.rpe.rotation_deg);
  out += fmt::format("  (RPE over a delta of {})\n", delta);
  out += "\n";
  if (!r.drift.available) {
    out += fmt::format("  KITTI drift   n/a ({})\n", r.drift.reason);
  } else {
    out += fmt::format(
        "  KITTI drift   t_rel {:.4f} %, r_rel {:.4f} deg/100 m over {} segments (first frame "
        "every {})\n",
        r.drift.t_rel_percent, r.drift.r_rel_deg_per_100m, r.drift.segments, r.drift.step_frames);
    out += fmt::format("  {:>12}{:>10}{:>12}{:>18}\n", "length [m]", "segments", "t_rel [%]",
                       "r_rel [deg/100m]");
    for (const DriftLength& per : r.drift.per_length) {
      out += fmt::format("  {:>12g}{:>10}{:>12.4f}{:>18.4f}\n", per.length_m, per.segments,
                         per.t_rel_percent, per.r_rel_deg_per_100m);
    }
  }
  for (const std::string& warning : r.warnings) out += fmt::format("  warning: {}\n", warning);
  return out;
}

}  // namespace dspslam::eval
