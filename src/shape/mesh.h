#pragma once
// Triangle meshes and their files: PLY (binary little-endian, binary big-endian and ASCII read;
// binary little-endian or ASCII write) and Wavefront OBJ (read and write).
//
// Convention: triangles are counter-clockwise seen from outside, so the face normal
// (v1 − v0) × (v2 − v0) points outwards. Meshes of shapes are in the object frame (DESIGN §5).
//
// Readers take meshes from anywhere (users' CAD models): polygons are fan-triangulated, faces
// with fewer than 3 vertices and triangles repeating a vertex are dropped, any other problem
// (missing or truncated data, bad numbers, out-of-range indices, non-finite coordinates,
// unsupported format) throws core::InputError naming the file and what was wrong.
#include <cstdint>
#include <filesystem>
#include <vector>

#include <Eigen/Core>

#include "geometry/sim3.h"
#include "geometry/types.h"

namespace dspslam::shape {

using Color = Eigen::Matrix<std::uint8_t, 3, 1>;  ///< RGB, 0–255

struct Mesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3i> triangles;  ///< indices into vertices, counter-clockwise
  std::vector<Eigen::Vector3f> normals;    ///< empty, or one unit normal per vertex
  std::vector<Color> colors;               ///< empty, or one colour per vertex

  int num_vertices() const { return static_cast<int>(vertices.size()); }
  int num_triangles() const { return static_cast<int>(triangles.size()); }
  bool empty() const { return triangles.empty(); }
  /// Vertices as a 3×N matrix (copy).
  Eigen::Matrix3Xf VertexMatrix() const;
};

/// Throws std::logic_error when indices are out of range or normals/colours have the wrong size.
void CheckMesh(const Mesh& mesh);

/// Area-weighted vertex normals from the faces (replaces mesh->normals).
void ComputeVertexNormals(Mesh* mesh);
/// p' = S p for every vertex; normals are rotated.
Mesh TransformMesh(const Mesh& mesh, const geometry::Sim3& S);
/// Axis-aligned box of the vertices (empty box for no vertices).
Eigen::AlignedBox3d MeshBounds(const Mesh& mesh);
double MeshArea(const Mesh& mesh);
/// Signed volume by the divergence theorem (positive for a closed outward-oriented mesh).
double MeshVolume(const Mesh& mesh);

/// Edge and component counts of a mesh.
struct MeshTopology {
  int num_vertices = 0;  ///< vertices referenced by at least one triangle
  int num_edges = 0;     ///< undirected edges
  int num_triangles = 0;
  int boundary_edges = 0;        ///< edges of one triangle
  int non_manifold_edges = 0;    ///< edges of three or more triangles
  int inconsistent_edges = 0;    ///< two-triangle edges traversed in the same direction by both
  int degenerate_triangles = 0;  ///< repeated index or zero area
  int components = 0;            ///< connected components (through shared vertices)
  int euler_characteristic = 0;  ///< V − E + F
  /// Closed 2-manifold, consistently oriented, without degenerate triangles.
  bool watertight() const {
    return num_triangles > 0 && boundary_edges == 0 && non_manifold_edges == 0 &&
           inconsistent_edges == 0 && degenerate_triangles == 0;
  }
};
MeshTopology AnalyzeTopology(const Mesh& mesh);

/// PLY with x, y, z as float, then nx ny nz (float) and red green blue (uchar) when present;
/// faces as `list uchar int vertex_indices`. Through core::WriteFileAtomically.
void WritePly(const Mesh& mesh, const std::filesystem::path& path, bool binary = true);
/// Reads ASCII, binary_little_endian and binary_big_endian PLY 1.0. Vertex properties x, y, z
/// (any numeric type) are required; nx/ny/nz and red/green/blue (integer 0–255 or float 0–1)
/// are read when all three are present; other properties and elements are skipped. Faces come
/// from the list property `vertex_indices` (or `vertex_index`).
Mesh ReadPly(const std::filesystem::path& path);

/// OBJ: `v x y z [r g b]` (colours as 0–1 when present), `vn` when normals are present, `f`
/// with 1-based indices (`f a//a ...` with normals).
void WriteObj(const Mesh& mesh, const std::filesystem::path& path);
/// Reads `v` (optional trailing r g b colours in 0–1 when every vertex has them) and `f` lines
/// (`i`, `i/t`, `i/t/n`, `i//n`, negative = relative); other statements (vn, vt, o, g, s, usemtl,
/// mtllib, l, p, ...) are ignored, so normals are not read.
Mesh ReadObj(const std::filesystem::path& path);

/// ReadPly or ReadObj by the extension (.ply / .obj, case-insensitive); InputError otherwise.
Mesh ReadMesh(const std::filesystem::path& path);
/// WritePly (binary) or WriteObj by the extension; InputError for any other extension.
void WriteMesh(const Mesh& mesh, const std::filesystem::path& path);

}  // namespace dspslam::shape
