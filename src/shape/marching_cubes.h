#pragma once
// Zero-level surface extraction from any batched SDF, coarse to fine.
//
// Method: marching tetrahedra on a regular grid. Every grid cell is split into the 6 tetrahedra
// of the Kuhn (Freudenthal) decomposition around its main diagonal, which all cells share, so
// neighbouring cells cut their common faces along the same diagonals: there are no ambiguous
// cases and the output is watertight by construction (unlike table-driven marching cubes, whose
// ambiguous faces need extra care). One vertex per grid edge crossed by the surface (cell edges,
// face diagonals and the body diagonal), shared by every triangle that uses it. Vertices are
// placed by linear interpolation, kept at least `edge_clamp` of the edge away from its ends,
// which rules out degenerate triangles; triangles are oriented counter-clockwise seen from the
// positive (outside) side, decided from the tetrahedron's corner signs, not from floating point.
// "Inside" is sdf < 0; sdf == 0 counts as outside.
//
// Coarse to fine: the grid is first sampled every S cells (S a power of two); a cell of size s
// is refined into 8 cells of size s/2 only when its corners change sign or all |sdf| at its
// corners are ≤ refine_margin × its diagonal — for an SDF whose value never exceeds the
// distance to the surface (exact or conservative), a cell that fails this test cannot contain
// surface, so the result equals the dense one. A final flood step also polygonises any cell
// that shares a sign-changing face with a polygonised one, so SDFs that overestimate distance
// (learned decoders) still give closed meshes. The SDF is called in batches.
#include <cstdint>
#include <functional>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "shape/mesh.h"

namespace dspslam::shape {

/// Batched SDF callable: fills (*sdf)(i) with the signed distance at points.col(i) (resizing
/// *sdf to points.cols()). The form every SDF consumer in this module takes (decoders too).
using BatchSdf = std::function<void(const Eigen::Matrix3Xf& points, Eigen::VectorXf* sdf)>;

struct MarchingCubesOptions {
  int resolution = 64;            ///< cells along the longest box axis (isotropic) or every axis
  bool isotropic = true;          ///< cubic cells; the box grows symmetrically to whole cells
  bool coarse_to_fine = true;     ///< false: evaluate the dense grid
  int coarse_cell_size = 0;       ///< cells per coarse cell, a power of two; 0 = auto (≈ N/8)
  double refine_margin = 1.0;     ///< refine when all |sdf| ≤ margin × cell diagonal (≥ 1 safe
                                  ///< for exact/conservative SDFs; raise for learned decoders)
  bool flood_fill = true;         ///< polygonise neighbours across sign-changing faces
  bool close_at_boundary = true;  ///< treat grid-boundary samples as outside (closed meshes even
                                  ///< when the shape leaves the box)
  float edge_clamp = 1e-3f;       ///< min vertex distance from an edge end, fraction of the edge
  int batch_size = 65536;         ///< max points per SDF call
  bool compute_normals = true;    ///< area-weighted vertex normals from the faces
  void Check() const;             ///< throws std::invalid_argument on bad values
};

struct MarchingCubesStats {
  std::int64_t sdf_evaluations = 0;                 ///< points passed to the SDF
  std::int64_t dense_grid_points = 0;               ///< (nx+1)(ny+1)(nz+1), for comparison
  std::int64_t sdf_calls = 0;                       ///< batches
  std::int64_t cells_polygonised = 0;               ///< fine cells with a sign change
  std::int64_t flood_cells = 0;                     ///< of those, added by the flood step
  Eigen::Vector3i cells = Eigen::Vector3i::Zero();  ///< fine cells per axis
  Eigen::Vector3d cell_size = Eigen::Vector3d::Zero();
  int coarse_cell_size = 1;
  double time_ms = 0.0;
};

/// Mesh of {sdf = 0} inside `box`. The grid covers `box` (grown to whole isotropic cells when
/// options.isotropic). Empty mesh when the surface does not cross the grid.
Mesh MarchingCubes(const BatchSdf& sdf, const Eigen::AlignedBox3d& box,
                   const MarchingCubesOptions& options = {}, MarchingCubesStats* stats = nullptr);

}  // namespace dspslam::shape
