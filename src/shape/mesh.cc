#include "shape/mesh.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <numeric>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <system_error>

#include "core/error.h"
#include "core/files.h"

namespace dspslam::shape {
namespace {

namespace fs = std::filesystem;

// ---------------------------------------------------------------------------------------------
// Shared helpers

bool IsSpace(char c) {
  return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f';
}

std::string Quoted(std::string_view s) {
  constexpr std::size_t kMax = 40;
  std::string q(s.substr(0, kMax));
  if (s.size() > kMax) q += "...";
  return "'" + q + "'";
}

std::optional<double> ParseDouble(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  double v = 0.0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) {
    // from_chars rejects out-of-range values such as 1e-400; accept them as 0 / inf like strtod.
    if (ec == std::errc::result_out_of_range && ptr == s.data() + s.size()) {
      return std::strtod(std::string(s).c_str(), nullptr);
    }
    return std::nullopt;
  }
  return v;
}

std::optional<long long> ParseInteger(std::string_view s) {
  if (!s.empty() && s.front() == '+') s.remove_prefix(1);
  long long v = 0;
  const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}

void AppendFloat(std::string* out, double v) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), static_cast<float>(v));
  out->append(buf, result.ptr);
}

void AppendInt(std::string* out, long long v) {
  char buf[32];
  const auto result = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, result.ptr);
}

template <typename T>
void AppendLittleEndian(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  if constexpr (std::endian::native == std::endian::big) std::reverse(bytes, bytes + sizeof(T));
  out->append(bytes, sizeof(T));
}

/// Adds the fan triangulation of `polygon` to `triangles`, skipping triangles that repeat a
/// vertex.
void AddFan(const std::vector<int>& polygon, std::vector<Eigen::Vector3i>* triangles) {
  for (std::size_t k = 1; k + 1 < polygon.size(); ++k) {
    const int a = polygon[0], b = polygon[k], c = polygon[k + 1];
    if (a == b || b == c || a == c) continue;
    triangles->emplace_back(a, b, c);
  }
}

// ---------------------------------------------------------------------------------------------
// PLY

enum class PlyType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

std::optional<PlyType> ParsePlyType(std::string_view s) {
  if (s == "char" || s == "int8") return PlyType::kInt8;
  if (s == "uchar" || s == "uint8") return PlyType::kUint8;
  if (s == "short" || s == "int16") return PlyType::kInt16;
  if (s == "ushort" || s == "uint16") return PlyType::kUint16;
  if (s == "int" || s == "int32") return PlyType::kInt32;
  if (s == "uint" || s == "uint32") return PlyType::kUint32;
  if (s == "float" || s == "float32") return PlyType::kFloat32;
  if (s == "double" || s == "float64") return PlyType::kFloat64;
  return std::nullopt;
}

std::size_t PlyTypeSize(PlyType t) {
  switch (t) {
    case PlyType::kInt8:
    case PlyType::kUint8:
      return 1;
    case PlyType::kInt16:
    case PlyType::kUint16:
      return 2;
    case PlyType::kInt32:
    case PlyType::kUint32:
    case PlyType::kFloat32:
      return 4;
    case PlyType::kFloat64:
      return 8;
  }
  return 1;
}

bool PlyTypeIsFloat(PlyType t) { return t == PlyType::kFloat32 || t == PlyType::kFloat64; }

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;  // item type for lists
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  long long count = 0;
  std::vector<PlyProperty> properties;
};

enum class PlyFormat { kAscii, kBinaryLittle, kBinaryBig };

struct PlyHeader {
  PlyFormat format = PlyFormat::kAscii;
  std::vector<PlyElement> elements;
  std::size_t data_offset = 0;
  int data_line = 1;  ///< line number of the first data line (ASCII)
};

std::vector<std::string_view> SplitWords(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && IsSpace(line[i])) ++i;
    if (i >= line.size()) break;
    std::size_t j = i;
    while (j < line.size() && !IsSpace(line[j])) ++j;
    words.push_back(line.substr(i, j - i));
    i = j;
  }
  return words;
}

