// Detection files: 2D / 3D round trips, the accepted variants (uncompressed RLE, bare arrays,
// box from the mask), KITTI labels converted to the LiDAR frame against corners computed the
// KITTI devkit's way, and error messages that name the file and the field or line.
#include "io/detection_files.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <fstream>
#include <numbers>

#include <opencv2/imgproc.hpp>

#include "core/error.h"
#include "io/coco_rle.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

using geometry::Mat3;
using geometry::SE3;
using geometry::Vec3;

void WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream(path) << text;
}

/// The message of the core::InputError that `f` throws ("" if none).
template <typename F>
std::string InputErrorOf(F&& f) {
  try {
    f();
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Detections2D, RoundTrip) {
  testing::TempDir dir;
  const int W = 64, H = 40;
  std::vector<detect::Detection2D> dets(3);
  dets[0].cls = "car";
  dets[0].score = 0.875;
  dets[0].mask = cv::Mat(H, W, CV_8U, cv::Scalar(0));
  cv::ellipse(dets[0].mask, cv::Point(20, 15), cv::Size(10, 6), 20, 0, 360, cv::Scalar(255),
              cv::FILLED);
  dets[0].box = cv::Rect2d(9.5, 8.5, 21, 14);
  dets[0].source_id = 7;
  dets[1].cls = "pedestrian";
  dets[1].score = 0.5;
  dets[1].box = cv::Rect2d(40.25, 2.5, 5.5, 20);  // box only, no mask
  dets[2].cls = "bus";
  dets[2].score = 1.0;
  dets[2].mask = cv::Mat(H, W, CV_8U, cv::Scalar(0));
  dets[2].mask(cv::Rect(0, 0, W, 3)).setTo(1);  // touches the image corners
  dets[2].mask.at<uint8_t>(H - 1, W - 1) = 1;
  dets[2].box = cv::Rect2d(-0.5, -0.5, W, H);
  const auto file = dir / "000012.json";
  WriteDetections2D(file, dets, W, H, 12, 1700000000480000000);
  const auto back = ReadDetections2D(file, W, H);
  ASSERT_EQ(back.size(), dets.size());
  for (size_t i = 0; i < dets.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(back[i].cls, dets[i].cls);
    EXPECT_DOUBLE_EQ(back[i].score, dets[i].score);
    EXPECT_DOUBLE_EQ(back[i].box.x, dets[i].box.x);
    EXPECT_DOUBLE_EQ(back[i].box.y, dets[i].box.y);
    EXPECT_DOUBLE_EQ(back[i].box.width, dets[i].box.width);
    EXPECT_DOUBLE_EQ(back[i].box.height, dets[i].box.height);
    EXPECT_EQ(back[i].source_id, dets[i].source_id);
    ASSERT_EQ(back[i].mask.empty(), dets[i].mask.empty());
    if (!dets[i].mask.empty()) {
      EXPECT_EQ(back[i].mask.type(), CV_8UC1);
      EXPECT_EQ(cv::countNonZero((back[i].mask != 0) != (dets[i].mask != 0)), 0);
    }
  }
}

TEST(Detections2D, UncompressedCountsBareArrayAndBoxFromMask) {
  testing::TempDir dir;
  // 3 rows × 4 columns; column-major runs: 3 background (column 0), 2 foreground (column 1,
  // rows 0-1), 7 background.
  WriteText(dir / "a.json",
            R"([{"class": "motorcycle", "score": 0.6,
                 "mask": {"size": [3, 4], "counts": [3, 2, 7]}}])");
  const auto dets = ReadDetections2D(dir / "a.json", 4, 3);
  ASSERT_EQ(dets.size(), 1u);
  EXPECT_EQ(dets[0].mask.at<uint8_t>(0, 1), 255);
  EXPECT_EQ(dets[0].mask.at<uint8_t>(1, 1), 255);
  EXPECT_EQ(cv::countNonZero(dets[0].mask), 2);
  // The box around pixels (1, 0) and (1, 1), as pixel edges.
  EXPECT_DOUBLE_EQ(dets[0].box.x, 0.5);
  EXPECT_DOUBLE_EQ(dets[0].box.y, -0.5);
  EXPECT_DOUBLE_EQ(dets[0].box.width, 1.0);
  EXPECT_DOUBLE_EQ(dets[0].box.height, 2.0);
  // The compressed string of the same runs reads the same.
  WriteText(dir / "b.json", R"({"detections": [{"class": "motorcycle", "score": 0.6,
              "mask": {"size": [3, 4], "counts": ")" +
                                RleToString(Rle{3, 4, {3, 2, 7}}) + R"("}}]})");
  EXPECT_EQ(cv::countNonZero(ReadDetections2D(dir / "b.json", 4, 3)[0].mask != dets[0].mask), 0);
}

