#include "eval/trajectory_metrics.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "core/error.h"

namespace dspslam::eval {
namespace {

constexpr double kRadToDeg = 180.0 / std::numbers::pi;

/// Cumulative path length: dist[0] = 0, dist[i] = dist[i-1] + |p_i − p_{i-1}|.
std::vector<double> CumulativeDistances(const std::vector<geometry::SE3>& poses) {
  std::vector<double> dist(poses.size(), 0.0);
  for (std::size_t i = 1; i < poses.size(); ++i) {
    dist[i] = dist[i - 1] + (poses[i].translation() - poses[i - 1].translation()).norm();
  }
  return dist;
}

}  // namespace

AlignedPairs MakeAlignedPairs(const io::Trajectory& gt, const io::Trajectory& est,
                              const Association& association, const geometry::Sim3& T_gt_est) {
  AlignedPairs pairs;
  pairs.gt.reserve(association.pairs.size());
  pairs.est.reserve(association.pairs.size());
  pairs.t_ns.reserve(association.pairs.size());
  for (const PosePair& pair : association.pairs) {
    pairs.gt.push_back(gt.at(pair.gt).T_world_body);
    pairs.est.push_back(ApplyAlignment(T_gt_est, est.at(pair.est).T_world_body));
    pairs.t_ns.push_back(gt.at(pair.gt).t_ns);
  }
  return pairs;
}

double PathLength(const std::vector<geometry::SE3>& poses) {
  const std::vector<double> dist = CumulativeDistances(poses);
  return dist.empty() ? 0.0 : dist.back();
}

AteResult ComputeAte(const AlignedPairs& pairs) {
  core::Require(pairs.gt.size() == pairs.est.size(), "ComputeAte: as many estimates as gt");
  std::vector<double> trans;
  std::vector<double> rot;
  trans.reserve(pairs.gt.size());
  rot.reserve(pairs.gt.size());
  for (std::size_t k = 0; k < pairs.gt.size(); ++k) {
    trans.push_back((pairs.gt[k].translation() - pairs.est[k].translation()).norm());
    rot.push_back(
        geometry::RotationAngle(pairs.gt[k].rotation().transpose() * pairs.est[k].rotation()) *
        kRadToDeg);
  }
  return {core::Summarize(trans), core::Summarize(rot)};
}

void RpeOptions::Check() const {
  if (delta_m <= 0 && delta_frames < 1) {
    throw std::invalid_argument("RpeOptions.delta_frames must be >= 1, got " +
                                std::to_string(delta_frames));
  }
  if (!std::isfinite(delta_m)) throw std::invalid_argument("RpeOptions.delta_m must be finite");
}

RpeResult ComputeRpe(const AlignedPairs& pairs, const RpeOptions& options) {
  options.Check();
  core::Require(pairs.gt.size() == pairs.est.size(), "ComputeRpe: as many estimates as gt");
  const std::size_t n = pairs.gt.size();
  std::vector<double> trans;
  std::vector<double> rot;
  const auto add = [&](std::size_t k, std::size_t l) {
    const geometry::SE3 delta_gt = pairs.gt[k].Inverse() * pairs.gt[l];
    const geometry::SE3 delta_est = pairs.est[k].Inverse() * pairs.est[l];
    const geometry::SE3 error = delta_gt.Inverse() * delta_est;
    trans.push_back(error.translation().norm());
    rot.push_back(geometry::RotationAngle(error.rotation()) * kRadToDeg);
  };
  if (options.delta_m > 0) {
    const std::vector<double> dist = CumulativeDistances(pairs.gt);
    std::size_t l = 0;
    for (std::size_t k = 0; k < n; ++k) {
      l = std::max(l, k + 1);
      // Relative slack of 1e-9 so that rounding in the sums does not skip an exact step.
      while (l < n && dist[l] - dist[k] < options.delta_m * (1.0 - 1e-9)) ++l;
      if (l >= n) break;
      add(k, l);
    }
  } else {
    const auto delta = static_cast<std::size_t>(options.delta_frames);
    for (std::size_t k = 0; k + delta < n; ++k) add(k, k + delta);
  }
  return {options, core::Summarize(trans), core::Summarize(rot)};
}

void DriftOptions::Check() const {
  if (step_frames < 1) {
    throw std::invalid_argument("DriftOptions.step_frames must be >= 1, got " +
                                std::to_string(step_frames));
  }
  if (lengths_m.empty()) throw std::invalid_argument("DriftOptions.lengths_m must not be empty");
  for (double length : lengths_m) {
    if (!(length > 0) || !std::isfinite(length)) {
      throw std::invalid_argument("DriftOptions.lengths_m must be positive, got " +
                                  std::to_string(length));
    }
  }
}

DriftResult ComputeKittiDrift(const AlignedPairs& pairs, const DriftOptions& options) {
  options.Check();
  core::Require(pairs.gt.size() == pairs.est.size(), "ComputeKittiDrift: as many est as gt");
  const std::size_t n = pairs.gt.size();
  const std::vector<double> dist = CumulativeDistances(pairs.gt);
  DriftResult result;
  result.step_frames = options.step_frames;
  double t_sum = 0;
  double r_sum = 0;
  for (double length : options.lengths_m) {
    DriftLength per{length, 0, 0, 0};
    for (std::size_t first = 0; first < n; first += static_cast<std::size_t>(options.step_frames)) {
      // The devkit's lastFrameFromSegmentLength: first frame strictly beyond the length.
      std::size_t last = first;
      while (last < n && !(dist[last] > dist[first] + length)) ++last;
      if (last >= n) break;  // later first frames reach even less far
      const geometry::SE3 delta_gt = pairs.gt[first].Inverse() * pairs.gt[last];
      const geometry::SE3 delta_est = pairs.est[first].Inverse() * pairs.est[last];
      const geometry::SE3 error = delta_est.Inverse() * delta_gt;
      const double t_err = error.translation().norm() / length;
      const double r_err = geometry::RotationAngle(error.rotation()) / length;
      ++per.segments;
      per.t_rel_percent += t_err;
      per.r_rel_deg_per_100m += r_err;
    }
    if (per.segments == 0) continue;
    t_sum += per.t_rel_percent;
    r_sum += per.r_rel_deg_per_100m;
    result.segments += per.segments;
    const double count = static_cast<double>(per.segments);
    per.t_rel_percent = per.t_rel_percent / count * 100.0;
    per.r_rel_deg_per_100m = per.r_rel_deg_per_100m / count * kRadToDeg * 100.0;
    result.per_length.push_back(per);
  }
  if (result.segments == 0) {
    const double shortest = *std::min_element(options.lengths_m.begin(), options.lengths_m.end());
    const double path = dist.empty() ? 0.0 : dist.back();
    result.reason = path < shortest ? fmt::format("path {:.1f} m < {:g} m", path, shortest)
                                    : fmt::format("path {:.1f} m: no segment longer than {:g} m",
                                                  path, shortest);
    return result;
  }
  const double count = static_cast<double>(result.segments);
  result.available = true;
  result.t_rel_percent = t_sum / count * 100.0;
  result.r_rel_deg_per_100m = r_sum / count * kRadToDeg * 100.0;
  return result;
}

}  // namespace dspslam::eval
