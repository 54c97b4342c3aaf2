#include "tracking/moving_boxes.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace dspslam::tracking {

using geometry::SE3;
using geometry::Vec3;

CameraBox::CameraBox(const SE3& T_cam_box, const Vec3& dimensions, double margin)
    : T_box_cam_(T_cam_box.Inverse()), half_(0.5 * dimensions + Vec3::Constant(margin)) {}

bool CameraBox::Holds(const Vec3& p_cam) const {
  const Vec3 p = T_box_cam_ * p_cam;
  return (p.array().abs() <= half_.array()).all();
}

bool CameraBox::HitBy(const Vec3& ray_cam) const {
  // Slab test in the box frame: the ray o + t d, t ≥ 0, against |x_k| ≤ h_k on each axis.
  const Vec3 o = T_box_cam_.translation();
  const Vec3 d = T_box_cam_.rotation() * ray_cam;
  double t_in = 0, t_out = std::numeric_limits<double>::infinity();
  for (int k = 0; k < 3; ++k) {
    if (std::abs(d[k]) < 1e-12) {
      if (std::abs(o[k]) > half_[k]) return false;  // parallel to the slab and outside it
      continue;
    }
    double t1 = (-half_[k] - o[k]) / d[k], t2 = (half_[k] - o[k]) / d[k];
    if (t1 > t2) std::swap(t1, t2);
    t_in = std::max(t_in, t1);
    t_out = std::min(t_out, t2);
    if (t_in > t_out) return false;
  }
  return true;
}

std::vector<CameraBox> PredictBoxes(const std::vector<map::MovingObject>& objects, int frame_index,
                                    int segment, const SE3& T_world_cam, double margin,
                                    int max_age_frames) {
  std::vector<CameraBox> boxes;
  const SE3 T_cam_world = T_world_cam.Inverse();
  for (const map::MovingObject& o : objects) {
    const int age = frame_index - o.last_frame;
    if (o.segment != segment || age < 0 || age > max_age_frames) continue;
    const SE3 T_world_box(o.T_world_obj.rotation(), o.T_world_obj.translation() + age * o.velocity);
    CameraBox box(T_cam_world * T_world_box, o.dimensions, margin);
    if (!box.Holds(Vec3::Zero())) boxes.push_back(box);
  }
  return boxes;
}

}  // namespace dspslam::tracking