TEST(Detections2D, ErrorsNameTheFileAndField) {
  testing::TempDir dir;
  const auto file = dir / "bad.json";
  auto expect_error = [&](const std::string& content, const std::string& field,
                          const std::string& what) {
    WriteText(file, content);
    const std::string msg = InputErrorOf([&] { ReadDetections2D(file, 4, 3); });
    EXPECT_NE(msg.find(file.string() + ": " + field), std::string::npos) << content << "\n" << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << content << "\n" << msg;
  };
  expect_error("{\"detections\": [", "", "not valid JSON");
  expect_error("{\"dets\": []}", "detections", "expected an array");
  expect_error("{\"width\": 5, \"detections\": []}", "width", "differs from the image width 4");
  expect_error(R"([{"class": "car", "score": 1.5, "box": [0, 0, 1, 1]}])", "detections[0].score",
               "[0, 1]");
  expect_error(R"([{"class": "car", "score": 0.5, "box": [0, 0, 1, 1]},
                   {"score": 0.5, "box": [0, 0, 1, 1]}])",
               "detections[1].class", "non-empty string");
  expect_error(R"([{"class": "car", "score": 0.5, "box": [2, 0, 1, 1]}])", "detections[0].box",
               "x1 <= x2");
  expect_error(R"([{"class": "car", "score": 0.5, "box": [0, 0, 1]}])", "detections[0].box",
               "expected 4 numbers");
  expect_error(R"([{"class": "car", "score": 0.5, "mask": {"size": [4, 3], "counts": "<"}}])",
               "detections[0].mask.size", "differs from the image size [3, 4]");
  expect_error(R"([{"class": "car", "score": 0.5, "mask": {"size": [3, 4], "counts": "414"}}])",
               "detections[0].mask.counts", "malformed compressed COCO RLE");
  expect_error(R"([{"class": "car", "score": 0.5, "mask": {"size": [3, 4], "counts": [4, 2]}}])",
               "detections[0].mask.counts", "add up to 6, expected height × width = 12");
  expect_error(R"([{"class": "car", "score": 0.5, "mask": {"size": [3, 4], "counts": [12]}}])",
               "detections[0].box", "a box or a non-empty mask");
  EXPECT_NE(InputErrorOf([&] {
              ReadDetections2D(dir / "missing.json", 4, 3);
            }).find((dir / "missing.json").string()),
            std::string::npos);
}

TEST(Detections3D, JsonRoundTrip) {
  testing::TempDir dir;
  std::vector<detect::Detection3D> dets(2);
  dets[0].cls = "car";
  dets[0].score = 0.9;
  dets[0].centre = Vec3(10.5, -3.25, -1.2);
  dets[0].dimensions = Vec3(4.4, 1.8, 1.5);
  dets[0].yaw = 2.5;
  dets[0].source_id = 3;
  dets[1].cls = "pedestrian";
  dets[1].score = 0.4;
  dets[1].centre = Vec3(-4, 7, -1.1);
  dets[1].dimensions = Vec3(0.6, 0.5, 1.7);
  dets[1].yaw = -0.3;
  WriteDetections3D(dir / "000004.json", dets, 4, 1700000000443000000);
  const auto back = ReadDetections3D(dir / "000004.json");
  ASSERT_EQ(back.size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back[i].cls, dets[i].cls);
    EXPECT_DOUBLE_EQ(back[i].score, dets[i].score);
    EXPECT_LT((back[i].centre - dets[i].centre).norm(), 1e-9);
    EXPECT_LT((back[i].dimensions - dets[i].dimensions).norm(), 1e-9);
    EXPECT_NEAR(back[i].yaw, dets[i].yaw, 1e-9);
    EXPECT_EQ(back[i].source_id, dets[i].source_id);
  }
  // Without "yaw" the pose matrix gives it.
  WriteText(dir / "t.json", R"({"frame": "lidar", "detections": [{"class": "bus", "score": 1,
      "center": [1, 2, 3], "dimensions": [11, 2.5, 3.1],
      "T_lidar_obj": [0, -1, 0, 1, 1, 0, 0, 2, 0, 0, 1, 3, 0, 0, 0, 1]}]})");
  EXPECT_NEAR(ReadDetections3D(dir / "t.json")[0].yaw, std::numbers::pi / 2, 1e-12);
  WriteText(dir / "cam.json", R"({"frame": "camera", "detections": []})");
  EXPECT_NE(InputErrorOf([&] {
              ReadDetections3D(dir / "cam.json");
            }).find((dir / "cam.json").string() + ": frame: expected \"lidar\""),
            std::string::npos);
  WriteText(dir / "neg.json", R"([{"class": "car", "score": 1, "center": [0, 0, 0],
      "dimensions": [4, -1, 1.5], "yaw": 0}])");
  EXPECT_NE(InputErrorOf([&] {
              ReadDetections3D(dir / "neg.json");
            }).find("neg.json: detections[0].dimensions: expected positive"),
            std::string::npos);
}

