// End-to-end tests of `dspslam eval traj`: run the built binary (DSPSLAM_CLI_PATH) on the
// example files in tests/data and check its exit code, table and JSON. The expected numbers
// come from how the example was made (eval/example_trajectories.h): the estimate is the ground
// truth seen through a known Sim3 (scale 2.5, 40°) with 5 cm / 0.2° Gaussian noise.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "eval/example_trajectories.h"
#include "eval/trajectory_report.h"
#include "io/trajectory_io.h"
#include "testing/test_support.h"

namespace dspslam {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

struct RunResult {
  int exit_code = -1;
  std::string out;
  std::string err;
};

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string Quote(const std::string& s) { return "'" + s + "'"; }

class EvalCli : public ::testing::Test {
 protected:
  RunResult Run(const std::string& arguments) {
    const fs::path out = dir_ / "stdout.txt";
    const fs::path err = dir_ / "stderr.txt";
    const std::string command = Quote(DSPSLAM_CLI_PATH) + " " + arguments + " >" +
                                Quote(out.string()) + " 2>" + Quote(err.string());
    const int status = std::system(command.c_str());
    RunResult result;
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    result.out = ReadText(out);
    result.err = ReadText(err);
    return result;
  }
  std::string Data(const std::string& name) const {
    return Quote((testing::SourceDir() / "tests" / "data" / name).string());
  }
  nlohmann::json ReadJson(const fs::path& path) const {
    std::ifstream in(path);
    return nlohmann::json::parse(in);
  }

