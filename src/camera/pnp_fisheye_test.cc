// geometry::SolvePnpRansac with bearings from a real fisheye model: a 190° Kannala-Brandt lens
// whose corner pixels look more than 90° off the optical axis (camera-frame z < 0). Lives in
// camera's tests because camera depends on geometry, not the other way round.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "camera/camera_test_util.h"
#include "camera/kannala_brandt.h"
#include "geometry/geometry_test_util.h"
#include "geometry/pnp.h"

namespace dspslam::camera {
namespace {

using geometry::SE3;
using geometry::test::CentreError;
using geometry::test::RotationError;
using test::kDeg;

constexpr double kHalfFov = 95 * kDeg;

struct FisheyeScene {
  SE3 T_cam_world;
  std::vector<Vec3> bearings;  // from the measured pixels
  std::vector<Vec3> points;    // world
  std::vector<bool> outlier;
  int behind = 0;  // true rays with z < 0
};

// A pixel seen `angle` off the axis at a random azimuth, or nullopt when outside the image.
std::optional<Vec2> PixelAtAngle(const CameraModel& camera, double angle,
                                 geometry::test::Rng* rng) {
  const Vec3 ray = test::Direction(angle, rng->Uniform(-M_PI, M_PI));
  const std::optional<Vec2> uv = camera.Project(ray);
  if (!uv || !camera.InImage(*uv)) return std::nullopt;
  return uv;
}

// 150 pixels over the whole image plus 30 in the corners beyond 90° (91–94.5°), each at depth
// 2–30 m; measured pixels get N(0, pixel_sigma²) noise; the first outlier_ratio of the matches
// get an unrelated pixel whose ray is > 10 thresholds away.
FisheyeScene MakeScene(const CameraModel& camera, double pixel_sigma, double outlier_ratio,
                       double threshold, geometry::test::Rng* rng) {
  FisheyeScene s;
  s.T_cam_world = rng->Pose(5.0);
  const SE3 T_world_cam = s.T_cam_world.Inverse();
  std::vector<Vec2> pixels;
  while (pixels.size() < 150) {
    const Vec2 uv(rng->Uniform(-0.5, camera.width() - 0.5),
                  rng->Uniform(-0.5, camera.height() - 0.5));
    if (camera.Unproject(uv)) pixels.push_back(uv);
  }
  while (pixels.size() < 180) {
    if (const auto uv = PixelAtAngle(camera, rng->Uniform(91 * kDeg, 94.5 * kDeg), rng)) {
      pixels.push_back(*uv);
    }
  }
  const int outliers = static_cast<int>(outlier_ratio * static_cast<double>(pixels.size()));
  for (size_t i = 0; i < pixels.size(); ++i) {
    const Vec3 ray = *camera.Unproject(pixels[i]);
    const bool outlier = static_cast<int>(i) < outliers;
    std::optional<Vec3> measured;
    while (!measured) {
      Vec2 uv = pixels[i] + Vec2(rng->Normal(pixel_sigma), rng->Normal(pixel_sigma));
      if (outlier) uv = Vec2(rng->Uniform(0, camera.width()), rng->Uniform(0, camera.height()));
      measured = camera.Unproject(uv);
      if (measured && outlier && geometry::BearingAngle(*measured, ray) < 10 * threshold) {
        measured.reset();
      }
    }
    s.points.push_back(T_world_cam * (ray * rng->Uniform(2.0, 30.0)));
    s.bearings.push_back(*measured);
    s.outlier.push_back(outlier);
    s.behind += ray.z() < 0 ? 1 : 0;
  }
  return s;
}

// The largest angle one pixel of noise can turn a ray of this lens, over its valid field:
// radially 1 / (f d'(θ)), tangentially sin θ / (f d(θ)).
double RadiansPerPixel(const KannalaBrandt8& camera) {
  const double f = std::min(camera.options().fx, camera.options().fy);
  double worst = 1 / f;  // the axis
  for (double theta = 1e-3; theta <= camera.max_angle_rad(); theta += 1e-3) {
    double slope = 0;
    const double d = camera.Distortion(theta, &slope);
    worst = std::max({worst, 1 / (f * slope), std::sin(theta) / (f * d)});
  }
  return worst;
}

TEST(PnpFisheye, ExactPixelsBeyondNinetyDegreesGiveTheExactPose) {
  const KannalaBrandt8 camera(test::FisheyeOptions(), kHalfFov);
  geometry::test::Rng rng(31);
  geometry::PnpOptions options;
  options.max_angle_rad = 1e-6;
  for (int trial = 0; trial < 5; ++trial) {
    const FisheyeScene s = MakeScene(camera, 0.0, 0.3, options.max_angle_rad, &rng);
    ASSERT_GE(s.behind, 30);  // the corner rays, plus any of the uniform pixels beyond 90°
    const std::optional<geometry::PnpResult> r =
        geometry::SolvePnpRansac(s.bearings, s.points, options);
    ASSERT_TRUE(r.has_value()) << trial;
    for (size_t i = 0; i < s.outlier.size(); ++i) EXPECT_EQ(r->inlier[i], !s.outlier[i]) << i;
    EXPECT_LT(CentreError(r->T_cam_world, s.T_cam_world), 1e-9) << trial;
    EXPECT_LT(RotationError(r->T_cam_world, s.T_cam_world), 1e-9) << trial;
  }
}

// 0.5 px noise and 30 % outliers: the pose is within 4× the Cramér-Rao RMS computed with the
// lens' largest angle per pixel (so the bound is conservative), the inliers exactly the true
// ones, rays behind the camera plane included.
TEST(PnpFisheye, NoisyPixelsAndOutliersGiveThePoseWithinTheNoiseBound) {
  const KannalaBrandt8 camera(test::FisheyeOptions(), kHalfFov);
  const double pixel_sigma = 0.5;
  const double sigma = pixel_sigma * RadiansPerPixel(camera);
  geometry::test::Rng rng(32);
  geometry::PnpOptions options;
  options.max_angle_rad = 5 * sigma;
  for (int trial = 0; trial < 5; ++trial) {
    const FisheyeScene s = MakeScene(camera, pixel_sigma, 0.3, options.max_angle_rad, &rng);
    const std::optional<geometry::PnpResult> r =
        geometry::SolvePnpRansac(s.bearings, s.points, options);
    ASSERT_TRUE(r.has_value()) << trial;
    std::vector<Vec3> inlier_points;
    int behind_inliers = 0;
    for (size_t i = 0; i < s.outlier.size(); ++i) {
      EXPECT_EQ(r->inlier[i], !s.outlier[i]) << "trial " << trial << " match " << i;
      if (s.outlier[i]) continue;
      inlier_points.push_back(s.points[i]);
      behind_inliers += (s.T_cam_world * s.points[i]).z() < 0 && r->inlier[i] ? 1 : 0;
    }
    // The 30 corner rays (beyond 90°, never outliers) and any uniform ones there are kept.
    EXPECT_GE(behind_inliers, 30);
    if (trial == 0) test::RecordFigure("behind_inliers", behind_inliers);
    const geometry::test::PoseErrorScale bound =
        geometry::test::CramerRaoPoseError(s.T_cam_world, inlier_points, sigma);
    const double centre = CentreError(r->T_cam_world, s.T_cam_world);
    const double rotation = RotationError(r->T_cam_world, s.T_cam_world);
    EXPECT_LT(centre, 4 * bound.centre_rms) << trial;
    EXPECT_LT(rotation, 4 * bound.rotation_rms) << trial;
    if (trial == 0) {
      test::RecordFigure("angle_sigma_rad", sigma);
      test::RecordFigure("centre_error_m", centre);
      test::RecordFigure("centre_crb_rms_m", bound.centre_rms);
      test::RecordFigure("rotation_error_rad", rotation);
      test::RecordFigure("rotation_crb_rms_rad", bound.rotation_rms);
    }
  }
}

}  // namespace
}  // namespace dspslam::camera
