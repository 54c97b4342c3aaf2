#pragma once
// The camera–object relative-pose edge of joint BA (REFERENCE §5; paper "joint BA"):
//   e = Log(Z⁻¹ · T_cam_world · T_world_obj) · √information,
// Z = T_cam_obj measured by a reconstruction, both poses stored as 7 numbers (se3_manifold.h).
// Analytic Jacobians: with E = Z⁻¹ T_cw T_wo and left perturbations,
//   Z⁻¹ Exp(ξc) T_cw T_wo = Exp(Ad(Z⁻¹) ξc) E,   Z⁻¹ T_cw Exp(ξo) T_wo = Exp(Ad(Z⁻¹ T_cw) ξo) E,
// so de/dξ = J_l⁻¹(e) Ad(·). They are reported with respect to the 7 stored numbers as that times
// the manifold's MinusJacobian, a left inverse of its PlusJacobian, so Ceres recovers the tangent
// Jacobian exactly. (Central differences cost 29 evaluations per Jacobian and took a quarter of
// local BA with ~50 objects in the window.)
#include <memory>

#include <ceres/cost_function.h>

#include "geometry/se3.h"

namespace dspslam::optim {

/// The edge's cost function: 6 residuals, blocks (camera T_cam_world, object T_world_obj).
std::unique_ptr<ceres::CostFunction> MakeObjectEdgeCost(const geometry::SE3& T_cam_obj,
                                                        double sqrt_information);

/// The residual alone (for χ² tests), r[6].
void ObjectEdgeResidual(const geometry::SE3& T_cam_obj, double sqrt_information, const double* cam,
                        const double* obj, double* r);

}  // namespace dspslam::optim
