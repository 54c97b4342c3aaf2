#pragma once
// Initial object pose from a 3D box (DSP-SLAM: a new object starts from its detected box), the
// 180° flip of an object about its up axis, and pose errors for evaluation.
//
// Frames (DESIGN §5): the box frame is the object frame, x forward (length), y left (width),
// z up (height), origin at the box centre, metres. "ref" is the frame the optimiser works in
// (the camera for one view, the world for several). The optimiser's pose is
// T_obj_ref ∈ Sim(3): ref → *normalised* object frame, whose unit is the object's scale s
// (metres), so T_obj_ref.scale() = 1 / s and T_obj_ref.Inverse() = (R_ref_obj, t_ref_obj, s).
#include "geometry/se3.h"
#include "geometry/sim3.h"
#include "geometry/types.h"

namespace dspslam::shape {

using geometry::Vec3;

/// An oriented 3D box of an object.
struct ObjectBox {
  geometry::SE3 T_ref_box;                ///< box (= object) frame → ref
  Vec3 dimensions = Vec3(4.0, 1.8, 1.5);  ///< length, width, height (m)
};

/// Box pose from a centre and a yaw about `up_ref`: the box's z axis is up_ref (normalised),
/// its x axis is `forward0_ref` (projected orthogonally to up) rotated by `yaw` about up, its
/// y axis completes a right-handed frame. Throws std::invalid_argument when forward0 is
/// parallel to up. Example (KITTI-like camera frame, y down): up (0, −1, 0), forward0 (0, 0, 1).
geometry::SE3 BoxPoseFromYaw(const Vec3& center_ref, double yaw, const Vec3& up_ref,
                             const Vec3& forward0_ref);

/// T_obj_ref for a box: rotation and centre from the box, scale s = scale_factor × half the box
/// diagonal (the normalisation of our decoders; sdf_decoder.h). scale_factor > 0.
geometry::Sim3 InitialPoseFromBox(const ObjectBox& box, double scale_factor = 1.0);

/// The same object turned by π about its own z (up) axis: T' = Rz(π) · T_obj_ref.
geometry::Sim3 FlipAboutUp(const geometry::Sim3& T_obj_ref);

/// Metric object pose and scale of an optimiser pose: T_ref_obj (rigid) and s.
geometry::SE3 MetricPose(const geometry::Sim3& T_obj_ref);
double MetricScale(const geometry::Sim3& T_obj_ref);
/// Inverse of the two: T_obj_ref from T_ref_obj and s.
geometry::Sim3 NormalisedPose(const geometry::SE3& T_ref_obj, double scale);

/// Difference between an estimated and a true object pose (both T_ref_obj).
struct PoseError {
  double translation_m = 0.0;  ///< distance between the object centres
  double yaw_rad = 0.0;        ///< |heading difference| about `up`, in [0, π]
  double rotation_rad = 0.0;   ///< full rotation angle of R_true⁻¹ R_est, in [0, π]
};
PoseError ComputePoseError(const geometry::SE3& T_ref_obj_est, const geometry::SE3& T_ref_obj_true,
                           const Vec3& up_ref);

}  // namespace dspslam::shape