/// A KITTI-like extrinsic: camera x = −LiDAR y, camera y = −LiDAR z, camera z = LiDAR x, then a
/// turn of `extra_yaw` about the camera's vertical axis (a camera not looking straight ahead)
/// and an offset. It keeps the camera level, so KITTI boxes map to yaw-only LiDAR boxes exactly.
SE3 KittiLikeTCamLidar(double extra_yaw) {
  Mat3 R_axes;
  R_axes << 0, -1, 0, 0, 0, -1, 1, 0, 0;
  const Mat3 R_turn = Eigen::AngleAxisd(extra_yaw, Vec3::UnitY()).toRotationMatrix();
  return SE3(R_turn * R_axes, Vec3(0.02, -0.08, -0.27));
}

/// The eight corners of a KITTI box in the camera frame, computed as the KITTI devkit does:
/// x = ±l/2, y ∈ {0, −h}, z = ±w/2 in the object frame, rotated by R_y(ry), plus the location.
std::vector<Vec3> KittiCorners(const Vec3& loc, double h, double w, double l, double ry) {
  Mat3 R_y;
  R_y << std::cos(ry), 0, std::sin(ry), 0, 1, 0, -std::sin(ry), 0, std::cos(ry);
  std::vector<Vec3> c;
  for (double sx : {-1.0, 1.0})
    for (double y : {0.0, -h})
      for (double sz : {-1.0, 1.0}) c.push_back(R_y * Vec3(sx * l / 2, y, sz * w / 2) + loc);
  return c;
}

std::vector<Vec3> BoxCorners(const detect::Detection3D& d) {
  const Mat3 R = Eigen::AngleAxisd(d.yaw, Vec3::UnitZ()).toRotationMatrix();
  std::vector<Vec3> c;
  for (double sx : {-1.0, 1.0})
    for (double sy : {-1.0, 1.0})
      for (double sz : {-1.0, 1.0})
        c.push_back(d.centre + R * (0.5 * d.dimensions.cwiseProduct(Vec3(sx, sy, sz))));
  return c;
}

/// Largest distance from a corner of `a` to the nearest corner of `b`, both ways.
double CornerSetDistance(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  double worst = 0;
  for (int pass = 0; pass < 2; ++pass) {
    const auto& p = pass == 0 ? a : b;
    const auto& q = pass == 0 ? b : a;
    for (const Vec3& x : p) {
      double best = 1e18;
      for (const Vec3& y : q) best = std::min(best, (x - y).norm());
      worst = std::max(worst, best);
    }
  }
  return worst;
}

TEST(Detections3D, KittiBoxHandComputed) {
  // Car 1.5 high, 1.8 wide, 4 long, bottom centre (2, 1.6, 10) in the camera, ry = 0 (length
  // along camera x = LiDAR −y). With T_cam_lidar = [R | t], p_lidar = Rᵀ (p_cam − t):
  // centre_cam = (2, 1.6 − 0.75, 10) → p_cam − t = (1.98, 0.93, 10.27)
  // → p_lidar = (z, −x, −y) = (10.27, −1.98, −0.93); yaw = −90°.
  const detect::Detection3D d =
      KittiBoxToLidar(Vec3(2, 1.6, 10), 1.5, 1.8, 4.0, 0.0, KittiLikeTCamLidar(0.0));
  EXPECT_LT((d.centre - Vec3(10.27, -1.98, -0.93)).norm(), 1e-12) << d.centre.transpose();
  EXPECT_NEAR(d.yaw, -std::numbers::pi / 2, 1e-12);
  EXPECT_LT((d.dimensions - Vec3(4.0, 1.8, 1.5)).norm(), 1e-12);
  // ry = +90°: KITTI's forward axis R_y(90°)·x = (0, 0, −1), towards the camera = LiDAR −x.
  EXPECT_NEAR(std::abs(KittiBoxToLidar(Vec3(2, 1.6, 10), 1.5, 1.8, 4, std::numbers::pi / 2,
                                       KittiLikeTCamLidar(0.0))
                           .yaw),
              std::numbers::pi, 1e-12);
}

