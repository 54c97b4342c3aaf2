#include "io/glb_writer.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <map>
#include <stdexcept>
#include <utility>

#include <nlohmann/json.hpp>

#include "core/files.h"

namespace dspslam::io {
namespace {

using Json = nlohmann::ordered_json;

// glTF 2.0 constants (specification §3.6, §3.7, §4.4).
constexpr uint32_t kMagic = 0x46546C67;      // "glTF"
constexpr uint32_t kChunkJson = 0x4E4F534A;  // "JSON"
constexpr uint32_t kChunkBin = 0x004E4942;   // "BIN\0"
constexpr int kFloat = 5126;
constexpr int kUnsignedInt = 5125;
constexpr int kArrayBuffer = 34962;
constexpr int kElementArrayBuffer = 34963;
constexpr int kModePoints = 0;
constexpr int kModeLineStrip = 3;
constexpr int kModeTriangles = 4;
constexpr const char* kUnlit = "KHR_materials_unlit";

// Colours of the non-object parts.
constexpr Rgba kTrajectoryColour = {0.10, 0.80, 0.25, 1.0};  // green
constexpr Rgba kKeyframeColour = {0.20, 0.40, 0.95, 1.0};    // blue
constexpr Rgba kPointColour = {0.45, 0.45, 0.50, 1.0};       // grey

void AppendU32(std::string& out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
}

void AppendF32(std::string& out, float f) {
  uint32_t bits = 0;
  static_assert(sizeof(bits) == sizeof(f));
  std::memcpy(&bits, &f, sizeof(f));
  AppendU32(out, bits);
}

void PadTo4(std::string& s, char fill) {
  while (s.size() % 4 != 0) s.push_back(fill);
}

uint32_t CheckedU32(size_t n, const char* what) {
  if (n > std::numeric_limits<uint32_t>::max()) {
    throw std::length_error(std::string("GLB: ") + what + " exceeds 4 GiB");
  }
  return static_cast<uint32_t>(n);
}

/// Collects the binary buffer and the JSON arrays that index into it.
class GltfBuilder {
 public:
  /// A VEC3 FLOAT accessor with min/max (POSITION); returns its index.
  int AddPositions(const std::vector<Eigen::Vector3f>& p, const std::string& what) {
    Eigen::Vector3f lo = Eigen::Vector3f::Constant(std::numeric_limits<float>::infinity());
    Eigen::Vector3f hi = -lo;
    const size_t begin = bin_.size();
    for (size_t i = 0; i < p.size(); ++i) {
      if (!p[i].allFinite()) {
        throw std::logic_error("GLB: " + what + " vertex " + std::to_string(i) + " is not finite");
      }
      lo = lo.cwiseMin(p[i]);
      hi = hi.cwiseMax(p[i]);
      for (int k = 0; k < 3; ++k) AppendF32(bin_, p[i][k]);
    }
    const int view = AddView(begin, kArrayBuffer);
    accessors_.push_back({{"bufferView", view},
                          {"componentType", kFloat},
                          {"count", p.size()},
                          {"type", "VEC3"},
                          {"min", {lo.x(), lo.y(), lo.z()}},
                          {"max", {hi.x(), hi.y(), hi.z()}}});
    return static_cast<int>(accessors_.size()) - 1;
  }

  /// A SCALAR UNSIGNED_INT index accessor over the triangles; returns its index.
  int AddTriangles(const std::vector<Eigen::Vector3i>& faces, size_t num_vertices,
                   const std::string& what) {
    const size_t begin = bin_.size();
    for (size_t f = 0; f < faces.size(); ++f) {
      for (int k = 0; k < 3; ++k) {
        const int v = faces[f][k];
        if (v < 0 || static_cast<size_t>(v) >= num_vertices) {
          throw std::logic_error("GLB: " + what + " face " + std::to_string(f) + " has index " +
                                 std::to_string(v) + " outside [0, " +
                                 std::to_string(num_vertices) + ")");
        }
        AppendU32(bin_, static_cast<uint32_t>(v));
      }
    }
    const int view = AddView(begin, kElementArrayBuffer);
    accessors_.push_back({{"bufferView", view},
                          {"componentType", kUnsignedInt},
                          {"count", faces.size() * 3},
                          {"type", "SCALAR"}});
    return static_cast<int>(accessors_.size()) - 1;
  }

