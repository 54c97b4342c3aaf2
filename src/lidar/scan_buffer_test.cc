#include "lidar/scan_buffer.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <vector>

namespace dspslam::lidar {
namespace {

constexpr int64_t kMs = 1'000'000;

/// A 10 Hz sweep starting at t_ns whose points' offsets cover [0, 0.1) s.
LidarScan Sweep(int index, int64_t t_ns, bool timed = true, int n = 50) {
  LidarScan scan;
  scan.index = index;
  scan.t_ns = t_ns;
  for (int k = 0; k < n; ++k) {
    LidarPoint p;
    p.x = 10;
    p.time_offset = timed ? 0.1f * k / n : 0.0f;
    scan.points.push_back(p);
  }
  return scan;
}

TEST(ScanBufferOptions, Check) {
  EXPECT_NO_THROW(ScanBufferOptions().Check());
  ScanBufferOptions o;
  o.capacity = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.max_time_gap_s = -0.1;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.keyframe_max_time_gap_s = std::numeric_limits<double>::infinity();
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.max_scans = 0;
  EXPECT_THROW(ScanBuffer(o, 0.0), std::invalid_argument);
}

TEST(ScanBuffer, AsynchronousTenHertzScansAndTwentyFiveHertzImages) {
  // LiDAR clock starts 12.3 ms after the camera's scan grid; t_camera = t_lidar + 20 ms.
  const double offset_s = 0.020;
  const int64_t lidar_t0 = 12'300'000, offset_ns = 20 * kMs;
  ScanBufferOptions options;
  ScanBuffer buffer(options, offset_s);
  EXPECT_EQ(buffer.offset_ns(), offset_ns);
  std::vector<LidarScan> all;
  for (int k = 0; k < 40; ++k) all.push_back(Sweep(k, lidar_t0 + k * 100 * kMs));

  int next_scan = 0, frames_with_two = 0;
  for (int f = 0; f < 90; ++f) {
    const int64_t t_image = 200 * kMs + f * 40 * kMs;  // 25 Hz
    // A scan arrives when its sweep has ended (camera clock); feed those, like a live stream,
    // plus the one in progress (a player that reads ahead: Select must not care).
    while (next_scan < int(all.size()) && all[next_scan].t_ns + offset_ns <= t_image + 100 * kMs) {
      buffer.Add(all[next_scan++]);
    }
    const auto selected = buffer.Select(t_image);
    // Brute force over every scan ever made: gap to the sweep [start, start + 98 ms].
    struct Expect {
      int64_t gap;
      int index;
    };
    std::vector<Expect> expected;
    for (int k = std::max(0, next_scan - options.capacity); k < next_scan; ++k) {
      const int64_t begin = all[k].t_ns + offset_ns, end = begin + 98 * kMs;
      const int64_t gap = std::max<int64_t>({begin - t_image, t_image - end, 0});
      if (gap <= 60 * kMs) expected.push_back({gap, k});
    }
    std::sort(expected.begin(), expected.end(),
              [](const Expect& a, const Expect& b) { return a.gap < b.gap; });
    if (int(expected.size()) > options.max_scans) expected.resize(options.max_scans);
    ASSERT_EQ(selected.size(), expected.size()) << "frame " << f;
    for (size_t i = 0; i < expected.size(); ++i) {
      EXPECT_EQ(selected[i]->index, expected[i].index) << "frame " << f << " rank " << i;
    }
    // The sweep that covers the image time always comes first.
    ASSERT_FALSE(selected.empty());
    const int64_t first_begin = selected[0]->t_ns + offset_ns;
    EXPECT_LE(first_begin, t_image);
    EXPECT_GE(first_begin + 100 * kMs, t_image);
    frames_with_two += selected.size() == 2;
  }
  // Sweeps are 98 ms long with 2 ms gaps: some neighbour is always within 60 ms of the image.
  EXPECT_EQ(frames_with_two, 90);
  EXPECT_LE(buffer.size(), options.capacity);
}

// A causal stream, as the runner plays one: a sweep is there once it has begun (the one that
// covers the image), the next one not yet. A frame late in its sweep is then more than
// max_time_gap_s from the previous sweep and gets one; the keyframe gap always reaches it.
TEST(ScanBuffer, KeyframeGapGivesTwoSweepsAtEveryPhase) {
  ScanBufferOptions options;
  ScanBuffer buffer(options, 0.0);
  int next_scan = 0, frames_with_one = 0;
  for (int f = 0; f < 50; ++f) {
    const int64_t t_image = 300 * kMs + f * 40 * kMs;  // 25 Hz against 10 Hz sweeps
    for (; next_scan * 100 * kMs <= t_image; ++next_scan) {
      buffer.Add(Sweep(next_scan, next_scan * 100 * kMs));
    }
    const int covering = static_cast<int>(t_image / (100 * kMs));
    const auto tight = buffer.Select(t_image);
    ASSERT_FALSE(tight.empty());
    EXPECT_EQ(tight[0]->index, covering);
    frames_with_one += tight.size() == 1;
    const auto wide = buffer.SelectForKeyframe(t_image);
    ASSERT_EQ(wide.size(), 2u) << "frame " << f;
    EXPECT_EQ(wide[0]->index, covering);
    EXPECT_EQ(wide[1]->index, covering - 1);
  }
  // The frames fall 0, 40, 80, 20 and 60 ms into their sweep. The previous sweep (98 ms long)
  // ended 82 and 62 ms before the last two, beyond the tight 60 ms: 2 frames in 5.
  EXPECT_EQ(frames_with_one, 20);
}

TEST(ScanBuffer, UntimedScansAreInstantsAndOldOnesAreDropped) {
  // KITTI raw: time_offset 0 everywhere; scans at the image times (± 2 ms), 10 Hz.
  ScanBufferOptions options;
  options.capacity = 3;
  ScanBuffer buffer(options, 0.0);
  for (int k = 0; k < 6; ++k) buffer.Add(Sweep(k, k * 100 * kMs + 2 * kMs, false));
  EXPECT_EQ(buffer.size(), 3);
  auto s = buffer.Select(500 * kMs);
  ASSERT_EQ(s.size(), 1u);  // the neighbours are 98 and 102 ms away
  EXPECT_EQ(s[0]->index, 5);
  EXPECT_EQ(buffer.SelectForKeyframe(500 * kMs), s);  // no sweep phase: the same gap
  s = buffer.Select(350 * kMs);  // halfway: 48 and 52 ms, both within 60 ms, nearer first
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0]->index, 3);
  EXPECT_EQ(s[1]->index, 4);
  EXPECT_TRUE(buffer.Select(100 * kMs).empty());  // scan 1 was dropped (capacity 3)
  EXPECT_TRUE(buffer.Select(900 * kMs).empty());  // nothing near
  EXPECT_THROW(buffer.Add(Sweep(9, 502 * kMs)), std::invalid_argument);  // not newer
  // An empty scan is never selected, however near.
  buffer.Add(Sweep(10, 540 * kMs, false, 0));
  s = buffer.Select(530 * kMs);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0]->index, 5);
}

