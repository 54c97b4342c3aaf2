#include "camera/virtual_pinhole.h"

#include <Eigen/Geometry>

#include <cmath>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "core/error.h"

namespace dspslam::camera {
namespace {

const CameraOptions& SourceOptions(const std::shared_ptr<const CameraModel>& source) {
  core::Require(source != nullptr, "VirtualPinhole needs a source camera");
  return source->options();
}

}  // namespace

VirtualPinhole::VirtualPinhole(std::shared_ptr<const CameraModel> source)
    : VirtualPinhole(source, SourceOptions(source).fx, SourceOptions(source).fy,
                     SourceOptions(source).cx, SourceOptions(source).cy,
                     SourceOptions(source).width, SourceOptions(source).height) {}

VirtualPinhole::VirtualPinhole(std::shared_ptr<const CameraModel> source, double fx, double fy,
                               double cx, double cy, int width, int height)
    : source_(std::move(source)), pinhole_(Pinhole::Ideal(fx, fy, cx, cy, width, height)) {
  core::Require(source_ != nullptr, "VirtualPinhole needs a source camera");
}

VirtualPinhole VirtualPinhole::ForFieldOfView(std::shared_ptr<const CameraModel> source,
                                              double fov_deg, int width, int height) {
  if (!(fov_deg > 0 && fov_deg < 180)) {
    throw std::invalid_argument("camera: virtual pinhole field of view must be in (0, 180) deg");
  }
  if (width <= 0 || height <= 0) {
    throw std::invalid_argument("camera: virtual pinhole width and height must be > 0");
  }
  const double f = 0.5 * width / std::tan(0.5 * fov_deg * std::numbers::pi / 180);
  return VirtualPinhole(std::move(source), f, f, 0.5 * (width - 1), 0.5 * (height - 1), width,
                        height);
}

VirtualPinhole VirtualPinhole::Turned(double yaw_rad) const {
  VirtualPinhole turned = *this;
  // R_source_virtual takes the virtual axis z to (sin yaw, 0, cos yaw).
  turned.R_virtual_source_ =
      Eigen::AngleAxisd(yaw_rad, Vec3::UnitY()).toRotationMatrix().transpose();
  return turned;
}

std::vector<Vec3> VirtualPinhole::InVirtualFrame(const std::vector<Vec3>& points_source) const {
  std::vector<Vec3> out;
  out.reserve(points_source.size());
  for (const Vec3& p : points_source) out.push_back(R_virtual_source_ * p);
  return out;
}

std::optional<Vec2> VirtualPinhole::RectifyPoint(const Vec2& raw_uv) const {
  const auto bearing = source_->Unproject(raw_uv);
  if (!bearing) return std::nullopt;
  const Vec3 b = R_virtual_source_ * *bearing;
  if (!(b.z() >= kMinBearingZ)) return std::nullopt;
  return pinhole_.Project(b);
}

std::optional<Vec2> VirtualPinhole::DistortPoint(const Vec2& virtual_uv) const {
  const auto bearing = pinhole_.Unproject(virtual_uv);  // ideal pinhole: always succeeds
  if (!bearing) return std::nullopt;
  return source_->Project(R_virtual_source_.transpose() * *bearing);
}

std::vector<std::optional<Vec2>> VirtualPinhole::RectifyPoints(
    const std::vector<Vec2>& raw_uv) const {
  std::vector<std::optional<Vec2>> out;
  out.reserve(raw_uv.size());
  for (const Vec2& uv : raw_uv) out.push_back(RectifyPoint(uv));
  return out;
}

std::vector<std::optional<Vec2>> VirtualPinhole::DistortPoints(
    const std::vector<Vec2>& virtual_uv) const {
  std::vector<std::optional<Vec2>> out;
  out.reserve(virtual_uv.size());
  for (const Vec2& uv : virtual_uv) out.push_back(DistortPoint(uv));
  return out;
}

}  // namespace dspslam::camera
