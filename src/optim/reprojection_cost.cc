#include "optim/reprojection_cost.h"

#include <Eigen/Core>
#include <stdexcept>
#include <string>

#include "geometry/so3.h"

namespace dspslam::optim {

using geometry::Mat23;
using geometry::Mat3;
using geometry::Quat;
using geometry::SE3;
using geometry::Vec2;
using geometry::Vec3;

namespace {
// p_cam = R(q) p + t and, when asked, its Jacobians with respect to the pose block's 7 stored
// numbers (3 × 7) and to p (3 × 3). R(q) p = p + 2w (v × p) + 2 v × (v × p) for a unit
// q = (v, w). The pose block's q is unit (the manifold normalises it); the Jacobian is that of
// this polynomial, whose derivative along the manifold's tangent directions is the true one.
struct CameraPoint {
  Vec3 p_cam;
  Eigen::Matrix<double, 3, kPoseSize> J_pose;
  Mat3 J_point;
};

CameraPoint TransformToCamera(const double* pose, const double* p_world, bool jacobians) {
  const Eigen::Map<const Vec3> v(pose);
  const double w = pose[3];
  const Eigen::Map<const Vec3> t(pose + 4);
  const Eigen::Map<const Vec3> p(p_world);
  const Vec3 vxp = v.cross(p);
  CameraPoint out;
  out.p_cam = p + 2.0 * w * vxp + 2.0 * v.cross(vxp) + t;
  if (!jacobians) return out;
  out.J_pose.leftCols<3>() = 2.0 * (v.dot(p) * Mat3::Identity() + v * p.transpose() -
                                    2.0 * p * v.transpose() - w * geometry::Hat(p));
  out.J_pose.col(3) = 2.0 * vxp;
  out.J_pose.rightCols<3>() = Mat3::Identity();
  out.J_point = Eigen::Map<const Quat>(pose).toRotationMatrix();
  return out;
}
}  // namespace

bool EvaluateReprojection(const camera::CameraModel& camera, const ReprojectionMeasurement& m,
                          const double* pose, const double* p_world, double* residuals,
                          double* J_pose, double* J_point) {
  const bool want_jacobian = J_pose != nullptr || J_point != nullptr;
  const CameraPoint c = TransformToCamera(pose, p_world, want_jacobian);
  Mat23 J_proj;
  const std::optional<Vec2> uv = camera.Project(c.p_cam, want_jacobian ? &J_proj : nullptr);
  if (!uv) return false;

  const double inv_px = 1.0 / m.sigma_px;
  Eigen::Map<Vec2>{residuals} = (*uv - m.uv) * inv_px;
  const bool depth = m.has_depth();
  const double inv_z = depth ? 1.0 / m.sigma_depth : 0.0;
  if (depth) residuals[2] = (c.p_cam.z() - m.depth) * inv_z;
  if (!want_jacobian) return true;

  // d r / d p_cam, whitened: 2 or 3 rows.
  Eigen::Matrix3d J_r;
  J_r.topRows<2>() = J_proj * inv_px;
  J_r.row(2) << 0.0, 0.0, inv_z;
  const int rows = depth ? 3 : 2;
  if (J_pose != nullptr) {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, kPoseSize, Eigen::RowMajor>>(
        J_pose, rows, kPoseSize) = J_r.topRows(rows) * c.J_pose;
  }
  if (J_point != nullptr) {
    Eigen::Map<Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>>(J_point, rows, 3) =
        J_r.topRows(rows) * c.J_point;
  }
  return true;
}

std::optional<double> ReprojectionChi2(const camera::CameraModel& camera,
                                       const ReprojectionMeasurement& m, const SE3& T_cam_world,
                                       const Vec3& p_world) {
  double pose[kPoseSize];
  PoseToParameters(T_cam_world, pose);
  double r[3];
  if (!EvaluateReprojection(camera, m, pose, p_world.data(), r, nullptr, nullptr)) {
    return std::nullopt;
  }
  double chi2 = r[0] * r[0] + r[1] * r[1];
  if (m.has_depth()) chi2 += r[2] * r[2];
  return chi2;
}

namespace {
void CheckMeasurement(const ReprojectionMeasurement& m, int residuals) {
  if (m.num_residuals() != residuals) {
    throw std::invalid_argument("reprojection cost with " + std::to_string(residuals) +
                                " residuals given a measurement with " +
                                std::to_string(m.num_residuals()));
  }
  if (!(m.sigma_px > 0)) throw std::invalid_argument("reprojection cost: sigma_px must be > 0");
  if (m.has_depth() && !(m.sigma_depth > 0)) {
    throw std::invalid_argument("reprojection cost: sigma_depth must be > 0");
  }
}
}  // namespace

template <int kResiduals>
PoseOnlyReprojectionCost<kResiduals>::PoseOnlyReprojectionCost(
    const camera::CameraModel* camera, const ReprojectionMeasurement& measurement,
    const Vec3& p_world)
    : camera_(camera), measurement_(measurement), p_world_(p_world) {
  CheckMeasurement(measurement, kResiduals);
}

template <int kResiduals>
bool PoseOnlyReprojectionCost<kResiduals>::Evaluate(double const* const* parameters,
                                                    double* residuals, double** jacobians) const {
  return EvaluateReprojection(*camera_, measurement_, parameters[0], p_world_.data(), residuals,
                              jacobians != nullptr ? jacobians[0] : nullptr, nullptr);
}

template <int kResiduals>
ReprojectionCost<kResiduals>::ReprojectionCost(const camera::CameraModel* camera,
                                               const ReprojectionMeasurement& measurement)
    : camera_(camera), measurement_(measurement) {
  CheckMeasurement(measurement, kResiduals);
}

template <int kResiduals>
bool ReprojectionCost<kResiduals>::Evaluate(double const* const* parameters, double* residuals,
                                            double** jacobians) const {
  double* J_pose = jacobians != nullptr ? jacobians[0] : nullptr;
  double* J_point = jacobians != nullptr ? jacobians[1] : nullptr;
  return EvaluateReprojection(*camera_, measurement_, parameters[0], parameters[1], residuals,
                              J_pose, J_point);
}

DepthCost::DepthCost(const ReprojectionMeasurement& measurement) : measurement_(measurement) {
  CheckMeasurement(measurement, 3);
}

bool DepthCost::Evaluate(double const* const* parameters, double* residuals,
                         double** jacobians) const {
  double* J_pose = jacobians != nullptr ? jacobians[0] : nullptr;
  double* J_point = jacobians != nullptr ? jacobians[1] : nullptr;
  const CameraPoint c = TransformToCamera(parameters[0], parameters[1], J_pose || J_point);
  const double inv_z = 1.0 / measurement_.sigma_depth;
  residuals[0] = (c.p_cam.z() - measurement_.depth) * inv_z;
  residuals[1] = 0.0;
  if (J_pose != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, kPoseSize, Eigen::RowMajor>> J(J_pose);
    J.row(0) = inv_z * c.J_pose.row(2);
    J.row(1).setZero();
  }
  if (J_point != nullptr) {
    Eigen::Map<Eigen::Matrix<double, 2, 3, Eigen::RowMajor>> J(J_point);
    J.row(0) = inv_z * c.J_point.row(2);
    J.row(1).setZero();
  }
  return true;
}

template class PoseOnlyReprojectionCost<2>;
template class PoseOnlyReprojectionCost<3>;
template class ReprojectionCost<2>;
template class ReprojectionCost<3>;

std::unique_ptr<ceres::CostFunction> MakeReprojectionCost(
    const camera::CameraModel* camera, const ReprojectionMeasurement& measurement) {
  if (measurement.has_depth()) return std::make_unique<ReprojectionCost<3>>(camera, measurement);
  return std::make_unique<ReprojectionCost<2>>(camera, measurement);
}

std::unique_ptr<ceres::CostFunction> MakePoseOnlyReprojectionCost(
    const camera::CameraModel* camera, const ReprojectionMeasurement& measurement,
    const Vec3& p_world) {
  if (measurement.has_depth()) {
    return std::make_unique<PoseOnlyReprojectionCost<3>>(camera, measurement, p_world);
  }
  return std::make_unique<PoseOnlyReprojectionCost<2>>(camera, measurement, p_world);
}

}  // namespace dspslam::optim