TEST(Detections3D, KittiLabelsWrittenReadBack) {
  testing::TempDir dir;
  camera::CameraOptions c;
  c.width = 1242, c.height = 375, c.fx = c.fy = 721.5, c.cx = 609.6, c.cy = 172.9;
  const std::unique_ptr<camera::CameraModel> camera = camera::MakeCamera(c);
  const SE3 T_cam_lidar = KittiLikeTCamLidar(0.05);
  std::vector<detect::Detection3D> boxes(4);
  boxes[0] = {"car", 0.9, Vec3(12, 2, -0.9), Vec3(4.2, 1.8, 1.5), 0.4, 0};
  boxes[1] = {"bus", 0.7, Vec3(25, -4, -0.2), Vec3(11, 2.5, 3.1), -2.9, 0};
  boxes[2] = {"motorcycle", 0.6, Vec3(8, -1, -0.9), Vec3(2, 0.8, 1.6), 1.6, 0};
  boxes[3] = {"car", 0.8, Vec3(-10, 0, -0.9), Vec3(4, 1.8, 1.5), 0, 0};  // behind the camera
  WriteKittiLabels(dir / "000000.txt", boxes, T_cam_lidar, *camera);
  const std::vector<detect::Detection3D> back = ReadDetections3D(dir / "000000.txt", T_cam_lidar);
  ASSERT_EQ(back.size(), 3u);  // the one behind is not in the camera's labels
  for (int k = 0; k < 3; ++k) {
    SCOPED_TRACE(k);
    EXPECT_EQ(back[k].cls, boxes[k].cls);
    EXPECT_LT((back[k].centre - boxes[k].centre).norm(), 0.02);  // 2 decimals per coordinate
    EXPECT_NEAR(std::remainder(back[k].yaw - boxes[k].yaw, 2 * std::numbers::pi), 0.0, 0.01);
    EXPECT_LT((back[k].dimensions - boxes[k].dimensions).norm(), 0.01);
    EXPECT_NEAR(back[k].score, boxes[k].score, 1e-4);
    EXPECT_GT(BevIoU(back[k], boxes[k]), 0.98);
  }
}

TEST(Detections3D, KittiCornersMatchBothWays) {
  for (double extra : {0.0, 0.3, -1.1}) {
    for (double ry : {0.0, 0.7, -2.4, 3.1}) {
      SCOPED_TRACE(::testing::Message() << "extra yaw " << extra << " ry " << ry);
      const SE3 T_cam_lidar = KittiLikeTCamLidar(extra);
      const Vec3 loc(-3.2, 1.7, 14.5);
      const double h = 1.6, w = 1.7, l = 4.3;
      const detect::Detection3D d = KittiBoxToLidar(loc, h, w, l, ry, T_cam_lidar);
      // KITTI corners taken into the LiDAR frame vs our box's corners ...
      std::vector<Vec3> kitti_in_lidar;
      for (const Vec3& c : KittiCorners(loc, h, w, l, ry)) {
        kitti_in_lidar.push_back(T_cam_lidar.Inverse() * c);
      }
      EXPECT_LT(CornerSetDistance(kitti_in_lidar, BoxCorners(d)), 1e-9);
      // ... and our corners taken into the camera vs KITTI's.
      std::vector<Vec3> ours_in_cam;
      for (const Vec3& c : BoxCorners(d)) ours_in_cam.push_back(T_cam_lidar * c);
      EXPECT_LT(CornerSetDistance(ours_in_cam, KittiCorners(loc, h, w, l, ry)), 1e-9);
      // The length axis is the one that matches: the box's forward axis in the camera is
      // KITTI's R_y(ry)·x.
      const Vec3 fwd_cam = T_cam_lidar.rotation() * Vec3(std::cos(d.yaw), std::sin(d.yaw), 0.0);
      EXPECT_LT((fwd_cam - Vec3(std::cos(ry), 0, -std::sin(ry))).norm(), 1e-9);
    }
  }
}

