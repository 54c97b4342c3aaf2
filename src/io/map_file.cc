#include "io/map_file.h"

#include <bit>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>

#include "core/byte_io.h"
#include "core/error.h"
#include "core/files.h"
#include "io/zstd_frame.h"

namespace dspslam::io {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, ".dspmap files are little-endian");

namespace {

constexpr char kMagic[8] = {'D', 'S', 'P', 'M', 'A', 'P', '\0', '\n'};
constexpr int kZstdLevel = 6;
// Counts read from the file are checked against the bytes left, so a corrupt count can never
// ask for more memory than the file could hold.

#pragma pack(push, 1)
struct Header {
  char magic[8];
  uint32_t version;
  uint64_t payload_bytes;
  uint64_t compressed_bytes;
};
#pragma pack(pop)
static_assert(sizeof(Header) == 28);

// The map's own field types on top of core's little-endian bytes: trivially copyable values as
// they lie in memory (the file is little-endian, asserted above), Eigen matrices column-major,
// u64 counts.
class Writer {
 public:
  template <typename T>
  void Put(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    out_.Raw(&v, sizeof(T));
  }
  void PutBytes(const void* data, std::size_t n) { out_.Raw(data, n); }
  void PutSize(std::size_t n) { out_.U64(n); }
  void PutString(const std::string& s) {
    PutSize(s.size());
    out_.Raw(s);
  }
  template <typename M>
  void PutMatrix(const M& m) {  // fixed-size Eigen
    PutBytes(m.data(), sizeof(typename M::Scalar) * m.size());
  }
  void PutPose(const geometry::SE3& T) {
    PutMatrix(T.rotation());
    PutMatrix(T.translation());
  }
  void PutMat(const cv::Mat& m) {  // CV_8U rows × cols (descriptors)
    if (!m.empty() && m.type() != CV_8U) throw std::invalid_argument("map file: descriptor type");
    out_.I32(m.rows);
    out_.I32(m.cols);
    for (int r = 0; r < m.rows; ++r) PutBytes(m.ptr(r), m.cols);
  }
  const std::string& bytes() { return out_.bytes(); }

 private:
  core::ByteWriter out_;
};

class Reader {
 public:
  Reader(std::string_view bytes, const fs::path& path) : in_(bytes, path.string()) {}

  template <typename T>
  T Get() {
    static_assert(std::is_trivially_copyable_v<T>);
    T v;
    in_.Raw(&v, sizeof(T), section_);
    return v;
  }
  void GetBytes(void* out, std::size_t n) { in_.Raw(out, n, section_); }
  /// A count of items of at least `item_bytes` each; refused when the rest could not hold them.
  std::size_t GetCount(std::size_t item_bytes) {
    const uint64_t n = in_.U64(section_);
    if (item_bytes > 0 && n > in_.remaining() / item_bytes) {
      in_.Fail(section_, "announces " + std::to_string(n) + " items, more than the file holds");
    }
    return static_cast<std::size_t>(n);
  }
  std::string GetString() {
    std::string s(GetCount(1), '\0');
    GetBytes(s.data(), s.size());
    return s;
  }
  template <typename M>
  void GetMatrix(M& m) {
    GetBytes(m.data(), sizeof(typename M::Scalar) * m.size());
  }
  geometry::SE3 GetPose() {
    geometry::Mat3 R;
    geometry::Vec3 t;
    GetMatrix(R);
    GetMatrix(t);
    if (!((R.transpose() * R - geometry::Mat3::Identity()).norm() < 1e-6)) {
      in_.Fail(section_, "a pose is not a rotation");
    }
    return geometry::SE3(R, t);
  }
  cv::Mat GetMat() {
    const int32_t rows = in_.I32(section_), cols = in_.I32(section_);
    if (rows < 0 || cols < 0 ||
        static_cast<uint64_t>(rows) * static_cast<uint64_t>(cols) > in_.remaining()) {
      in_.Fail(section_, "bad descriptor size");
    }
    cv::Mat m(rows, cols, CV_8U);
    for (int r = 0; r < rows; ++r) GetBytes(m.ptr(r), cols);
    return m;
  }
  void Section(std::string name) { section_ = std::move(name); }
  bool done() const { return in_.remaining() == 0; }