  /// The material named `name` with this colour, created once; returns its index.
  int Material(const std::string& name, const Rgba& rgba, bool unlit) {
    const auto key = std::make_pair(name, rgba);
    if (const auto it = material_index_.find(key); it != material_index_.end()) return it->second;
    Json m = {{"name", name},
              {"pbrMetallicRoughness",
               {{"baseColorFactor", {rgba[0], rgba[1], rgba[2], rgba[3]}},
                {"metallicFactor", 0.0},
                {"roughnessFactor", 1.0}}},
              {"doubleSided", true}};
    if (rgba[3] < 1.0) m["alphaMode"] = "BLEND";
    if (unlit) {
      m["extensions"] = {{kUnlit, Json::object()}};
      uses_unlit_ = true;
    }
    materials_.push_back(std::move(m));
    const int index = static_cast<int>(materials_.size()) - 1;
    material_index_.emplace(key, index);
    return index;
  }

  /// A mesh with one primitive and a node for it (a child of the root, placed by `pose`).
  void AddNode(const std::string& name, Json primitive, const geometry::SE3* pose, Json extras) {
    meshes_.push_back({{"name", name}, {"primitives", Json::array({std::move(primitive)})}});
    Json node = {{"name", name}, {"mesh", meshes_.size() - 1}};
    // The identity is glTF's default and is not written (the validator flags it).
    if (pose != nullptr && pose->Matrix() != geometry::Mat4::Identity()) {
      const geometry::Mat4 T = pose->Matrix();
      Json m = Json::array();
      for (int c = 0; c < 4; ++c) {
        for (int r = 0; r < 4; ++r) m.push_back(T(r, c));  // column-major
      }
      node["matrix"] = std::move(m);
    }
    if (!extras.is_null()) node["extras"] = std::move(extras);
    nodes_.push_back(std::move(node));
  }

  std::string Finish() {
    // Node 0 is the root; the content nodes follow it.
    Json root = {{"name", "dspslam_world"},
                 {"rotation", {1.0, 0.0, 0.0, 0.0}},  // x, y, z, w: 180° about x
                 {"extras",
                  {{"world_frame",
                    "SLAM world = first tracked camera (x right, y down, z forward), metres; "
                    "this node turns it into glTF's y-up frame (x -> x, y -> -y, z -> -z)"}}}};
    if (!nodes_.empty()) {
      Json children = Json::array();
      for (size_t i = 0; i < nodes_.size(); ++i) children.push_back(i + 1);
      root["children"] = std::move(children);
    }
    Json all_nodes = Json::array({std::move(root)});
    for (Json& n : nodes_) all_nodes.push_back(std::move(n));

    Json doc = {{"asset", {{"version", "2.0"}, {"generator", "DSP-SLAM++ io::WriteGlb"}}}};
    if (uses_unlit_) doc["extensionsUsed"] = {kUnlit};
    doc["scene"] = 0;
    doc["scenes"] = Json::array({{{"name", "map"}, {"nodes", {0}}}});
    doc["nodes"] = std::move(all_nodes);
    if (!meshes_.empty()) doc["meshes"] = std::move(meshes_);
    if (!materials_.empty()) doc["materials"] = std::move(materials_);
    if (!accessors_.empty()) doc["accessors"] = std::move(accessors_);
    if (!views_.empty()) doc["bufferViews"] = std::move(views_);
    if (!bin_.empty()) doc["buffers"] = Json::array({{{"byteLength", bin_.size()}}});

    std::string json = doc.dump(-1, ' ', false, Json::error_handler_t::replace);
    PadTo4(json, ' ');
    std::string bin = std::move(bin_);
    PadTo4(bin, '\0');

    size_t total = 12 + 8 + json.size();
    if (!bin.empty()) total += 8 + bin.size();
    std::string out;
    out.reserve(total);
    AppendU32(out, kMagic);
    AppendU32(out, 2);
    AppendU32(out, CheckedU32(total, "file"));
    AppendU32(out, CheckedU32(json.size(), "JSON chunk"));
    AppendU32(out, kChunkJson);
    out += json;
    if (!bin.empty()) {
      AppendU32(out, CheckedU32(bin.size(), "BIN chunk"));
      AppendU32(out, kChunkBin);
      out += bin;
    }
    return out;
  }

