#pragma once
// A distortion-free "virtual" pinhole attached to a real (source) camera: the paper rectifies
// fisheye keypoints and instance masks into it so LiDAR points can be projected with a plain
// pinhole (paper, "Sensor Modality and Versatility"; REFERENCE §1 "RGB-L with fisheye").
// raw pixel --source.Unproject--> unit bearing --pinhole.Project--> virtual pixel, and back.
#include <memory>
#include <optional>
#include <vector>

#include "camera/camera_model.h"
#include "camera/pinhole.h"

namespace dspslam::camera {

class VirtualPinhole {
 public:
  /// Bearings closer than this to the image plane (z = cos of the angle from the axis,
  /// 1e-3 ≈ 89.94°) are not rectified: their pinhole pixel would be meaningless or infinite.
  static constexpr double kMinBearingZ = 1e-3;

  /// The sensible default: same focal lengths, principal point and size as the source. For a
  /// pinhole source this only removes the distortion; for a wide fisheye it keeps the centre
  /// resolution and crops the periphery (use ForFieldOfView to choose the coverage instead).
  explicit VirtualPinhole(std::shared_ptr<const CameraModel> source);
  /// An explicit ideal pinhole. source must not be null; intrinsics as in CameraOptions::Check.
  VirtualPinhole(std::shared_ptr<const CameraModel> source, double fx, double fy, double cx,
                 double cy, int width, int height);
  /// Square pixels (fx = fy), principal point at the image centre ((w−1)/2, (h−1)/2), focal
  /// length such that the horizontal field of view across the full width is fov_deg
  /// (0 < fov_deg < 180): f = (width/2) / tan(fov/2).
  static VirtualPinhole ForFieldOfView(std::shared_ptr<const CameraModel> source, double fov_deg,
                                       int width, int height);
  /// The same pinhole turned about the camera's y axis (down) by yaw_rad: its optical axis is
  /// (sin yaw, 0, cos yaw) in the source camera frame (positive: to the right). Several turned
  /// pinholes cover a fisheye's field of view, which one pinhole cannot (it needs < 180°, and
  /// its resolution falls towards the centre as its field of view grows).
  VirtualPinhole Turned(double yaw_rad) const;

  /// Raw (source) pixel → virtual pinhole pixel; nullopt when the source cannot unproject it
  /// or its bearing is behind / within kMinBearingZ of the virtual image plane.
  std::optional<Vec2> RectifyPoint(const Vec2& raw_uv) const;
  /// Virtual pixel → raw pixel (the inverse); nullopt when the source cannot project the ray.
  std::optional<Vec2> DistortPoint(const Vec2& virtual_uv) const;

  std::vector<std::optional<Vec2>> RectifyPoints(const std::vector<Vec2>& raw_uv) const;
  std::vector<std::optional<Vec2>> DistortPoints(const std::vector<Vec2>& virtual_uv) const;

  const Pinhole& pinhole() const { return pinhole_; }
  /// Source camera frame → the virtual camera's frame (identity unless Turned()).
  const geometry::Mat3& R_virtual_source() const { return R_virtual_source_; }
  /// Points of the source camera's frame in the virtual camera's frame.
  std::vector<Vec3> InVirtualFrame(const std::vector<Vec3>& points_source) const;
  const CameraModel& source() const { return *source_; }
  int width() const { return pinhole_.width(); }
  int height() const { return pinhole_.height(); }

 private:
  std::shared_ptr<const CameraModel> source_;
  Pinhole pinhole_;
  geometry::Mat3 R_virtual_source_ = geometry::Mat3::Identity();
};

}  // namespace dspslam::camera
