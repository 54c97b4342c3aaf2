#pragma once
// The render term's rays of one object in one view (shape/render_term.h; DSP-SLAM's and the
// paper's mask term): foreground rays through the object's LiDAR points that project into its
// instance mask, with the point's z as the observed depth, and background rays through pixels
// of the mask's box (grown by a margin) that lie outside every mask of the frame — a pixel of
// another instance may be that instance occluding the object, so it says nothing about it.
//
// Masks live in the projection camera's image: the raw pinhole image, or a fisheye camera's
// virtual pinhole after rectification. Rays are in that camera's frame with z = 1, which is the
// real camera's frame too (the virtual pinhole shares the centre and axes).
#include <vector>

#include <opencv2/core/mat.hpp>

#include "camera/camera_model.h"
#include "camera/virtual_pinhole.h"
#include "geometry/types.h"
#include "shape/render_term.h"

namespace dspslam::objects {

struct MaskRayOptions {
  int foreground = 50;      ///< rays through LiDAR points in the mask (evenly chosen; 0: none)
  int background = 50;      ///< rays through box pixels outside every mask (0: none)
  double box_margin = 0.1;  ///< the mask's box grown by this fraction of its size on each side
};

/// points_cam: the object's LiDAR points in the camera frame; mask: CV_8U, non-zero on the
/// object; any_mask: CV_8U of the same size, non-zero on every instance of the frame (the
/// object's included). Empty when the mask is empty.
std::vector<shape::DepthRay> MaskRays(const std::vector<geometry::Vec3>& points_cam,
                                      const cv::Mat& mask, const cv::Mat& any_mask,
                                      const camera::CameraModel& projection,
                                      const MaskRayOptions& options);

/// The same for a mask rectified into a virtual pinhole that may be turned (a fisheye's mask
/// cameras, camera::VirtualPinhole::Turned): points_cam and the rays are in the real camera's
/// frame (z = 1, depth along its z); rays 90° or more from its axis are left out.
std::vector<shape::DepthRay> MaskRays(const std::vector<geometry::Vec3>& points_cam,
                                      const cv::Mat& mask, const cv::Mat& any_mask,
                                      const camera::VirtualPinhole& mask_camera,
                                      const MaskRayOptions& options);

}  // namespace dspslam::objects
