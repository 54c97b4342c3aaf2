#pragma once
// Shape quality metrics: surface sampling, nearest neighbours (k-d tree), point-to-mesh
// distance (triangle BVH), Chamfer distance and F-score.
//
// Conventions (REFERENCE §6 asks to say them):
//  - Chamfer distance is TWO-SIDED and NOT SQUARED: the mean Euclidean distance (metres) from
//    each point of A to its nearest point of B, and from B to A, averaged:
//        CD(A, B) = ( mean_a min_b |a − b| + mean_b min_a |a − b| ) / 2.
//    Between meshes it is computed on `num_samples` points sampled uniformly by area on each.
//  - F-score at threshold τ: precision P = fraction of A (the prediction) within τ of B (the
//    reference), recall R = fraction of B within τ of A, F = 2PR / (P + R) (0 when P + R = 0).
//    Default τ: 1 % of the object size, the largest dimension of the reference's bounding box.
#include <cstdint>
#include <vector>

#include <Eigen/Core>

#include "geometry/types.h"
#include "shape/mesh.h"

namespace dspslam::shape {

using geometry::Vec3;

/// `count` points uniformly distributed by area on the mesh surface; a pure function of the
/// mesh and the seed (std::mt19937_64 with an explicit mapping, identical on every platform).
/// Throws std::invalid_argument when count > 0 and the mesh has no area.
Eigen::Matrix3Xd SamplePointsOnMesh(const Mesh& mesh, int count, std::uint64_t seed);

/// Static k-d tree over 3-D points for nearest-neighbour and radius queries.
class KdTree {
 public:
  struct Neighbor {
    int index = -1;  ///< column of the point given to the constructor; -1 for an empty tree
    double distance = 0.0;
  };

  explicit KdTree(const Eigen::Matrix3Xd& points);

  Neighbor Nearest(const Vec3& query) const;
  /// Columns of all points within `radius` of the query (any order).
  std::vector<int> WithinRadius(const Vec3& query, double radius) const;
  int size() const { return static_cast<int>(order_.size()); }

 private:
  struct Node {
    int begin = 0, end = 0;     ///< range in order_ / points_
    int left = -1, right = -1;  ///< children (-1: leaf)
    int axis = 0;
    double split = 0.0;
  };
  int Build(int begin, int end);
  void NearestIn(int node, const Vec3& q, Neighbor* best, double* best_d2) const;
  void RadiusIn(int node, const Vec3& q, double r2, std::vector<int>* out) const;

  Eigen::Matrix3Xd points_;  ///< points in tree order
  std::vector<int> order_;   ///< tree position -> original column
  std::vector<Node> nodes_;
};

/// Distance of every column of `from` to its nearest point in `to`.
Eigen::VectorXd NearestDistances(const Eigen::Matrix3Xd& from, const KdTree& to);

/// Exact closest points on a triangle mesh (bounding-volume hierarchy over the triangles).
class MeshDistance {
 public:
  struct Closest {
    double distance = 0.0;
    Vec3 point = Vec3::Zero();
    int triangle = -1;
  };

  /// Throws std::invalid_argument for a mesh without triangles.
  explicit MeshDistance(const Mesh& mesh);

  Closest ClosestPoint(const Vec3& query) const;
  double Distance(const Vec3& query) const { return ClosestPoint(query).distance; }

 private:
  struct Node {
    Eigen::AlignedBox3d box;
    int begin = 0, end = 0;
    int left = -1, right = -1;
  };
  int Build(int begin, int end);
  void ClosestIn(int node, const Vec3& q, Closest* best, double* best_d2) const;

  std::vector<Vec3> a_, b_, c_;  ///< triangle corners in tree order
  std::vector<int> order_;       ///< tree position -> triangle index
  std::vector<Vec3> centroid_;
  std::vector<Node> nodes_;
};

/// Closest point to p on triangle (a, b, c).
Vec3 ClosestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c);

struct ChamferResult {
  double a_to_b = 0.0;   ///< mean distance from A to B (metres)
  double b_to_a = 0.0;   ///< mean distance from B to A
  double chamfer = 0.0;  ///< (a_to_b + b_to_a) / 2
};

struct FScoreResult {
  double threshold = 0.0;
  double precision = 0.0;  ///< fraction of A within threshold of B
  double recall = 0.0;     ///< fraction of B within threshold of A
  double fscore = 0.0;
};

struct ShapeComparison {
  ChamferResult chamfer;
  FScoreResult fscore;
};

/// Throws std::invalid_argument when a set is empty (or threshold ≤ 0 for the F-score).
ChamferResult ChamferDistance(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b);
FScoreResult FScore(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b, double threshold);
/// Both from one pair of nearest-neighbour passes.
ShapeComparison ComparePointSets(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b,
                                 double fscore_threshold);

struct ShapeMetricsOptions {
  int num_samples = 30000;        ///< points sampled on each mesh
  std::uint64_t seed = 0;         ///< sampling seed (the same for both meshes)
  double fscore_threshold = 0.0;  ///< metres; 0 = fscore_fraction × reference size
  double fscore_fraction = 0.01;  ///< of the largest dimension of the reference's box
  void Check() const;             ///< throws std::invalid_argument
};

/// Metrics of `predicted` against `reference` (both in the same frame and units).
ShapeComparison CompareMeshes(const Mesh& predicted, const Mesh& reference,
                              const ShapeMetricsOptions& options = {});

}  // namespace dspslam::shape
