#include "eval/object_metrics.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <string>
#include <vector>

#include "core/error.h"
#include "io/trajectory_io.h"
#include "shape/mesh.h"
#include "testing/test_support.h"

namespace dspslam::eval {
namespace {

namespace fs = std::filesystem;
using geometry::Mat3;
using geometry::SE3;
using geometry::Vec3;
using ::testing::HasSubstr;
using Json = nlohmann::json;

constexpr int kFrames = 10;
constexpr int64_t kT0 = 1'000'000'000;
constexpr int64_t kFramePeriod = 100'000'000;  // 10 Hz
const std::vector<int> kKeyframes = {0, 3, 6, 9};

int64_t FrameTime(int frame) { return kT0 + frame * kFramePeriod; }

SE3 YawPose(double yaw_deg, const Vec3& t) {
  const double a = yaw_deg * std::numbers::pi / 180.0;
  return SE3(Mat3(Eigen::AngleAxisd(a, Vec3::UnitZ())), t);
}

/// A closed box mesh centred on the origin (counter-clockwise seen from outside).
shape::Mesh BoxMesh(const Vec3& dims) {
  shape::Mesh mesh;
  const Vec3 h = dims / 2;
  for (int k = 0; k < 8; ++k) {
    mesh.vertices.emplace_back(static_cast<float>(k & 1 ? h.x() : -h.x()),
                               static_cast<float>(k & 2 ? h.y() : -h.y()),
                               static_cast<float>(k & 4 ? h.z() : -h.z()));
  }
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    mesh.triangles.emplace_back(q[0], q[1], q[2]);
    mesh.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return mesh;
}

Json FlatPose(const SE3& T) {
  Json j = Json::array();
  const geometry::Mat4 M = T.Matrix();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) j.push_back(M(r, c));
  return j;
}

Json NestedPose(const SE3& T) {
  Json j = Json::array();
  const geometry::Mat4 M = T.Matrix();
  for (int r = 0; r < 4; ++r) j.push_back({M(r, 0), M(r, 1), M(r, 2), M(r, 3)});
  return j;
}

struct GtSpec {
  int id;
  std::string cls;
  Vec3 dims;
  SE3 pose;                      // at rest / at frame 0
  Vec3 velocity = Vec3::Zero();  // m per frame, moving objects only
  std::vector<int> frames;       // frames whose mask shows it
  int pixels = 150;
  SE3 PoseAtFrame(int frame) const {
    return SE3(pose.rotation(), pose.translation() + frame * velocity);
  }
};

// The ground-truth world (x east, y north, z up): the camera drives 4.5 m east along y = 0 and
// looks east; five objects plus one too small in the masks.
class ObjectMetricsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::vector<int> all = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9};
    gt_ = {
        {1, "car", {4.5, 1.8, 1.5}, YawPose(0, {10, 0, 0.75}), Vec3::Zero(), all},
        {2, "car", {4.2, 1.7, 1.4}, YawPose(90, {12, 5, 0.7}), Vec3::Zero(), all},
        {3, "pedestrian", {0.8, 0.5, 1.8}, YawPose(30, {8, -4, 0.9}), Vec3::Zero(), {0, 3}},
        {4, "bus", {10, 2.5, 3}, YawPose(0, {40, 0, 1.5}), Vec3::Zero(), all},
        {5, "car", {4.4, 1.8, 1.5}, YawPose(180, {5, -3, 0.75}), Vec3(0.4, 0, 0), all},
        {6, "motorcycle", {1.8, 0.8, 1.2}, YawPose(0, {6, 3, 0.6}), Vec3::Zero(), all, 50},
    };
    seq_ = tmp_ / "seq";
    run_ = tmp_ / "run";
    fs::create_directories(seq_ / "groundtruth" / "masks");
    fs::create_directories(seq_ / "groundtruth" / "meshes");
    fs::create_directories(seq_ / "camera0");
    fs::create_directories(run_ / "meshes");
    WriteGroundTruth();
    // The SLAM world is the first camera frame (x right, y down, z forward).
    T_slam_gt_ = CameraPose(0).Inverse();
    io::Trajectory trajectory, keyframes;
    for (int f = 0; f < kFrames; ++f) {
      // Stamps 1 ms off the ground truth's, as a real run's may be.
      const io::StampedPose pose{FrameTime(f) + 1'000'000, T_slam_gt_ * CameraPose(f)};
      trajectory.push_back(pose);
      if (std::find(kKeyframes.begin(), kKeyframes.end(), f) != kKeyframes.end())
        keyframes.push_back(pose);
    }
    io::WriteTrajectoryTum(trajectory, run_ / "trajectory.tum");
    io::WriteTrajectoryTum(keyframes, run_ / "keyframes.tum");
  }

  static SE3 CameraPose(int frame) {
    Mat3 R;
    R.col(0) = Vec3(0, -1, 0);  // right = south
    R.col(1) = Vec3(0, 0, -1);  // down
    R.col(2) = Vec3(1, 0, 0);   // forward = east
    return SE3(R, Vec3(0.5 * frame, 0, 1.6));
  }

  void WriteGroundTruth() {
    Json objects = Json::array();
    for (const GtSpec& g : gt_) {
      Json o = {{"id", g.id},
                {"class", g.cls},
                {"family", g.cls},
                {"dimensions", {g.dims.x(), g.dims.y(), g.dims.z()}},
                {"mesh", "meshes/" + std::to_string(g.id) + ".ply"},
                {"moving", g.velocity.norm() > 0},
                {"T_world_obj", FlatPose(g.pose)}};
      if (g.velocity.norm() > 0) {
        Json samples = Json::array();
        for (int f = 0; f < kFrames; ++f)
          samples.push_back({{"t_ns", FrameTime(f)}, {"T_world_obj", FlatPose(g.PoseAtFrame(f))}});
        o["trajectory"] = samples;
      }
      objects.push_back(o);
      shape::WritePly(BoxMesh(g.dims),
                      seq_ / "groundtruth" / "meshes" / (std::to_string(g.id) + ".ply"));
    }
    std::ofstream(seq_ / "groundtruth" / "objects.json")
        << Json{{"format_version", 1}, {"objects", objects}}.dump(1);

    std::ofstream stamps(seq_ / "camera0" / "timestamps.txt");
    stamps << "# camera0 frames: t_ns filename\n";
    io::Trajectory poses;
    for (int f = 0; f < kFrames; ++f) {
      stamps << FrameTime(f) << " " << f << ".png\n";
      poses.push_back({FrameTime(f), CameraPose(f)});
      cv::Mat mask(30, 40, CV_16UC1, cv::Scalar(0));
      int cursor = 0;
      for (const GtSpec& g : gt_) {
        if (std::find(g.frames.begin(), g.frames.end(), f) == g.frames.end()) continue;
        for (int k = 0; k < g.pixels; ++k, ++cursor)
          mask.at<uint16_t>(cursor / 40, cursor % 40) = static_cast<uint16_t>(g.id);
      }
      char name[32];
      std::snprintf(name, sizeof(name), "%06d.png", f);
      ASSERT_TRUE(cv::imwrite((seq_ / "groundtruth" / "masks" / name).string(), mask));
    }
    io::WriteTrajectoryTum(poses, seq_ / "groundtruth" / "poses_tum.txt");
  }

  /// An estimate of ground-truth object `gt_id` (index into gt_) with its pose in the ground-
  /// truth world `T_world_obj_gt`, written in the SLAM world with the ground-truth box mesh.
  Json EstimateOf(int est_id, const GtSpec& g, const SE3& T_world_obj_gt,
                  const std::string& cls = "", std::vector<int> frames = {9}) {
    const std::string mesh = "meshes/" + std::to_string(est_id) + ".ply";
    shape::WritePly(BoxMesh(g.dims), run_ / mesh);
    Json observations = Json::array();
    for (int f : frames) observations.push_back({{"keyframe", f}, {"frame", f}});
    return {{"id", est_id},
            {"class", cls.empty() ? g.cls : cls},
            {"state", "reconstructed"},
            {"T_world_obj", NestedPose(T_slam_gt_ * T_world_obj_gt)},
            {"scale", g.dims.norm() / 2},
            {"dimensions", {g.dims.x(), g.dims.y(), g.dims.z()}},
            {"code", {0.1, -0.2}},
            {"observations", observations},
            {"moving", g.velocity.norm() > 0},
            {"mesh", mesh}};
  }

  /// Exact estimates of the three objects that count (1, 2, 5) and of the far bus (4).
  std::vector<Json> PerfectEstimates() {
    return {EstimateOf(11, gt_[0], gt_[0].pose), EstimateOf(12, gt_[1], gt_[1].pose),
            EstimateOf(15, gt_[4], gt_[4].PoseAtFrame(9)), EstimateOf(14, gt_[3], gt_[3].pose)};
  }

  ObjectReport Evaluate(const std::vector<Json>& objects, ObjectEvalOptions options = {}) {
    WriteObjects(objects);
    options.chamfer_samples = 2000;
    ObjectReport report =
        EvaluateObjects(ReadObjectGroundTruth(seq_), ReadObjectEstimate(run_), options);
    report.gt_name = seq_.string();
    report.est_name = run_.string();
    return report;
  }

  void WriteObjects(const std::vector<Json>& objects) {
    std::ofstream(run_ / "objects.json")
        << Json{{"format_version", 1}, {"frame", "SLAM world"}, {"objects", objects}}.dump(1);
  }

  static const EstObjectResult& Est(const ObjectReport& r, int id) {
    for (const EstObjectResult& e : r.est)
      if (e.id == id) return e;
    throw std::out_of_range("no estimate " + std::to_string(id));
  }

  testing::TempDir tmp_;
  fs::path seq_, run_;
  std::vector<GtSpec> gt_;
  SE3 T_slam_gt_;
};