 private:
  core::ByteReader in_;
  std::string section_ = "header";
};

// ---- keyframes ----------------------------------------------------------------------------

void PutKeyframe(Writer& w, const map::Keyframe& kf) {
  w.Put(kf.id);
  w.Put(static_cast<int32_t>(kf.frame_index));
  w.Put(kf.t_ns);
  w.Put(static_cast<int32_t>(kf.segment));
  w.PutPose(kf.T_world_cam);
  w.PutSize(kf.features.keypoints.size());
  for (const features::Keypoint& k : kf.features.keypoints) {
    w.PutMatrix(k.uv);
    w.Put(k.angle_deg);
    w.Put(k.response);
    w.Put(static_cast<int32_t>(k.octave));
  }
  w.PutMat(kf.features.descriptors);
  // The per-keypoint arrays have the keypoints' length (Map(MapContents) checks it on load).
  w.PutBytes(kf.depth.data(), sizeof(double) * kf.depth.size());
  w.PutBytes(kf.depth_sigma.data(), sizeof(double) * kf.depth_sigma.size());
  for (const geometry::Vec3& b : kf.bearing) w.PutMatrix(b);
  w.PutBytes(kf.points.data(), sizeof(map::PointId) * kf.points.size());
  for (bool m : kf.movable) w.Put(static_cast<uint8_t>(m));
}

map::Keyframe GetKeyframe(Reader& r) {
  map::Keyframe kf;
  kf.id = r.Get<map::KeyframeId>();
  kf.frame_index = r.Get<int32_t>();
  kf.t_ns = r.Get<int64_t>();
  kf.segment = r.Get<int32_t>();
  kf.T_world_cam = r.GetPose();
  const std::size_t n = r.GetCount(2 * sizeof(double));
  kf.features.keypoints.resize(n);
  for (features::Keypoint& k : kf.features.keypoints) {
    r.GetMatrix(k.uv);
    k.angle_deg = r.Get<float>();
    k.response = r.Get<float>();
    k.octave = r.Get<int32_t>();
  }
  kf.features.descriptors = r.GetMat();
  kf.depth.resize(n);
  r.GetBytes(kf.depth.data(), sizeof(double) * n);
  kf.depth_sigma.resize(n);
  r.GetBytes(kf.depth_sigma.data(), sizeof(double) * n);
  kf.bearing.resize(n);
  for (geometry::Vec3& b : kf.bearing) r.GetMatrix(b);
  kf.points.resize(n);
  r.GetBytes(kf.points.data(), sizeof(map::PointId) * n);
  kf.movable.resize(n);
  for (std::size_t i = 0; i < n; ++i) kf.movable[i] = r.Get<uint8_t>() != 0;
  return kf;
}

// ---- points -------------------------------------------------------------------------------

void PutPoint(Writer& w, const map::MapPoint& p) {
  w.Put(p.id);
  w.PutMatrix(p.p_world);
  w.PutMat(p.descriptor);
  w.PutSize(p.observations.size());
  for (const auto& [kf, kp] : p.observations) {
    w.Put(kf);
    w.Put(static_cast<int32_t>(kp));
  }
  w.Put(p.reference);
  w.Put(static_cast<int32_t>(p.created_keyframes));
  w.PutMatrix(p.normal);
  w.Put(p.min_distance);
  w.Put(p.max_distance);
  w.Put(static_cast<int32_t>(p.visible));
  w.Put(static_cast<int32_t>(p.found));
  w.Put(static_cast<int32_t>(p.segment));
}

map::MapPoint GetPoint(Reader& r) {
  map::MapPoint p;
  p.id = r.Get<map::PointId>();
  r.GetMatrix(p.p_world);
  p.descriptor = r.GetMat();
  const std::size_t n = r.GetCount(sizeof(map::KeyframeId) + sizeof(int32_t));
  for (std::size_t i = 0; i < n; ++i) {
    const auto kf = r.Get<map::KeyframeId>();
    p.observations.emplace_hint(p.observations.end(), kf, r.Get<int32_t>());
  }
  p.reference = r.Get<map::KeyframeId>();
  p.created_keyframes = r.Get<int32_t>();
  r.GetMatrix(p.normal);
  p.min_distance = r.Get<double>();
  p.max_distance = r.Get<double>();
  p.visible = r.Get<int32_t>();
  p.found = r.Get<int32_t>();
  p.segment = r.Get<int32_t>();
  return p;
}

// ---- objects ------------------------------------------------------------------------------

void PutObject(Writer& w, const map::MapObject& o) {
  w.Put(o.id);
  w.PutString(o.cls);
  w.Put(static_cast<int32_t>(o.segment));
  w.PutPose(o.T_world_obj);
  w.Put(o.scale);
  w.PutMatrix(o.dimensions);
  w.PutSize(o.code.size());
  w.PutBytes(o.code.data(), sizeof(float) * o.code.size());
  w.PutSize(o.observations.size());
  for (const map::ObjectObservation& ob : o.observations) {
    w.Put(ob.keyframe);
    w.Put(static_cast<int32_t>(ob.frame_index));
    w.Put(static_cast<int32_t>(ob.num_points));
    w.Put(static_cast<uint8_t>(ob.has_mask));
    w.Put(static_cast<uint8_t>(ob.has_pose));
    w.PutPose(ob.T_cam_obj);
    w.Put(static_cast<int32_t>(ob.pose_views));
  }
  w.Put(static_cast<uint8_t>(o.reconstructed));
  w.Put(static_cast<uint8_t>(o.moving));
  w.Put(static_cast<int32_t>(o.version));
  w.PutSize(o.mesh_vertices.size());
  for (const Eigen::Vector3f& v : o.mesh_vertices) w.PutMatrix(v);
  w.PutSize(o.mesh_faces.size());
  for (const Eigen::Vector3i& f : o.mesh_faces) w.PutMatrix(f);
}

map::MapObject GetObject(Reader& r) {
  map::MapObject o;
  o.id = r.Get<map::ObjectId>();
  o.cls = r.GetString();
  o.segment = r.Get<int32_t>();
  o.T_world_obj = r.GetPose();
  o.scale = r.Get<double>();
  r.GetMatrix(o.dimensions);
  o.code.resize(static_cast<Eigen::Index>(r.GetCount(sizeof(float))));
  r.GetBytes(o.code.data(), sizeof(float) * o.code.size());
  o.observations.resize(r.GetCount(sizeof(map::KeyframeId)));
  for (map::ObjectObservation& ob : o.observations) {
    ob.keyframe = r.Get<map::KeyframeId>();
    ob.frame_index = r.Get<int32_t>();
    ob.num_points = r.Get<int32_t>();
    ob.has_mask = r.Get<uint8_t>() != 0;
    ob.has_pose = r.Get<uint8_t>() != 0;
    ob.T_cam_obj = r.GetPose();
    ob.pose_views = r.Get<int32_t>();
  }
  o.reconstructed = r.Get<uint8_t>() != 0;
  o.moving = r.Get<uint8_t>() != 0;
  o.version = r.Get<int32_t>();
  o.mesh_vertices.resize(r.GetCount(3 * sizeof(float)));
  for (Eigen::Vector3f& v : o.mesh_vertices) r.GetMatrix(v);
  o.mesh_faces.resize(r.GetCount(3 * sizeof(int)));
  for (Eigen::Vector3i& f : o.mesh_faces) r.GetMatrix(f);
  return o;
}

// ---- whole map ----------------------------------------------------------------------------

std::string Serialise(const map::MapContents& c) {
  Writer w;
  w.Put(c.options.scale_factor);
  w.Put(static_cast<int32_t>(c.options.num_levels));
  w.Put(c.next_keyframe);
  w.Put(c.next_point);
  w.Put(c.next_object);
  w.PutSize(c.keyframes.size());
  for (const auto& [id, kf] : c.keyframes) PutKeyframe(w, kf);
  w.PutSize(c.points.size());
  for (const auto& [id, p] : c.points) PutPoint(w, p);
  w.PutSize(c.erased.size());
  for (const auto& [id, e] : c.erased) {
    w.Put(id);
    w.Put(e.parent);
    w.PutPose(e.T_parent_kf);
  }
  w.PutSize(c.segment_roots.size());
  for (const auto& [segment, root] : c.segment_roots) {
    w.Put(static_cast<int32_t>(segment));
    w.Put(root);
  }
  w.PutSize(c.objects.size());
  for (const auto& [id, o] : c.objects) PutObject(w, o);
  return w.bytes();
}

// Each item is inserted under the id it carries; a repeated id is a corrupt file.
template <typename M, typename V>
void InsertUnique(M& items, uint64_t id, V value, const fs::path& path, const char* what) {
  if (!items.emplace(id, std::move(value)).second) {
    core::ThrowInputError(path.string(),
                          std::string(what) + " " + std::to_string(id) + " appears twice");
  }
}

map::MapContents Deserialise(std::string_view bytes, const fs::path& path) {
  Reader r(bytes, path);
  map::MapContents c;
  r.Section("options");
  c.options.scale_factor = r.Get<double>();
  c.options.num_levels = r.Get<int32_t>();
  c.next_keyframe = r.Get<map::KeyframeId>();
  c.next_point = r.Get<map::PointId>();
  c.next_object = r.Get<map::ObjectId>();
  r.Section("keyframes");
  for (std::size_t n = r.GetCount(64); n > 0; --n) {
    map::Keyframe kf = GetKeyframe(r);
    InsertUnique(c.keyframes, kf.id, std::move(kf), path, "keyframe");
  }
  r.Section("points");
  for (std::size_t n = r.GetCount(64); n > 0; --n) {
    map::MapPoint p = GetPoint(r);
    InsertUnique(c.points, p.id, std::move(p), path, "point");
  }
  r.Section("erased keyframes");
  for (std::size_t n = r.GetCount(16); n > 0; --n) {
    const auto id = r.Get<map::KeyframeId>();
    map::ErasedKeyframe e;
    e.parent = r.Get<map::KeyframeId>();
    e.T_parent_kf = r.GetPose();
    InsertUnique(c.erased, id, e, path, "erased keyframe");
  }
  r.Section("segments");
  for (std::size_t n = r.GetCount(12); n > 0; --n) {
    const int segment = r.Get<int32_t>();
    if (!c.segment_roots.emplace(segment, r.Get<map::KeyframeId>()).second) {
      core::ThrowInputError(path.string(), "segment " + std::to_string(segment) + " appears twice");
    }
  }
  r.Section("objects");
  for (std::size_t n = r.GetCount(64); n > 0; --n) {
    map::MapObject o = GetObject(r);
    InsertUnique(c.objects, o.id, std::move(o), path, "object");
  }
  if (!r.done()) core::ThrowInputError(path.string(), "bytes left after the objects; corrupt map?");
  return c;
}

}  // namespace