TEST(Detections3D, KittiLabelFile) {
  testing::TempDir dir;
  const auto file = dir / "000008.txt";
  WriteText(file,
            "Car 0.00 0 -1.57 599.41 156.40 629.75 189.25 1.50 1.80 4.00 2.00 1.60 10.00 0.00\n"
            "DontCare -1 -1 -10 503.89 169.71 590.61 190.13 -1 -1 -1 -1000 -1000 -1000 -10\n"
            "Pedestrian 0.00 0 0.2 100 100 120 160 1.75 0.6 0.8 -1.0 1.7 8.0 1.2 0.83\n"
            "Cyclist 0 1 0 0 0 1 1 1.7 0.6 1.8 4 1.6 20 -0.5\n"
            "Truck 0 0 0 0 0 1 1 3.2 2.5 10 6 1.8 30 0.1\n");
  const auto dets = ReadDetections3D(file, KittiLikeTCamLidar(0.0));
  ASSERT_EQ(dets.size(), 4u);
  EXPECT_EQ(dets[0].cls, "car");
  EXPECT_DOUBLE_EQ(dets[0].score, 1.0);
  EXPECT_LT((dets[0].centre - Vec3(10.27, -1.98, -0.93)).norm(), 1e-9);
  EXPECT_EQ(dets[1].cls, "pedestrian");
  EXPECT_DOUBLE_EQ(dets[1].score, 0.83);
  EXPECT_EQ(dets[2].cls, "motorcycle");
  EXPECT_EQ(dets[3].cls, "bus");
}

TEST(Detections3D, KittiErrorsNameTheLine) {
  testing::TempDir dir;
  const auto file = dir / "bad.txt";
  auto expect_error = [&](const std::string& content, const std::string& where,
                          const std::string& what) {
    WriteText(file, content);
    const std::string msg = InputErrorOf([&] { ReadDetections3D(file); });
    EXPECT_NE(msg.find(file.string() + where), std::string::npos) << msg;
    EXPECT_NE(msg.find(what), std::string::npos) << msg;
  };
  const std::string ok = "Car 0 0 0 0 0 1 1 1.5 1.8 4 2 1.6 10 0\n";
  expect_error(ok + "Car 0 0 0 0 0 1 1 1.5 1.8 4 2 1.6 10\n", ":2:", "expected 15 fields");
  expect_error(ok + "# comment\nBicycle 0 0 0 0 0 1 1 1.5 1.8 4 2 1.6 10 0\n",
               ":3:", "unknown type 'Bicycle'");
  expect_error("Van 0 0 0 0 0 1 1 1.5 abc 4 2 1.6 10 0\n", ":1:", "field 10 (w) 'abc'");
  expect_error("Van 0 0 0 0 0 1 1 1.5 0 4 2 1.6 10 0\n", ":1:", "must be positive");
  // Boxes no object has (issue 21: a 3e38 m box became an object).
  expect_error("Car 0 0 0 0 0 1 1 1.5 1.8 3e38 2 1.6 10 0\n", ":1:", "at most 100 m");
  expect_error("Car 0 0 0 0 0 1 1 1.5 1.8 4 2e6 1.6 10 0\n", ":1:", "within 10 km");
}

TEST(Detections3D, JsonBoxesBeyondAnyObjectAreRefused) {
  testing::TempDir dir;
  std::vector<detect::Detection3D> dets(1);
  dets[0].cls = "car";
  dets[0].score = 0.9;
  dets[0].centre = Vec3(10, 0, 0);
  dets[0].dimensions = Vec3(3e38, 1.8, 1.5);
  WriteDetections3D(dir / "big.json", dets, 0, 0);
  EXPECT_NE(InputErrorOf([&] { ReadDetections3D(dir / "big.json"); }).find("at most 100 m"),
            std::string::npos);
  dets[0].dimensions = Vec3(4, 1.8, 1.5);
  dets[0].centre = Vec3(2e6, 0, 0);
  WriteDetections3D(dir / "far.json", dets, 0, 0);
  EXPECT_NE(InputErrorOf([&] { ReadDetections3D(dir / "far.json"); }).find("within 10 km"),
            std::string::npos);
}

TEST(Detections3D, KittiTypes) {
  EXPECT_EQ(KittiTypeToClass("Car"), "car");
  EXPECT_EQ(KittiTypeToClass("Van"), "car");
  EXPECT_EQ(KittiTypeToClass("Truck"), "bus");
  EXPECT_EQ(KittiTypeToClass("Tram"), "bus");
  EXPECT_EQ(KittiTypeToClass("Pedestrian"), "pedestrian");
  EXPECT_EQ(KittiTypeToClass("Person_sitting"), "pedestrian");
  EXPECT_EQ(KittiTypeToClass("Cyclist"), "motorcycle");
  EXPECT_EQ(KittiTypeToClass("DontCare"), "");
  EXPECT_EQ(KittiTypeToClass("Misc"), "");
  EXPECT_EQ(KittiTypeToClass("bus"), "bus");
  EXPECT_FALSE(KittiTypeToClass("car "));
}

}  // namespace
}  // namespace dspslam::io
