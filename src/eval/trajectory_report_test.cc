#include "eval/trajectory_report.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "eval/example_trajectories.h"
#include "testing/test_support.h"

namespace dspslam::eval {
namespace {

using ::testing::HasSubstr;

std::string InputErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}

TEST(TrajectoryReport, ExampleDataSim3) {
  const testdata::ExampleData data = testdata::MakeExampleData();
  TrajectoryEvalOptions options;
  options.alignment = AlignmentMode::kSim3;
  TrajectoryReport report = EvaluateTrajectory(data.gt, data.est, options);
  report.gt_name = "gt.tum";
  report.est_name = "est.tum";
  const geometry::Sim3 truth = testdata::ExampleTrueGtFromEst();
  EXPECT_EQ(report.gt_poses, testdata::kExampleGtPoses);
  EXPECT_EQ(report.est_poses, data.est.size());
  EXPECT_EQ(report.associated, data.est.size());  // all jitter is within 3 ms < 10 ms
  EXPECT_LE(report.max_abs_dt_s, 0.003 + 1e-12);
  EXPECT_NEAR(report.T_gt_est.scale(), truth.scale(), 1e-3);
  // 0.05 m noise on ~420 positions whose spread across the road is ~15 m: the rotation about
  // the road's direction is known to σ ≈ 0.05 / (15·√420) rad ≈ 0.01°, and the translation
  // to that times the ~120 m lever arm of the centroid (≈ 2 cm): allow about 5σ.
  EXPECT_LT(geometry::RotationAngle(report.T_gt_est.rotation().transpose() * truth.rotation()),
            0.05 * std::numbers::pi / 180);
  EXPECT_LT((report.T_gt_est.translation() - truth.translation()).norm(), 0.05);
  const double expected_ate = testdata::kExamplePositionSigmaM * std::sqrt(3.0);
  EXPECT_NEAR(report.ate.translation_m.rmse, expected_ate, 0.1 * expected_ate);
  EXPECT_GT(report.gt_length_m, 200.0);
  EXPECT_NEAR(report.duration_s, 44.9, 1e-9);
  EXPECT_TRUE(report.drift.available);
  EXPECT_EQ(report.rpe.translation_m.count, report.associated - 1);
  EXPECT_TRUE(report.warnings.empty());

  // Per pose: every pair, in time order, the errors the ATE summarises.
  ASSERT_EQ(report.per_pose.size(), report.associated);
  double sum = 0;
  for (std::size_t k = 0; k < report.per_pose.size(); ++k) {
    const PoseError& p = report.per_pose[k];
    EXPECT_NEAR(p.translation_m, (p.gt - p.est).norm(), 1e-12);
    if (k > 0) {
      EXPECT_GT(p.t_ns, report.per_pose[k - 1].t_ns);
    }
    sum += p.translation_m * p.translation_m;
  }
  EXPECT_NEAR(std::sqrt(sum / report.per_pose.size()), report.ate.translation_m.rmse, 1e-12);

  const nlohmann::ordered_json j = ToJson(report);
  EXPECT_EQ(j["schema"], "dspslam.eval.traj/1");
  ASSERT_EQ(j["per_pose"].size(), report.associated);
  EXPECT_DOUBLE_EQ(j["per_pose"][3]["translation_m"].get<double>(),
                   report.per_pose[3].translation_m);
  EXPECT_EQ(j["per_pose"][3]["gt"].size(), 3u);
  EXPECT_EQ(j["ground_truth"]["name"], "gt.tum");
  EXPECT_EQ(j["association"]["mode"], "timestamp");
  EXPECT_EQ(j["association"]["pairs"], report.associated);
  EXPECT_DOUBLE_EQ(j["association"]["max_dt_s"].get<double>(), 0.01);
  EXPECT_EQ(j["alignment"]["mode"], "sim3");
  EXPECT_DOUBLE_EQ(j["alignment"]["scale"].get<double>(), report.T_gt_est.scale());
  EXPECT_NEAR(j["alignment"]["rotation_angle_deg"].get<double>(), testdata::kExampleAngleDeg, 0.01);
  EXPECT_DOUBLE_EQ(j["ate"]["translation_m"]["rmse"].get<double>(), report.ate.translation_m.rmse);
  EXPECT_DOUBLE_EQ(j["rpe"]["rotation_deg"]["max"].get<double>(), report.rpe.rotation_deg.max);
  EXPECT_EQ(j["rpe"]["delta_unit"], "frames");
  EXPECT_EQ(j["rpe"]["delta"], 1);
  EXPECT_EQ(j["kitti_drift"]["available"], true);
  EXPECT_TRUE(j["kitti_drift"]["reason"].is_null());
  EXPECT_DOUBLE_EQ(j["kitti_drift"]["t_rel_percent"].get<double>(), report.drift.t_rel_percent);
  EXPECT_EQ(j["kitti_drift"]["lengths"].size(), report.drift.per_length.size());
  EXPECT_EQ(j["alignment"]["matrix"][3][3], 1.0);
  EXPECT_DOUBLE_EQ(j["alignment"]["matrix"][0][0].get<double>(),
                   report.T_gt_est.scale() * report.T_gt_est.rotation()(0, 0));

  const std::string table = FormatReportTable(report);
  EXPECT_THAT(table, HasSubstr("gt.tum: 450 poses"));
  EXPECT_THAT(table, HasSubstr("by timestamp (max dt 10 ms)"));
  EXPECT_THAT(table, HasSubstr("ATE translation [m]"));
  EXPECT_THAT(table, HasSubstr("RPE rotation [deg]"));
  EXPECT_THAT(table, HasSubstr("KITTI drift   t_rel"));
  EXPECT_THAT(table, HasSubstr(fmt::format("s = {:.6f}", report.T_gt_est.scale())));
  EXPECT_THAT(table, HasSubstr(fmt::format("{:.4f}", report.ate.translation_m.rmse)));

  testing::TempDir dir;
  WriteReportJson(report, dir / "out" / "report.json");
  std::ifstream in(dir / "out" / "report.json");
  EXPECT_EQ(nlohmann::ordered_json::parse(in), j);
}

TEST(TrajectoryReport, AlignmentChoiceMatters) {
  const testdata::ExampleData data = testdata::MakeExampleData();
  TrajectoryEvalOptions options;
  options.alignment = AlignmentMode::kSE3;  // the estimate is 2.5× too small: SE3 fits badly
  const TrajectoryReport se3 = EvaluateTrajectory(data.gt, data.est, options);
  EXPECT_EQ(se3.T_gt_est.scale(), 1.0);
  EXPECT_GT(se3.ate.translation_m.rmse, 10.0);
  options.alignment = AlignmentMode::kNone;
  const TrajectoryReport none = EvaluateTrajectory(data.gt, data.est, options);
  EXPECT_TRUE(none.T_gt_est.rotation().isIdentity(0));
  EXPECT_GT(none.ate.translation_m.rmse, se3.ate.translation_m.rmse);
  // Scale-free drift: with a 2.5× scale error every segment is 60 % short.
  EXPECT_NEAR(none.drift.t_rel_percent, se3.drift.t_rel_percent, 1e-6);
  EXPECT_GT(none.drift.t_rel_percent, 50.0);
}

TEST(TrajectoryReport, ScaleDriftIsRemovedBySim3ButNotBySe3) {
  const io::Trajectory gt = testdata::MakeSmoothPath(600);
  io::Trajectory est = gt;
  for (auto& pose : est) {
    pose.T_world_body =
        geometry::SE3(pose.T_world_body.rotation(), 1.01 * pose.T_world_body.translation());
  }
  TrajectoryEvalOptions options;
  options.alignment = AlignmentMode::kSE3;
  const TrajectoryReport se3 = EvaluateTrajectory(gt, est, options);
  EXPECT_GT(se3.drift.t_rel_percent, 0.9);
  // The path comes out 1 % long, start to end, whatever the rigid alignment.
  EXPECT_NEAR(se3.est_displacement_m / se3.gt_displacement_m, 1.01, 1e-9);
  EXPECT_GT(se3.gt_displacement_m, 10.0);
  EXPECT_NEAR(ToJson(se3)["displacement_ratio"].get<double>(), 1.01, 1e-9);
  // Started at the first true pose, the end is off by the 1 % of the start-to-end distance.
  EXPECT_NEAR(se3.end_error_m, 0.01 * se3.gt_displacement_m, 1e-9);
  EXPECT_NEAR(ToJson(se3)["ate"]["rmse_percent_of_path"].get<double>(),
              100.0 * se3.ate.translation_m.rmse / se3.gt_length_m, 1e-12);
  options.alignment = AlignmentMode::kSim3;
  const TrajectoryReport sim3 = EvaluateTrajectory(gt, est, options);
  EXPECT_NEAR(sim3.T_gt_est.scale(), 1 / 1.01, 1e-9);
  EXPECT_LT(sim3.drift.t_rel_percent, 1e-6);
  EXPECT_LT(sim3.ate.translation_m.rmse, 1e-9);
  EXPECT_NEAR(sim3.est_displacement_m / sim3.gt_displacement_m, 1.0, 1e-9);
}

TEST(TrajectoryReport, ShortPathAndIndexAssociation) {
  const io::Trajectory gt = testdata::MakeSmoothPath(80);
  io::Trajectory est = gt;
  est.resize(70);
  TrajectoryEvalOptions options;
  options.association = AssociationMode::kIndex;
  options.rpe.delta_m = 5.0;
  TrajectoryReport report = EvaluateTrajectory(gt, est, options);
  EXPECT_EQ(report.associated, 70u);
  ASSERT_EQ(report.warnings.size(), 1u);
  EXPECT_FALSE(report.drift.available);
  EXPECT_LT(report.ate.translation_m.rmse, 1e-9);
  EXPECT_GT(report.rpe.translation_m.count, 0u);
  const nlohmann::ordered_json j = ToJson(report);
  EXPECT_EQ(j["association"]["mode"], "index");
  EXPECT_TRUE(j["association"]["max_dt_s"].is_null());
  EXPECT_EQ(j["kitti_drift"]["available"], false);
  EXPECT_TRUE(j["kitti_drift"]["t_rel_percent"].is_null());
  EXPECT_THAT(j["kitti_drift"]["reason"].get<std::string>(), HasSubstr("< 100 m"));
  EXPECT_EQ(j["rpe"]["delta_unit"], "m");
  EXPECT_EQ(j["warnings"].size(), 1u);
  const std::string table = FormatReportTable(report);
  EXPECT_THAT(table, HasSubstr("KITTI drift   n/a (path "));
  EXPECT_THAT(table, HasSubstr("by index: 70 pairs"));
  EXPECT_THAT(table, HasSubstr("warning: ground truth has 80 poses, estimate 70"));
  EXPECT_THAT(table, HasSubstr("delta of 5 m"));
}

TEST(TrajectoryReport, UnusableInputsThrowInputError) {
  const io::Trajectory gt = testdata::MakeSmoothPath(50);
  EXPECT_THAT(InputErrorOf([&] { EvaluateTrajectory({}, gt); }),
              HasSubstr("ground truth holds no poses"));
  EXPECT_THAT(InputErrorOf([&] { EvaluateTrajectory(gt, {}); }),
              HasSubstr("estimate holds no poses"));
  io::Trajectory shifted = gt;
  for (auto& pose : shifted) pose.t_ns += 1'000'000'000'000;  // other clock
  EXPECT_THAT(InputErrorOf([&] { EvaluateTrajectory(gt, shifted); }),
              HasSubstr("only 0 estimated poses have a ground-truth pose within 0.01 s"));
  io::Trajectory line;
  for (int k = 0; k < 20; ++k) {
    line.push_back(
        {k * 100'000'000, geometry::SE3(geometry::Mat3::Identity(), geometry::Vec3(k, 0, 0))});
  }
  EXPECT_THAT(InputErrorOf([&] { EvaluateTrajectory(line, line); }),
              HasSubstr("cannot align with se3"));
  TrajectoryEvalOptions none;
  none.alignment = AlignmentMode::kNone;
  EXPECT_NO_THROW(EvaluateTrajectory(line, line, none));
  TrajectoryEvalOptions bad;
  bad.max_dt_ns = -1;
  EXPECT_THROW(EvaluateTrajectory(gt, gt, bad), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::eval
