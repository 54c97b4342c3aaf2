#include "eval/loop_metrics.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>

namespace dspslam::eval {

void LoopEvalOptions::Check() const {
  auto positive = [](double v, const char* name) {
    if (!(v > 0))
      throw std::invalid_argument(std::string("LoopEvalOptions.") + name + " must be > 0");
  };
  positive(true_loop_distance_m, "true_loop_distance_m");
  positive(revisit_radius_m, "revisit_radius_m");
  positive(sample_s, "sample_s");
  positive(join_s, "join_s");
  if (!(min_gap_s >= 0)) throw std::invalid_argument("LoopEvalOptions.min_gap_s must be >= 0");
  if (!(max_heading_deg > 0 && max_heading_deg < 90)) {
    throw std::invalid_argument("LoopEvalOptions.max_heading_deg must be in (0, 90)");
  }
}

namespace {

double Seconds(const io::StampedPose& p) { return static_cast<double>(p.t_ns) * 1e-9; }

// The ground-truth pose nearest in time (gt sorted by time).
const io::StampedPose& Nearest(const io::Trajectory& gt, double t_s) {
  auto it = std::lower_bound(gt.begin(), gt.end(), t_s,
                             [](const io::StampedPose& p, double t) { return Seconds(p) < t; });
  if (it == gt.end()) return gt.back();
  if (it != gt.begin() && t_s - Seconds(*std::prev(it)) < Seconds(*it) - t_s) --it;
  return *it;
}

// Angle between the two cameras' optical axes (z), degrees.
double HeadingDifferenceDeg(const io::StampedPose& a, const io::StampedPose& b) {
  const geometry::Vec3 za = a.T_world_body.rotation().col(2);
  const geometry::Vec3 zb = b.T_world_body.rotation().col(2);
  return std::acos(std::clamp(za.dot(zb), -1.0, 1.0)) * 180.0 / std::numbers::pi;
}

}  // namespace

LoopReport EvaluateLoops(const io::Trajectory& gt, const std::vector<LoopTimes>& loops,
                         const LoopEvalOptions& o) {
  o.Check();
  if (gt.empty()) throw std::invalid_argument("EvaluateLoops: empty ground truth");
  LoopReport r;
  std::vector<double> true_loop_times;
  for (const LoopTimes& l : loops) {
    const double d = (Nearest(gt, l.t_s).T_world_body.translation() -
                      Nearest(gt, l.match_t_s).T_world_body.translation())
                         .norm();
    r.loop_distance_m.push_back(d);
    ++r.loops;
    if (d <= o.true_loop_distance_m) {
      ++r.true_loops;
      true_loop_times.push_back(l.t_s);
    } else {
      ++r.false_loops;
    }
  }
  // Scan the drive: each sample that passes near an older one (same or opposite heading).
  std::vector<const io::StampedPose*> samples;
  for (double t = Seconds(gt.front()); t <= Seconds(gt.back()); t += o.sample_s) {
    samples.push_back(&Nearest(gt, t));
  }
  for (std::size_t i = 0; i < samples.size(); ++i) {
    int kind = 0;  // 1 same direction, 2 opposite
    for (std::size_t j = 0; j < i && kind != 1; ++j) {
      if (Seconds(*samples[i]) - Seconds(*samples[j]) < o.min_gap_s) break;
      const double d =
          (samples[i]->T_world_body.translation() - samples[j]->T_world_body.translation()).norm();
      if (d > o.revisit_radius_m) continue;
      const double h = HeadingDifferenceDeg(*samples[i], *samples[j]);
      if (h < o.max_heading_deg) kind = 1;
      if (h > 180.0 - o.max_heading_deg) kind = std::max(kind, 2);
    }
    if (kind == 0) continue;
    const double t = Seconds(*samples[i]);
    const bool same = kind == 1;
    if (!r.revisits.empty() && r.revisits.back().same_direction == same &&
        t - r.revisits.back().end_s <= o.join_s) {
      r.revisits.back().end_s = t;
    } else {
      r.revisits.push_back({t, t, same, false});
    }
  }
  for (Revisit& v : r.revisits) {
    v.detected = std::any_of(true_loop_times.begin(), true_loop_times.end(), [&](double t) {
      return t >= v.start_s - o.join_s && t <= v.end_s + o.join_s;
    });
    (v.same_direction ? r.same_direction : r.opposite) += 1;
    (v.same_direction ? r.same_direction_detected : r.opposite_detected) += v.detected ? 1 : 0;
  }
  return r;
}

}  // namespace dspslam::eval
