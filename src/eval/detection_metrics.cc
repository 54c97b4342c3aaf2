#include "eval/detection_metrics.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <numbers>
#include <set>

namespace dspslam::eval {

using detect::Detection3D;

namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Greedy matching in one frame, detections by descending score, each taking the unmatched
// ground-truth box it overlaps most: the true-positive flag per detection (in `order`) and the
// index of its ground-truth box (-1: none).
struct FrameMatch {
  std::vector<int> order;  // detection indices by descending score
  std::vector<int> gt_of;  // per entry of order
  std::vector<double> iou;
};

template <typename Iou>
FrameMatch Match(const std::vector<const Detection3D*>& gt,
                 const std::vector<const Detection3D*>& est, Iou iou_of) {
  FrameMatch m;
  m.order.resize(est.size());
  for (size_t k = 0; k < est.size(); ++k) m.order[k] = static_cast<int>(k);
  std::stable_sort(m.order.begin(), m.order.end(),
                   [&](int a, int b) { return est[a]->score > est[b]->score; });
  std::vector<bool> taken(gt.size(), false);
  for (int k : m.order) {
    int best = -1;
    double best_iou = 0;
    for (size_t g = 0; g < gt.size(); ++g) {
      if (taken[g]) continue;
      const double iou = iou_of(*est[k], *gt[g]);
      if (iou > best_iou) best_iou = iou, best = static_cast<int>(g);
    }
    if (best >= 0) taken[best] = true;
    m.gt_of.push_back(best);
    m.iou.push_back(best_iou);
  }
  return m;
}

// R40 average precision from (score, true positive) over all frames and the number of
// ground-truth boxes: the mean over recall r = 1/N ... 1 of the best precision at recall ≥ r.
double AveragePrecision(std::vector<std::pair<double, bool>> ranked, int ground_truth, int points) {
  if (ground_truth == 0 || ranked.empty()) return 0.0;
  std::stable_sort(ranked.begin(), ranked.end(),
                   [](const auto& a, const auto& b) { return a.first > b.first; });
  std::vector<double> precision, recall;
  int tp = 0;
  for (size_t k = 0; k < ranked.size(); ++k) {
    tp += ranked[k].second;
    precision.push_back(static_cast<double>(tp) / (k + 1));
    recall.push_back(static_cast<double>(tp) / ground_truth);
  }
  // Precision made monotone from the right (the interpolated envelope).
  for (int k = static_cast<int>(precision.size()) - 2; k >= 0; --k) {
    precision[k] = std::max(precision[k], precision[k + 1]);
  }
  double sum = 0;
  size_t k = 0;
  for (int i = 1; i <= points; ++i) {
    const double r = static_cast<double>(i) / points;
    while (k < recall.size() && recall[k] < r - 1e-12) ++k;
    if (k == recall.size()) break;
    sum += precision[k];
  }
  return sum / points;
}

}  // namespace

DetectionReport EvaluateDetections(const std::vector<FrameBoxes>& frames,
                                   const DetectionEvalOptions& options) {
  DetectionReport report;
  report.frames = static_cast<int>(frames.size());
  std::set<std::string> classes;
  for (const auto& [gt, est] : frames) {
    for (const Detection3D& d : gt) classes.insert(d.cls);
    for (const Detection3D& d : est) classes.insert(d.cls);
  }
  for (const std::string& cls : classes) {
    ClassDetectionReport c;
    c.cls = cls;
    // Per frame, this class's boxes.
    std::vector<std::pair<std::vector<const Detection3D*>, std::vector<const Detection3D*>>> of;
    for (const auto& [gt, est] : frames) {
      auto& [g, e] = of.emplace_back();
      for (const Detection3D& d : gt) {
        if (d.cls == cls) g.push_back(&d);
      }
      for (const Detection3D& d : est) {
        if (d.cls == cls) e.push_back(&d);
      }
      c.ground_truth += static_cast<int>(g.size());
      c.detections += static_cast<int>(e.size());
    }
    for (const std::string kind : {"bev", "3d"}) {
      const auto iou_of = [&](const Detection3D& a, const Detection3D& b) {
        return kind == "bev" ? detect::BevIoU(a, b) : detect::Iou3D(a, b);
      };
      std::vector<FrameMatch> matches;
      for (const auto& [g, e] : of) matches.push_back(Match(g, e, iou_of));
      for (double threshold : options.iou_thresholds) {
        DetectionScores s;
        s.iou_kind = kind;
        s.iou = threshold;
        std::vector<std::pair<double, bool>> ranked;
        for (size_t f = 0; f < of.size(); ++f) {
          const FrameMatch& m = matches[f];
          for (size_t k = 0; k < m.order.size(); ++k) {
            const bool tp = m.gt_of[k] >= 0 && m.iou[k] >= threshold;
            s.tp += tp;
            ranked.emplace_back(of[f].second[m.order[k]]->score, tp);
          }
        }
        s.fp = c.detections - s.tp;
        s.fn = c.ground_truth - s.tp;
        s.precision = c.detections > 0 ? static_cast<double>(s.tp) / c.detections : 0.0;
        s.recall = c.ground_truth > 0 ? static_cast<double>(s.tp) / c.ground_truth : 0.0;
        s.ap = AveragePrecision(std::move(ranked), c.ground_truth, options.recall_points);
        c.scores.push_back(s);
      }
      if (kind != "bev") continue;
      std::vector<double> yaw, axis;
      int flipped = 0;
      for (size_t f = 0; f < of.size(); ++f) {
        const FrameMatch& m = matches[f];
        for (size_t k = 0; k < m.order.size(); ++k) {
          if (m.gt_of[k] < 0 || m.iou[k] < options.yaw_iou) continue;
          const double d = std::abs(std::remainder(
              of[f].second[m.order[k]]->yaw - of[f].first[m.gt_of[k]]->yaw, 2 * std::numbers::pi));
          yaw.push_back(d * 180 / std::numbers::pi);
          axis.push_back(std::min(d, std::numbers::pi - d) * 180 / std::numbers::pi);
          flipped += d > std::numbers::pi / 2;
        }
      }
      c.yaw_pairs = static_cast<int>(yaw.size());
      c.yaw_error_median_deg = Median(yaw);
      c.axis_error_median_deg = Median(axis);
      c.flipped_share = yaw.empty() ? 0.0 : static_cast<double>(flipped) / yaw.size();
    }
    report.classes.push_back(std::move(c));
  }
  return report;
}

}  // namespace dspslam::eval
