#include "shape/shape_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>

#include "shape/shape_family.h"  // UnitUniform

namespace dspslam::shape {
namespace {

constexpr int kLeafSize = 8;
constexpr int kBvhLeafSize = 4;

double BoxDistanceSquared(const Eigen::AlignedBox3d& box, const Vec3& p) {
  return (box.min() - p).cwiseMax(p - box.max()).cwiseMax(0.0).squaredNorm();
}

}  // namespace

Eigen::Matrix3Xd SamplePointsOnMesh(const Mesh& mesh, int count, std::uint64_t seed) {
  CheckMesh(mesh);
  if (count < 0) throw std::invalid_argument("SamplePointsOnMesh: negative count");
  Eigen::Matrix3Xd out(3, count);
  if (count == 0) return out;
  std::vector<double> cumulative(mesh.triangles.size());
  double total = 0.0;
  for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
    const Eigen::Vector3i& t = mesh.triangles[i];
    const Vec3 a = mesh.vertices[t[0]].cast<double>();
    const Vec3 b = mesh.vertices[t[1]].cast<double>();
    const Vec3 c = mesh.vertices[t[2]].cast<double>();
    total += 0.5 * (b - a).cross(c - a).norm();
    cumulative[i] = total;
  }
  if (!(total > 0.0)) throw std::invalid_argument("SamplePointsOnMesh: the mesh has no area");
  std::mt19937_64 rng(seed);
  for (int i = 0; i < count; ++i) {
    const double u0 = UnitUniform(rng()) * total;
    const double u1 = UnitUniform(rng());
    const double u2 = UnitUniform(rng());
    std::size_t tri = static_cast<std::size_t>(
        std::upper_bound(cumulative.begin(), cumulative.end(), u0) - cumulative.begin());
    tri = std::min(tri, cumulative.size() - 1);
    const Eigen::Vector3i& t = mesh.triangles[tri];
    const Vec3 a = mesh.vertices[t[0]].cast<double>();
    const Vec3 b = mesh.vertices[t[1]].cast<double>();
    const Vec3 c = mesh.vertices[t[2]].cast<double>();
    const double s = std::sqrt(u1);
    out.col(i) = (1.0 - s) * a + s * (1.0 - u2) * b + s * u2 * c;
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// KdTree

KdTree::KdTree(const Eigen::Matrix3Xd& points) : points_(points) {
  order_.resize(static_cast<std::size_t>(points.cols()));
  std::iota(order_.begin(), order_.end(), 0);
  if (!order_.empty()) {
    nodes_.reserve(2 * order_.size() / kLeafSize + 2);
    Build(0, static_cast<int>(order_.size()));
  }
  Eigen::Matrix3Xd sorted(3, points.cols());
  for (std::size_t i = 0; i < order_.size(); ++i) {
    sorted.col(static_cast<Eigen::Index>(i)) = points.col(order_[i]);
  }
  points_ = std::move(sorted);
}

int KdTree::Build(int begin, int end) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{begin, end, -1, -1, 0, 0.0});
  if (end - begin <= kLeafSize) return id;
  Vec3 lo = Vec3::Constant(std::numeric_limits<double>::infinity());
  Vec3 hi = -lo;
  for (int i = begin; i < end; ++i) {
    lo = lo.cwiseMin(points_.col(order_[i]));
    hi = hi.cwiseMax(points_.col(order_[i]));
  }
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  const int mid = (begin + end) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [this, axis](int a, int b) { return points_(axis, a) < points_(axis, b); });
  const double split = points_(axis, order_[mid]);
  const int left = Build(begin, mid);
  const int right = Build(mid, end);
  nodes_[id].left = left;
  nodes_[id].right = right;
  nodes_[id].axis = axis;
  nodes_[id].split = split;
  return id;
}

void KdTree::NearestIn(int node_id, const Vec3& q, Neighbor* best, double* best_d2) const {
  const Node& node = nodes_[node_id];
  if (node.left < 0) {
    for (int i = node.begin; i < node.end; ++i) {
      const double d2 = (points_.col(i) - q).squaredNorm();
      if (d2 < *best_d2) {
        *best_d2 = d2;
        best->index = order_[i];
      }
    }
    return;
  }
  const double diff = q[node.axis] - node.split;
  const int near = diff < 0.0 ? node.left : node.right;
  const int far = diff < 0.0 ? node.right : node.left;
  NearestIn(near, q, best, best_d2);
  if (diff * diff < *best_d2) NearestIn(far, q, best, best_d2);
}

