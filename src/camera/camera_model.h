#pragma once
// The camera model interface every module projects through (DESIGN §3 "camera").
//
// Pixel convention, used everywhere in this module: pixel centres sit at integer coordinates,
// pixel (i, j) covers [i - 0.5, i + 0.5) x [j - 0.5, j + 0.5); u grows right, v grows down.
// Camera frame: x right, y down, z forward (DESIGN §5).
#include <memory>
#include <optional>
#include <string>

#include "camera/camera_options.h"
#include "geometry/types.h"

namespace dspslam::camera {

using geometry::Mat23;
using geometry::Vec2;
using geometry::Vec3;

class CameraModel {
 public:
  virtual ~CameraModel() = default;

  /// Pixel of a point in the camera frame; nullopt when the point is outside the field of view
  /// the model is valid for (behind a pinhole, beyond max_angle_rad() for a fisheye). The pixel
  /// may still lie outside the image: use InView() for "projects and is seen".
  std::optional<Vec2> Project(const Vec3& p_cam) const { return DoProject(p_cam, nullptr); }
  /// Same, and when J_point is not null and the projection is valid, the analytic Jacobian
  /// d(u, v) / d(p_cam).
  std::optional<Vec2> Project(const Vec3& p_cam, Mat23* J_point) const {
    return DoProject(p_cam, J_point);
  }
  /// Unit bearing of a pixel (not a z = 1 ray, so fields of view of 180° and more work);
  /// nullopt when the pixel is outside the model's valid region. The pixel need not be inside
  /// the image.
  std::optional<Vec3> Unproject(const Vec2& uv) const { return DoUnproject(uv); }

  /// True when uv rounds to a pixel of the image at least `border` pixels from every side:
  /// border - 0.5 <= u < width - 0.5 - border (same for v). False for NaN.
  bool InImage(const Vec2& uv, double border = 0) const;
  /// True when p_cam projects (valid field of view) and the pixel is inside the image.
  bool InView(const Vec3& p_cam) const;

  int width() const { return options_.width; }
  int height() const { return options_.height; }
  const CameraOptions& options() const { return options_; }
  /// Half field of view (angle from the optical axis) the model is valid for, radians.
  virtual double max_angle_rad() const = 0;

 protected:
  /// Calls options.Check() (throws std::invalid_argument naming the field).
  explicit CameraModel(const CameraOptions& options);
  CameraModel(const CameraModel&) = default;
  CameraModel& operator=(const CameraModel&) = default;

  virtual std::optional<Vec2> DoProject(const Vec3& p_cam, Mat23* J_point) const = 0;
  virtual std::optional<Vec3> DoUnproject(const Vec2& uv) const = 0;

  CameraOptions options_;
};

/// The model options.type names (Pinhole or KannalaBrandt8); throws std::invalid_argument when
/// the options fail Check().
std::unique_ptr<CameraModel> MakeCamera(const CameraOptions& options);

/// Whether the model can serve its image: of a grid over the image (its border included) the
/// centre and at least half the pixels must unproject (a fisheye's dark corners may not), every
/// pixel that unprojects must project back to itself within 0.5 px, and the image must span a
/// plausible field of view (at least kMinFieldOfViewDeg across). A calibration with
/// absurd coefficients (k1 = 1e6, k4 = −1e12, fx = 1e300) or a distortion that folds back
/// inside the image fails it. nullopt when it serves; else what is wrong, for the user.
std::optional<std::string> CheckServesImage(const CameraModel& camera);
inline constexpr double kMinFieldOfViewDeg = 3.0;  ///< below: no camera lens

}  // namespace dspslam::camera
