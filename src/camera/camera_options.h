#pragma once
// What a camera is, as read from a settings file (io parses; camera builds the model).
#include <array>
#include <string>

namespace dspslam::camera {

enum class CameraType { kPinhole, kKannalaBrandt8 };

struct CameraOptions {
  CameraType type = CameraType::kPinhole;  ///< "PinHole" or "KannalaBrandt8" in ORB-SLAM3 files
  int width = 0;                           ///< image width in pixels (Camera.width)
  int height = 0;                          ///< image height in pixels (Camera.height)
  double fps = 10.0;                       ///< nominal frame rate (Camera.fps)
  double fx = 0, fy = 0, cx = 0, cy = 0;   ///< intrinsics in pixels (Camera1.fx ...)
  /// Pinhole: k1 k2 p1 p2 k3 (radial-tangential, all zero = no distortion).
  /// KannalaBrandt8: k1 k2 k3 k4 in the first four entries, the fifth unused.
  std::array<double, 5> distortion{0, 0, 0, 0, 0};
  bool rgb = true;  ///< Camera.RGB: 1 = images are RGB, 0 = BGR (ORB-SLAM3 meaning)

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

std::string ToString(CameraType type);

}  // namespace dspslam::camera