 private:
  int AddView(size_t begin, int target) {
    // Every element is 4 bytes wide, so each view starts 4-byte aligned.
    views_.push_back({{"buffer", 0},
                      {"byteOffset", begin},
                      {"byteLength", bin_.size() - begin},
                      {"target", target}});
    return static_cast<int>(views_.size()) - 1;
  }

  std::string bin_;
  Json views_ = Json::array();
  Json accessors_ = Json::array();
  Json materials_ = Json::array();
  Json meshes_ = Json::array();
  std::vector<Json> nodes_;
  std::map<std::pair<std::string, Rgba>, int> material_index_;
  bool uses_unlit_ = false;
};

std::vector<Eigen::Vector3f> ToFloat(const std::vector<Eigen::Vector3d>& p) {
  std::vector<Eigen::Vector3f> out;
  out.reserve(p.size());
  for (const Eigen::Vector3d& v : p) out.push_back(v.cast<float>());
  return out;
}

Json Primitive(int positions, int material, int mode) {
  return {{"attributes", {{"POSITION", positions}}}, {"material", material}, {"mode", mode}};
}

/// The 8 corners and 12 outward triangles of an l × w × h box centred on the origin.
void BoxMesh(const geometry::Vec3& dims, GlbMesh& mesh) {
  const Eigen::Vector3f h = (0.5 * dims).cast<float>();
  for (int i = 0; i < 8; ++i) {
    mesh.vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                               (i & 4) ? h.z() : -h.z());
  }
  // Two triangles per face, counter-clockwise seen from outside.
  const int quads[6][4] = {{0, 4, 6, 2}, {1, 3, 7, 5}, {0, 1, 5, 4},   // -x, +x, -y
                           {2, 6, 7, 3}, {0, 2, 3, 1}, {4, 5, 7, 6}};  // +y, -z, +z
  for (const auto& q : quads) {
    mesh.faces.emplace_back(q[0], q[1], q[2]);
    mesh.faces.emplace_back(q[0], q[2], q[3]);
  }
}

/// Finite vertices and every face index in range: what EncodeGlb accepts.
bool ValidMesh(const std::vector<Eigen::Vector3f>& vertices,
               const std::vector<Eigen::Vector3i>& faces) {
  for (const Eigen::Vector3f& v : vertices) {
    if (!v.allFinite()) return false;
  }
  const int n = static_cast<int>(vertices.size());
  for (const Eigen::Vector3i& f : faces) {
    if ((f.array() < 0).any() || (f.array() >= n).any()) return false;
  }
  return true;
}

}  // namespace

Rgba ClassColour(std::string_view cls) {
  if (cls == "car") return {0.85, 0.20, 0.15, 1.0};
  if (cls == "bus") return {0.95, 0.60, 0.10, 1.0};
  if (cls == "truck") return {0.55, 0.35, 0.20, 1.0};
  if (cls == "motorcycle") return {0.60, 0.25, 0.75, 1.0};
  if (cls == "bicycle") return {0.15, 0.65, 0.65, 1.0};
  if (cls == "pedestrian") return {0.95, 0.85, 0.15, 1.0};
  return {0.60, 0.60, 0.60, 1.0};
}