KdTree::Neighbor KdTree::Nearest(const Vec3& query) const {
  Neighbor best;
  if (nodes_.empty()) return best;
  double best_d2 = std::numeric_limits<double>::infinity();
  NearestIn(0, query, &best, &best_d2);
  best.distance = std::sqrt(best_d2);
  return best;
}

void KdTree::RadiusIn(int node_id, const Vec3& q, double r2, std::vector<int>* out) const {
  const Node& node = nodes_[node_id];
  if (node.left < 0) {
    for (int i = node.begin; i < node.end; ++i) {
      if ((points_.col(i) - q).squaredNorm() <= r2) out->push_back(order_[i]);
    }
    return;
  }
  const double diff = q[node.axis] - node.split;
  if (diff < 0.0 || diff * diff <= r2) RadiusIn(node.left, q, r2, out);
  if (diff >= 0.0 || diff * diff <= r2) RadiusIn(node.right, q, r2, out);
}

std::vector<int> KdTree::WithinRadius(const Vec3& query, double radius) const {
  std::vector<int> out;
  if (!nodes_.empty() && radius >= 0.0) RadiusIn(0, query, radius * radius, &out);
  return out;
}

Eigen::VectorXd NearestDistances(const Eigen::Matrix3Xd& from, const KdTree& to) {
  if (to.size() == 0) throw std::invalid_argument("NearestDistances: empty tree");
  Eigen::VectorXd d(from.cols());
  for (Eigen::Index i = 0; i < from.cols(); ++i) d(i) = to.Nearest(from.col(i)).distance;
  return d;
}

// ---------------------------------------------------------------------------------------------
// MeshDistance

Vec3 ClosestPointOnTriangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  // Ericson, Real-Time Collision Detection, 5.1.5.
  const Vec3 ab = b - a, ac = c - a, ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return a;
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return b;
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    const double v = d1 / (d1 - d3);
    return a + v * ab;
  }
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return c;
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    const double w = d2 / (d2 - d6);
    return a + w * ac;
  }
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0) {
    const double w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return b + w * (c - b);
  }
  const double denom = va + vb + vc;
  if (!(std::abs(denom) > 0.0)) return a;  // degenerate triangle
  const double v = vb / denom, w = vc / denom;
  return a + ab * v + ac * w;
}

MeshDistance::MeshDistance(const Mesh& mesh) {
  CheckMesh(mesh);
  if (mesh.triangles.empty()) throw std::invalid_argument("MeshDistance: mesh has no triangles");
  const std::size_t n = mesh.triangles.size();
  order_.resize(n);
  std::iota(order_.begin(), order_.end(), 0);
  centroid_.resize(n);
  std::vector<Vec3> a(n), b(n), c(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3i& t = mesh.triangles[i];
    a[i] = mesh.vertices[t[0]].cast<double>();
    b[i] = mesh.vertices[t[1]].cast<double>();
    c[i] = mesh.vertices[t[2]].cast<double>();
    centroid_[i] = (a[i] + b[i] + c[i]) / 3.0;
  }
  a_ = a;
  b_ = b;
  c_ = c;
  nodes_.reserve(2 * n / kBvhLeafSize + 2);
  Build(0, static_cast<int>(n));
  // Reorder the corners into tree order for locality.
  for (std::size_t i = 0; i < n; ++i) {
    a_[i] = a[order_[i]];
    b_[i] = b[order_[i]];
    c_[i] = c[order_[i]];
  }
  centroid_.clear();
  centroid_.shrink_to_fit();
}

int MeshDistance::Build(int begin, int end) {
  const int id = static_cast<int>(nodes_.size());
  nodes_.push_back(Node{});
  Eigen::AlignedBox3d box, centroids;
  for (int i = begin; i < end; ++i) {
    const int t = order_[i];
    box.extend(a_[t]);
    box.extend(b_[t]);
    box.extend(c_[t]);
    centroids.extend(centroid_[t]);
  }
  nodes_[id].box = box;
  nodes_[id].begin = begin;
  nodes_[id].end = end;
  if (end - begin <= kBvhLeafSize) return id;
  int axis = 0;
  centroids.sizes().maxCoeff(&axis);
  const int mid = (begin + end) / 2;
  std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                   [this, axis](int x, int y) { return centroid_[x][axis] < centroid_[y][axis]; });
  const int left = Build(begin, mid);
  const int right = Build(mid, end);
  nodes_[id].left = left;
  nodes_[id].right = right;
  return id;
}

