// GLB of the map: the written bytes are parsed back here (header, chunks, alignment, JSON,
// accessor ranges, POSITION min/max, exact round trip of vertices, faces and node matrices),
// for a scene with two objects, a trajectory and points, for an empty scene, and for failures.
#include "io/glb_writer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/files.h"
#include "testing/test_support.h"

namespace dspslam::io {
namespace {

using geometry::SE3;
using geometry::Vec3;
using Json = nlohmann::json;

uint32_t U32At(const std::string& s, size_t offset) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= uint32_t(static_cast<unsigned char>(s[offset + i])) << (8 * i);
  return v;
}

float F32At(const std::string& s, size_t offset) {
  const uint32_t bits = U32At(s, offset);
  float f = 0;
  std::memcpy(&f, &bits, sizeof(f));
  return f;
}

/// A GLB file taken apart; `ok` is false (with test failures added) when its structure is wrong.
struct Glb {
  bool ok = false;
  Json json;
  std::string bin;  ///< BIN chunk data (with its padding); empty when there is no BIN chunk
};

Glb ParseGlb(const std::string& bytes) {
  Glb g;
  if (bytes.size() < 20) {
    ADD_FAILURE() << "file of " << bytes.size() << " bytes is too short";
    return g;
  }
  EXPECT_EQ(bytes.substr(0, 4), "glTF");
  EXPECT_EQ(U32At(bytes, 4), 2u) << "version";
  EXPECT_EQ(U32At(bytes, 8), bytes.size()) << "total length in the header";
  EXPECT_EQ(bytes.size() % 4, 0u);
  size_t at = 12;
  int chunk = 0;
  bool have_json = false;
  while (at < bytes.size()) {
    if (at + 8 > bytes.size()) {
      ADD_FAILURE() << "truncated chunk header at " << at;
      return g;
    }
    const uint32_t length = U32At(bytes, at);
    const std::string type = bytes.substr(at + 4, 4);
    EXPECT_EQ(length % 4, 0u) << "chunk " << chunk << " length";
    if (at + 8 + length > bytes.size()) {
      ADD_FAILURE() << "chunk " << chunk << " runs past the end";
      return g;
    }
    const std::string data = bytes.substr(at + 8, length);
    if (chunk == 0) {
      EXPECT_EQ(type, std::string("JSON", 4));
      // Padding of the JSON chunk is spaces (trailing whitespace is valid JSON).
      const size_t end = data.find_last_not_of(' ');
      EXPECT_LT(data.size() - (end + 1), 4u) << "more padding than needed";
      g.json = Json::parse(data);  // throws (fails the test) on invalid JSON
      have_json = true;
    } else if (chunk == 1) {
      EXPECT_EQ(type, std::string("BIN\0", 4));
      g.bin = data;
    } else {
      ADD_FAILURE() << "unexpected chunk " << chunk;
    }
    at += 8 + length;
    ++chunk;
  }
  EXPECT_TRUE(have_json);
  g.ok = have_json && !::testing::Test::HasFailure();
  return g;
}

/// Every accessor inside its bufferView, every view inside the buffer, offsets 4-aligned.
void ExpectRangesValid(const Glb& g) {
  const Json& j = g.json;
  if (!j.contains("accessors")) {
    EXPECT_FALSE(j.contains("bufferViews"));
    EXPECT_FALSE(j.contains("buffers"));
    EXPECT_TRUE(g.bin.empty());
    return;
  }
  ASSERT_EQ(j["buffers"].size(), 1u);
  const size_t buffer_length = j["buffers"][0]["byteLength"];
  EXPECT_FALSE(j["buffers"][0].contains("uri")) << "GLB-stored buffer has no uri";
  EXPECT_LE(buffer_length, g.bin.size());
  EXPECT_LT(g.bin.size() - buffer_length, 4u);
  for (const Json& v : j["bufferViews"]) {
    EXPECT_EQ(v["buffer"], 0);
    const size_t offset = v.value("byteOffset", 0);
    EXPECT_EQ(offset % 4, 0u);
    EXPECT_LE(offset + size_t(v["byteLength"]), buffer_length);
  }
  std::set<int> views_used;
  for (const Json& a : j["accessors"]) {
    const int view = a["bufferView"];
    ASSERT_LT(view, int(j["bufferViews"].size()));
    views_used.insert(view);
    const int component = a["componentType"];
    EXPECT_TRUE(component == 5126 || component == 5125) << component;
    const size_t components = a["type"] == "VEC3" ? 3 : 1;
    EXPECT_TRUE(a["type"] == "VEC3" || a["type"] == "SCALAR");
    const size_t count = a["count"];
    EXPECT_GE(count, 1u);
    const size_t need = a.value("byteOffset", 0) + count * components * 4;
    EXPECT_LE(need, size_t(j["bufferViews"][view]["byteLength"]));
  }
  EXPECT_EQ(views_used.size(), j["bufferViews"].size()) << "unused bufferView";
}

std::vector<Eigen::Vector3f> ReadVec3(const Glb& g, int accessor) {
  const Json& a = g.json["accessors"][accessor];
  const Json& v = g.json["bufferViews"][int(a["bufferView"])];
  EXPECT_EQ(a["componentType"], 5126);
  EXPECT_EQ(a["type"], "VEC3");
  const size_t base = size_t(v.value("byteOffset", 0)) + size_t(a.value("byteOffset", 0));
  std::vector<Eigen::Vector3f> out(a["count"].get<size_t>());
  for (size_t i = 0; i < out.size(); ++i) {
    for (int k = 0; k < 3; ++k) out[i][k] = F32At(g.bin, base + (3 * i + k) * 4);
  }
  return out;
}

std::vector<uint32_t> ReadU32(const Glb& g, int accessor) {
  const Json& a = g.json["accessors"][accessor];
  const Json& v = g.json["bufferViews"][int(a["bufferView"])];
  EXPECT_EQ(a["componentType"], 5125);
  EXPECT_EQ(a["type"], "SCALAR");
  const size_t base = size_t(v.value("byteOffset", 0)) + size_t(a.value("byteOffset", 0));
  std::vector<uint32_t> out(a["count"].get<size_t>());
  for (size_t i = 0; i < out.size(); ++i) out[i] = U32At(g.bin, base + i * 4);
  return out;
}

/// Every POSITION accessor has min/max equal to the componentwise extremes of its data.
void ExpectMinMaxExact(const Glb& g) {
  if (!g.json.contains("meshes")) return;
  for (const Json& mesh : g.json["meshes"]) {
    for (const Json& prim : mesh["primitives"]) {
      const int acc = prim["attributes"]["POSITION"];
      const Json& a = g.json["accessors"][acc];
      ASSERT_TRUE(a.contains("min") && a.contains("max")) << mesh["name"];
      const auto data = ReadVec3(g, acc);
      Eigen::Vector3f lo = data.at(0), hi = data.at(0);
      for (const auto& p : data) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
      }
      for (int k = 0; k < 3; ++k) {
        EXPECT_EQ(float(a["min"][k]), lo[k]) << mesh["name"] << " min " << k;
        EXPECT_EQ(float(a["max"][k]), hi[k]) << mesh["name"] << " max " << k;
      }
    }
  }
}

