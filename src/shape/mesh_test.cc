#include "shape/mesh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <string>

#include "core/error.h"
#include "testing/test_support.h"

namespace dspslam::shape {
namespace {

namespace fs = std::filesystem;
using geometry::Vec3;

/// Unit cube [0, 1]³, 12 outward counter-clockwise triangles.
Mesh UnitCube() {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back(static_cast<float>(i & 1), static_cast<float>((i >> 1) & 1),
                            static_cast<float>((i >> 2) & 1));
  }
  // Faces as quads (outward, counter-clockwise), split in two.
  const int quads[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& q : quads) {
    m.triangles.emplace_back(q[0], q[1], q[2]);
    m.triangles.emplace_back(q[0], q[2], q[3]);
  }
  return m;
}

Mesh DecoratedCube() {
  Mesh m = UnitCube();
  ComputeVertexNormals(&m);
  for (int i = 0; i < m.num_vertices(); ++i) {
    m.colors.emplace_back(static_cast<std::uint8_t>(30 * i), static_cast<std::uint8_t>(255 - i),
                          static_cast<std::uint8_t>(7 * i));
  }
  // Non-representable decimals to check exact float round trips.
  m.vertices[3] = Eigen::Vector3f(0.1f, -1.0f / 3.0f, 1e-7f);
  m.vertices[5] = Eigen::Vector3f(12345.678f, 3.14159265f, -2.5e-3f);
  return m;
}

void WriteText(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

std::string ReadText(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

/// Runs `f`, expects an InputError whose message contains every needle.
template <typename F>
void ExpectInputError(F f, std::initializer_list<std::string> needles) {
  try {
    f();
    ADD_FAILURE() << "expected InputError";
  } catch (const core::InputError& e) {
    const std::string msg = e.what();
    for (const std::string& n : needles) {
      EXPECT_NE(msg.find(n), std::string::npos) << "'" << n << "' not in: " << msg;
    }
  }
}

TEST(Mesh, CubeTopologyVolumeArea) {
  const Mesh cube = UnitCube();
  const MeshTopology t = AnalyzeTopology(cube);
  EXPECT_TRUE(t.watertight());
  EXPECT_EQ(t.num_vertices, 8);
  EXPECT_EQ(t.num_edges, 18);
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_EQ(t.components, 1);
  EXPECT_NEAR(MeshVolume(cube), 1.0, 1e-12);
  EXPECT_NEAR(MeshArea(cube), 6.0, 1e-12);

  Mesh open = cube;
  open.triangles.pop_back();
  const MeshTopology to = AnalyzeTopology(open);
  EXPECT_EQ(to.boundary_edges, 3);
  EXPECT_FALSE(to.watertight());

  Mesh flipped = cube;
  std::swap(flipped.triangles[0][1], flipped.triangles[0][2]);
  EXPECT_EQ(AnalyzeTopology(flipped).inconsistent_edges, 3);

  Mesh degenerate = cube;
  degenerate.triangles.emplace_back(0, 0, 1);
  EXPECT_EQ(AnalyzeTopology(degenerate).degenerate_triangles, 1);

  Mesh two = cube;
  for (const Eigen::Vector3f& v : cube.vertices)
    two.vertices.push_back(v + Eigen::Vector3f(3, 0, 0));
  for (const Eigen::Vector3i& tri : cube.triangles) two.triangles.push_back(tri.array() + 8);
  EXPECT_EQ(AnalyzeTopology(two).components, 2);
  EXPECT_EQ(AnalyzeTopology(two).euler_characteristic, 4);
}

TEST(Mesh, NormalsTransformBounds) {
  Mesh cube = UnitCube();
  ComputeVertexNormals(&cube);
  ASSERT_EQ(cube.normals.size(), 8u);
  // Corner 7 = (1, 1, 1): the normal points along (1, 1, 1).
  EXPECT_GT(cube.normals[7].dot(Eigen::Vector3f(1, 1, 1).normalized()), 0.9f);
  EXPECT_NEAR(cube.normals[7].norm(), 1.0f, 1e-6f);

  const geometry::Sim3 S(Eigen::AngleAxisd(0.5, Vec3(0, 0, 1)).toRotationMatrix(), Vec3(1, 2, 3),
                         2.0);
  const Mesh moved = TransformMesh(cube, S);
  EXPECT_NEAR(MeshVolume(moved), 8.0, 1e-5);
  EXPECT_LT((moved.vertices[0].cast<double>() - Vec3(1, 2, 3)).norm(), 1e-6);
  EXPECT_NEAR(moved.normals[7].norm(), 1.0f, 1e-6f);
  const Eigen::AlignedBox3d b = MeshBounds(cube);
  EXPECT_EQ(b.min(), Vec3(0, 0, 0));
  EXPECT_EQ(b.max(), Vec3(1, 1, 1));
  EXPECT_TRUE(MeshBounds(Mesh{}).isEmpty());
}

TEST(Mesh, PlyRoundTripBinaryAndAscii) {
  testing::TempDir dir;
  const Mesh m = DecoratedCube();
  for (const bool binary : {true, false}) {
    const fs::path path = dir / (binary ? "sub/cube_bin.ply" : "cube_ascii.ply");
    WritePly(m, path, binary);
    const Mesh r = ReadPly(path);
    ASSERT_EQ(r.vertices.size(), m.vertices.size());
    ASSERT_EQ(r.triangles.size(), m.triangles.size());
    ASSERT_EQ(r.normals.size(), m.normals.size());
    ASSERT_EQ(r.colors.size(), m.colors.size());
    for (std::size_t i = 0; i < m.vertices.size(); ++i) {
      EXPECT_EQ(r.vertices[i], m.vertices[i]) << "binary " << binary << " vertex " << i;
      EXPECT_EQ(r.normals[i], m.normals[i]);
      EXPECT_EQ(r.colors[i], m.colors[i]);
    }
    for (std::size_t i = 0; i < m.triangles.size(); ++i) EXPECT_EQ(r.triangles[i], m.triangles[i]);
    EXPECT_EQ(ReadMesh(path).triangles.size(), m.triangles.size());
  }
  // A plain mesh writes no optional properties.
  WritePly(UnitCube(), dir / "plain.ply", false);
  const std::string text = ReadText(dir / "plain.ply");
  EXPECT_EQ(text.find("nx"), std::string::npos);
  EXPECT_EQ(text.find("red"), std::string::npos);
  const Mesh plain = ReadPly(dir / "plain.ply");
  EXPECT_TRUE(plain.normals.empty());
  EXPECT_TRUE(plain.colors.empty());
}

TEST(Mesh, ObjRoundTrip) {
  testing::TempDir dir;
  const Mesh m = DecoratedCube();
  WriteObj(m, dir / "cube.obj");
  const Mesh r = ReadObj(dir / "cube.obj");
  ASSERT_EQ(r.vertices.size(), m.vertices.size());
  ASSERT_EQ(r.triangles.size(), m.triangles.size());
  ASSERT_EQ(r.colors.size(), m.colors.size());
  EXPECT_TRUE(r.normals.empty());  // OBJ normals are per corner; not read
  for (std::size_t i = 0; i < m.vertices.size(); ++i) {
    EXPECT_EQ(r.vertices[i], m.vertices[i]);
    EXPECT_EQ(r.colors[i], m.colors[i]);
  }
  for (std::size_t i = 0; i < m.triangles.size(); ++i) EXPECT_EQ(r.triangles[i], m.triangles[i]);
  WriteMesh(UnitCube(), dir / "plain.OBJ");
  EXPECT_EQ(ReadMesh(dir / "plain.OBJ").num_triangles(), 12);
  ExpectInputError([&] { WriteMesh(UnitCube(), dir / "cube.stl"); }, {"cube.stl", "unknown"});
}

TEST(Mesh, ObjPolygonsNegativeIndicesAndExtras) {
  testing::TempDir dir;
  WriteText(dir / "quad.obj",
            "# comment\r\n"
            "mtllib x.mtl\n"
            "o thing\n"
            "v 0 0 0\n"
            "v 1 0 0\n"
            "v 1 1 0\n"
            "v 0 1 0 1.0\n"
            "vt 0 0\n"
            "vn 0 0 1\n"
            "g group\n"
            "usemtl m\n"
            "s off\n"
            "f 1/1/1 2/1/1 3/1/1 4/1/1\n"  // quad -> 2 triangles
            "f -4//1 -2//1 -1//1\n"        // relative
            "f 1 1 2\n"                    // degenerate: dropped
            "l 1 2\n");
  const Mesh m = ReadObj(dir / "quad.obj");
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_triangles(), 3);
  EXPECT_EQ(m.triangles[0], Eigen::Vector3i(0, 1, 2));
  EXPECT_EQ(m.triangles[1], Eigen::Vector3i(0, 2, 3));
  EXPECT_EQ(m.triangles[2], Eigen::Vector3i(0, 2, 3));
  EXPECT_TRUE(m.colors.empty());
}

TEST(Mesh, ObjErrorsNameFileAndLine) {
  testing::TempDir dir;
  WriteText(dir / "bad1.obj", "v 0 0 0\nv 1 0 zero\n");
  ExpectInputError([&] { ReadObj(dir / "bad1.obj"); }, {"bad1.obj:2", "zero"});
  WriteText(dir / "bad2.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 7\n");
  ExpectInputError([&] { ReadObj(dir / "bad2.obj"); }, {"bad2.obj:4", "7"});
  WriteText(dir / "bad3.obj", "v 0 0 0\nf -3 1 1\n");
  ExpectInputError([&] { ReadObj(dir / "bad3.obj"); }, {"bad3.obj:2"});
  WriteText(dir / "bad4.obj", "v 0 0\n");
  ExpectInputError([&] { ReadObj(dir / "bad4.obj"); }, {"bad4.obj:1"});
  WriteText(dir / "bad5.obj", "v 0 0 nan\n");
  ExpectInputError([&] { ReadObj(dir / "bad5.obj"); }, {"bad5.obj:1", "non-finite"});
  ExpectInputError([&] { ReadObj(dir / "missing.obj"); }, {"missing.obj"});
}

TEST(Mesh, PlyTruncatedAndMalformed) {
  testing::TempDir dir;
  Mesh m = DecoratedCube();
  WritePly(m, dir / "good.ply", true);
  const std::string good = ReadText(dir / "good.ply");
  // Truncated binary: cut in the middle of the faces and in the middle of the vertices.
  for (const std::size_t keep : {good.size() - 7, good.size() / 2, good.find("end_header") + 20}) {
    WriteText(dir / "cut.ply", good.substr(0, keep));
    ExpectInputError([&] { ReadPly(dir / "cut.ply"); }, {"cut.ply", "truncated"});
  }
  // Header cut before end_header.
  WriteText(dir / "nohead.ply", good.substr(0, 40));
  ExpectInputError([&] { ReadPly(dir / "nohead.ply"); }, {"nohead.ply", "end_header"});
  // Truncated ASCII.
  WritePly(m, dir / "good_ascii.ply", false);
  const std::string ascii = ReadText(dir / "good_ascii.ply");
  WriteText(dir / "cut_ascii.ply", ascii.substr(0, ascii.size() - 10));
  ExpectInputError([&] { ReadPly(dir / "cut_ascii.ply"); }, {"cut_ascii.ply", "face"});
  // Not a PLY.
  WriteText(dir / "notply.ply", "solid cube\n");
  ExpectInputError([&] { ReadPly(dir / "notply.ply"); }, {"notply.ply", "not a PLY"});
  // Unknown format and property type.
  WriteText(dir / "fmt.ply", "ply\nformat binary_middle_endian 1.0\nend_header\n");
  ExpectInputError([&] { ReadPly(dir / "fmt.ply"); }, {"fmt.ply", "line 2", "format"});
  WriteText(dir / "type.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float128 x\nend_header\n0\n");
  ExpectInputError([&] { ReadPly(dir / "type.ply"); }, {"type.ply", "line 4"});
  // Missing coordinates.
  WriteText(dir / "noxyz.ply",
            "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
            "end_header\n0 0\n");
  ExpectInputError([&] { ReadPly(dir / "noxyz.ply"); }, {"noxyz.ply", "x, y, z"});
  // Index out of range, bad number.
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  WriteText(dir / "range.ply", head + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n");
  ExpectInputError([&] { ReadPly(dir / "range.ply"); }, {"range.ply", "out of range"});
  WriteText(dir / "num.ply", head + "0 0 0\n1 x 0\n0 1 0\n3 0 1 2\n");
  ExpectInputError([&] { ReadPly(dir / "num.ply"); }, {"num.ply:11", "'x'", "vertex"});
  // A header claiming far more data than the file holds fails before allocating it.
  WriteText(dir / "huge.ply",
            "ply\nformat binary_little_endian 1.0\nelement vertex 2000000000\nproperty float x\n"
            "property float y\nproperty float z\nend_header\n\x01\x02");
  ExpectInputError([&] { ReadPly(dir / "huge.ply"); }, {"huge.ply", "truncated"});
}

TEST(Mesh, PlyOtherLayouts) {
  testing::TempDir dir;
  // ASCII with double coordinates, extra properties, a list on the vertex, float colours, an
  // extra element, polygons and CRLF line ends.
  WriteText(dir / "odd.ply",
            "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info x\r\n"
            "element vertex 4\r\nproperty double x\r\nproperty double y\r\nproperty double z\r\n"
            "property int flags\r\nproperty list uchar float extra\r\n"
            "property float red\r\nproperty float green\r\nproperty float blue\r\n"
            "element face 2\r\nproperty uchar kind\r\nproperty list uchar uint vertex_index\r\n"
            "element camera 1\r\nproperty float fov\r\nend_header\r\n"
            "0 0 0 5 2 0.5 0.5 1 0 0\r\n1 0 0 5 0 0 1 0\r\n1 1 0 5 1 9 0 0 1\r\n"
            "0 1 0 5 0 0.5 0.5 0.5\r\n"
            "7 4 0 1 2 3\r\n7 2 0 1\r\n60\r\n");
  const Mesh m = ReadPly(dir / "odd.ply");
  ASSERT_EQ(m.num_vertices(), 4);
  ASSERT_EQ(m.num_triangles(), 2);  // the quad fans into two, the 2-gon is dropped
  EXPECT_EQ(m.triangles[1], Eigen::Vector3i(0, 2, 3));
  ASSERT_EQ(m.colors.size(), 4u);
  EXPECT_EQ(m.colors[0], Color(255, 0, 0));
  EXPECT_EQ(m.colors[3], Color(128, 128, 128));

  // Binary big-endian written by hand: 3 vertices (float), one face (uchar count, int indices).
  std::string be =
      "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\n"
      "property float y\nproperty float z\nelement face 1\n"
      "property list uchar int vertex_indices\nend_header\n";
  auto put_float = [&be](float f) {
    std::uint32_t u;
    std::memcpy(&u, &f, 4);
    for (int s = 24; s >= 0; s -= 8) be.push_back(static_cast<char>((u >> s) & 0xff));
  };
  auto put_int = [&be](std::int32_t i) {
    const auto u = static_cast<std::uint32_t>(i);
    for (int s = 24; s >= 0; s -= 8) be.push_back(static_cast<char>((u >> s) & 0xff));
  };
  const float xyz[9] = {0, 0, 0, 1.5f, 0, 0, 0, -2.25f, 0};
  for (float f : xyz) put_float(f);
  be.push_back(3);
  put_int(0);
  put_int(1);
  put_int(2);
  WriteText(dir / "be.ply", be);
  const Mesh b = ReadPly(dir / "be.ply");
  ASSERT_EQ(b.num_vertices(), 3);
  EXPECT_EQ(b.vertices[1], Eigen::Vector3f(1.5f, 0, 0));
  EXPECT_EQ(b.vertices[2], Eigen::Vector3f(0, -2.25f, 0));
  ASSERT_EQ(b.num_triangles(), 1);
  EXPECT_EQ(b.triangles[0], Eigen::Vector3i(0, 1, 2));
}

TEST(Mesh, CheckMeshRejectsBadIndices) {
  Mesh m = UnitCube();
  EXPECT_NO_THROW(CheckMesh(m));
  m.triangles.emplace_back(0, 1, 8);
  EXPECT_THROW(CheckMesh(m), std::logic_error);
  Mesh n = UnitCube();
  n.normals.resize(3);
  EXPECT_THROW(CheckMesh(n), std::logic_error);
}

}  // namespace
}  // namespace dspslam::shape
