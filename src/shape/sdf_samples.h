#pragma once
// SDF training and fitting samples of one shape, from a parametric family shape (exact SDF)
// or from a triangle mesh (users' CAD models, possibly not watertight), in the decoder's
// normalised object frame (sdf_decoder.h): centred at the centre of the shape's tight
// axis-aligned box and divided by its half box diagonal, so the shape touches the unit sphere
// at the box corners.
//
// Sample mix (fractions of num_samples; the rest uniform in a ball):
//   fine    surface points + N(0, fine_sigma²) per axis      (DeepSDF: σ 0.0005–0.005)
//   coarse  surface points + N(0, coarse_sigma²) per axis
//   wide    surface points + N(0, wide_sigma²) per axis      (fills the clamp band |sdf| < 0.1)
//   uniform in the ball of radius uniform_radius             (free space around the object)
// Surface points are uniform by area on the shape's surface (a fine marching-cubes mesh of a
// family shape, projected onto the exact zero level; a mesh's own triangles).
//
// Mesh signs: the unsigned distance is exact (closest point on the triangles); the sign is a
// majority vote of ray-parity tests along several fixed directions, which stays right for
// meshes with holes, flipped or inconsistent triangles and duplicated faces as long as most
// directions see a closed surface (a generalised-winding-number test would need consistent
// orientation).
#include <cstdint>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "shape/mesh.h"
#include "shape/shape_family.h"

namespace dspslam::shape {

/// Deterministic random numbers, identical on every platform and standard library:
/// std::mt19937_64 with explicit mappings (UnitUniform; Box–Muller for normals).
class DeterministicRng {
 public:
  explicit DeterministicRng(std::uint64_t seed) : engine_(seed) {}
  std::uint64_t Next() { return engine_(); }
  /// Uniform in [0, 1).
  double Uniform() { return UnitUniform(engine_()); }
  /// Uniform in [lo, hi).
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  /// Uniform integer in [0, n), n ≥ 1.
  int Index(int n);
  /// Standard normal.
  double Normal();

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0.0;
};

/// Seed of the independent stream `index` of `seed` (SplitMix64 of both).
std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t index);

/// Object frame (metres) → normalised object frame: p_norm = (p_obj − center) / scale,
/// sdf_norm = sdf / scale.
struct SdfNormalisation {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  ///< box centre in the object frame
  double scale = 1.0;                                ///< half box diagonal (metres)
  Eigen::Vector3d box = Eigen::Vector3d::Zero();     ///< box dimensions l, w, h (metres)

  /// From a tight axis-aligned box (throws std::invalid_argument for an empty or flat box).
  static SdfNormalisation FromBox(const Eigen::AlignedBox3d& box);
};

/// SDF samples of one shape in its normalised object frame.
struct SdfSamples {
  Eigen::Matrix3Xf points;  ///< normalised object frame
  Eigen::VectorXf sdf;      ///< normalised units, negative inside
  SdfNormalisation normalisation;
  std::string name;  ///< where it came from ("car seed 12", a file name)

  Eigen::Index size() const { return points.cols(); }
};

struct SdfSampleOptions {
  int num_samples = 12000;    ///< samples per shape
  double fine_sigma = 0.003;  ///< normalised units
  double fine_fraction = 0.35;
  double coarse_sigma = 0.01;
  double coarse_fraction = 0.35;
  double wide_sigma = 0.05;
  double wide_fraction = 0.15;
  double uniform_radius = 1.2;  ///< ball of the uniform samples (normalised units)
  int mesh_resolution = 96;     ///< cells along the longest box axis of a family's surface mesh
  int sign_rays = 9;            ///< ray directions voting on a mesh sample's sign (odd)
  /// Throws std::invalid_argument naming the field.
  void Check() const;
};

/// Samples of a family shape (exact SDF). A pure function of the shape, options and seed.
SdfSamples SampleShapeSdf(const ParametricShape& shape, const SdfSampleOptions& options,
                          std::uint64_t seed);

/// Signed distance to a triangle mesh with a robust sign (see the file comment).
class MeshSdf {
 public:
  /// Throws std::invalid_argument for a mesh without triangles or sign_rays < 1.
  explicit MeshSdf(const Mesh& mesh, int sign_rays = 9);
  ~MeshSdf();
  MeshSdf(MeshSdf&&) noexcept;
  MeshSdf& operator=(MeshSdf&&) noexcept;

  /// Signed distance (mesh units, negative inside).
  double Sdf(const Eigen::Vector3d& p) const;
  /// Majority vote of the ray-parity tests.
  bool Inside(const Eigen::Vector3d& p) const;
  double UnsignedDistance(const Eigen::Vector3d& p) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Samples of a mesh (its triangles in the object frame, any units; normalised by its box).
/// Throws std::invalid_argument for a mesh without area.
SdfSamples SampleMeshSdf(const Mesh& mesh, const SdfSampleOptions& options, std::uint64_t seed);

/// `count` points uniformly by area on the mesh with their face normals (unit; zero for
/// degenerate faces); a pure function of the mesh and the seed.
void SampleSurface(const Mesh& mesh, int count, std::uint64_t seed, Eigen::Matrix3Xd* points,
                   Eigen::Matrix3Xd* normals);

}  // namespace dspslam::shape
