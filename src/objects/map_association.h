#pragma once
// Class-aware map association (paper, "Class-Aware Map Association"; Alg. 1 lines 4–13): which
// object candidate of a keyframe (a matched or unmatched 3D detection, already in the world
// frame) is a new observation of which map object, and which candidates become new objects.
//
// First pass (Alg. 1 lines 5–10): each *tracked* map object m of class c takes its nearest
// unassociated candidate of class c in the ground plane if the distance is below the class's
// radius — r_c = sqrt(l_c² + w_c²) (kClassRadius) or one radius for every class (kFixedRadius,
// DSP-SLAM's 5 m, for the ablation). The pairs are taken closest first over all tracked objects,
// not object by object: visited in a fixed order, an object whose own detection was missed took
// its neighbour's candidate (pedestrians 0.8 m apart on the fisheye preset), and the neighbour
// then made a duplicate.
// Second pass (paper: "a second global association against all map objects before creating a
// new instance"; objects seen again after a tracking loss or a loop): the remaining candidates
// against every map object not associated yet, tracked or not, closest same-class pairs first
// (globally, so the result does not depend on the order), with the same radius.
// The rest (Alg. 1 lines 11–13) become new objects if they have enough LiDAR points.
//
// Point counts (REFERENCE §5, DSP-SLAM): a candidate with fewer than min_points_associate points
// is dropped; one with fewer than min_points_create may update an object but not create one.
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/types.h"

namespace dspslam::objects {

class ClassRegistry;

/// What the association needs of a map object.
struct MapObjectState {
  std::uint64_t id = 0;
  std::string cls;
  geometry::Vec3 position = geometry::Vec3::Zero();  ///< object centre, world frame (m)
  /// In the set the first pass visits (the paper's "currently tracked objects", e.g. seen in a
  /// recent keyframe); false for objects from before a tracking loss or elsewhere in the map,
  /// which only the second pass can find.
  bool tracked = true;
  /// When both are > 0, the object takes only candidates whose ground-plane offset in its own
  /// frame (x forward, y left; DESIGN §5) is within ±gate_half_extents, instead of its class's
  /// radius: the front end sets it for an object known to be still in place (its box holds
  /// LiDAR points), where a neighbour parked end to end or side by side is one length or one
  /// width away while its own box centre may slide along its length.
  geometry::Vec2 gate_half_extents = geometry::Vec2::Zero();
  geometry::Mat3 R_world_obj = geometry::Mat3::Identity();  ///< its orientation (for the gate)
};

/// An object candidate of one keyframe.
struct ObjectCandidate {
  std::string cls;
  geometry::Vec3 position = geometry::Vec3::Zero();  ///< box centre, world frame (m)
  int num_points = 0;                                ///< LiDAR points of the object
};

/// One association.
struct ObjectAssociation {
  std::uint64_t object_id = 0;
  int candidate = -1;     ///< index into the candidates
  double distance = 0.0;  ///< ground-plane distance (m)
  int pass = 1;           ///< 1: first pass (tracked objects), 2: second, global pass
};

struct AssociationResult {
  std::vector<ObjectAssociation> associations;  ///< first-pass ones first, in their order
  std::vector<int> new_objects;                 ///< candidates that become new objects, increasing
  std::vector<int> dropped;                     ///< too few points or an unknown class, increasing
};

/// Distance of a and b in the ground plane: the norm of a − b without its component along `up`
/// (which need not be unit).
double GroundPlaneDistance(const geometry::Vec3& a, const geometry::Vec3& b,
                           const geometry::Vec3& up);

/// The association of one keyframe's candidates with the map. Radii, point counts and whether
/// the second pass runs come from the registry's options. up_world: the world's up direction
/// (default: −y, the first camera's up for a level camera, DESIGN §5).
AssociationResult AssociateWithMap(const std::vector<MapObjectState>& objects,
                                   const std::vector<ObjectCandidate>& candidates,
                                   const ClassRegistry& registry,
                                   const geometry::Vec3& up_world = geometry::Vec3(0, -1, 0));

}  // namespace dspslam::objects
