#pragma once
// The ray-casting scene: Embree (3.x) over the static city mesh and one instance per object
// (its mesh in the object frame, placed by T_world_obj). Objects that move are handled with
// Embree's instance motion blur: SetTime() puts every object at its pose of one instant (camera
// frames), SetInterval() gives each instance its poses at the start and end of a LiDAR sweep
// and rays carry their own time in between (the objects move linearly, so this is exact).
//
// Determinism: the device is created with one build thread (the BVH does not depend on any
// thread count), scenes are robust (watertight). Intersect/Occluded are thread-safe between
// SetTime/SetInterval calls; those must not run concurrently with queries.
#include <cstdint>
#include <memory>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "shape/mesh.h"
#include "sim/world.h"

namespace dspslam::sim {

struct RayHit {
  float t = 0.f;           ///< distance along the (unit) ray
  int object = -1;         ///< object index (into the vector given to the scene), -1: static world
  uint32_t prim = 0;       ///< triangle index in the world mesh or the object mesh
  float u = 0.f, v = 0.f;  ///< barycentric coordinates of the hit in the triangle
};

class RayScene {
 public:
  /// object_meshes[k]: mesh of object k in its object frame.
  RayScene(const StaticMesh& world, const std::vector<const shape::Mesh*>& object_meshes);
  ~RayScene();
  RayScene(const RayScene&) = delete;
  RayScene& operator=(const RayScene&) = delete;

  /// All objects at the given poses (T_world_obj), rays with time 0.
  void SetPoses(const std::vector<geometry::SE3>& T_world_obj);
  /// Poses at the start and end of an interval; rays give time in [0, 1] across it.
  void SetPoses(const std::vector<geometry::SE3>& T_world_obj_start,
                const std::vector<geometry::SE3>& T_world_obj_end);

  /// Nearest hit along org + t dir, t in [t_near, t_far]; dir must be unit length.
  bool Intersect(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float t_near, float t_far,
                 float time, RayHit* hit) const;
  /// True when anything is hit in [t_near, t_far].
  bool Occluded(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float t_near, float t_far,
                float time) const;

  /// Packet of up to 16 rays (coherent primary rays): hits[i].t < 0 for a miss. valid[i] = 0
  /// skips ray i.
  void Intersect16(const float* org_x, const float* org_y, const float* org_z, const float* dir_x,
                   const float* dir_y, const float* dir_z, const int* valid, float t_near,
                   float t_far, float time, RayHit* hits) const;
  void Occluded16(const float* org_x, const float* org_y, const float* org_z, const float* dir_x,
                  const float* dir_y, const float* dir_z, const int* valid, const float* t_near,
                  float t_far, float time, bool* occluded) const;

  int num_objects() const { return static_cast<int>(object_instances_.size()); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<unsigned> object_instances_;  ///< geometry id of each object's instance
};

}  // namespace dspslam::sim
