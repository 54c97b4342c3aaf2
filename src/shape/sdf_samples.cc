#include "shape/sdf_samples.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <utility>

#include "shape/shape_metrics.h"

namespace dspslam::shape {

using Eigen::Vector3d;

// ---------------------------------------------------------------------------------------------
// Random numbers

int DeterministicRng::Index(int n) {
  const int i = static_cast<int>(Uniform() * n);
  return std::min(i, n - 1);
}

double DeterministicRng::Normal() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  const double u1 = 1.0 - Uniform();  // (0, 1]
  const double u2 = Uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double theta = 2.0 * std::numbers::pi * u2;
  spare_ = r * std::sin(theta);
  has_spare_ = true;
  return r * std::cos(theta);
}

std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t index) {
  auto mix = [](std::uint64_t z) {
    z += 0x9e3779b97f4a7c15ULL;
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  return mix(mix(seed) ^ (index * 0xd1b54a32d192ed03ULL + 0x632be59bd9b4e019ULL));
}

// ---------------------------------------------------------------------------------------------
// Options and normalisation

void SdfSampleOptions::Check() const {
  auto fail = [](const std::string& field, const std::string& what) {
    throw std::invalid_argument("SdfSampleOptions." + field + ": " + what);
  };
  if (num_samples < 1) fail("num_samples", "must be ≥ 1");
  for (auto [name, value] : {std::pair{"fine_sigma", fine_sigma},
                             {"coarse_sigma", coarse_sigma},
                             {"wide_sigma", wide_sigma},
                             {"uniform_radius", uniform_radius}}) {
    if (!(value > 0.0) || !std::isfinite(value)) fail(name, "must be positive");
  }
  for (auto [name, value] : {std::pair{"fine_fraction", fine_fraction},
                             {"coarse_fraction", coarse_fraction},
                             {"wide_fraction", wide_fraction}}) {
    if (!(value >= 0.0 && value <= 1.0)) fail(name, "must be in [0, 1]");
  }
  if (fine_fraction + coarse_fraction + wide_fraction > 1.0 + 1e-12) {
    fail("fine_fraction", "fine + coarse + wide fractions exceed 1");
  }
  if (mesh_resolution < 8) fail("mesh_resolution", "must be ≥ 8");
  if (sign_rays < 1 || sign_rays % 2 == 0) fail("sign_rays", "must be odd and ≥ 1");
}

SdfNormalisation SdfNormalisation::FromBox(const Eigen::AlignedBox3d& box) {
  if (box.isEmpty() || !(box.sizes().minCoeff() > 0.0) || !box.sizes().allFinite()) {
    throw std::invalid_argument("SdfNormalisation: empty, flat or non-finite box");
  }
  SdfNormalisation n;
  n.center = box.center();
  n.box = box.sizes();
  n.scale = 0.5 * n.box.norm();
  return n;
}

// ---------------------------------------------------------------------------------------------
// Surface sampling

void SampleSurface(const Mesh& mesh, int count, std::uint64_t seed, Eigen::Matrix3Xd* points,
                   Eigen::Matrix3Xd* normals) {
  const int f = mesh.num_triangles();
  std::vector<double> cumulative(f);
  double total = 0.0;
  for (int t = 0; t < f; ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const Vector3d a = mesh.vertices[tri[0]].cast<double>();
    const Vector3d b = mesh.vertices[tri[1]].cast<double>();
    const Vector3d c = mesh.vertices[tri[2]].cast<double>();
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative[t] = total;
  }
  if (count > 0 && !(total > 0.0)) {
    throw std::invalid_argument("SampleSurface: the mesh has no area");
  }
  points->resize(3, count);
  if (normals) normals->resize(3, count);
  DeterministicRng rng(seed);
  for (int i = 0; i < count; ++i) {
    const double r = rng.Uniform() * total;
    int t = static_cast<int>(std::upper_bound(cumulative.begin(), cumulative.end(), r) -
                             cumulative.begin());
    t = std::min(t, f - 1);
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const Vector3d a = mesh.vertices[tri[0]].cast<double>();
    const Vector3d b = mesh.vertices[tri[1]].cast<double>();
    const Vector3d c = mesh.vertices[tri[2]].cast<double>();
    double u = rng.Uniform(), v = rng.Uniform();
    if (u + v > 1.0) {
      u = 1.0 - u;
      v = 1.0 - v;
    }
    points->col(i) = a + u * (b - a) + v * (c - a);
    if (normals) {
      const Vector3d n = (b - a).cross(c - a);
      const double len = n.norm();
      normals->col(i) = len > 0.0 ? Vector3d(n / len) : Vector3d::Zero();
    }
  }
}

namespace {

// Fills the sample positions (normalised frame) from unit-sphere-scaled surface points.
// surface: normalised surface points. Returns the positions; the caller computes the SDF.
Eigen::Matrix3Xd SamplePositions(const Eigen::Matrix3Xd& surface, const SdfSampleOptions& o,
                                 DeterministicRng* rng) {
  const int n = o.num_samples;
  const int n_fine = static_cast<int>(std::lround(o.fine_fraction * n));
  const int n_coarse = static_cast<int>(std::lround(o.coarse_fraction * n));
  const int n_wide =
      std::min(n - n_fine - n_coarse, static_cast<int>(std::lround(o.wide_fraction * n)));
  const int n_near = n_fine + n_coarse + n_wide;
  Eigen::Matrix3Xd out(3, n);
  const int m = static_cast<int>(surface.cols());
  for (int i = 0; i < n_near; ++i) {
    const double sigma = i < n_fine              ? o.fine_sigma
                         : i < n_fine + n_coarse ? o.coarse_sigma
                                                 : o.wide_sigma;
    const Vector3d base = surface.col(i % m);
    const double dx = rng->Normal(), dy = rng->Normal(), dz = rng->Normal();
    out.col(i) = base + sigma * Vector3d(dx, dy, dz);
  }
  for (int i = n_near; i < n; ++i) {
    Vector3d p;
    do {
      const double x = rng->Uniform(-1.0, 1.0), y = rng->Uniform(-1.0, 1.0),
                   z = rng->Uniform(-1.0, 1.0);
      p = Vector3d(x, y, z);
    } while (p.squaredNorm() > 1.0);
    out.col(i) = o.uniform_radius * p;
  }
  return out;
}

}  // namespace

SdfSamples SampleShapeSdf(const ParametricShape& shape, const SdfSampleOptions& options,
                          std::uint64_t seed) {
  options.Check();
  SdfSamples result;
  result.normalisation = SdfNormalisation::FromBox(shape.Box());
  const SdfNormalisation& norm = result.normalisation;
  const Mesh mesh = shape.ToMesh(options.mesh_resolution);
  const int near = options.num_samples;  // at most one surface point per sample
  Eigen::Matrix3Xd surface, normals;
  SampleSurface(mesh, near, DeriveSeed(seed, 1), &surface, &normals);
  // Project the marching-cubes points onto the exact zero level (one step along the normal).
  for (int i = 0; i < surface.cols(); ++i) {
    const Vector3d p = surface.col(i);
    const double d = shape.Sdf(p);
    const Vector3d q = p - d * normals.col(i);
    if (std::abs(shape.Sdf(q)) < std::abs(d)) surface.col(i) = q;
  }
  surface = (surface.colwise() - norm.center) / norm.scale;
  DeterministicRng rng(DeriveSeed(seed, 2));
  const Eigen::Matrix3Xd positions = SamplePositions(surface, options, &rng);
  Eigen::Matrix3Xd metres = (positions * norm.scale).colwise() + norm.center;
  Eigen::VectorXd sdf;
  shape.SdfBatch(metres, &sdf);
  result.points = positions.cast<float>();
  result.sdf = (sdf / norm.scale).cast<float>();
  result.name = shape.family();
  return result;
}

// ---------------------------------------------------------------------------------------------
// Mesh SDF with a robust sign

struct MeshSdf::Impl {
  struct Node {
    Eigen::AlignedBox3d box;
    int begin = 0, end = 0;
    int left = -1, right = -1;
  };
  std::vector<Vector3d> a, b, c;  // triangles in tree order
  std::vector<Node> nodes;
  std::vector<Vector3d> directions;
  std::unique_ptr<MeshDistance> distance;

  int Build(std::vector<int>* order, const std::vector<Vector3d>& centroid, int begin, int end,
            const std::vector<Eigen::AlignedBox3d>& boxes) {
    Node node;
    node.begin = begin;
    node.end = end;
    for (int i = begin; i < end; ++i) node.box.extend(boxes[(*order)[i]]);
    const int index = static_cast<int>(nodes.size());
    nodes.push_back(node);
    if (end - begin <= 4) return index;
    Eigen::AlignedBox3d cbox;
    for (int i = begin; i < end; ++i) cbox.extend(centroid[(*order)[i]]);
    int axis = 0;
    cbox.sizes().maxCoeff(&axis);
    const int mid = (begin + end) / 2;
    std::nth_element(order->begin() + begin, order->begin() + mid, order->begin() + end,
                     [&](int x, int y) {
                       if (centroid[x][axis] != centroid[y][axis]) {
                         return centroid[x][axis] < centroid[y][axis];
                       }
                       return x < y;
                     });
    const int left = Build(order, centroid, begin, mid, boxes);
    const int right = Build(order, centroid, mid, end, boxes);
    nodes[index].left = left;
    nodes[index].right = right;
    return index;
  }

  static bool RayHitsBox(const Eigen::AlignedBox3d& box, const Vector3d& o, const Vector3d& inv) {
    double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
    for (int k = 0; k < 3; ++k) {
      double near = (box.min()[k] - o[k]) * inv[k];
      double far = (box.max()[k] - o[k]) * inv[k];
      if (near > far) std::swap(near, far);
      t0 = std::max(t0, near);
      t1 = std::min(t1, far);
      if (t0 > t1) return false;
    }
    return true;
  }

  // Möller–Trumbore, counting hits with t > 0.
  static bool RayHitsTriangle(const Vector3d& o, const Vector3d& d, const Vector3d& a,
                              const Vector3d& b, const Vector3d& c) {
    const Vector3d e1 = b - a, e2 = c - a;
    const Vector3d p = d.cross(e2);
    const double det = e1.dot(p);
    if (std::abs(det) < 1e-300) return false;
    const double inv = 1.0 / det;
    const Vector3d s = o - a;
    const double u = s.dot(p) * inv;
    if (u < 0.0 || u > 1.0) return false;
    const Vector3d q = s.cross(e1);
    const double v = d.dot(q) * inv;
    if (v < 0.0 || u + v > 1.0) return false;
    return e2.dot(q) * inv > 0.0;
  }

  int CountHits(const Vector3d& o, const Vector3d& d) const {
    const Vector3d inv(1.0 / d.x(), 1.0 / d.y(), 1.0 / d.z());
    int hits = 0;
    int stack[128];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& node = nodes[stack[--top]];
      if (!RayHitsBox(node.box, o, inv)) continue;
      if (node.left < 0) {
        for (int i = node.begin; i < node.end; ++i) hits += RayHitsTriangle(o, d, a[i], b[i], c[i]);
      } else {
        stack[top++] = node.left;
        stack[top++] = node.right;
      }
    }
    return hits;
  }
};

