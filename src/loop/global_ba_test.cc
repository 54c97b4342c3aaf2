#include "loop/global_ba.h"

#include <gtest/gtest.h>

#include <future>
#include <random>

#include "camera/camera_test_util.h"

namespace dspslam::loop {
namespace {

using geometry::SE3;
using geometry::Vec3;

// A drive of `n` keyframes 1.5 m apart along z past a field of points 8–30 m ahead, each
// keyframe seeing every point in its image with a pixel and a LiDAR depth (both exact).
struct Scene {
  std::vector<SE3> T_world_cam;
  std::vector<Vec3> points;
  std::vector<map::KeyframeId> keyframes;
  std::vector<map::PointId> point_ids;
};

Scene BuildMap(const camera::CameraModel& camera, int n, map::Map* map) {
  Scene s;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> x(-12, 12), y(-3, 2), z(8, 30);
  for (int j = 0; j < 400; ++j) s.points.push_back(Vec3(x(rng), y(rng), z(rng)));
  s.point_ids.assign(s.points.size(), map::kNoId);
  for (int k = 0; k < n; ++k) {
    const SE3 T_world_cam(geometry::Mat3::Identity(), Vec3(0.1 * k, 0, 1.5 * k));
    s.T_world_cam.push_back(T_world_cam);
    map::Keyframe kf;
    kf.T_world_cam = T_world_cam;
    kf.t_ns = int64_t{k} * 100'000'000;
    std::vector<map::NewPoint> fresh;
    std::vector<int> point_of_keypoint;
    for (size_t j = 0; j < s.points.size(); ++j) {
      const Vec3 p_cam = T_world_cam.Inverse() * s.points[j];
      const std::optional<geometry::Vec2> uv = camera.Project(p_cam);
      if (p_cam.z() < 1 || !uv || !camera.InImage(*uv)) continue;
      features::Keypoint key;
      key.uv = *uv;
      const int i = static_cast<int>(kf.features.keypoints.size());
      kf.features.keypoints.push_back(key);
      kf.depth.push_back(p_cam.z());
      kf.depth_sigma.push_back(0.05);
      kf.bearing.push_back(p_cam.normalized());
      kf.movable.push_back(false);
      kf.points.push_back(s.point_ids[j]);
      if (s.point_ids[j] == map::kNoId) fresh.push_back({i, s.points[j]});
      point_of_keypoint.push_back(static_cast<int>(j));
    }
    kf.features.descriptors = cv::Mat::zeros(static_cast<int>(kf.points.size()), 32, CV_8U);
    const map::KeyframeId id = map->InsertKeyframe(std::move(kf), fresh);
    s.keyframes.push_back(id);
    const std::vector<map::PointId> seen = map->KeyframePoints(id);
    for (size_t i = 0; i < seen.size(); ++i) s.point_ids[point_of_keypoint[i]] = seen[i];
  }
  return s;
}

double PositionRmse(const map::Map& map, const Scene& s) {
  double sum = 0;
  for (size_t k = 0; k < s.keyframes.size(); ++k) {
    sum += (map.GetKeyframe(s.keyframes[k])->T_world_cam.translation() -
            s.T_world_cam[k].translation())
               .squaredNorm();
  }
  return std::sqrt(sum / static_cast<double>(s.keyframes.size()));
}

// What a rigid pose-graph correction leaves: keyframes and their points off by a smooth drift
// (here growing to 0.6 m and 1.2°), the first keyframe where it was.
void InjectDrift(const Scene& s, map::Map* map) {
  std::map<map::KeyframeId, SE3> poses;
  for (size_t k = 1; k < s.keyframes.size(); ++k) {
    const double f = static_cast<double>(k) / static_cast<double>(s.keyframes.size() - 1);
    const SE3 drift(Eigen::AngleAxisd(0.02 * f, Vec3::UnitY()).toRotationMatrix(),
                    Vec3(0.6 * f, 0.1 * f, -0.3 * f));
    poses[s.keyframes[k]] = drift * s.T_world_cam[k];
  }
  map->ApplyCorrection(poses);
}

TEST(GlobalBundleAdjuster, RemovesTheDriftAPoseGraphLeaves) {
  const std::shared_ptr<const camera::CameraModel> camera =
      camera::MakeCamera(camera::test::IdealPinholeOptions());
  map::Map map;
  const Scene s = BuildMap(*camera, 12, &map);
  InjectDrift(s, &map);
  const double before = PositionRmse(map, s);
  GlobalBundleAdjuster adjuster(camera, {}, 1.2, &map);
  const GlobalBaResult r = adjuster.Run(0, adjuster.generation());
  EXPECT_FALSE(r.stats.aborted);
  EXPECT_EQ(r.stats.keyframes, 12);
  EXPECT_EQ(r.stats.points, static_cast<int>(map.num_points()));
  ASSERT_EQ(r.solution.T_world_cam.size(), 12u);
  // The oldest keyframe holds the gauge, bit for bit.
  EXPECT_EQ(r.solution.T_world_cam.at(s.keyframes[0]).Matrix(), s.T_world_cam[0].Matrix());
  map.ApplyWindow(r.solution.T_world_cam, r.solution.p_world, r.solution.outliers);
  const double after = PositionRmse(map, s);
  EXPECT_GT(before, 0.25);
  EXPECT_LT(after, 0.01) << "before " << before;  // exact data: only the solver's tolerance
}

TEST(GlobalBundleAdjuster, ThreadDeliversAndANewerRequestAborts) {
  const std::shared_ptr<const camera::CameraModel> camera =
      camera::MakeCamera(camera::test::IdealPinholeOptions());
  map::Map map;
  const Scene s = BuildMap(*camera, 8, &map);
  InjectDrift(s, &map);
  GlobalBundleAdjuster adjuster(camera, {}, 1.2, &map);
  // A run carrying an older generation than the adjuster's is stale: it stops at its first
  // iteration and returns no solution.
  const GlobalBaResult stale = adjuster.Run(0, adjuster.generation() + 1);
  EXPECT_TRUE(stale.stats.aborted);
  EXPECT_TRUE(stale.solution.T_world_cam.empty());

  std::promise<GlobalBaResult> delivered;
  adjuster.SetResultHandler([&](GlobalBaResult r) { delivered.set_value(std::move(r)); });
  adjuster.Start();
  adjuster.Request(0);
  const GlobalBaResult r = delivered.get_future().get();
  adjuster.Stop();
  EXPECT_TRUE(adjuster.IsCurrent(r));
  EXPECT_FALSE(r.stats.aborted);
  EXPECT_EQ(r.solution.T_world_cam.size(), 8u);
}

}  // namespace
}  // namespace dspslam::loop