PlyHeader ParsePlyHeader(const std::string& text, const std::string& file) {
  PlyHeader header;
  std::size_t pos = 0;
  int line_number = 0;
  bool have_format = false;
  auto where = [&]() { return file + ": header line " + std::to_string(line_number); };
  while (true) {
    if (pos >= text.size()) core::ThrowInputError(file, "PLY header has no 'end_header' line");
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) {
      core::ThrowInputError(file, "PLY header has no 'end_header' line (file truncated?)");
    }
    ++line_number;
    const std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    const std::vector<std::string_view> words = SplitWords(line);
    if (line_number == 1) {
      if (words.size() != 1 || words[0] != "ply") {
        core::ThrowInputError(file, "not a PLY file (first line is not 'ply')");
      }
      continue;
    }
    if (words.empty()) continue;
    const std::string_view key = words[0];
    if (key == "end_header") break;
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      if (words.size() != 3) core::ThrowInputError(where(), "expected 'format <type> 1.0'");
      if (words[1] == "ascii") {
        header.format = PlyFormat::kAscii;
      } else if (words[1] == "binary_little_endian") {
        header.format = PlyFormat::kBinaryLittle;
      } else if (words[1] == "binary_big_endian") {
        header.format = PlyFormat::kBinaryBig;
      } else {
        core::ThrowInputError(where(), "unknown PLY format " + Quoted(words[1]));
      }
      if (words[2] != "1.0" && words[2] != "1") {
        core::ThrowInputError(where(), "unsupported PLY version " + Quoted(words[2]));
      }
      have_format = true;
    } else if (key == "element") {
      if (words.size() != 3) core::ThrowInputError(where(), "expected 'element <name> <count>'");
      const auto count = ParseInteger(words[2]);
      if (!count || *count < 0 || *count > std::numeric_limits<int>::max()) {
        core::ThrowInputError(where(), "bad element count " + Quoted(words[2]));
      }
      header.elements.push_back(PlyElement{std::string(words[1]), *count, {}});
    } else if (key == "property") {
      if (header.elements.empty()) {
        core::ThrowInputError(where(), "property before any element");
      }
      PlyProperty prop;
      if (words.size() == 5 && words[1] == "list") {
        const auto ct = ParsePlyType(words[2]);
        const auto it = ParsePlyType(words[3]);
        if (!ct || !it) core::ThrowInputError(where(), "unknown property type in list");
        if (PlyTypeIsFloat(*ct)) core::ThrowInputError(where(), "list count must be an integer");
        prop.is_list = true;
        prop.count_type = *ct;
        prop.type = *it;
        prop.name = std::string(words[4]);
      } else if (words.size() == 3) {
        const auto t = ParsePlyType(words[1]);
        if (!t) core::ThrowInputError(where(), "unknown property type " + Quoted(words[1]));
        prop.type = *t;
        prop.name = std::string(words[2]);
      } else {
        core::ThrowInputError(where(),
                              "expected 'property <type> <name>' or "
                              "'property list <count type> <item type> <name>'");
      }
      header.elements.back().properties.push_back(std::move(prop));
    } else {
      core::ThrowInputError(where(), "unknown header keyword " + Quoted(key));
    }
  }
  if (!have_format) core::ThrowInputError(file, "PLY header has no 'format' line");
  header.data_offset = pos;
  header.data_line = line_number + 1;
  return header;
}

/// Reads scalars from the data section, either binary or ASCII tokens.
class PlyReader {
 public:
  PlyReader(const std::string& text, std::size_t offset, int first_line, PlyFormat format,
            std::string file)
      : text_(text), pos_(offset), format_(format), file_(std::move(file)), line_(first_line) {}

  void SetContext(const PlyElement* element, long long instance) {
    element_ = element;
    instance_ = instance;
  }

  std::size_t remaining() const { return text_.size() - pos_; }

  double Read(PlyType type) {
    if (format_ == PlyFormat::kAscii) return ReadAscii(type);
    const std::size_t n = PlyTypeSize(type);
    if (pos_ + n > text_.size()) Fail("truncated file: data ends");
    unsigned char bytes[8];
    std::memcpy(bytes, text_.data() + pos_, n);
    pos_ += n;
    const bool file_big = format_ == PlyFormat::kBinaryBig;
    if (file_big != (std::endian::native == std::endian::big)) std::reverse(bytes, bytes + n);
    switch (type) {
      case PlyType::kInt8:
        return static_cast<double>(Load<std::int8_t>(bytes));
      case PlyType::kUint8:
        return static_cast<double>(Load<std::uint8_t>(bytes));
      case PlyType::kInt16:
        return static_cast<double>(Load<std::int16_t>(bytes));
      case PlyType::kUint16:
        return static_cast<double>(Load<std::uint16_t>(bytes));
      case PlyType::kInt32:
        return static_cast<double>(Load<std::int32_t>(bytes));
      case PlyType::kUint32:
        return static_cast<double>(Load<std::uint32_t>(bytes));
      case PlyType::kFloat32:
        return static_cast<double>(Load<float>(bytes));
      case PlyType::kFloat64:
        return Load<double>(bytes);
    }
    return 0.0;
  }