TEST_F(ObjectMetricsTest, PerfectEstimateInARotatedSlamWorld) {
  const ObjectReport r = Evaluate(PerfectEstimates());
  // The SLAM world is recovered exactly, although the drive is a straight line.
  EXPECT_LT(r.alignment_rmse_m, 1e-9);
  EXPECT_EQ(r.trajectory_pairs, 10u);
  EXPECT_EQ(r.keyframes_used, 4u);

  std::map<int, bool> counted;
  for (const GtObjectResult& g : r.gt) counted[g.id] = g.counted;
  EXPECT_TRUE(counted[1]);
  EXPECT_TRUE(counted[2]);
  EXPECT_FALSE(counted[3]);  // seen in 2 keyframes only
  EXPECT_FALSE(counted[4]);  // beyond 25 m
  EXPECT_TRUE(counted[5]);   // moving, seen at every keyframe
  EXPECT_FALSE(counted[6]);  // 50 pixels < 100

  const ObjectMetrics& m = r.overall;
  EXPECT_EQ(m.gt_counted, 3);
  EXPECT_EQ(m.matched, 3);
  EXPECT_DOUBLE_EQ(*m.recall, 1.0);
  EXPECT_EQ(m.duplicates, 0);
  EXPECT_EQ(m.false_positives, 0);
  EXPECT_EQ(m.ignored, 1);  // the far bus: matched, but neither counted nor a false positive
  EXPECT_EQ(Est(r, 14).outcome, EstOutcome::kIgnored);
  EXPECT_DOUBLE_EQ(*m.class_accuracy, 1.0);
  EXPECT_LT(m.position_error_m.max, 1e-6);
  EXPECT_LT(m.yaw_error_deg.max, 1e-4);
  ASSERT_EQ(m.chamfer_percent.count, 3u);
  EXPECT_LT(m.chamfer_percent.max, 0.05);
  EXPECT_EQ(r.per_class.at("car").matched, 3);
  EXPECT_EQ(r.per_class.at("bus").gt_counted, 0);
  EXPECT_FALSE(r.per_class.at("bus").recall.has_value());

  // The table and the JSON carry the numbers.
  const std::string table = FormatReportTable(r);
  EXPECT_THAT(table, HasSubstr("Object evaluation"));
  EXPECT_THAT(table, HasSubstr("100.0"));
  const nlohmann::ordered_json j = ToJson(r);
  EXPECT_EQ(j["schema"], "dspslam.eval.objects/1");
  EXPECT_EQ(j["overall"]["recall"], 1.0);
  EXPECT_EQ(j["ground_truth"]["counted"], 3);
  EXPECT_TRUE(j["per_class"]["bus"]["recall"].is_null());
  EXPECT_EQ(j["est_objects"][3]["outcome"], "ignored");
  WriteReportJson(r, tmp_ / "report.json");
  EXPECT_TRUE(fs::is_regular_file(tmp_ / "report.json"));
}