const Json* NodeNamed(const Json& j, const std::string& name) {
  for (const Json& n : j["nodes"]) {
    if (n.value("name", "") == name) return &n;
  }
  return nullptr;
}

const Json& PrimitiveOf(const Json& j, const Json& node) {
  return j["meshes"][int(node["mesh"])]["primitives"][0];
}

GlbMesh Tetrahedron(const std::string& name, const std::string& cls, const SE3& pose) {
  GlbMesh m;
  m.name = name;
  m.cls = cls;
  m.T_world_obj = pose;
  m.rgba = ClassColour(cls);
  m.vertices = {
      {0.1f, -0.7f, 0.3f}, {2.25f, 0.5f, -0.125f}, {-1.0f / 3, 1.5f, 0.75f}, {0.4f, 0.2f, 1.9f}};
  m.faces = {{0, 2, 1}, {0, 1, 3}, {1, 2, 3}, {0, 3, 2}};
  return m;
}

GlbScene TestScene() {
  GlbScene s;
  const SE3 car_pose(Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Vec3(0.1, -1, 0.2).normalized())),
                     Vec3(3.5, 1.25, 12.0));
  const SE3 ped_pose(Eigen::Quaterniond(Eigen::AngleAxisd(-2.0, Vec3::UnitY())),
                     Vec3(-4.0, 0.5, 20.0));
  s.meshes.push_back(Tetrahedron("object_3_car", "car", car_pose));
  GlbMesh ped = Tetrahedron("object_7_pedestrian", "pedestrian", ped_pose);
  ped.vertices.push_back({0.0f, 0.0f, -2.5f});  // 5 vertices, 6 faces
  ped.faces.push_back({4, 0, 1});
  ped.faces.push_back({4, 1, 2});
  s.meshes.push_back(ped);
  for (int i = 0; i < 6; ++i) s.trajectory.push_back(Vec3(0.1 * i, 0.01 * i * i, 1.5 * i));
  s.keyframe_centres = {s.trajectory[0], s.trajectory[3]};
  for (int i = 0; i < 9; ++i) s.points.push_back({0.5f * i - 2, -0.25f * (i % 3), 5.0f + i});
  return s;
}