MeshSdf::MeshSdf(const Mesh& mesh, int sign_rays) : impl_(std::make_unique<Impl>()) {
  if (mesh.triangles.empty()) throw std::invalid_argument("MeshSdf: the mesh has no triangles");
  if (sign_rays < 1) throw std::invalid_argument("MeshSdf: sign_rays must be ≥ 1");
  Impl& m = *impl_;
  const int f = mesh.num_triangles();
  std::vector<Vector3d> centroid(f);
  std::vector<Eigen::AlignedBox3d> boxes(f);
  std::vector<int> order(f);
  for (int t = 0; t < f; ++t) {
    order[t] = t;
    const Eigen::Vector3i& tri = mesh.triangles[t];
    Eigen::AlignedBox3d box;
    for (int k = 0; k < 3; ++k) box.extend(mesh.vertices[tri[k]].cast<double>());
    boxes[t] = box;
    centroid[t] = box.center();
  }
  m.Build(&order, centroid, 0, f, boxes);
  m.a.resize(f);
  m.b.resize(f);
  m.c.resize(f);
  for (int i = 0; i < f; ++i) {
    const Eigen::Vector3i& tri = mesh.triangles[order[i]];
    m.a[i] = mesh.vertices[tri[0]].cast<double>();
    m.b[i] = mesh.vertices[tri[1]].cast<double>();
    m.c[i] = mesh.vertices[tri[2]].cast<double>();
  }
  // Fibonacci-sphere directions with an irrational tilt, so none is axis-aligned.
  const double golden = std::numbers::pi * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < sign_rays; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / sign_rays;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * i + 0.3183;
    Vector3d d(r * std::cos(phi), r * std::sin(phi), z);
    d = Eigen::AngleAxisd(0.2718, Vector3d(0.48, 0.6, 0.64).normalized()) * d;
    for (int k = 0; k < 3; ++k) {
      if (std::abs(d[k]) < 1e-6) d[k] = 1e-6;
    }
    m.directions.push_back(d.normalized());
  }
  m.distance = std::make_unique<MeshDistance>(mesh);
}