std::string EncodeGlb(const GlbScene& scene) {
  GltfBuilder b;
  for (const GlbMesh& m : scene.meshes) {
    if (m.vertices.empty() || m.faces.empty()) continue;
    const std::string what = "mesh '" + m.name + "'";
    const int positions = b.AddPositions(m.vertices, what);
    const int indices = b.AddTriangles(m.faces, m.vertices.size(), what);
    const std::string cls = m.cls.empty() ? "other" : m.cls;
    Json primitive =
        Primitive(positions, b.Material("class_" + cls, m.rgba, false), kModeTriangles);
    primitive["indices"] = indices;
    b.AddNode(m.name, std::move(primitive), &m.T_world_obj, {{"class", m.cls}});
  }
  if (scene.trajectory.size() >= 2) {
    const int positions = b.AddPositions(ToFloat(scene.trajectory), "trajectory");
    b.AddNode(
        "trajectory",
        Primitive(positions, b.Material("trajectory", kTrajectoryColour, true), kModeLineStrip),
        nullptr, nullptr);
  }
  if (!scene.keyframe_centres.empty()) {
    const int positions = b.AddPositions(ToFloat(scene.keyframe_centres), "keyframes");
    b.AddNode("keyframes",
              Primitive(positions, b.Material("keyframes", kKeyframeColour, true), kModePoints),
              nullptr, nullptr);
  }
  if (!scene.points.empty()) {
    const int positions = b.AddPositions(scene.points, "map points");
    b.AddNode("map_points",
              Primitive(positions, b.Material("map_points", kPointColour, true), kModePoints),
              nullptr, nullptr);
  }
  return b.Finish();
}

void WriteGlb(const GlbScene& scene, const std::filesystem::path& path) {
  const std::string bytes = EncodeGlb(scene);  // before touching the file system
  core::WriteFileAtomically(path, [&](std::ostream& os) {
    os.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  });
}

GlbScene SceneFromMap(const std::vector<map::MapObject>& objects,
                      const std::vector<map::Keyframe>& keyframes,
                      const std::vector<map::MapPoint>& points, const Trajectory& camera_poses) {
  GlbScene scene;
  for (const map::MapObject& o : objects) {
    GlbMesh mesh;
    mesh.name = "object_" + std::to_string(o.id) + "_" + o.cls;
    mesh.cls = o.cls;
    mesh.T_world_obj = o.T_world_obj;
    mesh.rgba = ClassColour(o.cls);
    if (!o.T_world_obj.Matrix().allFinite()) continue;
    if (!o.mesh_faces.empty() && !o.mesh_vertices.empty() &&
        ValidMesh(o.mesh_vertices, o.mesh_faces)) {
      mesh.vertices = o.mesh_vertices;
      mesh.faces = o.mesh_faces;
    } else if ((o.dimensions.array() > 0).all() && o.dimensions.allFinite()) {
      mesh.name += "_box";
      BoxMesh(o.dimensions, mesh);
    } else {
      continue;
    }
    scene.meshes.push_back(std::move(mesh));
  }
  for (const StampedPose& p : camera_poses) {
    if (p.T_world_body.translation().cast<float>().allFinite()) {
      scene.trajectory.push_back(p.T_world_body.translation());
    }
  }
  for (const map::Keyframe& kf : keyframes) {
    if (kf.T_world_cam.translation().cast<float>().allFinite()) {
      scene.keyframe_centres.push_back(kf.T_world_cam.translation());
    }
  }
  scene.points.reserve(points.size());
  for (const map::MapPoint& p : points) {
    const Eigen::Vector3f v = p.p_world.cast<float>();
    if (v.allFinite()) scene.points.push_back(v);
  }
  return scene;
}

}  // namespace dspslam::io
