#pragma once
// Test helpers of the shape optimiser tests: an analytic egg object seen by the simulated
// LiDAR and camera (lidar_view.h) from a KITTI-like level camera.
#include <cmath>
#include <numbers>

#include "geometry/se3.h"
#include "shape/box_init.h"
#include "shape/lidar_view.h"
#include "shape/shape_model.h"
#include "shape/shape_optimizer.h"

namespace dspslam::shape::testing {

inline double Deg(double d) { return d * std::numbers::pi / 180.0; }

/// Camera up (y down) and the heading of yaw 0 (along the optical axis).
inline Vec3 CameraUp() { return Vec3(0.0, -1.0, 0.0); }
inline Vec3 CameraForward() { return Vec3(0.0, 0.0, 1.0); }

/// An egg of scale `scale` metres and code `code` at a pose in front of the camera.
struct EggScene {
  EggShapeModel model;
  Eigen::Vector4d code = Eigen::Vector4d(0.08, -0.06, 0.05, 0.04);
  double scale = 2.2;
  geometry::SE3 T_cam_obj;
  SimulatedView view;

  ObjectBox TrueBox() const {
    ObjectBox box;
    box.T_ref_box = T_cam_obj;
    box.dimensions = scale * model.BoxDimensions(code);
    return box;
  }
  geometry::Sim3 TruePose() const { return NormalisedPose(T_cam_obj, scale); }
  ShapeProblem Problem() const {
    ShapeProblem p;
    p.observations.push_back(view.observation);
    p.up_ref = CameraUp();
    return p;
  }
};

inline EggScene MakeEggScene(const Vec3& center = Vec3(1.5, 0.6, 9.0), double yaw = Deg(35.0),
                             LidarViewOptions options = {}) {
  EggScene scene;
  scene.T_cam_obj = BoxPoseFromYaw(center, yaw, CameraUp(), CameraForward());
  const EggShapeModel model = scene.model;
  const Eigen::Vector4d code = scene.code;
  const double s = scene.scale;
  const Vec3 half = 0.5 * s * model.BoxDimensions(code);
  const Eigen::AlignedBox3d bounds(-half, half);
  if (options.mask_stride == 1) options.mask_stride = 2;
  scene.view = SimulateView([model, code, s](const Vec3& p) { return s * model.Sdf(p / s, code); },
                            bounds, scene.T_cam_obj, options);
  return scene;
}

/// The box of `scene` moved by `dt` metres (in the ground plane), turned by `dyaw` and scaled
/// by `dscale` (dimensions × (1 + dscale)).
inline ObjectBox PerturbBox(const ObjectBox& box, const Vec3& dt, double dyaw, double dscale) {
  ObjectBox out = box;
  const Vec3 c = box.T_ref_box.translation() + dt;
  const Vec3 x = box.T_ref_box.rotation().col(0);
  out.T_ref_box = BoxPoseFromYaw(c, dyaw, CameraUp(), x);
  out.dimensions = box.dimensions * (1.0 + dscale);
  return out;
}

}  // namespace dspslam::shape::testing
