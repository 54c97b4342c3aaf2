// Depth association on a real KITTI raw frame (HDL-64E + rectified colour camera): skipped with
// a message when ../shared/data is absent.
#include <gtest/gtest.h>

#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

#include "camera/camera_model.h"
#include "io/sequence.h"
#include "lidar/depth_association.h"
#include "lidar/deskew.h"
#include "lidar/scan_buffer.h"
#include "testing/test_support.h"

namespace dspslam::lidar {
namespace {

using geometry::Vec2;
using geometry::Vec3;

TEST(LidarKitti, Frame0KeypointDepthCoverageAndStrategiesAgree) {
  DSPSLAM_SHARED_DATA_OR_SKIP(root, "kitti_raw_0052_78");
  const auto sequence = io::OpenKittiRaw(root);
  const io::SequenceInfo& info = sequence->info();
  ASSERT_TRUE(info.settings.lidar.has_value());
  const LidarOptions& lidar = *info.settings.lidar;
  const io::CameraFrame frame = sequence->ReadFrame(0);

  // Scans through the buffer, as the tracker will do. KITTI raw has no per-point times (all 0),
  // and frame and scan times coincide here: exactly scan 0 is chosen.
  ScanBuffer buffer(ScanBufferOptions{}, lidar.time_offset_s);
  for (int k = 0; k < 3; ++k) buffer.Add(sequence->ReadScan(k));
  const auto scans = buffer.Select(frame.t_ns);
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_EQ(scans[0]->index, 0);
  EXPECT_GT(scans[0]->points.size(), 40000u);
  std::vector<Vec3> points;
  for (const LidarScan* s : scans) {
    DeskewToImage(*s, buffer.offset_ns(), lidar.T_cam_lidar, CameraMotion{}, frame.t_ns,
                  lidar.min_range, lidar.max_range, &points);
  }

  cv::Mat grey;
  if (frame.image.channels() == 3) {
    cv::cvtColor(frame.image, grey, cv::COLOR_BGR2GRAY);
  } else {
    grey = frame.image;
  }
  std::vector<cv::KeyPoint> keypoints;
  cv::ORB::create(2000)->detect(grey, keypoints);
  ASSERT_GT(keypoints.size(), 1500u);
  std::vector<Vec2> uv;
  for (const auto& k : keypoints) uv.emplace_back(k.pt.x, k.pt.y);

  const auto cam = std::make_shared<const camera::VirtualPinhole>(
      std::shared_ptr<const camera::CameraModel>(camera::MakeCamera(info.settings.camera)));
  DepthAssociationOptions options;
  DepthAssociator rectify(cam, options);
  options.strategy = DepthStrategy::kDistortPoints;
  DepthAssociator distort(cam, options);
  const auto a = rectify.Associate(uv, cam->RectifyPoints(uv), points);
  const auto b = distort.Associate(uv, {}, points);
  EXPECT_GT(rectify.last_stats().points_used, 10000);

  // The HDL-64 sees from +2° to −25°: the lower half of the image (road, cars) is covered,
  // the bridge and trees above are not (REFERENCE §3).
  int lower = 0, lower_valid = 0, both = 0, agree = 0;
  std::vector<double> depths;
  for (size_t k = 0; k < uv.size(); ++k) {
    if (a[k].valid()) {
      EXPECT_GE(a[k].depth, options.min_depth);
      EXPECT_LE(a[k].depth, options.max_depth);
      depths.push_back(a[k].depth);
    }
    if (uv[k].y() >= 0.5 * grey.rows) {
      ++lower;
      lower_valid += a[k].valid();
    }
    EXPECT_EQ(a[k].valid(), b[k].valid()) << "keypoint " << k;
    if (a[k].valid() && b[k].valid()) {
      ++both;
      agree += std::abs(a[k].depth - b[k].depth) < 1e-3;
    }
  }
  const double coverage = double(lower_valid) / std::max(lower, 1);
  ::testing::Test::RecordProperty("lower_half_keypoints", lower);
  ::testing::Test::RecordProperty("lower_half_coverage", std::to_string(coverage));
  ::testing::Test::RecordProperty("edge_rejected", rectify.last_stats().edge);
  ASSERT_GT(lower, 300);
  // Measured 0.48 (bench/README.md); the rest: between beam rows, or on depth edges and
  // on the road far ahead (seen at a grazing angle, its depth spreads over the window).
  EXPECT_GT(coverage, 0.4) << lower_valid << " of " << lower;
  // The rectified KITTI camera is an ideal pinhole: both strategies see the same pixels.
  EXPECT_EQ(agree, both);
  ASSERT_FALSE(depths.empty());
  std::nth_element(depths.begin(), depths.begin() + depths.size() / 2, depths.end());
  const double median = depths[depths.size() / 2];
  EXPECT_GT(median, 4.0);  // a traffic queue: the cars around are a few to tens of metres away
  EXPECT_LT(median, 40.0);
}

}  // namespace
}  // namespace dspslam::lidar
