#include "camera/camera_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "camera/camera_test_util.h"
#include "camera/kannala_brandt.h"
#include "camera/pinhole.h"

namespace dspslam::camera {
namespace {

using test::Direction;
using test::kDeg;

TEST(MakeCamera, BuildsTheTypeTheOptionsName) {
  const auto fisheye = MakeCamera(test::FisheyeOptions());
  EXPECT_NE(dynamic_cast<const KannalaBrandt8*>(fisheye.get()), nullptr);
  const auto pinhole = MakeCamera(test::DistortedPinholeOptions());
  EXPECT_NE(dynamic_cast<const Pinhole*>(pinhole.get()), nullptr);
  EXPECT_EQ(pinhole->width(), 1242);
  EXPECT_EQ(pinhole->height(), 375);
  EXPECT_EQ(fisheye->options().fx, 380.0);
}

TEST(MakeCamera, ChecksTheOptions) {
  CameraOptions o = test::FisheyeOptions();
  o.width = 0;
  EXPECT_THROW(MakeCamera(o), std::invalid_argument);
  o = test::FisheyeOptions();
  o.fx = -3;
  EXPECT_THROW(MakeCamera(o), std::invalid_argument);
  o = test::DistortedPinholeOptions();
  o.distortion[1] = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(MakeCamera(o), std::invalid_argument);
}

// Pixel (i, j) covers [i − 0.5, i + 0.5): the image spans [−0.5, width − 0.5).
// The calibrations of issue 21 that tracked nothing or tracked wrongly are refused; real ones,
// a 190° fisheye with dark corners included, pass.
TEST(CheckServesImage, RealCalibrationsPassAbsurdOnesFailWithTheReason) {
  for (const CameraOptions& o :
       {test::FisheyeOptions(), test::DistortedPinholeOptions(), test::IdealPinholeOptions()}) {
    EXPECT_EQ(CheckServesImage(*MakeCamera(o)), std::nullopt) << ToString(o.type);
  }
  const auto reason = [](CameraOptions o, int k, double value) {
    o.distortion[static_cast<std::size_t>(k)] = value;
    const std::optional<std::string> why = CheckServesImage(*MakeCamera(o));
    return why.value_or("(passed)");
  };
  EXPECT_NE(reason(test::FisheyeOptions(), 3, -1e12).find("pixels of a grid"), std::string::npos);
  EXPECT_NE(reason(test::FisheyeOptions(), 0, 1e6).find("spans"), std::string::npos);
  EXPECT_NE(reason(test::DistortedPinholeOptions(), 0, -2).find("pixels of a grid"),
            std::string::npos);
  CameraOptions huge_f = test::DistortedPinholeOptions();
  huge_f.fx = huge_f.fy = 1e300;
  EXPECT_NE(CheckServesImage(*MakeCamera(huge_f)).value_or("").find("spans 0°"), std::string::npos);
}

TEST(CameraModel, InImageEdges) {
  const auto camera = MakeCamera(test::FisheyeOptions());  // 1280 x 960
  EXPECT_TRUE(camera->InImage(Vec2(0, 0)));
  EXPECT_TRUE(camera->InImage(Vec2(-0.5, -0.5)));
  EXPECT_FALSE(camera->InImage(Vec2(-0.5001, 10)));
  EXPECT_FALSE(camera->InImage(Vec2(10, -0.5001)));
  EXPECT_TRUE(camera->InImage(Vec2(1279.4999, 959.4999)));
  EXPECT_FALSE(camera->InImage(Vec2(1279.5, 10)));
  EXPECT_FALSE(camera->InImage(Vec2(10, 959.5)));
  // A border shrinks every side by that many pixels.
  EXPECT_TRUE(camera->InImage(Vec2(9.5, 9.5), 10));
  EXPECT_FALSE(camera->InImage(Vec2(9.4999, 500), 10));
  EXPECT_FALSE(camera->InImage(Vec2(500, 9.4999), 10));
  EXPECT_TRUE(camera->InImage(Vec2(1269.4999, 949.4999), 10));
  EXPECT_FALSE(camera->InImage(Vec2(1269.5, 500), 10));
  EXPECT_FALSE(camera->InImage(Vec2(500, 949.5), 10));
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(camera->InImage(Vec2(nan, 10)));
  EXPECT_FALSE(camera->InImage(Vec2(10, nan)));
  const double inf = std::numeric_limits<double>::infinity();
  EXPECT_FALSE(camera->InImage(Vec2(inf, 10)));
  EXPECT_FALSE(camera->InImage(Vec2(-inf, 10)));
}

TEST(CameraModel, InViewFisheye) {
  const auto camera = MakeCamera(test::FisheyeOptions());
  EXPECT_TRUE(camera->InView(Vec3(0, 0, 5)));
  // 100° off axis towards the bottom-right corner: behind the image plane (z < 0), yet imaged
  // by the fisheye (u ≈ 1219, v ≈ 914).
  const Vec3 behind = 5 * Direction(100 * kDeg, 0.647);
  ASSERT_LT(behind.z(), 0);
  ASSERT_TRUE(camera->Project(behind));
  EXPECT_TRUE(camera->InView(behind));
  // 100° towards +y: valid for the model (≤ 110°) but below the image (v ≈ 1130 > 960).
  const Vec3 down = 5 * Direction(100 * kDeg, std::numbers::pi / 2);
  ASSERT_TRUE(camera->Project(down));
  EXPECT_FALSE(camera->InView(down));
  // Beyond the model's field of view: not even projected.
  EXPECT_FALSE(camera->InView(Direction(115 * kDeg, 0)));
  EXPECT_FALSE(camera->InView(Vec3(0, 0, -1)));
  EXPECT_FALSE(camera->InView(Vec3(0, 0, 0)));
}

TEST(CameraModel, InViewPinhole) {
  const auto camera = MakeCamera(test::IdealPinholeOptions());  // 1242 x 375, cx 609.6
  EXPECT_TRUE(camera->InView(Vec3(0, 0, 1)));
  // u = 721.5 x/z + 609.6 crosses 1241.5 at x/z = 0.8758.
  EXPECT_TRUE(camera->InView(Vec3(0.8757, 0, 1)));
  EXPECT_FALSE(camera->InView(Vec3(0.8759, 0, 1)));
  EXPECT_FALSE(camera->InView(Vec3(0, 0, 0)));
  EXPECT_FALSE(camera->InView(Vec3(0.1, 0, -1)));
}

TEST(CameraModel, ProjectWithAndWithoutJacobianAgree) {
  for (const auto& options : {test::FisheyeOptions(), test::DistortedPinholeOptions()}) {
    const auto camera = MakeCamera(options);
    const Vec3 p(0.4, -0.3, 2.0);
    Mat23 J;
    const auto a = camera->Project(p), b = camera->Project(p, &J);
    ASSERT_TRUE(a && b);
    EXPECT_EQ(*a, *b);
  }
}

}  // namespace
}  // namespace dspslam::camera