  /// Reads a list count: a non-negative integer.
  long long ReadCount(PlyType type) {
    const double v = Read(type);
    if (!(v >= 0.0) || v != std::floor(v) || v > 1e9) Fail("bad list length");
    return static_cast<long long>(v);
  }

  [[noreturn]] void Fail(const std::string& what) const {
    std::string where = file_;
    if (format_ == PlyFormat::kAscii) where += ":" + std::to_string(line_);
    std::string context;
    if (element_ != nullptr) {
      context = " in element '" + element_->name + "' (instance " + std::to_string(instance_) +
                " of " + std::to_string(element_->count) + ")";
    }
    core::ThrowInputError(where, what + context);
  }

 private:
  template <typename T>
  static T Load(const unsigned char* bytes) {
    T v;
    std::memcpy(&v, bytes, sizeof(T));
    return v;
  }

  double ReadAscii(PlyType type) {
    while (pos_ < text_.size() && IsSpace(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
    if (pos_ >= text_.size()) Fail("truncated file: data ends");
    std::size_t end = pos_;
    while (end < text_.size() && !IsSpace(text_[end])) ++end;
    const std::string_view token(text_.data() + pos_, end - pos_);
    pos_ = end;
    const auto v = ParseDouble(token);
    if (!v) Fail("bad number " + Quoted(token));
    if (!PlyTypeIsFloat(type) && *v != std::floor(*v)) Fail("non-integer " + Quoted(token));
    return *v;
  }

  const std::string& text_;
  std::size_t pos_;
  PlyFormat format_;
  std::string file_;
  int line_ = 1;
  const PlyElement* element_ = nullptr;
  long long instance_ = 0;
};

int FindProperty(const PlyElement& e, std::initializer_list<std::string_view> names) {
  for (const std::string_view name : names) {
    for (std::size_t i = 0; i < e.properties.size(); ++i) {
      if (!e.properties[i].is_list && e.properties[i].name == name) return static_cast<int>(i);
    }
  }
  return -1;
}

std::uint8_t ToColorByte(double v, PlyType type) {
  if (PlyTypeIsFloat(type)) v *= 255.0;
  if (!(v > 0.0)) return 0;
  if (v >= 255.0) return 255;
  return static_cast<std::uint8_t>(std::lround(v));
}

/// Smallest number of bytes one instance of `e` takes in the data section.
std::size_t MinInstanceBytes(const PlyElement& e, PlyFormat format) {
  std::size_t n = 0;
  for (const PlyProperty& p : e.properties) {
    if (format == PlyFormat::kAscii) {
      n += 2;  // one character and a separator
    } else {
      n += PlyTypeSize(p.is_list ? p.count_type : p.type);
    }
  }
  return n;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

Eigen::Matrix3Xf Mesh::VertexMatrix() const {
  Eigen::Matrix3Xf m(3, vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i)
    m.col(static_cast<Eigen::Index>(i)) = vertices[i];
  return m;
}

void CheckMesh(const Mesh& mesh) {
  const int n = mesh.num_vertices();
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if (t.minCoeff() < 0 || t.maxCoeff() >= n) {
      throw std::logic_error("Mesh: triangle index out of range");
    }
  }
  if (!mesh.normals.empty() && mesh.normals.size() != mesh.vertices.size()) {
    throw std::logic_error("Mesh: normals must be empty or one per vertex");
  }
  if (!mesh.colors.empty() && mesh.colors.size() != mesh.vertices.size()) {
    throw std::logic_error("Mesh: colours must be empty or one per vertex");
  }
}

void ComputeVertexNormals(Mesh* mesh) {
  std::vector<Eigen::Vector3d> acc(mesh->vertices.size(), Eigen::Vector3d::Zero());
  for (const Eigen::Vector3i& t : mesh->triangles) {
    const Eigen::Vector3d a = mesh->vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh->vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh->vertices[t[2]].cast<double>();
    const Eigen::Vector3d n = (b - a).cross(c - a);  // |n| = 2 × area
    for (int k = 0; k < 3; ++k) acc[t[k]] += n;
  }
  mesh->normals.resize(mesh->vertices.size());
  for (std::size_t i = 0; i < acc.size(); ++i) {
    const double norm = acc[i].norm();
    mesh->normals[i] =
        norm > 0.0 ? Eigen::Vector3f((acc[i] / norm).cast<float>()) : Eigen::Vector3f::Zero();
  }
}

Mesh TransformMesh(const Mesh& mesh, const geometry::Sim3& S) {
  Mesh out = mesh;
  const Eigen::Matrix3d sR = S.scale() * S.rotation();
  for (Eigen::Vector3f& v : out.vertices) {
    v = (sR * v.cast<double>() + S.translation()).cast<float>();
  }
  for (Eigen::Vector3f& n : out.normals) n = (S.rotation() * n.cast<double>()).cast<float>();
  return out;
}

Eigen::AlignedBox3d MeshBounds(const Mesh& mesh) {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3f& v : mesh.vertices) box.extend(v.cast<double>());
  return box;
}

double MeshArea(const Mesh& mesh) {
  double area = 0.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    area += 0.5 * (b - a).cross(c - a).norm();
  }
  return area;
}

