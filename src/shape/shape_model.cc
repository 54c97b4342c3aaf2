#include "shape/shape_model.h"

#include <stdexcept>

namespace dspslam::shape {

EggShapeModel::EggShapeModel(const Eigen::Vector4d& base_radii) : base_(base_radii) {
  if (!(base_radii.array() > 0.0).all()) {
    throw std::invalid_argument("EggShapeModel: base radii must be positive");
  }
}

Eigen::Vector3d EggShapeModel::BoxDimensions(const Eigen::Vector4d& code) const {
  const Eigen::Vector4d r = base_ + code;
  return Eigen::Vector3d(r(0) + r(1), 2.0 * r(2), 2.0 * r(3));
}

double EggShapeModel::Sdf(const Eigen::Vector3d& p, const Eigen::Vector4d& code,
                          Eigen::Vector3d* grad_point, Eigen::Vector4d* grad_code) const {
  // Radii stay positive even for wild codes (the optimiser may try any step).
  const Eigen::Vector4d r = (base_ + code).cwiseMax(1e-3);
  const double x0 = 0.5 * (r(1) - r(0));
  const Eigen::Vector3d q(p.x() - x0, p.y(), p.z());
  const bool front = q.x() >= 0.0;
  const Eigen::Vector3d R(front ? r(0) : r(1), r(2), r(3));
  const Eigen::Vector3d a = q.cwiseQuotient(R);
  const Eigen::Vector3d b = a.cwiseQuotient(R);
  const double k0 = a.norm();
  const double k1 = b.norm();
  if (k1 < 1e-12) {
    if (grad_point) grad_point->setZero();
    if (grad_code) grad_code->setZero();
    return -R.minCoeff();
  }
  const double f = k0 * (k0 - 1.0) / k1;
  if (!grad_point && !grad_code) return f;
  const double f0 = (2.0 * k0 - 1.0) / k1;  // ∂f/∂k0
  const double f1 = -f / k1;                // ∂f/∂k1
  Eigen::Vector3d g_q, g_R;
  for (int i = 0; i < 3; ++i) {
    g_q(i) = f0 * a(i) / (R(i) * k0) + f1 * b(i) / (R(i) * R(i) * k1);
    g_R(i) = -f0 * a(i) * a(i) / (R(i) * k0) - 2.0 * f1 * b(i) * b(i) / (R(i) * k1);
  }
  if (grad_point) *grad_point = g_q;
  if (grad_code) {
    // q.x = x − (r_back − r_front) / 2.
    (*grad_code)(0) = (front ? g_R(0) : 0.0) + 0.5 * g_q(0);
    (*grad_code)(1) = (front ? 0.0 : g_R(0)) - 0.5 * g_q(0);
    (*grad_code)(2) = g_R(1);
    (*grad_code)(3) = g_R(2);
  }
  return f;
}

void EggShapeModel::Evaluate(const Eigen::Matrix3Xf& points, const Eigen::VectorXf& code,
                             Eigen::VectorXf* sdf) const {
  EvaluateWithGradients(points, code, sdf, nullptr, nullptr);
}

void EggShapeModel::EvaluateWithGradients(const Eigen::Matrix3Xf& points,
                                          const Eigen::VectorXf& code, Eigen::VectorXf* sdf,
                                          Eigen::Matrix3Xf* grad_point,
                                          Eigen::MatrixXf* grad_code) const {
  if (code.size() != kCodeSize) {
    throw std::invalid_argument("EggShapeModel: code must have 4 values");
  }
  const Eigen::Vector4d z = code.cast<double>();
  const Eigen::Index n = points.cols();
  sdf->resize(n);
  if (grad_point) grad_point->resize(3, n);
  if (grad_code) grad_code->resize(kCodeSize, n);
  Eigen::Vector3d gp;
  Eigen::Vector4d gc;
  for (Eigen::Index i = 0; i < n; ++i) {
    const double f =
        Sdf(points.col(i).cast<double>(), z, grad_point ? &gp : nullptr, grad_code ? &gc : nullptr);
    (*sdf)(i) = static_cast<float>(f);
    if (grad_point) grad_point->col(i) = gp.cast<float>();
    if (grad_code) grad_code->col(i) = gc.cast<float>();
  }
}

}  // namespace dspslam::shape
