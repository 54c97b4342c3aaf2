// Tests of io/trajectory_io (kept in src/eval so they build while src/io is being extended).
#include "io/trajectory_io.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <functional>

#include "core/error.h"
#include "eval/example_trajectories.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

using ::testing::HasSubstr;

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

/// The message of the InputError `f` throws; fails the test when it throws nothing.
std::string InputErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  ADD_FAILURE() << "expected an InputError";
  return "";
}

/// A smooth path with odd timestamps and rotations that are not round numbers.
Trajectory MakeAwkwardTrajectory() {
  Trajectory trajectory = eval::testdata::MakeSmoothPath(60, 1'403'636'579'763'555'584, 50'123'457);
  eval::testdata::DeterministicRng rng(7);
  for (auto& pose : trajectory) {
    pose.T_world_body =
        geometry::SE3(pose.T_world_body.rotation() * geometry::ExpSO3(rng.Normal3()),
                      pose.T_world_body.translation() * 1e3 + rng.Normal3() * 1e-7);
  }
  trajectory[3].T_world_body = geometry::SE3();  // exact identity and zero position
  return trajectory;
}

void ExpectSameTrajectory(const Trajectory& a, const Trajectory& b, bool compare_times) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (compare_times) {
      EXPECT_EQ(a[i].t_ns, b[i].t_ns) << i;
    }
    EXPECT_LT((a[i].T_world_body.translation() - b[i].T_world_body.translation()).norm(), 1e-9)
        << i;
    EXPECT_LT((a[i].T_world_body.rotation() - b[i].T_world_body.rotation()).norm(), 1e-9) << i;
  }
}

TEST(TrajectoryIo, TumRoundTripIsExact) {
  testing::TempDir dir;
  const Trajectory original = MakeAwkwardTrajectory();
  WriteTrajectoryTum(original, dir / "sub" / "traj.tum");
  EXPECT_FALSE(std::filesystem::exists(dir / "sub" / "traj.tum.partial"));
  const Trajectory read = ReadTrajectoryTum(dir / "sub" / "traj.tum");
  ExpectSameTrajectory(original, read, true);
  // Positions are written with the shortest exact text: bit-identical after reading.
  for (std::size_t i = 0; i < read.size(); ++i) {
    EXPECT_EQ(read[i].T_world_body.translation(), original[i].T_world_body.translation());
  }
}

TEST(TrajectoryIo, KittiRoundTripWithAndWithoutTimes) {
  testing::TempDir dir;
  const Trajectory original = MakeAwkwardTrajectory();
  WriteTrajectoryKitti(original, dir / "poses.txt");
  std::vector<int64_t> times;
  for (const auto& pose : original) times.push_back(pose.t_ns);
  ExpectSameTrajectory(original, ReadTrajectoryKitti(dir / "poses.txt", &times), true);

  const Trajectory default_times = ReadTrajectoryKitti(dir / "poses.txt");
  ExpectSameTrajectory(original, default_times, false);
  for (std::size_t i = 0; i < default_times.size(); ++i) {
    EXPECT_EQ(default_times[i].t_ns, static_cast<int64_t>(i) * 100'000'000);
  }
}