void WriteMapFile(const fs::path& path, const map::MapContents& contents) {
  const std::string payload = Serialise(contents);
  const std::string packed = CompressZstd(payload, kZstdLevel);
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof(kMagic));
  h.version = kMapFileVersion;
  h.payload_bytes = payload.size();
  h.compressed_bytes = packed.size();
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(&h), sizeof(h));
    out.write(packed.data(), static_cast<std::streamsize>(packed.size()));
  });
}

map::MapContents ReadMapFile(const fs::path& path) {
  const std::string file = core::ReadFileToString(path);
  Header h{};
  if (file.size() < sizeof(Header) || std::memcmp(file.data(), kMagic, sizeof(kMagic)) != 0) {
    core::ThrowInputError(path.string(), "not a DSP-SLAM++ map file (no DSPMAP header)");
  }
  std::memcpy(&h, file.data(), sizeof(h));
  if (h.version != kMapFileVersion) {
    core::ThrowInputError(path.string(), "map file version " + std::to_string(h.version) +
                                             "; this build reads version " +
                                             std::to_string(kMapFileVersion));
  }
  if (h.compressed_bytes != file.size() - sizeof(Header)) {
    core::ThrowInputError(path.string(), "size " + std::to_string(file.size()) +
                                             " bytes, the header announces " +
                                             std::to_string(h.compressed_bytes + sizeof(Header)) +
                                             "; truncated file?");
  }
  const std::string payload = DecompressZstd(std::string_view(file).substr(sizeof(Header)),
                                             static_cast<std::size_t>(h.payload_bytes), path);
  map::MapContents contents = Deserialise(payload, path);
  try {
    map::CheckContents(contents);
  } catch (const std::invalid_argument& e) {
    core::ThrowInputError(path.string(), e.what());
  }
  return contents;
}

}  // namespace dspslam::io
