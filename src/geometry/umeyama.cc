#include "geometry/umeyama.h"

#include <Eigen/SVD>

namespace dspslam::geometry {

std::optional<Sim3> Umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            bool with_scale) {
  const Eigen::Index n = src.cols();
  if (n < 3 || dst.cols() != n) return std::nullopt;
  const Vec3 mu_src = src.rowwise().mean();
  const Vec3 mu_dst = dst.rowwise().mean();
  const Eigen::Matrix3Xd src_c = src.colwise() - mu_src;
  const Eigen::Matrix3Xd dst_c = dst.colwise() - mu_dst;
  const double var_src = src_c.squaredNorm() / static_cast<double>(n);
  const Mat3 cov = dst_c * src_c.transpose() / static_cast<double>(n);

  Eigen::JacobiSVD<Mat3> svd(cov, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Vec3 sv = svd.singularValues();
  // Points on one line (or one point) leave the rotation about that line undetermined.
  if (var_src < 1e-18 || sv(1) < 1e-12 * std::max(sv(0), 1e-300)) return std::nullopt;

  Mat3 D = Mat3::Identity();
  if (svd.matrixU().determinant() * svd.matrixV().determinant() < 0) D(2, 2) = -1;
  const Mat3 R = svd.matrixU() * D * svd.matrixV().transpose();
  const double s = with_scale ? (sv.asDiagonal() * D).trace() / var_src : 1.0;
  if (!(s > 0)) return std::nullopt;
  return Sim3(R, mu_dst - s * (R * mu_src), s);
}

}  // namespace dspslam::geometry