double MeshVolume(const Mesh& mesh) {
  double volume = 0.0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    volume += a.dot(b.cross(c));
  }
  return volume / 6.0;
}

MeshTopology AnalyzeTopology(const Mesh& mesh) {
  CheckMesh(mesh);
  MeshTopology topo;
  topo.num_triangles = mesh.num_triangles();
  const std::size_t nv = mesh.vertices.size();
  std::vector<char> used(nv, 0);
  // Directed edges, keyed by the undirected pair; the low bit says the direction.
  std::vector<std::uint64_t> edges;
  edges.reserve(3 * mesh.triangles.size());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d a = mesh.vertices[t[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[t[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[t[2]].cast<double>();
    if (t[0] == t[1] || t[1] == t[2] || t[0] == t[2] || (b - a).cross(c - a).norm() == 0.0) {
      ++topo.degenerate_triangles;
    }
    for (int k = 0; k < 3; ++k) {
      const auto u = static_cast<std::uint64_t>(t[k]);
      const auto v = static_cast<std::uint64_t>(t[(k + 1) % 3]);
      used[u] = 1;
      const std::uint64_t lo = std::min(u, v), hi = std::max(u, v);
      edges.push_back((lo << 33) | (hi << 1) | (u < v ? 0u : 1u));
    }
  }
  std::sort(edges.begin(), edges.end());
  for (std::size_t i = 0; i < edges.size();) {
    std::size_t j = i;
    while (j < edges.size() && (edges[j] >> 1) == (edges[i] >> 1)) ++j;
    const std::size_t count = j - i;
    ++topo.num_edges;
    if (count == 1) {
      ++topo.boundary_edges;
    } else if (count == 2) {
      if ((edges[i] & 1u) == (edges[i + 1] & 1u)) ++topo.inconsistent_edges;
    } else {
      ++topo.non_manifold_edges;
    }
    i = j;
  }
  // Components by union-find over triangle edges.
  std::vector<int> parent(nv);
  std::iota(parent.begin(), parent.end(), 0);
  auto find = [&parent](int x) {
    while (parent[x] != x) {
      parent[x] = parent[parent[x]];
      x = parent[x];
    }
    return x;
  };
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 1; k < 3; ++k) {
      const int a = find(t[0]), b = find(t[k]);
      if (a != b) parent[a] = b;
    }
  }
  for (std::size_t i = 0; i < nv; ++i) {
    if (!used[i]) continue;
    ++topo.num_vertices;
    if (find(static_cast<int>(i)) == static_cast<int>(i)) ++topo.components;
  }
  topo.euler_characteristic = topo.num_vertices - topo.num_edges + topo.num_triangles;
  return topo;
}

// ---------------------------------------------------------------------------------------------
// PLY

void WritePly(const Mesh& mesh, const fs::path& path, bool binary) {
  CheckMesh(mesh);
  const bool normals = !mesh.normals.empty();
  const bool colors = !mesh.colors.empty();
  std::string out;
  out += "ply\n";
  out += binary ? "format binary_little_endian 1.0\n" : "format ascii 1.0\n";
  out += "comment DSP-SLAM++ mesh\n";
  out += "element vertex " + std::to_string(mesh.vertices.size()) + "\n";
  out += "property float x\nproperty float y\nproperty float z\n";
  if (normals) out += "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "element face " + std::to_string(mesh.triangles.size()) + "\n";
  out += "property list uchar int vertex_indices\nend_header\n";
  if (binary) {
    out.reserve(out.size() + mesh.vertices.size() * (12 + (normals ? 12 : 0) + (colors ? 3 : 0)) +
                mesh.triangles.size() * 13);
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      for (int k = 0; k < 3; ++k) AppendLittleEndian<float>(&out, mesh.vertices[i][k]);
      if (normals) {
        for (int k = 0; k < 3; ++k) AppendLittleEndian<float>(&out, mesh.normals[i][k]);
      }
      if (colors) {
        for (int k = 0; k < 3; ++k) out.push_back(static_cast<char>(mesh.colors[i][k]));
      }
    }
    for (const Eigen::Vector3i& t : mesh.triangles) {
      out.push_back(static_cast<char>(3));
      for (int k = 0; k < 3; ++k) AppendLittleEndian<std::int32_t>(&out, t[k]);
    }
  } else {
    for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
      for (int k = 0; k < 3; ++k) {
        if (k > 0) out += ' ';
        AppendFloat(&out, mesh.vertices[i][k]);
      }
      if (normals) {
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          AppendFloat(&out, mesh.normals[i][k]);
        }
      }
      if (colors) {
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          AppendInt(&out, mesh.colors[i][k]);
        }
      }
      out += '\n';
    }
    for (const Eigen::Vector3i& t : mesh.triangles) {
      out += '3';
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendInt(&out, t[k]);
      }
      out += '\n';
    }
  }
  core::WriteFileAtomically(path, [&out](std::ostream& stream) {
    stream.write(out.data(), static_cast<std::streamsize>(out.size()));
  });
}

