#pragma once
// Instance-mask rectification from a raw (e.g. fisheye) image into a VirtualPinhole.
//
// The paper's method ("Sensor Modality and Versatility"; REFERENCE §1 "Mask rectification"):
// extract the mask's contour, rectify only the dense contour points with the lens model, and
// redraw the rectified contour as a filled polygon — far cheaper than remapping every pixel.
// MaskRemapper is the pixel-by-pixel reference it is compared with (tests and bench/).
//
// Masks are CV_8U, 0 = background, non-zero = object; results are 0/255 at the virtual size.
#include <opencv2/core.hpp>

#include "camera/virtual_pinhole.h"

namespace dspslam::camera {

/// What to do with a contour point whose bearing the virtual pinhole cannot take (behind or
/// within VirtualPinhole::kMinBearingZ of its image plane, or outside the source's model).
enum class FailedPointPolicy {
  kClamp,  ///< keep its direction, clamp the bearing to z = clamp_bearing_z (far off-image)
  kDrop,   ///< leave the point out of the polygon
};

struct MaskRectificationOptions {
  /// Move contour points from boundary-pixel centres to the true region boundary before
  /// rectifying, and back by the rasteriser's half pixel after (see mask_rectification.cc).
  bool half_pixel_compensation = true;
  FailedPointPolicy failed_points = FailedPointPolicy::kClamp;  ///< see FailedPointPolicy
  /// Bearing z used for clamped points: the smallest z RectifyPoint accepts, so clamped points
  /// lie just beyond their rectified neighbours, far outside the virtual image.
  double clamp_bearing_z = VirtualPinhole::kMinBearingZ;

  /// Throws std::invalid_argument naming the field when a value is out of range.
  void Check() const;
};

/// The contour method. RETR_CCOMP contours (outer borders and holes), CHAIN_APPROX_NONE (every
/// boundary pixel), each point rectified, each outer border filled with 255 with its holes left
/// 0, in an order that keeps islands inside holes. Output: virtual.height() x virtual.width().
/// Contours are searched inside the mask's bounding box only (one cheap scan of the image).
cv::Mat RectifyMaskByContour(const cv::Mat& raw_mask, const VirtualPinhole& virtual_camera,
                             const MaskRectificationOptions& options = {});
/// Same, searching contours only inside roi (e.g. the detection's box, when the mask is known
/// to be zero outside it), and writing into *rectified, which is reallocated only when its size
/// or type differ: a per-frame caller keeps one buffer and pays no allocation.
void RectifyMaskByContour(const cv::Mat& raw_mask, const cv::Rect& roi,
                          const VirtualPinhole& virtual_camera, cv::Mat* rectified,
                          const MaskRectificationOptions& options = {});

/// Pixel-by-pixel reference: every virtual pixel centre is distorted into the raw image once
/// (in the constructor) and looks up the nearest raw pixel in every mask given to Rectify.
class MaskRemapper {
 public:
  explicit MaskRemapper(const VirtualPinhole& virtual_camera);

  /// raw_mask must have the source camera's size; pixels that map outside it become 0.
  cv::Mat Rectify(const cv::Mat& raw_mask) const;
  /// Same, into *rectified (reallocated only when its size or type differ).
  void Rectify(const cv::Mat& raw_mask, cv::Mat* rectified) const;

 private:
  int raw_width_, raw_height_;
  cv::Mat map_;  ///< CV_16SC2: integer raw pixel per virtual pixel, (-1, -1) when none
};

/// MaskRemapper built and used once (what a caller without a cached map pays per mask).
cv::Mat RectifyMaskByRemap(const cv::Mat& raw_mask, const VirtualPinhole& virtual_camera);

/// Intersection over union of two masks of the same size (non-zero = in); 1 when both empty.
double MaskIoU(const cv::Mat& a, const cv::Mat& b);

}  // namespace dspslam::camera
