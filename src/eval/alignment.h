#pragma once
// Aligning an estimated trajectory to the ground truth before measuring it (evo's `-a` / `-as`).
// The result is T_gt_est, the similarity mapping estimate-world points into the ground-truth
// world: p_gt = s R p_est + t (s = 1 for SE3, identity for none). It is the least-squares fit
// (Umeyama) of the associated estimated positions to the ground-truth positions.
#include <optional>
#include <string>
#include <string_view>

#include "eval/association.h"
#include "geometry/se3.h"
#include "geometry/sim3.h"

namespace dspslam::eval {

enum class AlignmentMode { kNone, kSE3, kSim3 };

/// "none", "se3" or "sim3".
std::string ToString(AlignmentMode mode);
/// Parses "none" / "se3" / "sim3"; nullopt otherwise.
std::optional<AlignmentMode> ParseAlignmentMode(std::string_view name);

/// T_gt_est from the associated positions. kNone gives the identity. nullopt when an SE3 / Sim3
/// fit is impossible: fewer than 3 pairs, or the positions are degenerate (all on one line).
std::optional<geometry::Sim3> AlignTrajectories(const io::Trajectory& gt, const io::Trajectory& est,
                                                const Association& association, AlignmentMode mode);

/// An estimated pose T_est_body moved into the ground-truth world by T_gt_est: rotation R·R_est,
/// position s·R·p_est + t (the body frame keeps its metric size; only positions scale).
geometry::SE3 ApplyAlignment(const geometry::Sim3& T_gt_est, const geometry::SE3& T_est_body);

}  // namespace dspslam::eval
