#include "lidar/depth_association.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "camera/camera_model.h"
#include "camera/camera_test_util.h"
#include "lidar/lidar_test_scene.h"

namespace dspslam::lidar {
namespace {

using geometry::Vec2;
using geometry::Vec3;
using test::Box;
using test::kDeg;
using test::Plane;
using test::Scene;
using test::SpinningLidar;

std::shared_ptr<const camera::VirtualPinhole> MakeVirtual(const camera::CameraOptions& o) {
  return std::make_shared<const camera::VirtualPinhole>(
      std::shared_ptr<const camera::CameraModel>(camera::MakeCamera(o)));
}

DepthAssociationOptions Options(DepthStrategy strategy) {
  DepthAssociationOptions o;
  o.strategy = strategy;
  return o;
}

/// What the camera sees along a raw pixel: the surface (index: planes first, then boxes) and its
/// camera-frame z; surface -1 when the ray hits nothing.
struct Truth {
  int surface = -1;
  double depth = 0;
};

Truth SeeAt(const camera::CameraModel& cam, const Scene& scene, const Vec2& uv) {
  const auto bearing = cam.Unproject(uv);
  if (!bearing) return {};
  const auto t = scene.Hit(Vec3::Zero(), *bearing);
  if (!t) return {};
  const Vec3 p = *t * *bearing;
  // Which surface: the plane whose equation p satisfies, else a box.
  int surface = -1;
  for (size_t k = 0; k < scene.planes.size(); ++k) {
    if (std::abs(scene.planes[k].n.dot(p) - scene.planes[k].d) < 1e-6) surface = int(k);
  }
  if (surface < 0) surface = int(scene.planes.size());  // the (single) box of these scenes
  return {surface, p.z()};
}

/// True when every pixel of the rectangle uv ± (mx, my) sees `surface`.
bool Interior(const camera::CameraModel& cam, const Scene& scene, const Vec2& uv, int surface,
              int mx, int my) {
  for (int dy = -my; dy <= my; ++dy) {
    for (int dx = -mx; dx <= mx; ++dx) {
      if (SeeAt(cam, scene, uv + Vec2(dx, dy)).surface != surface) return false;
    }
  }
  return true;
}

/// Elevation of a camera-frame point seen from the LiDAR (to tell if a beam can reach it).
double LidarElevation(const Vec3& p_cam) {
  const Vec3 p = test::KittiLikeTCamLidar().Inverse() * p_cam;
  return std::atan2(p.z(), std::hypot(p.x(), p.y()));
}

/// Raw keypoints on a regular grid over the image, `step` pixels apart.
std::vector<Vec2> GridKeypoints(const camera::CameraModel& cam, int step, int border = 4) {
  std::vector<Vec2> uv;
  for (int v = border; v < cam.height() - border; v += step) {
    for (int u = border; u < cam.width() - border; u += step) uv.emplace_back(u + 0.3, v + 0.6);
  }
  return uv;
}

// ---- options ---------------------------------------------------------------------------------

TEST(DepthAssociationOptions, DefaultsPassAndBadValuesNameTheField) {
  EXPECT_NO_THROW(DepthAssociationOptions().Check());
  auto expect_fail = [](auto mutate, const std::string& field) {
    DepthAssociationOptions o;
    mutate(o);
    try {
      o.Check();
      ADD_FAILURE() << "no throw for " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  expect_fail([](auto& o) { o.window_radius_px = -1; }, "window_radius_px");
  expect_fail([](auto& o) { o.window_radius_v_px = 100; }, "window_radius_v_px");
  expect_fail([](auto& o) { o.min_depth = 0; }, "min_depth");
  expect_fail([](auto& o) { o.max_depth = 0.5; }, "max_depth");
  expect_fail([](auto& o) { o.min_edge_m = -1; }, "min_edge_m");
  expect_fail([](auto& o) { o.rel_edge = NAN; }, "rel_edge");
  expect_fail([](auto& o) { o.sigma_base_m = 0; }, "sigma_base_m");
  expect_fail([](auto& o) { o.sigma_rel = -0.1; }, "sigma_rel");
  // The constructor checks too.
  DepthAssociationOptions bad;
  bad.min_depth = -1;
  EXPECT_THROW(DepthAssociator(MakeVirtual(camera::test::IdealPinholeOptions()), bad),
               std::invalid_argument);
}

// ---- z-buffer and depth gate -----------------------------------------------------------------

class ZBufferTest : public ::testing::TestWithParam<DepthStrategy> {};

TEST_P(ZBufferTest, NearestPointWinsInEitherOrderAndScratchIsCleared) {
  const auto cam = MakeVirtual(camera::test::IdealPinholeOptions());
  DepthAssociationOptions o = Options(GetParam());
  o.window_radius_px = 0;
  o.window_radius_v_px = 0;
  DepthAssociator assoc(cam, o);
  const Vec2 uv(400, 200);
  const Vec3 ray = *cam->pinhole().Unproject(uv) / cam->pinhole().Unproject(uv)->z();
  const Vec3 near = 5.0 * ray, far = 20.0 * ray;
  for (const auto& points : {std::vector<Vec3>{near, far}, std::vector<Vec3>{far, near}}) {
    const auto d = assoc.Associate({uv}, {}, points);
    ASSERT_TRUE(d[0].valid());
    EXPECT_NEAR(d[0].depth, 5.0, 1e-5);  // the occluded point does not leak
  }
  // A later call without the near point must not see it any more (the buffer is scratch).
  const auto d = assoc.Associate({uv}, {}, {far});
  ASSERT_TRUE(d[0].valid());
  EXPECT_NEAR(d[0].depth, 20.0, 1e-5);
  EXPECT_FALSE(assoc.Associate({uv}, {}, {})[0].valid());
}

TEST_P(ZBufferTest, PointsOutsideTheDepthRangeAreIgnored) {
  const auto cam = MakeVirtual(camera::test::IdealPinholeOptions());
  DepthAssociator assoc(cam, Options(GetParam()));
  const auto& opt = assoc.options();
  // A dense fronto-parallel plane at 10 m, plus clutter nearer than min_depth on the same pixels
  // and behind the camera; without the gate the near clutter would win every z-buffer pixel.
  std::vector<Vec3> points;
  for (int v = 150; v <= 250; ++v) {
    for (int u = 350; u <= 450; ++u) {
      const Vec3 ray = *cam->pinhole().Unproject(Vec2(u, v));
      points.push_back(10.0 / ray.z() * ray);
      points.push_back(0.5 * opt.min_depth / ray.z() * ray);
      points.push_back(-3.0 / ray.z() * ray);
    }
  }
  const std::vector<Vec2> uv{{400, 200}, {380.4, 170.7}};
  for (const KeypointDepth& d : assoc.Associate(uv, {}, points)) {
    ASSERT_TRUE(d.valid());
    EXPECT_NEAR(d.depth, 10.0, 1e-5);
    EXPECT_NEAR(d.sigma, opt.sigma_base_m + opt.sigma_rel * 10.0, 1e-5);
  }
  // Everything beyond max_depth: no depth at all (not the far value).
  std::vector<Vec3> far;
  for (const Vec3& p : points) {
    if (p.z() > 5) far.push_back(p * (1.2 * opt.max_depth / 10.0));
  }
  for (const KeypointDepth& d : assoc.Associate(uv, {}, far)) EXPECT_FALSE(d.valid());
  EXPECT_EQ(assoc.last_stats().no_points, 2);
  EXPECT_EQ(assoc.last_stats().points_used, 0);
}

INSTANTIATE_TEST_SUITE_P(Strategies, ZBufferTest,
                         ::testing::Values(DepthStrategy::kRectifyKeypoints,
                                           DepthStrategy::kDistortPoints));

TEST(DepthAssociator, PrecomputedRectificationGivesTheSameDepthsAndSizesAreChecked) {
  const auto cam = MakeVirtual(camera::test::FisheyeOptions());
  DepthAssociator assoc(cam, Options(DepthStrategy::kRectifyKeypoints));
  Scene scene;
  scene.planes.push_back({Vec3(0, 0, 1), 8.0});
  const auto scan = SpinningLidar{}.Sweep(scene, test::Static(test::KittiLikeTCamLidar()), 0);
  const auto points = test::ToCamera(scan, test::KittiLikeTCamLidar());
  const auto uv = GridKeypoints(cam->source(), 23);
  const auto a = assoc.Associate(uv, {}, points);
  const auto b = assoc.Associate(uv, cam->RectifyPoints(uv), points);
  ASSERT_EQ(a.size(), b.size());
  int valid = 0;
  for (size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].depth, b[k].depth);
    valid += a[k].valid();
  }
  EXPECT_GT(valid, 100);
  EXPECT_THROW(assoc.Associate(uv, {std::nullopt}, points), std::invalid_argument);
}

// ---- a plane sampled by a simulated LiDAR ----------------------------------------------------

struct PlaneCase {
  const char* name;
  camera::CameraOptions camera;
  DepthStrategy strategy;
  int beams;
  double top_deg, bottom_deg;
  double min_coverage;  ///< of the keypoints well inside the beams' vertical field of view
};

void PrintTo(const PlaneCase& c, std::ostream* os) { *os << c.name; }

class PlaneDepthTest : public ::testing::TestWithParam<PlaneCase> {};

TEST_P(PlaneDepthTest, KeypointDepthWithinSigmaOfTruth) {
  const PlaneCase& c = GetParam();
  const auto cam = MakeVirtual(c.camera);
  DepthAssociator assoc(cam, Options(c.strategy));
  constexpr double kPlaneZ = 8.0;
  Scene scene;
  scene.planes.push_back({Vec3(0, 0, 1), kPlaneZ});
  SpinningLidar lidar;
  lidar.beams = c.beams;
  lidar.elevation_top = c.top_deg * kDeg;
  lidar.elevation_bottom = c.bottom_deg * kDeg;
  lidar.range_noise_m = 0.01;
  const auto T_cam_lidar = test::KittiLikeTCamLidar();
  const auto scan = lidar.Sweep(scene, test::Static(T_cam_lidar), 0, 7);
  const auto points = test::ToCamera(scan, T_cam_lidar);

  const auto uv = GridKeypoints(cam->source(), 9);
  const auto depth = assoc.Associate(uv, {}, points);
  int inside = 0, covered = 0, valid = 0;
  for (size_t k = 0; k < uv.size(); ++k) {
    const Truth truth = SeeAt(cam->source(), scene, uv[k]);
    if (depth[k].valid()) {
      ++valid;
      ASSERT_EQ(truth.surface, 0);
      EXPECT_LE(std::abs(depth[k].depth - truth.depth), depth[k].sigma)
          << "keypoint " << uv[k].transpose() << " depth " << depth[k].depth;
    }
    // Coverage where the beams reach and the rectified pixel lies in the virtual pinhole with a
    // window's margin (the fisheye periphery beyond the pinhole crop has no depth by design).
    const auto bearing = cam->source().Unproject(uv[k]);
    const auto rect = cam->RectifyPoint(uv[k]);
    if (truth.surface != 0 || !rect || !cam->pinhole().InImage(*rect, 8)) continue;
    const double el = LidarElevation(truth.depth / bearing->z() * *bearing);
    if (el > (c.top_deg - 1) * kDeg || el < (c.bottom_deg + 1) * kDeg) continue;
    ++inside;
    covered += depth[k].valid();
  }
  ASSERT_GT(inside, 200);
  const double coverage = double(covered) / inside;
  ::testing::Test::RecordProperty("coverage", std::to_string(coverage));
  EXPECT_GE(coverage, c.min_coverage)
      << covered << " of " << inside << " (" << valid << " valid overall)";
}

INSTANTIATE_TEST_SUITE_P(
    Cameras, PlaneDepthTest,
    ::testing::Values(PlaneCase{"fisheye_rectify_64", camera::test::FisheyeOptions(),
                                DepthStrategy::kRectifyKeypoints, 64, 2.0, -24.9, 0.97},
                      PlaneCase{"fisheye_distort_64", camera::test::FisheyeOptions(),
                                DepthStrategy::kDistortPoints, 64, 2.0, -24.9, 0.97},
                      PlaneCase{"fisheye_rectify_32", camera::test::FisheyeOptions(),
                                DepthStrategy::kRectifyKeypoints, 32, 10.0, -30.0, 0.38},
                      PlaneCase{"fisheye_distort_32", camera::test::FisheyeOptions(),
                                DepthStrategy::kDistortPoints, 32, 10.0, -30.0, 0.5},
                      PlaneCase{"pinhole_rectify_64", camera::test::DistortedPinholeOptions(),
                                DepthStrategy::kRectifyKeypoints, 64, 2.0, -24.9, 0.97},
                      PlaneCase{"pinhole_distort_64", camera::test::DistortedPinholeOptions(),
                                DepthStrategy::kDistortPoints, 64, 2.0, -24.9, 0.97}),
    [](const auto& info) { return std::string(info.param.name); });

// ---- a box in front of a wall: silhouettes -------------------------------------------------

struct BoxCase {
  const char* name;
  camera::CameraOptions camera;
  DepthStrategy strategy;
};

void PrintTo(const BoxCase& c, std::ostream* os) { *os << c.name; }

class BoxDepthTest : public ::testing::TestWithParam<BoxCase> {
 public:
  static Scene MakeScene() {
    Scene scene;
    scene.planes.push_back({Vec3(0, 0, 1), 20.0});  // wall
    // Box whose front face (z = 8) is all the camera sees of it, inside the beams' field of view.
    scene.boxes.push_back({Vec3(-1.0, -0.2, 8.0), Vec3(1.0, 1.6, 10.0)});
    return scene;
  }
};

TEST_P(BoxDepthTest, SilhouetteKeypointsRejectedInteriorOnesRight) {
  const BoxCase& c = GetParam();
  const auto cam = MakeVirtual(c.camera);
  DepthAssociator assoc(cam, Options(c.strategy));
  const auto& opt = assoc.options();
  const Scene scene = MakeScene();
  SpinningLidar lidar;
  lidar.range_noise_m = 0.01;
  const auto T_cam_lidar = test::KittiLikeTCamLidar();
  const auto points =
      test::ToCamera(lidar.Sweep(scene, test::Static(T_cam_lidar), 0, 3), T_cam_lidar);

  // Keypoints on every pixel of a band of rows crossing the box's left and right silhouettes,
  // plus a coarse grid over the whole image.
  const camera::CameraModel& src = cam->source();
  const Vec2 centre = *src.Project(Vec3(0, 0.7, 8.0));
  std::vector<Vec2> uv = GridKeypoints(src, 9);
  for (int dv = -10; dv <= 10; dv += 2) {
    for (int u = 0; u < src.width(); ++u) uv.emplace_back(u + 0.25, centre.y() + dv);
  }
  const auto depth = assoc.Associate(uv, {}, points);

  int near_edge = 0, near_edge_rejected = 0, interior = 0, interior_valid = 0;
  for (size_t k = 0; k < uv.size(); ++k) {
    const Truth truth = SeeAt(src, scene, uv[k]);
    if (truth.surface < 0) continue;
    // Left or right silhouette within 1 px, rows of both surfaces in the window.
    const bool vertical_edge = SeeAt(src, scene, uv[k] + Vec2(-1, 0)).surface != truth.surface ||
                               SeeAt(src, scene, uv[k] + Vec2(1, 0)).surface != truth.surface;
    if (vertical_edge && std::abs(uv[k].y() - centre.y()) <= 10) {
      ++near_edge;
      near_edge_rejected += !depth[k].valid();
    }
    // Well inside: the window plus 3 px (the LiDAR's parallax shows ~1-2 px of wall behind the
    // box's edge) sees one surface, and the beams reach it.
    const auto bearing = src.Unproject(uv[k]);
    const double el = LidarElevation(truth.depth / bearing->z() * *bearing);
    const auto rect = cam->RectifyPoint(uv[k]);
    if (el > 1 * kDeg || el < -23.9 * kDeg || !rect || !cam->pinhole().InImage(*rect, 8)) continue;
    if (!Interior(src, scene, uv[k], truth.surface, opt.window_radius_px + 3,
                  opt.window_radius_v_px + 3)) {
      continue;
    }
    ++interior;
    if (!depth[k].valid()) continue;
    ++interior_valid;
    EXPECT_LE(std::abs(depth[k].depth - truth.depth), depth[k].sigma)
        << "keypoint " << uv[k].transpose() << " surface " << truth.surface;
  }
  ::testing::Test::RecordProperty("near_edge", near_edge);
  ::testing::Test::RecordProperty("interior", interior);
  ASSERT_GT(near_edge, 40);
  EXPECT_EQ(near_edge_rejected, near_edge);
  ASSERT_GT(interior, 500);
  EXPECT_GE(interior_valid, 0.95 * interior) << interior_valid << " of " << interior;
}

INSTANTIATE_TEST_SUITE_P(
    Cameras, BoxDepthTest,
    ::testing::Values(BoxCase{"fisheye_rectify", camera::test::FisheyeOptions(),
                              DepthStrategy::kRectifyKeypoints},
                      BoxCase{"fisheye_distort", camera::test::FisheyeOptions(),
                              DepthStrategy::kDistortPoints},
                      BoxCase{"pinhole_rectify", camera::test::DistortedPinholeOptions(),
                              DepthStrategy::kRectifyKeypoints},
                      BoxCase{"pinhole_distort", camera::test::DistortedPinholeOptions(),
                              DepthStrategy::kDistortPoints}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(DepthAssociator, BothStrategiesAgreeOnTheFisheyeBoxScene) {
  const auto cam = MakeVirtual(camera::test::FisheyeOptions());
  DepthAssociator rectify(cam, Options(DepthStrategy::kRectifyKeypoints));
  DepthAssociator distort(cam, Options(DepthStrategy::kDistortPoints));
  Scene scene = BoxDepthTest::MakeScene();
  scene.planes.push_back({Vec3(0, -1, 0), -1.65});  // ground, 1.65 m below the camera
  SpinningLidar lidar;
  lidar.range_noise_m = 0.01;
  const auto T_cam_lidar = test::KittiLikeTCamLidar();
  const auto points =
      test::ToCamera(lidar.Sweep(scene, test::Static(T_cam_lidar), 0, 5), T_cam_lidar);
  const auto uv = GridKeypoints(cam->source(), 6);
  const auto a = rectify.Associate(uv, {}, points);
  const auto b = distort.Associate(uv, {}, points);
  int both = 0, agree = 0, only_a = 0, only_b = 0;
  for (size_t k = 0; k < uv.size(); ++k) {
    // Beyond the virtual pinhole's crop (±59° wide here) only the raw-image strategy has points.
    const auto rect = cam->RectifyPoint(uv[k]);
    if (!rect || !cam->pinhole().InImage(*rect, 8)) continue;
    only_a += a[k].valid() && !b[k].valid();
    only_b += !a[k].valid() && b[k].valid();
    if (!a[k].valid() || !b[k].valid()) continue;
    ++both;
    // 1.5 (σ_a + σ_b): the plane fit is linear in virtual-pinhole pixels but only approximately
    // in raw fisheye pixels, so on slanted surfaces the two differ a little more than the noise.
    agree += std::abs(a[k].depth - b[k].depth) <= 1.5 * (a[k].sigma + b[k].sigma);
  }
  ::testing::Test::RecordProperty("both", both);
  ::testing::Test::RecordProperty("only_rectify", only_a);
  ::testing::Test::RecordProperty("only_distort", only_b);
  ASSERT_GT(both, 1000);
  // They differ only where the windows (virtual vs raw pixels) straddle different points, i.e.
  // at silhouettes (foreground widened by the window) and at the edges of the beams' coverage.
  EXPECT_GE(agree, 0.97 * both) << agree << " of " << both;
  EXPECT_LE(std::abs(only_a - only_b), 0.1 * both) << only_a << " vs " << only_b;
}

}  // namespace
}  // namespace dspslam::lidar
