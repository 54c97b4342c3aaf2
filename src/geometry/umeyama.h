#pragma once
// Least-squares alignment of corresponding point sets (Umeyama 1991).
#include <optional>

#include "geometry/sim3.h"

namespace dspslam::geometry {

/// The transform S minimising sum |dst_i - S * src_i|^2, with the scale fixed to 1 when
/// with_scale is false. src and dst are 3×N with the same N. Returns nullopt when N < 3 or
/// the points are degenerate (all on one line, or zero spread).
std::optional<Sim3> Umeyama(const Eigen::Matrix3Xd& src, const Eigen::Matrix3Xd& dst,
                            bool with_scale);

}  // namespace dspslam::geometry
