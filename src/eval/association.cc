#include "eval/association.h"

#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>

#include "core/error.h"

namespace dspslam::eval {
namespace {

/// |a - b| without signed overflow.
uint64_t AbsDiff(int64_t a, int64_t b) {
  return a >= b ? static_cast<uint64_t>(a) - static_cast<uint64_t>(b)
                : static_cast<uint64_t>(b) - static_cast<uint64_t>(a);
}

bool StrictlyIncreasing(const io::Trajectory& trajectory) {
  for (std::size_t i = 1; i < trajectory.size(); ++i) {
    if (trajectory[i].t_ns <= trajectory[i - 1].t_ns) return false;
  }
  return true;
}

void Warn(Association& association, std::string message) {
  spdlog::warn("{}", message);
  association.warnings.push_back(std::move(message));
}

}  // namespace

std::string ToString(AssociationMode mode) {
  return mode == AssociationMode::kTimestamp ? "timestamp" : "index";
}

std::optional<AssociationMode> ParseAssociationMode(std::string_view name) {
  if (name == "timestamp" || name == "time") return AssociationMode::kTimestamp;
  if (name == "index") return AssociationMode::kIndex;
  return std::nullopt;
}

Association AssociateByTimestamp(const io::Trajectory& gt, const io::Trajectory& est,
                                 int64_t max_dt_ns) {
  core::Require(max_dt_ns >= 0, "AssociateByTimestamp: max_dt_ns >= 0");
  core::Require(StrictlyIncreasing(gt), "AssociateByTimestamp: ground-truth times increase");
  core::Require(StrictlyIncreasing(est), "AssociateByTimestamp: estimate times increase");
  Association association;
  association.mode = AssociationMode::kTimestamp;
  association.max_dt_ns = max_dt_ns;
  if (gt.empty() || est.empty()) return association;

  struct Candidate {
    PosePair pair;
    uint64_t dt = 0;
  };
  std::optional<Candidate> pending;  // best estimate so far for the current ground-truth pose
  std::size_t j = 0;                 // first ground-truth pose with time >= the estimate's
  for (std::size_t i = 0; i < est.size(); ++i) {
    const int64_t t = est[i].t_ns;
    while (j < gt.size() && gt[j].t_ns < t) ++j;
    // Nearest of gt[j - 1] (before) and gt[j] (at or after); ties go to the earlier one.
    std::size_t nearest = 0;
    if (j == gt.size()) {
      nearest = j - 1;
    } else if (j == 0) {
      nearest = 0;
    } else {
      nearest = AbsDiff(t, gt[j - 1].t_ns) <= AbsDiff(gt[j].t_ns, t) ? j - 1 : j;
    }
    const uint64_t dt = AbsDiff(t, gt[nearest].t_ns);
    if (dt > static_cast<uint64_t>(max_dt_ns)) continue;
    if (pending && pending->pair.gt == nearest) {
      if (dt < pending->dt) pending = Candidate{{nearest, i}, dt};
      continue;
    }
    if (pending) association.pairs.push_back(pending->pair);
    pending = Candidate{{nearest, i}, dt};
  }
  if (pending) association.pairs.push_back(pending->pair);

  if (2 * association.pairs.size() < std::min(gt.size(), est.size())) {
    Warn(association,
         fmt::format("only {} of {} estimated poses have a ground-truth pose within {:g} ms; "
                     "check the tolerance and that both files use the same clock",
                     association.pairs.size(), est.size(), static_cast<double>(max_dt_ns) * 1e-6));
  }
  return association;
}

Association AssociateByIndex(const io::Trajectory& gt, const io::Trajectory& est) {
  Association association;
  association.mode = AssociationMode::kIndex;
  association.max_dt_ns = 0;
  const std::size_t n = std::min(gt.size(), est.size());
  association.pairs.reserve(n);
  for (std::size_t k = 0; k < n; ++k) association.pairs.push_back({k, k});
  if (gt.size() != est.size()) {
    Warn(association,
         fmt::format("ground truth has {} poses, estimate {}: matching by index, using the first "
                     "{} of each",
                     gt.size(), est.size(), n));
  }
  return association;
}

}  // namespace dspslam::eval
