#include "optim/object_edge.h"

#include <ceres/sized_cost_function.h>

#include "optim/se3_manifold.h"

namespace dspslam::optim {

namespace {

using RowMajor67 = Eigen::Matrix<double, 6, kPoseSize, Eigen::RowMajor>;

class ObjectEdgeCost final : public ceres::SizedCostFunction<6, kPoseSize, kPoseSize> {
 public:
  ObjectEdgeCost(const geometry::SE3& T_cam_obj, double sqrt_information)
      : Z_inv_(T_cam_obj.Inverse()), sqrt_information_(sqrt_information) {}

  bool Evaluate(double const* const* x, double* r, double** jacobians) const override {
    const geometry::SE3 Z_inv_T_cw = Z_inv_ * ParametersToPose(x[0]);
    const geometry::Vec6 e = (Z_inv_T_cw * ParametersToPose(x[1])).Log();
    for (int i = 0; i < 6; ++i) r[i] = sqrt_information_ * e[i];
    if (jacobians == nullptr) return true;
    const geometry::Mat6 Jl_inv = sqrt_information_ * geometry::LeftJacobianInverseSE3(e);
    const geometry::SE3* frame[2] = {&Z_inv_, &Z_inv_T_cw};  // Ad(Z⁻¹) for ξc, Ad(Z⁻¹T_cw) for ξo
    for (int b = 0; b < 2; ++b) {
      if (jacobians[b] == nullptr) continue;
      RowMajor67 minus;
      Se3LeftManifold().MinusJacobian(x[b], minus.data());
      Eigen::Map<RowMajor67> J(jacobians[b]);
      J = Jl_inv * frame[b]->Adjoint() * minus;
    }
    return true;
  }

 private:
  geometry::SE3 Z_inv_;
  double sqrt_information_;
};

}  // namespace

std::unique_ptr<ceres::CostFunction> MakeObjectEdgeCost(const geometry::SE3& T_cam_obj,
                                                        double sqrt_information) {
  return std::make_unique<ObjectEdgeCost>(T_cam_obj, sqrt_information);
}

void ObjectEdgeResidual(const geometry::SE3& T_cam_obj, double sqrt_information, const double* cam,
                        const double* obj, double* r) {
  const geometry::Vec6 e =
      (T_cam_obj.Inverse() * ParametersToPose(cam) * ParametersToPose(obj)).Log();
  for (int i = 0; i < 6; ++i) r[i] = sqrt_information * e[i];
}

}  // namespace dspslam::optim