void MeshDistance::ClosestIn(int node_id, const Vec3& q, Closest* best, double* best_d2) const {
  const Node& node = nodes_[node_id];
  if (node.left < 0) {
    for (int i = node.begin; i < node.end; ++i) {
      const Vec3 p = ClosestPointOnTriangle(q, a_[i], b_[i], c_[i]);
      const double d2 = (p - q).squaredNorm();
      if (d2 < *best_d2) {
        *best_d2 = d2;
        best->point = p;
        best->triangle = order_[i];
      }
    }
    return;
  }
  const double dl = BoxDistanceSquared(nodes_[node.left].box, q);
  const double dr = BoxDistanceSquared(nodes_[node.right].box, q);
  const int first = dl <= dr ? node.left : node.right;
  const int second = dl <= dr ? node.right : node.left;
  if (std::min(dl, dr) < *best_d2) ClosestIn(first, q, best, best_d2);
  if (std::max(dl, dr) < *best_d2) ClosestIn(second, q, best, best_d2);
}

MeshDistance::Closest MeshDistance::ClosestPoint(const Vec3& query) const {
  Closest best;
  double best_d2 = std::numeric_limits<double>::infinity();
  ClosestIn(0, query, &best, &best_d2);
  best.distance = std::sqrt(best_d2);
  return best;
}

// ---------------------------------------------------------------------------------------------
// Chamfer and F-score

ShapeComparison ComparePointSets(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b,
                                 double fscore_threshold) {
  if (a.cols() == 0 || b.cols() == 0) {
    throw std::invalid_argument("ComparePointSets: empty point set");
  }
  const KdTree tree_a(a), tree_b(b);
  const Eigen::VectorXd da = NearestDistances(a, tree_b);
  const Eigen::VectorXd db = NearestDistances(b, tree_a);
  ShapeComparison out;
  out.chamfer.a_to_b = da.mean();
  out.chamfer.b_to_a = db.mean();
  out.chamfer.chamfer = 0.5 * (out.chamfer.a_to_b + out.chamfer.b_to_a);
  FScoreResult& f = out.fscore;
  f.threshold = fscore_threshold;
  f.precision = static_cast<double>((da.array() <= fscore_threshold).count()) /
                static_cast<double>(da.size());
  f.recall = static_cast<double>((db.array() <= fscore_threshold).count()) /
             static_cast<double>(db.size());
  f.fscore =
      f.precision + f.recall > 0.0 ? 2.0 * f.precision * f.recall / (f.precision + f.recall) : 0.0;
  return out;
}

ChamferResult ChamferDistance(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b) {
  return ComparePointSets(a, b, 0.0).chamfer;
}

FScoreResult FScore(const Eigen::Matrix3Xd& a, const Eigen::Matrix3Xd& b, double threshold) {
  if (!(threshold > 0.0)) throw std::invalid_argument("FScore: threshold must be > 0");
  return ComparePointSets(a, b, threshold).fscore;
}

void ShapeMetricsOptions::Check() const {
  if (num_samples < 1) throw std::invalid_argument("ShapeMetricsOptions: num_samples < 1");
  if (fscore_threshold < 0.0) {
    throw std::invalid_argument("ShapeMetricsOptions: fscore_threshold < 0");
  }
  if (fscore_threshold == 0.0 && !(fscore_fraction > 0.0)) {
    throw std::invalid_argument("ShapeMetricsOptions: fscore_fraction must be > 0");
  }
}

ShapeComparison CompareMeshes(const Mesh& predicted, const Mesh& reference,
                              const ShapeMetricsOptions& options) {
  options.Check();
  const Eigen::Matrix3Xd a = SamplePointsOnMesh(predicted, options.num_samples, options.seed);
  const Eigen::Matrix3Xd b = SamplePointsOnMesh(reference, options.num_samples, options.seed);
  double tau = options.fscore_threshold;
  if (tau == 0.0) tau = options.fscore_fraction * MeshBounds(reference).sizes().maxCoeff();
  return ComparePointSets(a, b, tau);
}

}  // namespace dspslam::shape
