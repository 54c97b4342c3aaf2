#pragma once
// KITTI calibration files. All three layouts end in the same numbers: the rectified projection
// P_c = K_c [I | t_c] of camera c (c = 0..3), the rectifying rotation R0_rect of camera 0, and the
// LiDAR-to-camera-0 transform, so that a LiDAR point X lands in image c at
// P_c · R0_rect · T_cam0_velo · X (homogeneous).
//  - KITTI odometry calib.txt:  P0..P3, Tr (R0_rect is identity: Tr already maps to rectified cam
//  0)
//  - KITTI object-style calib.txt (also used for raw drives): P0..P3, R0_rect, Tr_velo_to_cam
//  - KITTI raw calib_cam_to_cam.txt (P_rect_0c, R_rect_00, S_rect_0c) + calib_velo_to_cam.txt (R,
//  T)
#include <array>
#include <filesystem>
#include <optional>
#include <string>

#include "camera/camera_options.h"
#include "geometry/types.h"

namespace dspslam::io {

using Mat34 = Eigen::Matrix<double, 3, 4>;

struct KittiCalib {
  std::array<std::optional<Mat34>, 4>
      P;  ///< rectified projections of cameras 0..3 (absent ones nullopt)
  geometry::Mat3 R0_rect = geometry::Mat3::Identity();
  std::optional<geometry::Mat4> T_cam0_velo;  ///< Tr / Tr_velo_to_cam, unrectified camera 0
  std::array<std::optional<std::array<int, 2>>, 4> image_size;  ///< S_rect_0c (raw pair only)
  std::string source;                                           ///< the file(s) read, for messages
};

/// Reads a KITTI odometry or object-style calib.txt (keys `P0:` ... `Tr:` / `Tr_velo_to_cam:`;
/// other keys such as Tr_imu_to_velo are ignored). InputError "<file>:<line>: ..." for a wrong
/// number count or a value that is not a finite number; "<file>: ..." when no P is present.
KittiCalib ReadKittiCalibTxt(const std::filesystem::path& path);

/// Reads the KITTI raw pair calib_cam_to_cam.txt + calib_velo_to_cam.txt.
KittiCalib ReadKittiRawCalib(const std::filesystem::path& cam_to_cam,
                             const std::filesystem::path& velo_to_cam);

/// Pinhole intrinsics of camera c from P_c (no distortion: the images are rectified).
/// InputError when P_c is absent or not of the form K [I | t] with K = [fx 0 cx; 0 fy cy; 0 0 1].
camera::CameraOptions KittiPinhole(const KittiCalib& calib, int camera, int width, int height);

/// T_camc_velo = [I | t_c] · R0_rect · T_cam0_velo with t_c = K_c⁻¹ P_c[:, 3], exactly as the
/// file's numbers give it (not re-orthonormalised; the files round to 7 digits).
geometry::Mat4 KittiCamFromVelo(const KittiCalib& calib, int camera);

/// t_c = K_c⁻¹ P_c[:, 3]: T_camc_cam0rect = [I | t_c] maps rectified camera 0 into camera c
/// (all rectified cameras share one orientation).
geometry::Vec3 KittiCameraOffset(const KittiCalib& calib, int camera);

}  // namespace dspslam::io
