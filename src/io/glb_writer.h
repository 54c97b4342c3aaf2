#pragma once
// One glTF 2.0 binary file (GLB) of the whole map (DESIGN §6): the objects' meshes placed by
// their poses, the camera trajectory, the keyframe centres and the sparse map points, for any
// glTF viewer or a Blender import.
//
// Layout of the file (glTF 2.0, binary container):
//  - 12-byte header: magic "glTF", version 2, total length (little-endian uint32);
//  - a JSON chunk (padded with spaces to 4 bytes), then a BIN chunk (padded with zeros to 4
//    bytes) holding every vertex and index array; the BIN chunk is left out when there is no
//    data (empty scene).
//  - One root node "dspslam_world" carries the rotation from our world frame to glTF's: the
//    SLAM world is the first tracked camera (DESIGN §5: x right, y down, z forward); glTF is
//    y up, and viewers' default camera looks along -z. So the root rotates 180° about x
//    (x → x, y → -y, z → -z; quaternion [1, 0, 0, 0]): a viewer's default view then sees the
//    scene as the first camera did, upright when that camera was level.
//  - Under it, one node per object, named "object_<id>_<class>", whose column-major `matrix`
//    is T_world_obj (left out when it is the identity, glTF's default): the mesh stays in its
//    metric object frame (DESIGN §5: x forward, y left, z up) and the node places it.
//    Triangles (mode 4), one material per class (ClassColour), double-sided, flat-shaded (no
//    normals are written).
//  - "trajectory": the camera centres in the world as a line strip (mode 3; at least 2 centres),
//    "keyframes": the keyframe centres as points (mode 0), "map_points": the map points as
//    points (mode 0). Lines and points use unlit materials (KHR_materials_unlit, optional).
//  - Empty parts are left out (a mesh without vertices or faces, no trajectory, no points);
//    an empty scene is still a valid file with just the root node.
#include <array>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geometry/se3.h"
#include "io/trajectory.h"
#include "map/map_types.h"

namespace dspslam::io {

/// Linear RGBA in [0, 1] (glTF baseColorFactor).
using Rgba = std::array<double, 4>;

/// The palette of the object classes, fixed so that every GLB looks the same:
///   car        (0.85, 0.20, 0.15)  red
///   bus        (0.95, 0.60, 0.10)  orange
///   truck      (0.55, 0.35, 0.20)  brown
///   motorcycle (0.60, 0.25, 0.75)  purple
///   bicycle    (0.15, 0.65, 0.65)  teal
///   pedestrian (0.95, 0.85, 0.15)  yellow
///   other      (0.60, 0.60, 0.60)  grey (any class not listed above)
/// All opaque (alpha 1).
Rgba ClassColour(std::string_view cls);

/// One object mesh: vertices in its object frame (metres), placed in the world by T_world_obj.
struct GlbMesh {
  std::string name;  ///< node and mesh name, e.g. "object_12_car"
  std::string cls;   ///< class; objects of one class and colour share a material
  geometry::SE3 T_world_obj;
  std::vector<Eigen::Vector3f> vertices;  ///< object frame, metres; must be finite
  std::vector<Eigen::Vector3i> faces;     ///< triangles, indices into vertices
  Rgba rgba = ClassColour("other");
};

struct GlbScene {
  std::vector<GlbMesh> meshes;
  std::vector<Eigen::Vector3d> trajectory;        ///< camera centres in the world, in time order
  std::vector<Eigen::Vector3d> keyframe_centres;  ///< world
  std::vector<Eigen::Vector3f> points;            ///< map points, world
};

/// The bytes of the GLB file. Throws std::logic_error (core::Require) when a face index is out
/// of range or a coordinate is not finite.
std::string EncodeGlb(const GlbScene& scene);

/// Writes EncodeGlb(scene) atomically (core::WriteFileAtomically: missing parent folders are
/// created; on failure nothing is left behind and core::InputError names the file).
void WriteGlb(const GlbScene& scene, const std::filesystem::path& path);

/// The scene of a run's map: one mesh per object with a mesh (reconstructed), named
/// "object_<id>_<class>", coloured by ClassColour; an object without a usable mesh (placeholder)
/// but with positive box dimensions becomes its box (l × w × h centred on the object frame's
/// origin), named "object_<id>_<class>_box"; other objects are left out. Camera centres from
/// `camera_poses` (T_world_body), keyframe centres from the keyframes, map points from p_world.
/// Non-finite positions are skipped, so the result always encodes.
GlbScene SceneFromMap(const std::vector<map::MapObject>& objects,
                      const std::vector<map::Keyframe>& keyframes,
                      const std::vector<map::MapPoint>& points, const Trajectory& camera_poses);

}  // namespace dspslam::io
