#include "eval/alignment.h"

#include "geometry/umeyama.h"

namespace dspslam::eval {

std::string ToString(AlignmentMode mode) {
  switch (mode) {
    case AlignmentMode::kNone:
      return "none";
    case AlignmentMode::kSE3:
      return "se3";
    case AlignmentMode::kSim3:
      return "sim3";
  }
  return "?";
}

std::optional<AlignmentMode> ParseAlignmentMode(std::string_view name) {
  if (name == "none") return AlignmentMode::kNone;
  if (name == "se3") return AlignmentMode::kSE3;
  if (name == "sim3") return AlignmentMode::kSim3;
  return std::nullopt;
}

std::optional<geometry::Sim3> AlignTrajectories(const io::Trajectory& gt, const io::Trajectory& est,
                                                const Association& association,
                                                AlignmentMode mode) {
  if (mode == AlignmentMode::kNone) return geometry::Sim3();
  const auto n = static_cast<Eigen::Index>(association.pairs.size());
  Eigen::Matrix3Xd src(3, n);
  Eigen::Matrix3Xd dst(3, n);
  for (Eigen::Index k = 0; k < n; ++k) {
    const PosePair& pair = association.pairs[static_cast<std::size_t>(k)];
    src.col(k) = est.at(pair.est).T_world_body.translation();
    dst.col(k) = gt.at(pair.gt).T_world_body.translation();
  }
  return geometry::Umeyama(src, dst, mode == AlignmentMode::kSim3);
}

geometry::SE3 ApplyAlignment(const geometry::Sim3& T_gt_est, const geometry::SE3& T_est_body) {
  return geometry::SE3(T_gt_est.rotation() * T_est_body.rotation(),
                       T_gt_est * T_est_body.translation());
}

}  // namespace dspslam::eval