// A point time offset of 1e10 s once overflowed the nanosecond arithmetic (UBSan, issue 21);
// no sweep lasts more than seconds, so such a scan is a broken invariant.
TEST(ScanBuffer, AbsurdPointTimeOffsetsThrow) {
  ScanBuffer buffer({}, 0.0);
  LidarScan scan = Sweep(0, 0);
  scan.points[3].time_offset = 1e10f;
  EXPECT_THROW(buffer.Add(scan), std::invalid_argument);
  scan.points[3].time_offset = -11.0f;
  EXPECT_THROW(buffer.Add(scan), std::invalid_argument);
  EXPECT_EQ(buffer.size(), 0);
  scan.points[3].time_offset = -9.5f;  // odd, but representable: accepted
  buffer.Add(scan);
  EXPECT_EQ(buffer.size(), 1);
}

TEST(ScanBuffer, NegativeOffsetAndMaxScans) {
  ScanBufferOptions options;
  options.max_scans = 1;
  options.max_time_gap_s = 0.2;
  ScanBuffer buffer(options, -0.0305);
  EXPECT_EQ(buffer.offset_ns(), -30'500'000);
  for (int k = 0; k < 4; ++k) buffer.Add(Sweep(k, 1000 * kMs + k * 100 * kMs));
  // Scan 2 sweeps [1169.5, 1268.5] ms in the camera clock.
  const auto s = buffer.Select(1200 * kMs);
  ASSERT_EQ(s.size(), 1u);
  EXPECT_EQ(s[0]->index, 2);
}

}  // namespace
}  // namespace dspslam::lidar