TEST_F(ObjectMetricsTest, MovingObjectIsComparedWhereTheEstimateLastSawIt) {
  std::vector<Json> objects = PerfectEstimates();
  // Observed last at frame 3: the estimate there is right, the frame 9 position would be 2.4 m off.
  objects[2] = EstimateOf(15, gt_[4], gt_[4].PoseAtFrame(3), "", {0, 3});
  const ObjectReport r = Evaluate(objects);
  EXPECT_EQ(Est(r, 15).outcome, EstOutcome::kMatched);
  EXPECT_LT(Est(r, 15).position_error_m, 1e-6);
}

TEST_F(ObjectMetricsTest, ShiftedObjectGivesItsPositionError) {
  std::vector<Json> objects = PerfectEstimates();
  const Vec3 shift(0.5, 0.3, 0.2);
  objects[0] =
      EstimateOf(11, gt_[0], SE3(gt_[0].pose.rotation(), gt_[0].pose.translation() + shift));
  const ObjectReport r = Evaluate(objects);
  EXPECT_NEAR(Est(r, 11).position_error_m, shift.norm(), 1e-6);
  EXPECT_NEAR(Est(r, 11).ground_distance_m, shift.head<2>().norm(), 1e-6);
  EXPECT_NEAR(r.overall.position_error_m.max, shift.norm(), 1e-6);
  EXPECT_NEAR(r.overall.position_error_m.mean, shift.norm() / 3, 1e-6);
  EXPECT_GT(*Est(r, 11).chamfer_percent, 1.0);
  // Beyond the radius it is no match any more: a missed object and a false positive.
  objects[0] = EstimateOf(11, gt_[0],
                          SE3(gt_[0].pose.rotation(), gt_[0].pose.translation() + Vec3(2.5, 0, 0)));
  const ObjectReport far = Evaluate(objects);
  EXPECT_EQ(Est(far, 11).outcome, EstOutcome::kFalsePositive);
  EXPECT_NEAR(*far.overall.recall, 2.0 / 3.0, 1e-12);
  ObjectEvalOptions wide;
  wide.match_radius_m = 3.0;
  EXPECT_EQ(Est(Evaluate(objects, wide), 11).outcome, EstOutcome::kMatched);
}

