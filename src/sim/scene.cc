#include "sim/scene.h"

#include <embree3/rtcore.h>
#include <spdlog/spdlog.h>

#include <array>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

namespace dspslam::sim {
namespace {

void ErrorCallback(void* /*user*/, RTCError code, const char* message) {
  spdlog::error("embree error {}: {}", static_cast<int>(code), message ? message : "");
}

/// 3×4 column-major float transform of an SE3 (Embree's RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR).
std::array<float, 12> ColumnMajor(const geometry::SE3& T) {
  std::array<float, 12> m{};
  const auto& R = T.rotation();
  const auto& t = T.translation();
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) m[c * 3 + r] = static_cast<float>(R(r, c));
  for (int r = 0; r < 3; ++r) m[9 + r] = static_cast<float>(t(r));
  return m;
}

RTCScene TriangleScene(RTCDevice device, const float* vertices, size_t num_vertices,
                       const uint32_t* indices, size_t num_triangles, RTCBuildQuality quality) {
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneFlags(scene, RTC_SCENE_FLAG_ROBUST);
  rtcSetSceneBuildQuality(scene, quality);
  if (num_triangles > 0) {
    RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), num_vertices));
    auto* ix = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
        g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), num_triangles));
    if (!v || !ix) throw std::runtime_error("embree: cannot allocate geometry buffers");
    std::memcpy(v, vertices, num_vertices * 3 * sizeof(float));
    std::memcpy(ix, indices, num_triangles * 3 * sizeof(unsigned));
    rtcSetGeometryBuildQuality(g, quality);
    rtcCommitGeometry(g);
    rtcAttachGeometry(scene, g);
    rtcReleaseGeometry(g);
  }
  rtcCommitScene(scene);
  return scene;
}

void InitRay(RTCRay* r, const Eigen::Vector3f& o, const Eigen::Vector3f& d, float t_near,
             float t_far, float time) {
  r->org_x = o.x();
  r->org_y = o.y();
  r->org_z = o.z();
  r->dir_x = d.x();
  r->dir_y = d.y();
  r->dir_z = d.z();
  r->tnear = t_near;
  r->tfar = t_far;
  r->time = time;
  r->mask = 0xffffffffu;
  r->id = 0;
  r->flags = 0;
}

}  // namespace

struct RayScene::Impl {
  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  RTCScene world = nullptr;
  std::vector<RTCScene> objects;
  std::vector<RTCGeometry> instances;
  unsigned world_instance = RTC_INVALID_GEOMETRY_ID;
  std::vector<int> object_of_geometry;  ///< top-level geometry id → object index (-1 world)

  ~Impl() {
    for (RTCGeometry g : instances) rtcReleaseGeometry(g);
    if (top) rtcReleaseScene(top);
    for (RTCScene s : objects) rtcReleaseScene(s);
    if (world) rtcReleaseScene(world);
    if (device) rtcReleaseDevice(device);
  }

  int ObjectOf(unsigned inst_id) const {
    return inst_id < object_of_geometry.size() ? object_of_geometry[inst_id] : -1;
  }
};

RayScene::RayScene(const StaticMesh& world, const std::vector<const shape::Mesh*>& object_meshes)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.device = rtcNewDevice("threads=1");
  if (!m.device) {
    throw std::runtime_error("embree: cannot create a device (error " +
                             std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) + ")");
  }
  rtcSetDeviceErrorFunction(m.device, ErrorCallback, nullptr);

  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float));
  m.world = TriangleScene(m.device, world.vertices.empty() ? nullptr : world.vertices[0].data(),
                          world.vertices.size(),
                          world.triangles.empty() ? nullptr : world.triangles[0].data(),
                          world.triangles.size(), RTC_BUILD_QUALITY_HIGH);
  for (const shape::Mesh* mesh : object_meshes) {
    std::vector<uint32_t> idx;
    idx.reserve(mesh->triangles.size() * 3);
    for (const auto& t : mesh->triangles) {
      idx.push_back(static_cast<uint32_t>(t.x()));
      idx.push_back(static_cast<uint32_t>(t.y()));
      idx.push_back(static_cast<uint32_t>(t.z()));
    }
    m.objects.push_back(TriangleScene(
        m.device, mesh->vertices.empty() ? nullptr : mesh->vertices[0].data(),
        mesh->vertices.size(), idx.data(), mesh->triangles.size(), RTC_BUILD_QUALITY_MEDIUM));
  }

  m.top = rtcNewScene(m.device);
  rtcSetSceneFlags(m.top,
                   static_cast<RTCSceneFlags>(RTC_SCENE_FLAG_DYNAMIC | RTC_SCENE_FLAG_ROBUST));
  rtcSetSceneBuildQuality(m.top, RTC_BUILD_QUALITY_LOW);
  const std::array<float, 12> identity = ColumnMajor(geometry::SE3());
  {
    RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(g, m.world);
    rtcSetGeometryTimeStepCount(g, 1);
    rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity.data());
    rtcCommitGeometry(g);
    m.world_instance = rtcAttachGeometry(m.top, g);
    m.instances.push_back(g);
  }
  m.object_of_geometry.assign(m.world_instance + 1, -1);
  for (size_t k = 0; k < m.objects.size(); ++k) {
    RTCGeometry g = rtcNewGeometry(m.device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(g, m.objects[k]);
    rtcSetGeometryTimeStepCount(g, 2);
    rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity.data());
    rtcSetGeometryTransform(g, 1, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, identity.data());
    rtcCommitGeometry(g);
    const unsigned id = rtcAttachGeometry(m.top, g);
    m.instances.push_back(g);
    object_instances_.push_back(id);
    if (m.object_of_geometry.size() <= id) m.object_of_geometry.resize(id + 1, -1);
    m.object_of_geometry[id] = static_cast<int>(k);
  }
  rtcCommitScene(m.top);
}

