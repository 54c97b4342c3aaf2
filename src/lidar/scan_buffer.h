#pragma once
// Recent LiDAR scans, chosen by timestamp for a camera frame (DESIGN §2 step 3): the streams are
// asynchronous (LiDAR 10 Hz, camera 25 Hz, independent start times), so the scans whose sweep
// lies near the image time are the ones to use, each point later moved to the image time.
#include <cstdint>
#include <deque>
#include <vector>

#include "lidar/lidar_options.h"
#include "lidar/lidar_scan.h"

namespace dspslam::lidar {

struct ScanBufferOptions {
  int capacity = 4;  ///< scans kept (older ones dropped)
  /// A scan is used when some of its points lie within this time of the image (seconds);
  /// with 0.1 s sweeps the default picks the sweep that covers the image and its neighbour.
  double max_time_gap_s = 0.06;
  int max_scans = 2;  ///< scans merged for one frame (closest in time first)
  /// The same gap for a keyframe's points, the object layer's LiDAR (not its keypoint depth).
  /// With 0.1 s sweeps stamped at their centre, a frame 60–100 ms into its sweep is farther than
  /// max_time_gap_s from the previous sweep, and the next one has not been delivered yet (it
  /// ends later): that frame gets one sweep, half the points. Keyframes every 10 frames at 25 Hz
  /// all share one sweep phase, so a single dropped frame could halve the points of every later
  /// keyframe, and far pedestrians fell below the objects' point minimum. A gap a little over
  /// one sweep period always reaches the previous sweep. Keypoint depth keeps the tighter gap:
  /// an older sweep moved by the motion model changed the trajectory both ways (bench/README.md).
  double keyframe_max_time_gap_s = 0.12;

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

class ScanBuffer {
 public:
  /// `time_offset_s`: t_camera = t_lidar + offset (LidarOptions::time_offset_s).
  ScanBuffer(const ScanBufferOptions& options, double time_offset_s);

  /// Takes a scan (times in the LiDAR clock); scans must arrive in increasing t_ns
  /// (std::invalid_argument otherwise). Calls options.Check() in the constructor.
  void Add(LidarScan scan);
  /// The scans to use for an image at t_image_ns (camera clock), closest first; each point's
  /// absolute camera-clock time is scan.t_ns + offset + point.time_offset. Empty when none is
  /// near enough. Pointers stay valid until the next Add().
  std::vector<const LidarScan*> Select(int64_t t_image_ns) const;
  /// The scans for a keyframe's points: timed sweeps within keyframe_max_time_gap_s. Untimed
  /// scans (instants, e.g. KITTI's, taken with the images) have no sweep phase and keep
  /// max_time_gap_s.
  std::vector<const LidarScan*> SelectForKeyframe(int64_t t_image_ns) const;
  int64_t offset_ns() const { return offset_ns_; }
  int size() const { return static_cast<int>(scans_.size()); }

 private:
  /// Time span of a scan's points in the LiDAR clock, [begin, end] nanoseconds.
  struct Span {
    int64_t begin_ns = 0, end_ns = 0;
  };
  std::vector<const LidarScan*> Select(int64_t t_image_ns, double timed_gap_s) const;

  ScanBufferOptions options_;
  int64_t offset_ns_;
  std::deque<LidarScan> scans_;
  std::deque<Span> spans_;  // one per scan, computed once in Add()
};

}  // namespace dspslam::lidar