TEST_F(ObjectMetricsTest, DuplicateAndFalsePositiveAreCounted) {
  std::vector<Json> objects = PerfectEstimates();
  objects.push_back(
      EstimateOf(21, gt_[1], YawPose(90, gt_[1].pose.translation() + Vec3(0.8, 0, 0))));
  objects.push_back(EstimateOf(22, gt_[0], YawPose(0, {20, -10, 0.75})));
  const ObjectReport r = Evaluate(objects);
  EXPECT_EQ(Est(r, 12).outcome, EstOutcome::kMatched);  // the closer one keeps the match
  EXPECT_EQ(Est(r, 21).outcome, EstOutcome::kDuplicate);
  EXPECT_EQ(Est(r, 21).gt_id, 2);
  EXPECT_EQ(Est(r, 22).outcome, EstOutcome::kFalsePositive);
  EXPECT_EQ(r.overall.estimated, 6);
  EXPECT_EQ(r.overall.duplicates, 1);
  EXPECT_EQ(r.overall.false_positives, 1);
  EXPECT_NEAR(*r.overall.duplicate_rate, 1.0 / 6.0, 1e-12);
  EXPECT_NEAR(*r.overall.false_positive_rate, 1.0 / 6.0, 1e-12);
  EXPECT_DOUBLE_EQ(*r.overall.recall, 1.0);
  EXPECT_EQ(r.per_class.at("car").duplicates, 1);
  EXPECT_FALSE(Est(r, 21).moved);  // the same object twice where it stands
  EXPECT_EQ(r.overall.duplicates_moved, 0);
  EXPECT_NEAR(*r.overall.same_place_duplicate_rate, 1.0 / 6.0, 1e-12);
}