TEST(GlbWriter, SceneRoundTrips) {
  testing::TempDir dir;
  const GlbScene scene = TestScene();
  const auto file = dir / "map.glb";
  WriteGlb(scene, file);
  const std::string bytes = core::ReadFileToString(file);
  EXPECT_EQ(bytes, EncodeGlb(scene));
  EXPECT_FALSE(std::filesystem::exists(dir / "map.glb.partial"));
  const Glb g = ParseGlb(bytes);
  ASSERT_TRUE(g.ok);
  const Json& j = g.json;
  EXPECT_EQ(j["asset"]["version"], "2.0");
  EXPECT_TRUE(j["asset"]["generator"].is_string());
  ASSERT_FALSE(g.bin.empty());
  ExpectRangesValid(g);
  ExpectMinMaxExact(g);
  if (::testing::Test::HasFatalFailure()) return;

  // Scene: one root with the y-down → y-up rotation; every other node is its child.
  ASSERT_EQ(j["nodes"].size(), 1u + 2 + 3);  // root, 2 objects, trajectory, keyframes, points
  const int scene_index = j["scene"];
  ASSERT_EQ(j["scenes"][scene_index]["nodes"], Json::array({0}));
  const Json& root = j["nodes"][0];
  EXPECT_EQ(root["rotation"], Json::array({1.0, 0.0, 0.0, 0.0}));
  Json children = Json::array();
  for (size_t i = 1; i < j["nodes"].size(); ++i) children.push_back(i);
  EXPECT_EQ(root["children"], children);
  // World "up" is -y (camera y points down): the root rotation must map it to glTF +y.
  const Json& r = root["rotation"];
  const Eigen::Quaterniond q(r[3].get<double>(), r[0].get<double>(), r[1].get<double>(),
                             r[2].get<double>());
  EXPECT_TRUE((q * Vec3(0, -1, 0)).isApprox(Vec3(0, 1, 0)));
  EXPECT_TRUE((q * Vec3(1, 0, 0)).isApprox(Vec3(1, 0, 0)));  // right stays right

  // Objects: vertices, faces and pose exactly as given; materials by class.
  std::set<int> object_materials;
  for (const GlbMesh& m : scene.meshes) {
    SCOPED_TRACE(m.name);
    const Json* node = NodeNamed(j, m.name);
    ASSERT_NE(node, nullptr);
    const Json& prim = PrimitiveOf(j, *node);
    EXPECT_EQ(prim["mode"], 4);
    EXPECT_EQ(ReadVec3(g, prim["attributes"]["POSITION"]), m.vertices);
    const auto idx = ReadU32(g, prim["indices"]);
    ASSERT_EQ(idx.size(), m.faces.size() * 3);
    for (size_t f = 0; f < m.faces.size(); ++f) {
      for (int k = 0; k < 3; ++k) EXPECT_EQ(idx[3 * f + k], uint32_t(m.faces[f][k]));
    }
    ASSERT_EQ((*node)["matrix"].size(), 16u);
    const geometry::Mat4 T = m.T_world_obj.Matrix();
    for (int c = 0; c < 4; ++c) {
      for (int r = 0; r < 4; ++r) EXPECT_EQ(double((*node)["matrix"][4 * c + r]), T(r, c));
    }
    const Json& mat = j["materials"][int(prim["material"])];
    EXPECT_TRUE(mat["doubleSided"].get<bool>());
    const Rgba expected = ClassColour(m.cls);
    for (int k = 0; k < 4; ++k) {
      EXPECT_EQ(double(mat["pbrMetallicRoughness"]["baseColorFactor"][k]), expected[k]);
    }
    object_materials.insert(int(prim["material"]));
  }
  EXPECT_EQ(object_materials.size(), 2u) << "car and pedestrian share a material";
  EXPECT_NE(ClassColour("car"), ClassColour("pedestrian"));

  // Trajectory, keyframes, points.
  const Json* traj = NodeNamed(j, "trajectory");
  ASSERT_NE(traj, nullptr);
  EXPECT_FALSE(traj->contains("matrix"));
  EXPECT_EQ(PrimitiveOf(j, *traj)["mode"], 3);
  const auto traj_data = ReadVec3(g, PrimitiveOf(j, *traj)["attributes"]["POSITION"]);
  ASSERT_EQ(traj_data.size(), scene.trajectory.size());
  for (size_t i = 0; i < traj_data.size(); ++i) {
    EXPECT_EQ(traj_data[i], scene.trajectory[i].cast<float>());
  }
  const Json* kfs = NodeNamed(j, "keyframes");
  ASSERT_NE(kfs, nullptr);
  EXPECT_EQ(PrimitiveOf(j, *kfs)["mode"], 0);
  EXPECT_EQ(j["accessors"][int(PrimitiveOf(j, *kfs)["attributes"]["POSITION"])]["count"], 2);
  const Json* pts = NodeNamed(j, "map_points");
  ASSERT_NE(pts, nullptr);
  EXPECT_EQ(PrimitiveOf(j, *pts)["mode"], 0);
  EXPECT_EQ(ReadVec3(g, PrimitiveOf(j, *pts)["attributes"]["POSITION"]), scene.points);
}