MeshSdf::~MeshSdf() = default;
MeshSdf::MeshSdf(MeshSdf&&) noexcept = default;
MeshSdf& MeshSdf::operator=(MeshSdf&&) noexcept = default;

bool MeshSdf::Inside(const Vector3d& p) const {
  int inside = 0;
  for (const Vector3d& d : impl_->directions) inside += impl_->CountHits(p, d) % 2;
  return 2 * inside > static_cast<int>(impl_->directions.size());
}

double MeshSdf::UnsignedDistance(const Vector3d& p) const { return impl_->distance->Distance(p); }

double MeshSdf::Sdf(const Vector3d& p) const {
  const double d = UnsignedDistance(p);
  return Inside(p) ? -d : d;
}

SdfSamples SampleMeshSdf(const Mesh& mesh, const SdfSampleOptions& options, std::uint64_t seed) {
  options.Check();
  if (mesh.triangles.empty()) throw std::invalid_argument("SampleMeshSdf: mesh has no triangles");
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3i& tri : mesh.triangles) {
    for (int k = 0; k < 3; ++k) box.extend(mesh.vertices[tri[k]].cast<double>());
  }
  SdfSamples result;
  result.normalisation = SdfNormalisation::FromBox(box);
  const SdfNormalisation& norm = result.normalisation;
  Eigen::Matrix3Xd surface;
  SampleSurface(mesh, options.num_samples, DeriveSeed(seed, 1), &surface, nullptr);
  surface = (surface.colwise() - norm.center) / norm.scale;
  DeterministicRng rng(DeriveSeed(seed, 2));
  const Eigen::Matrix3Xd positions = SamplePositions(surface, options, &rng);
  const MeshSdf sdf(mesh, options.sign_rays);
  result.points = positions.cast<float>();
  result.sdf.resize(positions.cols());
  for (Eigen::Index i = 0; i < positions.cols(); ++i) {
    const Vector3d p = positions.col(i) * norm.scale + norm.center;
    result.sdf(i) = static_cast<float>(sdf.Sdf(p) / norm.scale);
  }
  return result;
}

}  // namespace dspslam::shape
