#pragma once
// Which estimated pose goes with which ground-truth pose.
//
//  by timestamp  every estimate is paired with the ground-truth pose nearest in time (ties go to
//                the earlier one) when it is at most max_dt away. When several estimates have
//                the same nearest ground-truth pose, only the closest of them keeps it (ties go
//                to the earlier estimate); the others stay unpaired — they are not moved to a
//                second-nearest pose. The result is one-to-one and monotone (both indices
//                increase along the list), because nearest neighbours of increasing times
//                never go backwards.
//  by index      pose k with pose k (KITTI files, which hold no times). When the counts differ
//                the shorter length is used and a warning is logged and recorded.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "io/trajectory.h"

namespace dspslam::eval {

enum class AssociationMode { kTimestamp, kIndex };

/// "timestamp" or "index".
std::string ToString(AssociationMode mode);
/// Parses "timestamp" / "time" / "index"; nullopt otherwise.
std::optional<AssociationMode> ParseAssociationMode(std::string_view name);

/// Default tolerance of the timestamp association: 10 ms.
inline constexpr int64_t kDefaultMaxDtNs = 10'000'000;

/// Indices of one associated pose pair in the two trajectories.
struct PosePair {
  std::size_t gt = 0;   ///< index into the ground truth
  std::size_t est = 0;  ///< index into the estimate
};

struct Association {
  AssociationMode mode = AssociationMode::kTimestamp;
  int64_t max_dt_ns = kDefaultMaxDtNs;  ///< tolerance used (timestamp mode only)
  std::vector<PosePair> pairs;          ///< increasing in both indices
  std::vector<std::string> warnings;    ///< also logged with spdlog::warn
};

/// Timestamp association as described above. Both trajectories must have strictly increasing
/// times and max_dt_ns must be >= 0 (std::logic_error otherwise). Warns when fewer pairs are
/// found than half the length of the shorter trajectory.
Association AssociateByTimestamp(const io::Trajectory& gt, const io::Trajectory& est,
                                 int64_t max_dt_ns = kDefaultMaxDtNs);

/// Index association: pairs (k, k) for k < min(gt.size(), est.size()); warns if they differ.
Association AssociateByIndex(const io::Trajectory& gt, const io::Trajectory& est);

}  // namespace dspslam::eval