TEST(GlbWriter, EmptySceneIsValid) {
  const std::string bytes = EncodeGlb(GlbScene{});
  const Glb g = ParseGlb(bytes);
  ASSERT_TRUE(g.ok);
  EXPECT_TRUE(g.bin.empty()) << "no BIN chunk without data";
  ExpectRangesValid(g);
  const Json& j = g.json;
  EXPECT_EQ(j["asset"]["version"], "2.0");
  ASSERT_EQ(j["nodes"].size(), 1u);
  EXPECT_FALSE(j["nodes"][0].contains("children"));
  EXPECT_EQ(j["scenes"][int(j["scene"])]["nodes"], Json::array({0}));
  // glTF arrays must not be empty: the parts without content are absent.
  for (const char* key : {"meshes", "materials", "accessors", "bufferViews", "buffers"}) {
    EXPECT_FALSE(j.contains(key)) << key;
  }
}

TEST(GlbWriter, EmptyPartsAreLeftOut) {
  GlbScene s;
  s.meshes.push_back(Tetrahedron("object_1_car", "car", SE3()));
  s.meshes.push_back(Tetrahedron("object_2_bus", "bus", SE3()));
  s.meshes.back().faces.clear();   // vertices but no faces: left out
  s.meshes.push_back(GlbMesh{});   // nothing at all
  s.trajectory = {Vec3(1, 2, 3)};  // one centre is no line
  const Glb g = ParseGlb(EncodeGlb(s));
  ASSERT_TRUE(g.ok);
  ExpectRangesValid(g);
  ASSERT_EQ(g.json["nodes"].size(), 2u);
  const Json* car = NodeNamed(g.json, "object_1_car");
  ASSERT_NE(car, nullptr);
  EXPECT_FALSE(car->contains("matrix")) << "identity is the default, not written";
  EXPECT_EQ(NodeNamed(g.json, "trajectory"), nullptr);
  EXPECT_EQ(NodeNamed(g.json, "map_points"), nullptr);
  EXPECT_EQ(g.json["accessors"].size(), 2u);
}

TEST(GlbWriter, UnwritablePathFailsCleanly) {
  testing::TempDir dir;
  const auto blocker = dir / "not_a_folder";
  std::ofstream(blocker) << "x";
  const auto file = blocker / "out" / "map.glb";  // parent cannot be created: it is under a file
  std::string message;
  try {
    WriteGlb(TestScene(), file);
  } catch (const core::InputError& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("not_a_folder"), std::string::npos) << message;
  EXPECT_NE(message.find("cannot create folder"), std::string::npos) << message;
  std::vector<std::filesystem::path> left;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir.path())) {
    left.push_back(e.path());
  }
  EXPECT_EQ(left, std::vector<std::filesystem::path>{blocker}) << "something was left behind";
}

TEST(GlbWriter, MissingFolderIsCreatedLikeTheOtherWriters) {
  testing::TempDir dir;
  const auto file = dir / "run" / "out" / "map.glb";
  WriteGlb(TestScene(), file);
  EXPECT_EQ(core::ReadFileToString(file), EncodeGlb(TestScene()));
}

TEST(GlbWriter, BadInputThrowsAndWritesNothing) {
  testing::TempDir dir;
  GlbScene s = TestScene();
  s.meshes[1].faces.push_back({0, 1, 5});  // vertex 5 of 5
  EXPECT_THROW(EncodeGlb(s), std::logic_error);
  EXPECT_THROW(WriteGlb(s, dir / "map.glb"), std::logic_error);
  EXPECT_TRUE(std::filesystem::is_empty(dir.path()));
  s = TestScene();
  s.points[2].y() = std::nanf("");
  EXPECT_THROW(EncodeGlb(s), std::logic_error);
}