Mesh ReadPly(const fs::path& path) {
  const std::string file = path.string();
  const std::string text = core::ReadFileToString(path);
  const PlyHeader header = ParsePlyHeader(text, file);
  PlyReader reader(text, header.data_offset, header.data_line, header.format, file);

  Mesh mesh;
  long long num_vertices = -1;
  bool has_colors = false, has_normals = false;
  for (const PlyElement& e : header.elements) {
    if (e.name == "vertex") {
      num_vertices = e.count;
      break;
    }
  }
  if (num_vertices < 0) core::ThrowInputError(file, "PLY header has no 'vertex' element");

  std::vector<int> polygon;
  for (const PlyElement& e : header.elements) {
    // Refuse counts the remaining data cannot hold before reserving memory for them.
    const std::size_t min_bytes = MinInstanceBytes(e, header.format);
    if (min_bytes > 0 && static_cast<double>(e.count) * static_cast<double>(min_bytes) >
                             static_cast<double>(reader.remaining()) + 1.0) {
      core::ThrowInputError(file, "truncated file: header declares " + std::to_string(e.count) +
                                      " '" + e.name + "' elements but only " +
                                      std::to_string(reader.remaining()) + " bytes of data follow");
    }
    if (e.name == "vertex") {
      const int ix = FindProperty(e, {"x"}), iy = FindProperty(e, {"y"}),
                iz = FindProperty(e, {"z"});
      if (ix < 0 || iy < 0 || iz < 0) {
        core::ThrowInputError(file, "vertex element lacks one of the properties x, y, z");
      }
      const int inx = FindProperty(e, {"nx"}), iny = FindProperty(e, {"ny"}),
                inz = FindProperty(e, {"nz"});
      const int ir = FindProperty(e, {"red", "diffuse_red", "r"});
      const int ig = FindProperty(e, {"green", "diffuse_green", "g"});
      const int ib = FindProperty(e, {"blue", "diffuse_blue", "b"});
      has_normals = inx >= 0 && iny >= 0 && inz >= 0;
      has_colors = ir >= 0 && ig >= 0 && ib >= 0;
      mesh.vertices.resize(static_cast<std::size_t>(e.count));
      if (has_normals) mesh.normals.resize(mesh.vertices.size());
      if (has_colors) mesh.colors.resize(mesh.vertices.size());
      std::vector<double> values(e.properties.size());
      for (long long i = 0; i < e.count; ++i) {
        reader.SetContext(&e, i);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (p.is_list) {
            const long long n = reader.ReadCount(p.count_type);
            for (long long j = 0; j < n; ++j) reader.Read(p.type);
            values[k] = 0.0;
          } else {
            values[k] = reader.Read(p.type);
          }
        }
        const auto idx = static_cast<std::size_t>(i);
        const Eigen::Vector3d v(values[ix], values[iy], values[iz]);
        if (!v.allFinite()) reader.Fail("non-finite vertex coordinate");
        mesh.vertices[idx] = v.cast<float>();
        if (has_normals) {
          mesh.normals[idx] = Eigen::Vector3d(values[inx], values[iny], values[inz]).cast<float>();
        }
        if (has_colors) {
          mesh.colors[idx] = Color(ToColorByte(values[ir], e.properties[ir].type),
                                   ToColorByte(values[ig], e.properties[ig].type),
                                   ToColorByte(values[ib], e.properties[ib].type));
        }
      }
    } else if (e.name == "face") {
      int list = -1;
      for (const std::string_view name : {"vertex_indices", "vertex_index"}) {
        for (std::size_t k = 0; k < e.properties.size() && list < 0; ++k) {
          if (e.properties[k].is_list && e.properties[k].name == name) list = static_cast<int>(k);
        }
      }
      if (list < 0) {
        core::ThrowInputError(file, "face element has no list property 'vertex_indices'");
      }
      if (PlyTypeIsFloat(e.properties[list].type)) {
        core::ThrowInputError(file, "face vertex_indices must have an integer type");
      }
      mesh.triangles.reserve(static_cast<std::size_t>(e.count));
      for (long long i = 0; i < e.count; ++i) {
        reader.SetContext(&e, i);
        for (std::size_t k = 0; k < e.properties.size(); ++k) {
          const PlyProperty& p = e.properties[k];
          if (!p.is_list) {
            reader.Read(p.type);
            continue;
          }
          const long long n = reader.ReadCount(p.count_type);
          if (static_cast<int>(k) != list) {
            for (long long j = 0; j < n; ++j) reader.Read(p.type);
            continue;
          }
          polygon.clear();
          for (long long j = 0; j < n; ++j) {
            const double v = reader.Read(p.type);
            if (v < 0.0 || v >= static_cast<double>(num_vertices)) {
              reader.Fail("vertex index " + std::to_string(static_cast<long long>(v)) +
                          " out of range [0, " + std::to_string(num_vertices) + ")");
            }
            polygon.push_back(static_cast<int>(v));
          }
          AddFan(polygon, &mesh.triangles);
        }
      }
    } else {
      // Any other element: read and drop.
      for (long long i = 0; i < e.count; ++i) {
        reader.SetContext(&e, i);
        for (const PlyProperty& p : e.properties) {
          if (p.is_list) {
            const long long n = reader.ReadCount(p.count_type);
            for (long long j = 0; j < n; ++j) reader.Read(p.type);
          } else {
            reader.Read(p.type);
          }
        }
      }
    }
  }
  return mesh;
}