  testing::TempDir dir_;
};

TEST_F(EvalCli, Sim3OnTheExampleRecoversTheKnownTransform) {
  const fs::path json_path = dir_ / "out" / "report.json";
  const RunResult r =
      Run("eval traj --gt " + Data("example_gt.tum") + " --est " + Data("example_est.tum") +
          " --align sim3 --json " + Quote(json_path.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = ReadJson(json_path);

  // Counts: every kept pose is within 3 ms of its ground-truth pose.
  std::size_t kept = 0;
  for (std::size_t k = 0; k < eval::testdata::kExampleGtPoses; ++k) {
    kept += eval::testdata::ExampleKeepsPose(k) ? 1 : 0;
  }
  EXPECT_EQ(j["ground_truth"]["poses"], eval::testdata::kExampleGtPoses);
  EXPECT_EQ(j["ground_truth"]["format"], "tum");
  EXPECT_EQ(j["estimate"]["poses"], kept);
  EXPECT_EQ(j["association"]["mode"], "timestamp");
  EXPECT_EQ(j["association"]["pairs"], kept);
  EXPECT_LE(j["association"]["max_abs_dt_s"].get<double>(), 0.003 + 1e-9);

  // The alignment is the known Sim3 (statistical precision: see trajectory_report_test.cc).
  const geometry::Sim3 truth = eval::testdata::ExampleTrueGtFromEst();
  EXPECT_EQ(j["alignment"]["mode"], "sim3");
  EXPECT_NEAR(j["alignment"]["scale"].get<double>(), eval::testdata::kExampleScale, 1e-3);
  EXPECT_NEAR(j["alignment"]["rotation_angle_deg"].get<double>(), eval::testdata::kExampleAngleDeg,
              0.05);
  geometry::Mat3 R;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) R(a, b) = j["alignment"]["rotation"][a][b].get<double>();
  }
  EXPECT_LT(geometry::RotationAngle(R.transpose() * truth.rotation()) * 180 / std::numbers::pi,
            0.05);
  for (int a = 0; a < 3; ++a) {
    EXPECT_NEAR(j["alignment"]["translation"][a].get<double>(), truth.translation()(a), 0.05);
  }

  // ATE is the noise: a 3D Gaussian of sigma per axis has RMS norm sigma·√3.
  const double ate_t = eval::testdata::kExamplePositionSigmaM * std::sqrt(3.0);
  const double ate_r = eval::testdata::kExampleRotationSigmaDeg * std::sqrt(3.0);
  EXPECT_NEAR(j["ate"]["translation_m"]["rmse"].get<double>(), ate_t, 0.1 * ate_t);
  EXPECT_NEAR(j["ate"]["rotation_deg"]["rmse"].get<double>(), ate_r, 0.1 * ate_r);
  EXPECT_EQ(j["ate"]["translation_m"]["count"], kept);
  EXPECT_EQ(j["rpe"]["translation_m"]["count"], kept - 1);
  EXPECT_TRUE(j["kitti_drift"]["available"].get<bool>());
  EXPECT_EQ(j["kitti_drift"]["lengths"].size(), 2u);  // ~240 m: 100 m and 200 m segments
  EXPECT_GT(j["ground_truth"]["path_length_m"].get<double>(), 200.0);

  // The binary reports exactly what the library computes from the same files.
  eval::TrajectoryEvalOptions options;
  options.alignment = eval::AlignmentMode::kSim3;
  const auto source = testing::SourceDir() / "tests" / "data";
  const eval::TrajectoryReport report =
      eval::EvaluateTrajectory(io::ReadTrajectoryTum(source / "example_gt.tum"),
                               io::ReadTrajectoryTum(source / "example_est.tum"), options);
  EXPECT_DOUBLE_EQ(j["alignment"]["scale"].get<double>(), report.T_gt_est.scale());
  EXPECT_DOUBLE_EQ(j["ate"]["translation_m"]["rmse"].get<double>(), report.ate.translation_m.rmse);
  EXPECT_DOUBLE_EQ(j["kitti_drift"]["t_rel_percent"].get<double>(), report.drift.t_rel_percent);

  // The table on stdout shows the same numbers.
  EXPECT_THAT(r.out, HasSubstr("ATE translation [m]"));
  EXPECT_THAT(r.out, HasSubstr(fmt::format("{:.4f}", report.ate.translation_m.rmse)));
  EXPECT_THAT(r.out, HasSubstr(fmt::format("s = {:.6f}", report.T_gt_est.scale())));
  EXPECT_THAT(r.out, HasSubstr("KITTI drift   t_rel"));
}

TEST_F(EvalCli, DefaultSe3KeepsTheScaleAtOne) {
  const fs::path json_path = dir_ / "se3.json";
  const RunResult r = Run("eval traj --gt " + Data("example_gt.tum") + " --est " +
                          Data("example_est.tum") + " --json " + Quote(json_path.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = ReadJson(json_path);
  EXPECT_EQ(j["alignment"]["mode"], "se3");
  EXPECT_EQ(j["alignment"]["scale"], 1.0);
  EXPECT_GT(j["ate"]["translation_m"]["rmse"].get<double>(), 1.0);  // the 2.5× scale error
}

TEST_F(EvalCli, ShortPathHasNoDriftAndKittiFilesMatchByIndex) {
  // 60 poses (6 s, ~33 m) of the ground truth as KITTI, and the same moved by a rigid motion.
  io::Trajectory gt = eval::testdata::MakeSmoothPath(60);
  io::Trajectory est = gt;
  const geometry::SE3 T(geometry::ExpSO3(geometry::Vec3(0.1, -0.2, 0.3)), geometry::Vec3(4, 5, 6));
  for (auto& pose : est) pose.T_world_body = T * pose.T_world_body;
  io::WriteTrajectoryKitti(gt, dir_ / "gt.txt");
  io::WriteTrajectoryKitti(est, dir_ / "est.txt");
  const fs::path json_path = dir_ / "kitti.json";
  const RunResult r =
      Run("eval traj --gt " + Quote((dir_ / "gt.txt").string()) + " --est " +
          Quote((dir_ / "est.txt").string()) + " --json " + Quote(json_path.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const nlohmann::json j = ReadJson(json_path);
  EXPECT_EQ(j["ground_truth"]["format"], "kitti");
  EXPECT_EQ(j["association"]["mode"], "index");
  EXPECT_EQ(j["association"]["pairs"], 60);
  EXPECT_LT(j["ate"]["translation_m"]["rmse"].get<double>(), 1e-9);
  EXPECT_FALSE(j["kitti_drift"]["available"].get<bool>());
  EXPECT_TRUE(j["kitti_drift"]["t_rel_percent"].is_null());
  EXPECT_THAT(r.out, HasSubstr("KITTI drift   n/a (path "));
  EXPECT_THAT(r.out, HasSubstr(" m < 100 m)"));

  // One line short: pairing line by line would compare different frames, so it is refused.
  io::Trajectory shorter(est.begin(), est.end() - 1);
  io::WriteTrajectoryKitti(shorter, dir_ / "short.txt");
  const RunResult bad = Run("eval traj --gt " + Quote((dir_ / "gt.txt").string()) + " --est " +
                            Quote((dir_ / "short.txt").string()));
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.err, HasSubstr("59 estimated poses against 60 ground-truth poses"));
}

// A drive localised in a saved map is measured in the map's frame: the alignment fitted to the
// mapping run is applied, so an offset of the localised drive from the map counts.
TEST_F(EvalCli, AlignLikeAppliesTheAlignmentOfAnotherPair) {
  io::Trajectory gt1 = eval::testdata::MakeSmoothPath(60);
  const geometry::SE3 T_map_gt(geometry::ExpSO3(geometry::Vec3(0.1, -0.2, 0.3)),
                               geometry::Vec3(4, 5, 6));
  io::Trajectory map_run = gt1, gt2 = gt1, loc = gt1;
  for (auto& p : map_run) p.T_world_body = T_map_gt * p.T_world_body;
  // The second drive: 2 m to the side of the first; localised 0.5 m off along x of the world.
  const geometry::SE3 side(geometry::Mat3::Identity(), geometry::Vec3(0, 2, 0));
  const geometry::SE3 off(geometry::Mat3::Identity(), geometry::Vec3(0.5, 0, 0));
  for (std::size_t k = 0; k < gt2.size(); ++k) {
    gt2[k].T_world_body = side * gt1[k].T_world_body;
    loc[k].T_world_body = T_map_gt * off * gt2[k].T_world_body;
  }
  for (const auto& [name, t] : {std::pair{"gt1.tum", &gt1}, std::pair{"map.tum", &map_run},
                                std::pair{"gt2.tum", &gt2}, std::pair{"loc.tum", &loc}}) {
    io::WriteTrajectoryTum(*t, dir_ / name);
  }
  const auto file = [&](const char* name) { return Quote((dir_ / name).string()); };
  const fs::path json_path = dir_ / "loc.json";
  RunResult r =
      Run("eval traj --gt " + file("gt2.tum") + " --est " + file("loc.tum") + " --align-like " +
          file("map.tum") + " " + file("gt1.tum") + " --json " + Quote(json_path.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  nlohmann::json j = ReadJson(json_path);
  EXPECT_TRUE(j["alignment"]["given"].get<bool>());
  EXPECT_NEAR(j["ate"]["translation_m"]["rmse"].get<double>(), 0.5, 1e-6);
  // Aligned to itself the offset would vanish.
  r = Run("eval traj --gt " + file("gt2.tum") + " --est " + file("loc.tum") + " --json " +
          Quote(json_path.string()));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  j = ReadJson(json_path);
  EXPECT_FALSE(j["alignment"]["given"].get<bool>());
  EXPECT_LT(j["ate"]["translation_m"]["rmse"].get<double>(), 1e-6);
}

TEST_F(EvalCli, GarbledOrTruncatedFilesExitWithCode2AndNameFileAndLine) {
  const std::string gt_text = ReadText(testing::SourceDir() / "tests" / "data" / "example_gt.tum");
  std::vector<std::string> lines;
  std::istringstream in(gt_text);
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_GT(lines.size(), 20u);

  // Line 10 garbled: a letter inside a number.
  std::string garbled;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    garbled += (i == 9 ? "1700000000.7 1.0 2.x 3.0 0 0 0 1" : lines[i]) + "\n";
  }
  const fs::path garbled_path = dir_ / "garbled.tum";
  std::ofstream(garbled_path) << garbled;
  RunResult r =
      Run("eval traj --gt " + Quote(garbled_path.string()) + " --est " + Data("example_est.tum"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr(garbled_path.string() + ":10: field 3 (ty) '2.x' is not a number"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_TRUE(r.out.empty());

  // Truncated in the middle of line 13 (as by a crash while writing).
  const std::size_t cut = gt_text.find(lines[12]) + lines[12].size() / 2;
  const fs::path truncated_path = dir_ / "truncated.tum";
  std::ofstream(truncated_path) << gt_text.substr(0, cut);
  r = Run("eval traj --gt " + Data("example_gt.tum") + " --est " + Quote(truncated_path.string()) +
          " --align sim3");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr(truncated_path.string() + ":13: expected 8 numbers"));
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;

  r = Run("eval traj --gt " + Quote((dir_ / "nope.tum").string()) + " --est " +
          Data("example_est.tum"));
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("nope.tum: cannot open"));

  // Files that do not overlap in time: the message names both files.
  r = Run("eval traj --gt " + Data("example_gt.tum") + " --est " + Data("example_est.tum") +
          " --max-dt 0");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("example_est.tum against --gt"));
  EXPECT_THAT(r.err, HasSubstr("check the tolerance (--max-dt)"));
}

TEST_F(EvalCli, HelpDescribesTheCommand) {
  RunResult r = Run("eval --help");
  EXPECT_EQ(r.exit_code, 0);
  EXPECT_THAT(r.out, HasSubstr("traj"));
  r = Run("eval traj --help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* option : {"--gt", "--est", "--align", "--format", "--max-dt", "--rpe-delta",
                             "--json", "ATE", "RPE", "KITTI"}) {
    EXPECT_THAT(r.out, HasSubstr(option));
  }
  // Usage errors are exit code 2 as well, with CLI11's message.
  r = Run("eval traj --gt a --est b --align affine");
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_THAT(r.err, HasSubstr("--align"));
  r = Run("eval traj --no-such-option");
  EXPECT_EQ(r.exit_code, 2);
}

}  // namespace
}  // namespace dspslam
