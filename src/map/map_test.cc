#include "map/map.h"

#include <gtest/gtest.h>

#include <cmath>

namespace dspslam::map {
namespace {

using geometry::SE3;
using geometry::Vec3;

// A keyframe with n keypoints (distinct descriptors) at the given position.
Keyframe MakeKeyframe(int n, const Vec3& position, int segment = 0) {
  Keyframe kf;
  kf.T_world_cam = SE3(geometry::Mat3::Identity(), position);
  kf.segment = segment;
  kf.features.descriptors = cv::Mat(n, 32, CV_8U);
  for (int i = 0; i < n; ++i) {
    features::Keypoint k;
    k.uv = {10.0 + i, 20.0};
    k.octave = i % 3;
    kf.features.keypoints.push_back(k);
    for (int b = 0; b < 32; ++b) kf.features.descriptors.at<uint8_t>(i, b) = uint8_t(i * 7 + b);
  }
  kf.depth.assign(n, 5.0);
  kf.depth_sigma.assign(n, 0.05);
  kf.bearing.assign(n, Vec3::UnitZ());
  kf.movable.assign(n, false);
  kf.points.assign(n, kNoId);
  return kf;
}

std::vector<NewPoint> DepthPoints(int n) {
  std::vector<NewPoint> out;
  for (int i = 0; i < n; ++i) out.push_back({i, Vec3(i, 0, 5)});
  return out;
}

TEST(Map, InsertKeyframeCreatesPointsAndObservations) {
  Map map;
  const KeyframeId a = map.InsertKeyframe(MakeKeyframe(10, Vec3::Zero()), DepthPoints(10));
  EXPECT_EQ(map.num_keyframes(), 1);
  EXPECT_EQ(map.num_points(), 10);
  const std::vector<PointId> ids = map.KeyframePoints(a);
  ASSERT_EQ(ids.size(), 10u);
  // A second keyframe re-observes points 0..5 through its keypoints 2..7.
  Keyframe kb = MakeKeyframe(10, Vec3(1, 0, 0));
  for (int i = 0; i < 6; ++i) kb.points[i + 2] = ids[i];
  const KeyframeId b = map.InsertKeyframe(std::move(kb), {});
  const auto covis = map.Covisible(a, 5);
  ASSERT_EQ(covis.size(), 1u);
  EXPECT_EQ(covis[0].first, b);
  EXPECT_EQ(covis[0].second, 6);
  const std::optional<MapPoint> p0 = map.GetPoint(ids[0]);
  ASSERT_TRUE(p0);
  EXPECT_EQ(p0->observations.size(), 2u);
  EXPECT_EQ(p0->observations.at(b), 2);
  EXPECT_EQ(map.TrackedPoints(a, 2), 6);
  // Distance range: seen at 5 m on level 0 → max 5 m, min 5 / 1.2^7.
  const std::optional<MapPoint> p3 = map.GetPoint(ids[3]);
  EXPECT_NEAR(p3->max_distance, Vec3(3, 0, 5).norm(), 1e-9);  // keypoint 3 is on level 0
  EXPECT_NEAR(p3->min_distance, Vec3(3, 0, 5).norm() / std::pow(1.2, 7), 1e-9);
  const std::optional<MapPoint> p4 = map.GetPoint(ids[4]);  // level 1
  EXPECT_NEAR(p4->max_distance, Vec3(4, 0, 5).norm() * 1.2, 1e-9);
}

TEST(Map, ErasingAKeyframeKeepsItsPoseResolvableAndDropsOrphanPoints) {
  Map map;
  const KeyframeId a = map.InsertKeyframe(MakeKeyframe(4, Vec3::Zero()), DepthPoints(4));
  const std::vector<PointId> ids = map.KeyframePoints(a);
  Keyframe kb = MakeKeyframe(4, Vec3(2, 0, 0));
  kb.points[0] = ids[0];
  const KeyframeId b = map.InsertKeyframe(std::move(kb), {{1, Vec3(0, 1, 5)}});
  EXPECT_EQ(map.num_points(), 5);
  map.EraseKeyframe(b, a);
  EXPECT_EQ(map.num_keyframes(), 1);
  EXPECT_EQ(map.num_points(), 4);  // b's own point had no other observer
  EXPECT_EQ(map.GetPoint(ids[0])->observations.size(), 1u);
  // Moving the parent moves the erased keyframe's resolved pose with it.
  map.ApplyWindow({{a, SE3(geometry::Mat3::Identity(), Vec3(0, 0, 1))}}, {}, {});
  const std::optional<SE3> pose_b = map.ResolvePose(b);
  ASSERT_TRUE(pose_b);
  EXPECT_NEAR((pose_b->translation() - Vec3(2, 0, 1)).norm(), 0, 1e-12);
  EXPECT_FALSE(map.ResolvePose(999));
}

TEST(Map, WindowHoldsFreeAndFixedKeyframesAndOutliersAreRemoved) {
  Map map;
  const KeyframeId a = map.InsertKeyframe(MakeKeyframe(6, Vec3::Zero()), DepthPoints(6));
  const std::vector<PointId> ids = map.KeyframePoints(a);
  Keyframe kb = MakeKeyframe(6, Vec3(1, 0, 0));
  for (int i = 0; i < 6; ++i) kb.points[i] = ids[i];
  const KeyframeId b = map.InsertKeyframe(std::move(kb), {});
  Keyframe kc = MakeKeyframe(6, Vec3(2, 0, 0));
  for (int i = 0; i < 3; ++i) kc.points[i] = ids[i];
  const KeyframeId c = map.InsertKeyframe(std::move(kc), {});
  const Window w = map.GetWindow(c, 2, 5);
  EXPECT_EQ(w.free_keyframes.size(), 2u);  // c and its best covisible
  EXPECT_TRUE(w.free_keyframes.count(c));
  EXPECT_EQ(w.fixed_keyframes.size(), 1u);
  EXPECT_EQ(w.points.size(), 6u);         // the points c and b see
  EXPECT_EQ(w.observations.size(), 15u);  // 3 points × 3 keyframes + 3 × 2
  map.ApplyWindow({}, {{ids[0], Vec3(9, 9, 9)}}, {{ids[1], c}, {ids[1], b}});
  EXPECT_NEAR(map.GetPoint(ids[0])->p_world.x(), 9, 1e-12);
  EXPECT_EQ(map.GetPoint(ids[1])->observations.size(), 1u);
  EXPECT_EQ(map.KeyframePoints(c)[1], kNoId);
  EXPECT_TRUE(map.IsSegmentRoot(a));
  EXPECT_FALSE(map.IsSegmentRoot(b));
}

TEST(Map, RedundantFractionCountsObserversAtSimilarScale) {
  Map map;
  const KeyframeId a = map.InsertKeyframe(MakeKeyframe(4, Vec3::Zero()), DepthPoints(4));
  const std::vector<PointId> ids = map.KeyframePoints(a);
  for (int k = 0; k < 3; ++k) {
    Keyframe kf = MakeKeyframe(4, Vec3(k + 1.0, 0, 0));
    for (int i = 0; i < 2; ++i) kf.points[i] = ids[i];  // two of a's four points, same levels
    map.InsertKeyframe(std::move(kf), {});
  }
  EXPECT_DOUBLE_EQ(map.RedundantFraction(a, 3), 0.5);
  EXPECT_DOUBLE_EQ(map.RedundantFraction(a, 4), 0.0);
}

}  // namespace
}  // namespace dspslam::map