// ---------------------------------------------------------------------------------------------
// OBJ

void WriteObj(const Mesh& mesh, const fs::path& path) {
  CheckMesh(mesh);
  const bool normals = !mesh.normals.empty();
  const bool colors = !mesh.colors.empty();
  std::string out = "# DSP-SLAM++ mesh\n";
  for (std::size_t i = 0; i < mesh.vertices.size(); ++i) {
    out += 'v';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendFloat(&out, mesh.vertices[i][k]);
    }
    if (colors) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendFloat(&out, mesh.colors[i][k] / 255.0);
      }
    }
    out += '\n';
  }
  if (normals) {
    for (const Eigen::Vector3f& n : mesh.normals) {
      out += "vn";
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendFloat(&out, n[k]);
      }
      out += '\n';
    }
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    out += 'f';
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendInt(&out, t[k] + 1);
      if (normals) {
        out += "//";
        AppendInt(&out, t[k] + 1);
      }
    }
    out += '\n';
  }
  core::WriteFileAtomically(path, [&out](std::ostream& stream) {
    stream.write(out.data(), static_cast<std::streamsize>(out.size()));
  });
}

Mesh ReadObj(const fs::path& path) {
  const std::string file = path.string();
  const std::string text = core::ReadFileToString(path);
  Mesh mesh;
  std::vector<Color> colors;
  bool all_colored = true;
  std::vector<int> polygon;
  std::vector<std::pair<int, int>> face_lines;  // (first triangle, line) for late index checks
  std::size_t pos = 0;
  int line_number = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string::npos) end = text.size();
    ++line_number;
    const std::string_view line(text.data() + pos, end - pos);
    pos = end + 1;
    const std::vector<std::string_view> words = SplitWords(line);
    if (words.empty() || words[0].front() == '#') continue;
    const std::string where = file + ":" + std::to_string(line_number);
    if (words[0] == "v") {
      if (words.size() < 4) core::ThrowInputError(where, "vertex needs x y z");
      Eigen::Vector3d v;
      for (int k = 0; k < 3; ++k) {
        const auto x = ParseDouble(words[1 + k]);
        if (!x) core::ThrowInputError(where, "bad number " + Quoted(words[1 + k]));
        v[k] = *x;
      }
      if (!v.allFinite()) core::ThrowInputError(where, "non-finite vertex coordinate");
      mesh.vertices.push_back(v.cast<float>());
      if (words.size() >= 7) {
        Color c;
        for (int k = 0; k < 3; ++k) {
          const auto x = ParseDouble(words[4 + k]);
          if (!x) core::ThrowInputError(where, "bad colour " + Quoted(words[4 + k]));
          c[k] = ToColorByte(*x, PlyType::kFloat64);
        }
        colors.push_back(c);
      } else {
        all_colored = false;
      }
    } else if (words[0] == "f") {
      polygon.clear();
      for (std::size_t k = 1; k < words.size(); ++k) {
        const std::string_view w = words[k];
        const std::string_view first = w.substr(0, w.find('/'));
        const auto idx = ParseInteger(first);
        if (!idx || *idx == 0) core::ThrowInputError(where, "bad face index " + Quoted(w));
        long long zero_based =
            *idx > 0 ? *idx - 1 : static_cast<long long>(mesh.vertices.size()) + *idx;
        if (zero_based < 0 || zero_based > std::numeric_limits<int>::max()) {
          core::ThrowInputError(where, "face index " + Quoted(w) + " before the first vertex");
        }
        polygon.push_back(static_cast<int>(zero_based));
      }
      if (polygon.size() < 3) continue;
      face_lines.emplace_back(mesh.num_triangles(), line_number);
      AddFan(polygon, &mesh.triangles);
    }
    // Everything else (vn, vt, o, g, s, usemtl, mtllib, l, p, ...) is ignored.
  }
  // Positive indices may refer to vertices defined later in the file: check them now.
  const int n = mesh.num_vertices();
  for (std::size_t f = 0; f < face_lines.size(); ++f) {
    const int t0 = face_lines[f].first;
    const int t1 = f + 1 < face_lines.size() ? face_lines[f + 1].first : mesh.num_triangles();
    for (int t = t0; t < t1; ++t) {
      if (mesh.triangles[t].maxCoeff() >= n) {
        core::ThrowInputError(file + ":" + std::to_string(face_lines[f].second),
                              "face index " + std::to_string(mesh.triangles[t].maxCoeff() + 1) +
                                  " beyond the " + std::to_string(n) + " vertices");
      }
    }
  }
  if (all_colored && !mesh.vertices.empty()) mesh.colors = std::move(colors);
  return mesh;
}

namespace {
std::string LowerExtension(const fs::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}
}  // namespace

Mesh ReadMesh(const fs::path& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".ply") return ReadPly(path);
  if (ext == ".obj") return ReadObj(path);
  core::ThrowInputError(path.string(), "unknown mesh format (expected .ply or .obj)");
}

void WriteMesh(const Mesh& mesh, const fs::path& path) {
  const std::string ext = LowerExtension(path);
  if (ext == ".ply") return WritePly(mesh, path, true);
  if (ext == ".obj") return WriteObj(mesh, path);
  core::ThrowInputError(path.string(), "unknown mesh format (expected .ply or .obj)");
}

}  // namespace dspslam::shape
