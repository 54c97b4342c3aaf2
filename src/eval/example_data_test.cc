// tests/data/example_{gt,est}.tum are written by MakeExampleData (example_trajectories.h).
// Regenerate them with
//   build/src/eval/dspslam_eval_test --gtest_also_run_disabled_tests
//       --gtest_filter=ExampleData.DISABLED_Regenerate
// (from the source folder); the other test checks that the committed files match.
#include <gtest/gtest.h>

#include "eval/example_trajectories.h"
#include "io/trajectory_io.h"
#include "testing/test_support.h"

namespace dspslam::eval {
namespace {

constexpr const char* kRegenerate =
    "# Regenerate: build/src/eval/dspslam_eval_test --gtest_also_run_disabled_tests "
    "--gtest_filter=ExampleData.DISABLED_Regenerate\n";

TEST(ExampleData, DISABLED_Regenerate) {
  const testdata::ExampleData data = testdata::MakeExampleData();
  const auto dir = testing::SourceDir() / "tests" / "data";
  testdata::WriteCompactTum(
      data.gt, dir / "example_gt.tum",
      std::string("# DSP-SLAM++ example ground truth (TUM: t tx ty tz qx qy qz qw), 450 poses at "
                  "10 Hz on a ~245 m road; made by eval/example_trajectories.h.\n") +
          kRegenerate);
  testdata::WriteCompactTum(
      data.est, dir / "example_est.tum",
      std::string("# DSP-SLAM++ example estimate: the ground truth in another frame at 1/2.5 "
                  "scale (T_gt_est: s 2.5, 40 deg, t [12 -5 1.5]), noise 5 cm / 0.2 deg, stamps "
                  "jittered by up to 3 ms, 46 poses dropped.\n") +
          kRegenerate);
}

void ExpectClose(const io::Trajectory& file, const io::Trajectory& generated, double position_tol) {
  ASSERT_EQ(file.size(), generated.size());
  for (std::size_t i = 0; i < file.size(); ++i) {
    EXPECT_EQ(file[i].t_ns, generated[i].t_ns) << i;
    EXPECT_LT((file[i].T_world_body.translation() - generated[i].T_world_body.translation())
                  .cwiseAbs()
                  .maxCoeff(),
              position_tol)
        << i;
    EXPECT_LT(geometry::RotationAngle(file[i].T_world_body.rotation().transpose() *
                                      generated[i].T_world_body.rotation()),
              1e-5)
        << i;
  }
}

TEST(ExampleData, CommittedFilesMatchTheGenerator) {
  const auto dir = testing::SourceDir() / "tests" / "data";
  const testdata::ExampleData data = testdata::MakeExampleData();
  // Written with 4 decimals: within half a unit of the last one (plus slack).
  ExpectClose(io::ReadTrajectoryTum(dir / "example_gt.tum"), data.gt, 6e-5);
  ExpectClose(io::ReadTrajectoryTum(dir / "example_est.tum"), data.est, 6e-5);
  EXPECT_EQ(data.gt.size() - data.est.size(), 46u);
}

}  // namespace
}  // namespace dspslam::eval
