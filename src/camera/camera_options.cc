#include "camera/camera_options.h"

#include <cmath>
#include <stdexcept>

namespace dspslam::camera {

void CameraOptions::Check() const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("camera: " + what); };
  if (width <= 0 || height <= 0) fail("width and height must be > 0");
  if (!(fx > 0) || !(fy > 0)) fail("fx and fy must be > 0");
  if (!std::isfinite(cx) || !std::isfinite(cy)) fail("cx and cy must be finite");
  if (!(fps > 0)) fail("fps must be > 0");
  for (double d : distortion) {
    if (!std::isfinite(d)) fail("distortion coefficients must be finite");
  }
}

std::string ToString(CameraType type) {
  return type == CameraType::kPinhole ? "PinHole" : "KannalaBrandt8";
}

}  // namespace dspslam::camera
