#include "camera/camera_model.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "camera/kannala_brandt.h"
#include "camera/pinhole.h"

namespace dspslam::camera {

CameraModel::CameraModel(const CameraOptions& options) : options_(options) { options_.Check(); }

bool CameraModel::InImage(const Vec2& uv, double border) const {
  // Written so that NaN compares false and the point is rejected.
  return uv.x() >= border - 0.5 && uv.x() < options_.width - 0.5 - border &&
         uv.y() >= border - 0.5 && uv.y() < options_.height - 0.5 - border;
}

bool CameraModel::InView(const Vec3& p_cam) const {
  const auto uv = Project(p_cam);
  return uv && InImage(*uv);
}

std::unique_ptr<CameraModel> MakeCamera(const CameraOptions& options) {
  options.Check();
  switch (options.type) {
    case CameraType::kPinhole:
      return std::make_unique<Pinhole>(options);
    case CameraType::kKannalaBrandt8:
      return std::make_unique<KannalaBrandt8>(options);
  }
  throw std::logic_error("MakeCamera: unknown camera type");
}

std::optional<std::string> CheckServesImage(const CameraModel& camera) {
  const double w = camera.width() - 1, h = camera.height() - 1;
  const double max_deg = camera.max_angle_rad() * 180 / std::numbers::pi;
  // A 17 x 17 grid, the image's edges and corners included. A fisheye's corners may lie beyond
  // its valid field of view (the dark corners of a circular image): pixels may fail to
  // unproject, but every one that does must project back to itself.
  constexpr int kSteps = 16;
  int served = 0;
  std::optional<Vec2> not_back;  // the first pixel that does not project back to itself
  for (int i = 0; i <= kSteps; ++i) {
    for (int j = 0; j <= kSteps; ++j) {
      const Vec2 uv(w * i / kSteps, h * j / kSteps);
      const std::optional<Vec3> ray = camera.Unproject(uv);
      if (!ray) continue;
      ++served;
      const std::optional<Vec2> back = camera.Project(*ray);
      if (!not_back && (!back || !((*back - uv).norm() <= 0.5))) not_back = uv;
    }
  }
  if (2 * served < (kSteps + 1) * (kSteps + 1) || !camera.Unproject(Vec2(w / 2, h / 2))) {
    return fmt::format(
        "only {} of {} pixels of a grid over the {}x{} image unproject: the model's valid field "
        "of view ({:.3g}° from the axis) ends well inside the image (check the distortion "
        "coefficients and fx, fy)",
        served, (kSteps + 1) * (kSteps + 1), camera.width(), camera.height(), max_deg);
  }
  // The field of view across the middle row, between its outermost pixels that unproject.
  std::optional<Vec3> left, right;
  for (int i = 0; i <= kSteps && !left; ++i) left = camera.Unproject(Vec2(w * i / kSteps, h / 2));
  for (int i = kSteps; i >= 0 && !right; --i) {
    right = camera.Unproject(Vec2(w * i / kSteps, h / 2));
  }
  const double fov_deg =
      std::acos(std::clamp(left->dot(*right), -1.0, 1.0)) * 180 / std::numbers::pi;
  if (!(fov_deg >= kMinFieldOfViewDeg)) {
    return fmt::format(
        "the {}-pixel-wide image spans {:.3g}° across, not a camera's field of view (check fx, "
        "fy and the distortion coefficients)",
        camera.width(), fov_deg);
  }
  if (not_back) {
    return fmt::format(
        "the model is not invertible over the image: pixel ({:.0f}, {:.0f}) unprojects to a "
        "ray that projects to another pixel (the distortion folds back inside the image; "
        "check the distortion coefficients)",
        not_back->x(), not_back->y());
  }
  return std::nullopt;
}

}  // namespace dspslam::camera
