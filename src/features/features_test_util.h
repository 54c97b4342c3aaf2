#pragma once
// Images for the features tests: a synthetic textured frame (runs everywhere) and the first KITTI
// raw frame from the shared data folder (tests skip when it is absent).
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <numbers>
#include <optional>
#include <string>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "geometry/types.h"
#include "testing/test_support.h"

namespace dspslam::features::test {

inline constexpr int kKittiWidth = 1242;
inline constexpr int kKittiHeight = 375;
inline constexpr const char* kKittiSequence = "kitti_raw_0052_78";

/// Grey image of random filled shapes of every size (3–80 px) and grey level over smoothed
/// noise, so corners occur everywhere and at every pyramid level. Fixed seed, deterministic.
inline cv::Mat TexturedImage(int width = kKittiWidth, int height = kKittiHeight,
                             uint64_t seed = 7) {
  cv::RNG rng(seed);
  cv::Mat noise(height, width, CV_8U);
  rng.fill(noise, cv::RNG::UNIFORM, 60, 196);
  cv::Mat image;
  cv::GaussianBlur(noise, image, cv::Size(0, 0), 6.0);
  cv::normalize(image, image, 40, 215, cv::NORM_MINMAX);
  const int shapes = width * height / 700;
  for (int i = 0; i < shapes; ++i) {
    const cv::Point c(rng.uniform(0, width), rng.uniform(0, height));
    const int size = static_cast<int>(3 + 77 * std::pow(rng.uniform(0.0, 1.0), 2.0));
    const cv::Scalar grey(rng.uniform(0, 256));
    switch (rng.uniform(0, 3)) {
      case 0:
        cv::circle(image, c, size / 2 + 1, grey, cv::FILLED, cv::LINE_AA);
        break;
      case 1: {
        const cv::RotatedRect box(c, cv::Size2f(size, rng.uniform(0.3f, 1.0f) * size),
                                  rng.uniform(0.0f, 180.0f));
        cv::Point2f corners[4];
        box.points(corners);
        cv::Point pts[4];
        for (int k = 0; k < 4; ++k) pts[k] = corners[k];
        cv::fillConvexPoly(image, pts, 4, grey, cv::LINE_AA);
        break;
      }
      default: {
        const cv::Point d(rng.uniform(-size, size + 1), rng.uniform(-size, size + 1));
        cv::line(image, c, c + d, grey, rng.uniform(1, 4), cv::LINE_AA);
        break;
      }
    }
  }
  return image;
}

/// The first left colour frame of the KITTI raw sequence in the shared data, or nullopt.
inline std::optional<std::filesystem::path> KittiFramePath(const std::filesystem::path& seq) {
  const auto path = seq / "image_02" / "data" / "0000000000.png";
  if (!std::filesystem::exists(path)) return std::nullopt;
  return path;
}

/// 2×3 affine map (pixel centres at integers, as cv::warpAffine uses) of a rotation by
/// `deg` (counter-clockwise on screen) about the image centre followed by a shift.
inline cv::Mat RotationShift(cv::Size size, double deg, double dx, double dy) {
  cv::Mat a = cv::getRotationMatrix2D(
      cv::Point2f((size.width - 1) * 0.5f, (size.height - 1) * 0.5f), deg, 1.0);
  a.at<double>(0, 2) += dx;
  a.at<double>(1, 2) += dy;
  return a;
}

inline geometry::Vec2 Apply(const cv::Mat& a, const geometry::Vec2& p) {
  return {a.at<double>(0, 0) * p.x() + a.at<double>(0, 1) * p.y() + a.at<double>(0, 2),
          a.at<double>(1, 0) * p.x() + a.at<double>(1, 1) * p.y() + a.at<double>(1, 2)};
}

/// Angle (degrees) by which the affine map turns directions, in image coordinates (y down),
/// i.e. what angle(warped keypoint) − angle(keypoint) should be.
inline double TurnDeg(const cv::Mat& a) {
  return std::atan2(a.at<double>(1, 0), a.at<double>(0, 0)) * 180.0 / std::numbers::pi;
}

/// a − b wrapped into (−180, 180].
inline double AngleDiffDeg(double a, double b) {
  double d = std::fmod(a - b, 360.0);
  if (d > 180.0) d -= 360.0;
  if (d <= -180.0) d += 360.0;
  return d;
}

}  // namespace dspslam::features::test