TEST(GlbSceneFromMap, ObjectsTrajectoryKeyframesPoints) {
  std::vector<map::MapObject> objects(3);
  objects[0].id = 12;
  objects[0].cls = "car";
  objects[0].reconstructed = true;
  objects[0].T_world_obj =
      SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Vec3::UnitY())), Vec3(1, 2, 3));
  objects[0].mesh_vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  objects[0].mesh_faces = {{0, 1, 2}};
  objects[1].id = 13;  // placeholder: drawn as its box
  objects[1].cls = "truck";
  objects[1].T_world_obj = SE3(Eigen::Quaterniond::Identity(), Vec3(-5, 0, 9));
  objects[1].dimensions = Vec3(8.0, 2.5, 3.5);
  objects[2].id = 14;  // neither mesh nor box: left out
  objects[2].cls = "bicycle";

  std::vector<map::Keyframe> keyframes(2);
  keyframes[0].T_world_cam = SE3();
  keyframes[1].T_world_cam = SE3(Eigen::Quaterniond::Identity(), Vec3(0.2, 0, 4));
  std::vector<map::MapPoint> points(4);
  for (int i = 0; i < 4; ++i) points[i].p_world = Vec3(i, -i, 10 + i);
  points[3].p_world.x() = std::numeric_limits<double>::quiet_NaN();  // skipped
  Trajectory poses;
  for (int i = 0; i < 5; ++i) {
    poses.push_back({int64_t(i) * 100'000'000, SE3(Eigen::Quaterniond::Identity(), Vec3(0, 0, i))});
  }

  const GlbScene s = SceneFromMap(objects, keyframes, points, poses);
  ASSERT_EQ(s.meshes.size(), 2u);
  EXPECT_EQ(s.meshes[0].name, "object_12_car");
  EXPECT_EQ(s.meshes[0].cls, "car");
  EXPECT_EQ(s.meshes[0].vertices, objects[0].mesh_vertices);
  EXPECT_TRUE(s.meshes[0].T_world_obj.Matrix() == objects[0].T_world_obj.Matrix());
  EXPECT_EQ(s.meshes[0].rgba, ClassColour("car"));
  EXPECT_EQ(s.meshes[1].name, "object_13_truck_box");
  EXPECT_EQ(s.meshes[1].vertices.size(), 8u);
  EXPECT_EQ(s.meshes[1].faces.size(), 12u);
  Eigen::Vector3f lo = s.meshes[1].vertices[0], hi = lo;
  for (const auto& v : s.meshes[1].vertices) {
    lo = lo.cwiseMin(v);
    hi = hi.cwiseMax(v);
  }
  EXPECT_TRUE((hi - lo).isApprox(Eigen::Vector3f(8.0f, 2.5f, 3.5f)));
  EXPECT_TRUE((hi + lo).isZero());
  ASSERT_EQ(s.trajectory.size(), 5u);
  EXPECT_EQ(s.trajectory[4], Vec3(0, 0, 4));
  ASSERT_EQ(s.keyframe_centres.size(), 2u);
  EXPECT_EQ(s.keyframe_centres[1], Vec3(0.2, 0, 4));
  ASSERT_EQ(s.points.size(), 3u);
  EXPECT_EQ(s.points[2], Eigen::Vector3f(2, -2, 12));

  // It encodes, and the box's triangles face outwards (positive signed volume).
  const Glb g = ParseGlb(EncodeGlb(s));
  ASSERT_TRUE(g.ok);
  ExpectRangesValid(g);
  EXPECT_EQ(g.json["nodes"].size(), 1u + 2 + 3);
  double volume = 0;
  const auto& box = s.meshes[1];
  for (const auto& f : box.faces) {
    const Eigen::Vector3f a = box.vertices[f[0]], b = box.vertices[f[1]], c = box.vertices[f[2]];
    EXPECT_GT((b - a).cross(c - a).dot(a + b + c), 0.0f) << "face " << f.transpose() << " inward";
    volume += box.vertices[f[0]].cast<double>().dot(
                  box.vertices[f[1]].cast<double>().cross(box.vertices[f[2]].cast<double>())) /
              6.0;
  }
  EXPECT_NEAR(volume, 8.0 * 2.5 * 3.5, 1e-4);
}

}  // namespace
}  // namespace dspslam::io
