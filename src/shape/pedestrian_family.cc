// Pedestrian in a walking pose, facing +x: feet, shins and thighs (the left leg back by half the
// stride), pelvis, torso, shoulders, arms swinging opposite to the legs, neck, head. Build
// frame: ground at z = 0, x = 0 at the hips, y = 0 on the centre line.
#include <algorithm>
#include <cmath>

#include "shape/shape_family.h"

namespace dspslam::shape {
namespace {

enum PedestrianParam {
  kHeight,
  kShoulderWidth,
  kTorsoDepth,
  kStride,
  kArmSwing,
  kHeadRadius,
  kLegSpacing,
  kBuild,
};

std::vector<ParameterSpec> PedestrianSpecs() {
  return {
      {"height", 1.5, 1.95, 1.72, "m", "sole to the top of the head (box height)"},
      {"shoulder_width", 0.36, 0.50, 0.43, "m", "across the shoulders and upper arms"},
      {"torso_depth", 0.18, 0.28, 0.22, "m", "front to back of the torso"},
      {"stride", 0.0, 0.7, 0.3, "m", "fore-aft distance between the ankles (0: standing)"},
      {"arm_swing", 0.0, 0.5, 0.25, "rad",
       "upper-arm angle from the vertical (left arm forward, right arm back)"},
      {"head_radius", 0.09, 0.12, 0.105, "m", "head size: its radius (the head is 2.2 radii tall)"},
      {"leg_spacing", 0.18, 0.26, 0.21, "m", "lateral distance between the hip joints"},
      {"build", 0.85, 1.15, 1.0, "", "limb thickness scale"},
  };
}

class PedestrianShapeFamily final : public ShapeFamily {
 public:
  PedestrianShapeFamily() : ShapeFamily("pedestrian", PedestrianSpecs()) {}

 protected:
  CsgShape BuildCsg(const ShapeParams& p) const override {
    const double H = p(kHeight);
    const double sw = p(kShoulderWidth);
    const double td = p(kTorsoDepth);
    const double hr = p(kHeadRadius);
    const double ls = p(kLegSpacing);
    const double build = p(kBuild);
    const double stride = p(kStride);
    const double swing = p(kArmSwing);

    const double z_head = H - 1.1 * hr;
    const double z_chin = H - 2.2 * hr;
    const double z_sh = z_chin - 0.06;  // top of the shoulders
    const double z_hip = 0.52 * H;
    const double arm_r = 0.042 * build;
    const double y_arm = 0.5 * sw - arm_r;
    const double r_thigh = 0.06 * build;
    const double r_shin = 0.045 * build;

    CsgShape csg;
    // Head: a short vertical capsule (1.1 hr above and below its centre).
    csg.Union(Capsule{Vec3(0.0, 0.0, z_head - 0.1 * hr), Vec3(0.0, 0.0, z_head + 0.1 * hr), hr});
    csg.Union(Capsule{Vec3(0.0, 0.0, z_sh - 0.03), Vec3(0.0, 0.0, z_chin + 0.04), 0.05 * build});
    // Torso: its sides run along the arm axes, so the hanging arms overlap it (and the pelvis)
    // by half their thickness: no thin gaps between parts.
    const double torso_half_w = y_arm;
    csg.Union(RoundBox{Vec3(0.0, 0.0, 0.5 * (z_sh + z_hip)),
                       Vec3(0.5 * td, torso_half_w, 0.5 * (z_sh - z_hip)),
                       std::min(0.07, 0.5 * td - 0.01)});
    csg.Union(Capsule{Vec3(0.0, -y_arm, z_sh - arm_r), Vec3(0.0, y_arm, z_sh - arm_r), arm_r});
    // Pelvis: as wide as the torso (the hanging arms overlap both alike).
    csg.Union(RoundBox{Vec3(0.0, 0.0, z_hip), Vec3(0.45 * td, torso_half_w, 0.1), 0.06});
    const double r_forearm = 0.036 * build;

    for (const double side : {1.0, -1.0}) {  // +1 left, -1 right
      // Legs: the left foot is behind (x < 0) while the left arm swings forward.
      const double x_foot = -side * 0.5 * stride;
      const double y_foot = side * (0.5 * ls + 0.02);
      const Vec3 hip(0.0, side * 0.5 * ls, z_hip);
      const Vec3 ankle(x_foot, y_foot, 0.085);
      const Vec3 knee = 0.5 * (hip + ankle) + Vec3(0.02, 0.0, 0.0);
      csg.Union(Capsule{hip, knee, r_thigh});
      csg.Union(Capsule{knee, ankle, r_shin});
      csg.Union(RoundBox{Vec3(x_foot + 0.05, y_foot, 0.04), Vec3(0.075 * H, 0.045, 0.04), 0.03});
      // Arms: upper arm at angle side·swing from the vertical, elbow bent 0.25 rad forward; the
      // hanging hand ends above the bottom of the pelvis.
      const double a = side * swing;
      const Vec3 shoulder(0.0, side * y_arm, z_sh - arm_r);
      const Vec3 elbow = shoulder + 0.17 * H * Vec3(std::sin(a), 0.0, -std::cos(a));
      const Vec3 hand = elbow + 0.17 * H * Vec3(std::sin(a + 0.25), 0.0, -std::cos(a + 0.25));
      csg.Union(Capsule{shoulder, elbow, arm_r});
      csg.Union(Capsule{elbow, hand, r_forearm});
    }
    return csg;
  }
};

}  // namespace

const ShapeFamily& PedestrianFamily() {
  static const PedestrianShapeFamily family;
  return family;
}

}  // namespace dspslam::shape
