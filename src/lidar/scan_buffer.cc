#include "lidar/scan_buffer.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <utility>

namespace dspslam::lidar {

void ScanBufferOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("scan buffer: " + what); };
  if (capacity < 1) fail("capacity must be >= 1");
  if (!(max_time_gap_s >= 0) || !std::isfinite(max_time_gap_s)) {
    fail("max_time_gap_s must be finite and >= 0");
  }
  if (!(keyframe_max_time_gap_s >= 0) || !std::isfinite(keyframe_max_time_gap_s)) {
    fail("keyframe_max_time_gap_s must be finite and >= 0");
  }
  if (max_scans < 1) fail("max_scans must be >= 1");
}

ScanBuffer::ScanBuffer(const ScanBufferOptions& options, double time_offset_s) : options_(options) {
  options_.Check();
  if (!std::isfinite(time_offset_s)) {
    throw std::invalid_argument("scan buffer: time_offset_s must be finite");
  }
  offset_ns_ = std::llround(time_offset_s * 1e9);
}

void ScanBuffer::Add(LidarScan scan) {
  if (!scans_.empty() && scan.t_ns <= scans_.back().t_ns) {
    throw std::invalid_argument("ScanBuffer::Add: scan " + std::to_string(scan.index) +
                                " is not newer than the last one (t_ns " +
                                std::to_string(scan.t_ns) +
                                " <= " + std::to_string(scans_.back().t_ns) + ")");
  }
  // The span is what Select compares with the image time; it costs one pass over the points,
  // so it is done once here rather than for every camera frame. KITTI scans have no per-point
  // times (all 0): their span is the single instant t_ns.
  Span span{scan.t_ns, scan.t_ns};
  if (!scan.points.empty()) {
    float lo = scan.points.front().time_offset, hi = lo;
    for (const LidarPoint& p : scan.points) {
      lo = std::min(lo, p.time_offset);
      hi = std::max(hi, p.time_offset);
    }
    if (!(std::abs(lo) <= kMaxTimeOffsetS && std::abs(hi) <= kMaxTimeOffsetS)) {
      throw std::invalid_argument("ScanBuffer::Add: a point time offset of " +
                                  std::to_string(std::abs(lo) > std::abs(hi) ? lo : hi) +
                                  " s is beyond ±10 s (no sweep lasts that long)");
    }
    span.begin_ns = scan.t_ns + std::llround(1e9 * static_cast<double>(lo));
    span.end_ns = scan.t_ns + std::llround(1e9 * static_cast<double>(hi));
  }
  scans_.push_back(std::move(scan));
  spans_.push_back(span);
  while (static_cast<int>(scans_.size()) > options_.capacity) {
    scans_.pop_front();
    spans_.pop_front();
  }
}

std::vector<const LidarScan*> ScanBuffer::Select(int64_t t_image_ns) const {
  return Select(t_image_ns, options_.max_time_gap_s);
}

std::vector<const LidarScan*> ScanBuffer::SelectForKeyframe(int64_t t_image_ns) const {
  return Select(t_image_ns, options_.keyframe_max_time_gap_s);
}

// `timed_gap_s`: the gap for sweeps with per-point times; untimed scans keep max_time_gap_s.
std::vector<const LidarScan*> ScanBuffer::Select(int64_t t_image_ns, double timed_gap_s) const {
  // Gap between the image time and the scan's sweep: 0 when the sweep covers the image,
  // otherwise the distance to its nearer end (camera clock).
  struct Candidate {
    int64_t gap_ns;
    int64_t centre_dist_ns;  // tie-break: a sweep centred nearer the image moves its points less
    const LidarScan* scan;
  };
  const int64_t timed_gap_ns = std::llround(timed_gap_s * 1e9);
  const int64_t untimed_gap_ns = std::llround(options_.max_time_gap_s * 1e9);
  std::vector<Candidate> candidates;
  for (size_t k = 0; k < scans_.size(); ++k) {
    if (scans_[k].points.empty()) continue;  // nothing to give
    const int64_t begin = spans_[k].begin_ns + offset_ns_, end = spans_[k].end_ns + offset_ns_;
    const int64_t gap = t_image_ns < begin ? begin - t_image_ns
                        : t_image_ns > end ? t_image_ns - end
                                           : 0;
    const bool timed = spans_[k].end_ns > spans_[k].begin_ns;
    if (gap > (timed ? timed_gap_ns : untimed_gap_ns)) continue;
    const int64_t centre = begin + (end - begin) / 2;
    candidates.push_back(
        {gap, centre > t_image_ns ? centre - t_image_ns : t_image_ns - centre, &scans_[k]});
  }
  std::sort(candidates.begin(), candidates.end(), [](const Candidate& a, const Candidate& b) {
    return a.gap_ns != b.gap_ns ? a.gap_ns < b.gap_ns : a.centre_dist_ns < b.centre_dist_ns;
  });
  std::vector<const LidarScan*> out;
  for (const Candidate& c : candidates) {
    if (static_cast<int>(out.size()) == options_.max_scans) break;
    out.push_back(c.scan);
  }
  return out;
}

}  // namespace dspslam::lidar
