#include "shape/box_init.h"

#include <cmath>
#include <numbers>
#include <stdexcept>

#include "geometry/so3.h"

namespace dspslam::shape {

using geometry::Mat3;
using geometry::SE3;
using geometry::Sim3;

SE3 BoxPoseFromYaw(const Vec3& center_ref, double yaw, const Vec3& up_ref,
                   const Vec3& forward0_ref) {
  const Vec3 z = up_ref.normalized();
  const Vec3 f = forward0_ref - forward0_ref.dot(z) * z;
  if (f.norm() < 1e-9 * std::max(1.0, forward0_ref.norm())) {
    throw std::invalid_argument("BoxPoseFromYaw: forward0 is parallel to up");
  }
  const Vec3 x0 = f.normalized();
  const Vec3 x = geometry::ExpSO3(yaw * z) * x0;
  Mat3 R;
  R.col(0) = x;
  R.col(1) = z.cross(x);
  R.col(2) = z;
  return SE3(R, center_ref);
}

Sim3 InitialPoseFromBox(const ObjectBox& box, double scale_factor) {
  if (!(scale_factor > 0.0) || !(box.dimensions.array() > 0.0).all()) {
    throw std::invalid_argument("InitialPoseFromBox: box dimensions and scale factor must be > 0");
  }
  const double s = scale_factor * 0.5 * box.dimensions.norm();
  return NormalisedPose(box.T_ref_box, s);
}

Sim3 FlipAboutUp(const Sim3& T_obj_ref) {
  const Mat3 Rz = geometry::ExpSO3(Vec3(0.0, 0.0, std::numbers::pi));
  return Sim3(Rz, Vec3::Zero(), 1.0) * T_obj_ref;
}

SE3 MetricPose(const Sim3& T_obj_ref) {
  const Sim3 T_ref_obj = T_obj_ref.Inverse();
  return SE3(T_ref_obj.rotation(), T_ref_obj.translation());
}

double MetricScale(const Sim3& T_obj_ref) { return 1.0 / T_obj_ref.scale(); }

Sim3 NormalisedPose(const SE3& T_ref_obj, double scale) {
  return Sim3(T_ref_obj.rotation(), T_ref_obj.translation(), scale).Inverse();
}

PoseError ComputePoseError(const SE3& T_ref_obj_est, const SE3& T_ref_obj_true,
                           const Vec3& up_ref) {
  PoseError e;
  e.translation_m = (T_ref_obj_est.translation() - T_ref_obj_true.translation()).norm();
  const Mat3 dR = T_ref_obj_true.rotation().transpose() * T_ref_obj_est.rotation();
  e.rotation_rad = geometry::RotationAngle(dR);
  // Headings: the object x axes projected onto the plane orthogonal to up.
  const Vec3 z = up_ref.normalized();
  Vec3 a = T_ref_obj_est.rotation().col(0);
  Vec3 b = T_ref_obj_true.rotation().col(0);
  a -= a.dot(z) * z;
  b -= b.dot(z) * z;
  if (a.norm() < 1e-12 || b.norm() < 1e-12) {
    e.yaw_rad = e.rotation_rad;
  } else {
    e.yaw_rad = std::abs(std::atan2(z.dot(b.cross(a)), b.dot(a)));
  }
  return e;
}

}  // namespace dspslam::shape