// A moving object seen at frame 0 and again at frame 9 (3.6 m on) by two estimates, each where
// it was: a duplicate, but of an object that moved, not one mapped twice where it stands.
TEST_F(ObjectMetricsTest, DuplicateOfAnObjectThatMovedIsMarked) {
  std::vector<Json> objects = PerfectEstimates();
  const SE3 at_frame_0 = gt_[4].PoseAtFrame(0);
  objects.push_back(EstimateOf(
      31, gt_[4], SE3(at_frame_0.rotation(), at_frame_0.translation() + Vec3(0, 0.3, 0)), "", {0}));
  const ObjectReport r = Evaluate(objects);
  EXPECT_EQ(Est(r, 15).outcome, EstOutcome::kMatched);  // exact at frame 9
  ASSERT_EQ(Est(r, 31).outcome, EstOutcome::kDuplicate);
  EXPECT_TRUE(Est(r, 31).moved);
  EXPECT_EQ(r.overall.duplicates, 1);
  EXPECT_EQ(r.overall.duplicates_moved, 1);
  EXPECT_DOUBLE_EQ(*r.overall.same_place_duplicate_rate, 0.0);
}

TEST_F(ObjectMetricsTest, WrongClassLowersClassAccuracy) {
  std::vector<Json> objects = PerfectEstimates();
  objects[2] = EstimateOf(15, gt_[4], gt_[4].PoseAtFrame(9), "bus");
  const ObjectReport r = Evaluate(objects);
  EXPECT_EQ(r.overall.matched, 3);
  EXPECT_NEAR(*r.overall.class_accuracy, 2.0 / 3.0, 1e-12);
  // Ground-truth-side numbers go by the ground-truth class, estimate-side ones by the estimate's.
  EXPECT_NEAR(*r.per_class.at("car").class_accuracy, 2.0 / 3.0, 1e-12);
  EXPECT_EQ(r.per_class.at("bus").estimated, 2);
  EXPECT_EQ(Est(r, 15).gt_cls, "car");
}

TEST_F(ObjectMetricsTest, FlippedCarHasYawError180AndZeroModulo180) {
  std::vector<Json> objects = PerfectEstimates();
  objects[0] = EstimateOf(11, gt_[0], gt_[0].pose * YawPose(180, Vec3::Zero()));
  objects[1] = EstimateOf(12, gt_[1], gt_[1].pose * YawPose(10, Vec3::Zero()));
  const ObjectReport r = Evaluate(objects);
  EXPECT_NEAR(*Est(r, 11).yaw_error_deg, 180.0, 1e-6);
  EXPECT_NEAR(*Est(r, 11).yaw_error_mod180_deg, 0.0, 1e-6);
  EXPECT_NEAR(*Est(r, 12).yaw_error_deg, 10.0, 1e-6);
  EXPECT_NEAR(*Est(r, 12).yaw_error_mod180_deg, 10.0, 1e-6);
  EXPECT_NEAR(r.overall.yaw_error_deg.median, 10.0, 1e-6);
  EXPECT_NEAR(r.overall.yaw_error_mod180_deg.max, 10.0, 1e-6);
  EXPECT_LT(Est(r, 11).position_error_m, 1e-6);
  // A box is symmetric under the flip: the shape is still right.
  EXPECT_LT(*Est(r, 11).chamfer_percent, 3.0);
}

TEST_F(ObjectMetricsTest, CountingFollowsTheOptions) {
  ObjectEvalOptions options;
  options.min_keyframes = 2;  // the pedestrian's two keyframes are enough now
  options.max_range_m = 50;   // and the far bus is in range
  options.min_pixels = 40;    // and the motorcycle's 50 pixels count
  const ObjectReport r = Evaluate(PerfectEstimates(), options);
  EXPECT_EQ(r.overall.gt_counted, 6);
  EXPECT_EQ(r.overall.matched, 4);
  EXPECT_EQ(Est(r, 14).outcome, EstOutcome::kMatched);
}

TEST_F(ObjectMetricsTest, PlaceholderWithoutMeshHasNoChamfer) {
  std::vector<Json> objects = PerfectEstimates();
  objects[0].erase("mesh");
  objects[0]["state"] = "placeholder";
  const ObjectReport r = Evaluate(objects);
  EXPECT_EQ(Est(r, 11).outcome, EstOutcome::kMatched);
  EXPECT_FALSE(Est(r, 11).chamfer_m.has_value());
  EXPECT_EQ(r.overall.chamfer_percent.count, 2u);
  EXPECT_EQ(ToJson(r)["estimate"]["placeholders"], 1);
}