RayScene::~RayScene() = default;

void RayScene::SetPoses(const std::vector<geometry::SE3>& T) { SetPoses(T, T); }

void RayScene::SetPoses(const std::vector<geometry::SE3>& T0,
                        const std::vector<geometry::SE3>& T1) {
  if (T0.size() != object_instances_.size() || T1.size() != object_instances_.size()) {
    throw std::logic_error("RayScene::SetPoses: one pose per object expected");
  }
  Impl& m = *impl_;
  for (size_t k = 0; k < object_instances_.size(); ++k) {
    RTCGeometry g = m.instances[k + 1];
    const auto a = ColumnMajor(T0[k]);
    const auto b = ColumnMajor(T1[k]);
    rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, a.data());
    rtcSetGeometryTransform(g, 1, RTC_FORMAT_FLOAT3X4_COLUMN_MAJOR, b.data());
    rtcCommitGeometry(g);
  }
  rtcCommitScene(m.top);
}

bool RayScene::Intersect(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float t_near,
                         float t_far, float time, RayHit* hit) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  InitRay(&rh.ray, org, dir, t_near, t_far, time);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->top, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  hit->t = rh.ray.tfar;
  hit->object = impl_->ObjectOf(rh.hit.instID[0]);
  hit->prim = rh.hit.primID;
  hit->u = rh.hit.u;
  hit->v = rh.hit.v;
  return true;
}

bool RayScene::Occluded(const Eigen::Vector3f& org, const Eigen::Vector3f& dir, float t_near,
                        float t_far, float time) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r;
  InitRay(&r, org, dir, t_near, t_far, time);
  rtcOccluded1(impl_->top, &ctx, &r);
  return r.tfar < 0.f;
}

void RayScene::Intersect16(const float* ox, const float* oy, const float* oz, const float* dx,
                           const float* dy, const float* dz, const int* valid, float t_near,
                           float t_far, float time, RayHit* hits) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  alignas(64) RTCRayHit16 rh;
  alignas(64) int v[16];
  for (int i = 0; i < 16; ++i) {
    v[i] = valid[i] ? -1 : 0;
    rh.ray.org_x[i] = ox[i];
    rh.ray.org_y[i] = oy[i];
    rh.ray.org_z[i] = oz[i];
    rh.ray.dir_x[i] = dx[i];
    rh.ray.dir_y[i] = dy[i];
    rh.ray.dir_z[i] = dz[i];
    rh.ray.tnear[i] = t_near;
    rh.ray.tfar[i] = t_far;
    rh.ray.time[i] = time;
    rh.ray.mask[i] = 0xffffffffu;
    rh.ray.id[i] = static_cast<unsigned>(i);
    rh.ray.flags[i] = 0;
    rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0][i] = RTC_INVALID_GEOMETRY_ID;
  }
  rtcIntersect16(v, impl_->top, &ctx, &rh);
  for (int i = 0; i < 16; ++i) {
    if (!valid[i] || rh.hit.geomID[i] == RTC_INVALID_GEOMETRY_ID) {
      hits[i].t = -1.f;
      continue;
    }
    hits[i].t = rh.ray.tfar[i];
    hits[i].object = impl_->ObjectOf(rh.hit.instID[0][i]);
    hits[i].prim = rh.hit.primID[i];
    hits[i].u = rh.hit.u[i];
    hits[i].v = rh.hit.v[i];
  }
}

void RayScene::Occluded16(const float* ox, const float* oy, const float* oz, const float* dx,
                          const float* dy, const float* dz, const int* valid, const float* t_near,
                          float t_far, float time, bool* occluded) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(64) RTCRay16 r;
  alignas(64) int v[16];
  for (int i = 0; i < 16; ++i) {
    v[i] = valid[i] ? -1 : 0;
    r.org_x[i] = ox[i];
    r.org_y[i] = oy[i];
    r.org_z[i] = oz[i];
    r.dir_x[i] = dx[i];
    r.dir_y[i] = dy[i];
    r.dir_z[i] = dz[i];
    r.tnear[i] = t_near[i];
    r.tfar[i] = t_far;
    r.time[i] = time;
    r.mask[i] = 0xffffffffu;
    r.id[i] = static_cast<unsigned>(i);
    r.flags[i] = 0;
  }
  rtcOccluded16(v, impl_->top, &ctx, &r);
  for (int i = 0; i < 16; ++i) occluded[i] = valid[i] && r.tfar[i] < 0.f;
}

}  // namespace dspslam::sim
