#pragma once
// SO(3) helpers on rotation vectors (axis * angle). Jacobians follow the convention
// exp(w + dw) ≈ exp(Jl(w) dw) exp(w) = exp(w) exp(Jr(w) dw).
#include "geometry/types.h"

namespace dspslam::geometry {

/// Skew-symmetric matrix: Hat(a) * b == a.cross(b).
Mat3 Hat(const Vec3& w);
Mat3 ExpSO3(const Vec3& w);
/// Rotation vector with angle in [0, pi]. Accurate near 0 and near pi.
Vec3 LogSO3(const Mat3& R);
Mat3 LeftJacobianSO3(const Vec3& w);
Mat3 LeftJacobianInverseSO3(const Vec3& w);
/// Jr(w) = Jl(-w).
Mat3 RightJacobianSO3(const Vec3& w);
Mat3 RightJacobianInverseSO3(const Vec3& w);
/// Nearest rotation matrix (SVD), for matrices read from files with rounding.
Mat3 NearestRotation(const Mat3& M);

}  // namespace dspslam::geometry