TEST(TrajectoryIo, TumSkipsCommentsBlankLinesAndNormalisesQuaternions) {
  testing::TempDir dir;
  WriteText(dir / "t.txt",
            "# timestamp tx ty tz qx qy qz qw\r\n"
            "\n"
            "   \t\n"
            "1.5 1 2 3 0 0 0 1.005\r\n"
            "  # indented comment\n"
            "2.000000001\t-1e-3 +2 3 0 0 0.7071 0.7071");  // no final newline
  const Trajectory t = ReadTrajectoryTum(dir / "t.txt");
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[0].t_ns, 1'500'000'000);
  EXPECT_EQ(t[1].t_ns, 2'000'000'001);
  EXPECT_TRUE(t[0].T_world_body.rotation().isIdentity(1e-15));
  EXPECT_EQ(t[1].T_world_body.translation(), geometry::Vec3(-1e-3, 2, 3));
  const geometry::Mat3 R = t[1].T_world_body.rotation();
  EXPECT_LT((R.transpose() * R - geometry::Mat3::Identity()).norm(), 1e-12);
  EXPECT_NEAR(geometry::RotationAngle(R), std::numbers::pi / 2, 1e-12);
}

TEST(TrajectoryIo, TumErrorsNameFileLineAndProblem) {
  testing::TempDir dir;
  const auto path = dir / "bad.tum";
  const std::string good = "# header\n0 0 0 0 0 0 0 1\n";
  const auto error_for = [&](const std::string& line) {
    WriteText(path, good + line + "\n");
    return InputErrorOf([&] { ReadTrajectoryTum(path); });
  };
  const std::string where = path.string() + ":3: ";
  EXPECT_THAT(error_for("1 0 0 0 0 0 1"), HasSubstr(where + "expected 8 numbers"));
  EXPECT_THAT(error_for("1 0 0 0 0 0 1"), HasSubstr("found 7 fields"));
  EXPECT_THAT(error_for("1 0 0 0 0 0 0 1 5"), HasSubstr("found 9 fields"));
  EXPECT_THAT(error_for("1 0 abc 0 0 0 0 1"),
              HasSubstr(where + "field 3 (ty) 'abc' is not a number"));
  EXPECT_THAT(error_for("1 0 1.2.3 0 0 0 0 1"), HasSubstr("not a number"));
  EXPECT_THAT(error_for("1 nan 0 0 0 0 0 1"), HasSubstr(where + "field 2 (tx) is nan"));
  EXPECT_THAT(error_for("1 0 0 inf 0 0 0 1"), HasSubstr("field 4 (tz) is inf"));
  EXPECT_THAT(error_for("nan 0 0 0 0 0 0 1"), HasSubstr("field 1 (t) is nan"));
  EXPECT_THAT(error_for("1 0 0 0 0 0 0 0.5"),
              HasSubstr(where + "quaternion (qx qy qz qw) has norm 0.5"));
  EXPECT_THAT(error_for("1 0 0 0 0 0 0 0"), HasSubstr("has norm 0"));
  EXPECT_THAT(error_for("0 0 0 0 0 0 0 1"), HasSubstr(where + "time 0 s is not after"));
  EXPECT_THAT(error_for("-1 0 0 0 0 0 0 1"), HasSubstr("times must increase strictly"));
  EXPECT_THAT(error_for("1e300 0 0 0 0 0 0 1"), HasSubstr("out of range"));
  EXPECT_THAT(InputErrorOf([&] { ReadTrajectoryTum(dir / "missing.tum"); }),
              HasSubstr("missing.tum: cannot open"));
}

TEST(TrajectoryIo, KittiErrorsNameFileLineAndProblem) {
  testing::TempDir dir;
  const auto path = dir / "bad.txt";
  const std::string good = "1 0 0 0 0 1 0 0 0 0 1 0\n";
  const auto error_for = [&](const std::string& line) {
    WriteText(path, good + line + "\n");
    return InputErrorOf([&] { ReadTrajectoryKitti(path); });
  };
  const std::string where = path.string() + ":2: ";
  EXPECT_THAT(error_for("1 0 0 0 0 1 0 0 0 0 1"), HasSubstr(where + "expected 12 numbers"));
  EXPECT_THAT(error_for("1 0 0 x 0 1 0 0 0 0 1 0"),
              HasSubstr(where + "field 4 (tx) 'x' is not a number"));
  EXPECT_THAT(error_for("2 0 0 0 0 2 0 0 0 0 2 0"),
              HasSubstr(where + "the 3x3 part is not a rotation"));
  EXPECT_THAT(error_for("-1 0 0 0 0 1 0 0 0 0 1 0"), HasSubstr("det = -1"));
  EXPECT_THAT(error_for("1 0 0 0 0 1 0 0 0 0 1 -inf"), HasSubstr("field 12 (tz) is -inf"));

  WriteText(path, good + good);
  const std::vector<int64_t> one_time = {5};
  EXPECT_THAT(InputErrorOf([&] { ReadTrajectoryKitti(path, &one_time); }),
              HasSubstr(path.string() + ": has 2 poses but 1 timestamps"));
  const std::vector<int64_t> equal_times = {5, 5};
  EXPECT_THAT(InputErrorOf([&] { ReadTrajectoryKitti(path, &equal_times); }),
              HasSubstr(path.string() + ":2: time 0.000000005 s is not after"));
}

TEST(TrajectoryIo, KittiRotationIsReorthonormalised) {
  testing::TempDir dir;
  // A rotation of 0.3 rad about z written with 4 decimals, off-orthonormal by ~1e-4.
  WriteText(dir / "p.txt", "0.9553 -0.2955 0.0001 1 0.2955 0.9553 0 2 0 0 1.0001 3\n");
  const Trajectory t = ReadTrajectoryKitti(dir / "p.txt");
  ASSERT_EQ(t.size(), 1u);
  const geometry::Mat3& R = t[0].T_world_body.rotation();
  EXPECT_LT((R.transpose() * R - geometry::Mat3::Identity()).norm(), 1e-12);
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
  EXPECT_NEAR(geometry::RotationAngle(R), 0.3, 1e-3);
  EXPECT_EQ(t[0].T_world_body.translation(), geometry::Vec3(1, 2, 3));
}

TEST(TrajectoryIo, ParsesSecondsExactly) {
  EXPECT_EQ(ParseSecondsToNs("1403636579.763555584"), 1'403'636'579'763'555'584);
  EXPECT_EQ(ParseSecondsToNs("12"), 12'000'000'000);
  EXPECT_EQ(ParseSecondsToNs("12."), 12'000'000'000);
  EXPECT_EQ(ParseSecondsToNs(".5"), 500'000'000);
  EXPECT_EQ(ParseSecondsToNs("-0.5"), -500'000'000);
  EXPECT_EQ(ParseSecondsToNs("+3.25"), 3'250'000'000);
  EXPECT_EQ(ParseSecondsToNs("0.0000000015"), 2);  // rounded on the 10th decimal
  EXPECT_EQ(ParseSecondsToNs("0.0000000014"), 1);
  EXPECT_EQ(ParseSecondsToNs("1.5e3"), 1'500'000'000'000);
  EXPECT_EQ(ParseSecondsToNs("-2E-3"), -2'000'000);
  for (const char* bad : {"", ".", "-", "abc", "1.2.3", "nan", "inf", "1e30", "99999999999"}) {
    EXPECT_EQ(ParseSecondsToNs(bad), std::nullopt) << bad;
  }
  for (int64_t t : {int64_t{0}, int64_t{1}, int64_t{-1}, int64_t{12'500'000'000},
                    int64_t{1'403'636'579'763'555'584}, int64_t{-7'000'000'010}}) {
    EXPECT_EQ(ParseSecondsToNs(FormatNsAsSeconds(t)), t) << FormatNsAsSeconds(t);
  }
  EXPECT_EQ(FormatNsAsSeconds(12'500'000'000), "12.5");
  EXPECT_EQ(FormatNsAsSeconds(-1), "-0.000000001");
  EXPECT_EQ(FormatNsAsSeconds(3'000'000'000), "3");
}

TEST(TrajectoryIo, GuessesFormatFromContentThenExtension) {
  testing::TempDir dir;
  WriteText(dir / "a.txt", "# c\n\n1 0 0 0 0 0 0 1\n");
  WriteText(dir / "b.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n");
  WriteText(dir / "c.kitti", "# nothing yet\n");
  WriteText(dir / "d.tum", "");
  WriteText(dir / "e.txt", "\n1 2 3 4 5\n");
  WriteText(dir / "f.txt", "");
  EXPECT_EQ(GuessTrajectoryFormat(dir / "a.txt"), TrajectoryFormat::kTum);
  EXPECT_EQ(GuessTrajectoryFormat(dir / "b.txt"), TrajectoryFormat::kKitti);
  EXPECT_EQ(GuessTrajectoryFormat(dir / "c.kitti"), TrajectoryFormat::kKitti);
  EXPECT_EQ(GuessTrajectoryFormat(dir / "d.tum"), TrajectoryFormat::kTum);
  EXPECT_THAT(InputErrorOf([&] { GuessTrajectoryFormat(dir / "e.txt"); }),
              HasSubstr((dir / "e.txt").string() + ":2: cannot tell the trajectory format"));
  EXPECT_THAT(InputErrorOf([&] { GuessTrajectoryFormat(dir / "f.txt"); }),
              HasSubstr("holds no poses"));
  EXPECT_EQ(ParseTrajectoryFormat("tum"), TrajectoryFormat::kTum);
  EXPECT_EQ(ParseTrajectoryFormat("kitti"), TrajectoryFormat::kKitti);
  EXPECT_EQ(ParseTrajectoryFormat("auto"), std::nullopt);
  EXPECT_EQ(ToString(TrajectoryFormat::kKitti), "kitti");
  EXPECT_TRUE(ReadTrajectory(dir / "d.tum", TrajectoryFormat::kTum).empty());
}

TEST(TrajectoryIo, WriterRefusesNonFinitePosesAndLeavesNoFile) {
  testing::TempDir dir;
  Trajectory t = eval::testdata::MakeSmoothPath(3);
  t[1].T_world_body = geometry::SE3(geometry::Mat3::Identity(),
                                    geometry::Vec3(0, std::numeric_limits<double>::quiet_NaN(), 0));
  EXPECT_THAT(InputErrorOf([&] { WriteTrajectoryTum(t, dir / "x.tum"); }),
              HasSubstr("pose 1 is not finite"));
  EXPECT_FALSE(std::filesystem::exists(dir / "x.tum"));
}

}  // namespace
}  // namespace dspslam::io