TEST_F(ObjectMetricsTest, EmptyEstimateHasZeroRecall) {
  const ObjectReport r = Evaluate({});
  EXPECT_DOUBLE_EQ(*r.overall.recall, 0.0);
  EXPECT_FALSE(r.overall.duplicate_rate.has_value());
  EXPECT_FALSE(r.overall.class_accuracy.has_value());
  EXPECT_THAT(FormatReportTable(r), HasSubstr("missed counted ground-truth objects: 1 (car)"));
}

std::string InputErrorText(const std::function<void()>& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

TEST_F(ObjectMetricsTest, MalformedFilesNameTheFileAndField) {
  WriteObjects(PerfectEstimates());
  std::ofstream(run_ / "objects.json") << "{\"format_version\": 1, \"objects\": [";
  EXPECT_THAT(InputErrorText([&] { ReadObjectEstimate(run_); }),
              HasSubstr((run_ / "objects.json").string() + ": not valid JSON"));

  std::vector<Json> objects = PerfectEstimates();
  objects[1].erase("class");
  WriteObjects(objects);
  EXPECT_THAT(InputErrorText([&] { ReadObjectEstimate(run_); }),
              HasSubstr("objects.json: field 'objects[1].class': missing"));

  objects = PerfectEstimates();
  objects[0]["T_world_obj"] = {1, 2, 3};
  WriteObjects(objects);
  EXPECT_THAT(InputErrorText([&] { ReadObjectEstimate(run_); }),
              HasSubstr("field 'objects[0].T_world_obj': expected a 4x4 matrix"));

  objects = PerfectEstimates();
  objects[0]["T_world_obj"][0][0] = 2.0;
  WriteObjects(objects);
  EXPECT_THAT(InputErrorText([&] { ReadObjectEstimate(run_); }), HasSubstr("not a rotation"));

  WriteObjects(PerfectEstimates());
  fs::remove(run_ / "keyframes.tum");
  EXPECT_THAT(InputErrorText([&] { ReadObjectEstimate(run_); }), HasSubstr("keyframes.tum"));

  std::ofstream(seq_ / "groundtruth" / "objects.json") << "{\"objects\": [{\"id\": \"x\"}]}";
  EXPECT_THAT(InputErrorText([&] { ReadObjectGroundTruth(seq_); }),
              HasSubstr("groundtruth/objects.json: field 'objects[0].id': expected an integer"));
}

TEST_F(ObjectMetricsTest, MissingMaskIsAnInputErrorNamingIt) {
  WriteObjects(PerfectEstimates());
  fs::remove(seq_ / "groundtruth" / "masks" / "000006.png");
  const ObjectGroundTruth gt = ReadObjectGroundTruth(seq_);
  const ObjectEstimate est = ReadObjectEstimate(run_);
  EXPECT_THAT(InputErrorText([&] { EvaluateObjects(gt, est); }), HasSubstr("000006.png"));
}

TEST_F(ObjectMetricsTest, UnrelatedClocksAreAnInputError) {
  WriteObjects(PerfectEstimates());
  const ObjectGroundTruth gt = ReadObjectGroundTruth(seq_);
  ObjectEstimate est = ReadObjectEstimate(run_);
  for (io::StampedPose& p : est.trajectory) p.t_ns += 5'000'000'000;
  EXPECT_THAT(InputErrorText([&] { EvaluateObjects(gt, est); }),
              HasSubstr("object evaluation: only 0 estimated camera poses"));
}

TEST(ObjectMetrics, GtPoseInterpolatesAlongTheTrajectory) {
  GtObject g;
  g.moving = true;
  g.trajectory = {{100, YawPose(0, {0, 0, 0})}, {200, YawPose(90, {2, 0, 0})}};
  EXPECT_TRUE(g.PoseAt(150).translation().isApprox(Vec3(1, 0, 0)));
  EXPECT_NEAR(geometry::RotationAngle(g.PoseAt(150).rotation()), std::numbers::pi / 4, 1e-12);
  EXPECT_TRUE(g.PoseAt(50).translation().isApprox(Vec3(0, 0, 0)));
  EXPECT_TRUE(g.PoseAt(500).translation().isApprox(Vec3(2, 0, 0)));
}

TEST(ObjectMetrics, OptionsAreChecked) {
  ObjectEvalOptions options;
  options.match_radius_m = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
  options = {};
  options.min_keyframes = 0;
  EXPECT_THROW(options.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::eval
