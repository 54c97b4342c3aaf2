#include "shape/shape_metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "core/timing.h"
#include "shape/marching_cubes.h"

namespace dspslam::shape {
namespace {

using Box = Eigen::AlignedBox3d;

Mesh SphereMesh(double r, int resolution = 64) {
  const BatchSdf sdf = [r](const Eigen::Matrix3Xf& p, Eigen::VectorXf* d) {
    *d = (p.colwise().norm().array() - static_cast<float>(r)).matrix().transpose();
  };
  MarchingCubesOptions o;
  o.resolution = resolution;
  const double b = 1.2 * r;
  return MarchingCubes(sdf, Box(Vec3::Constant(-b), Vec3::Constant(b)), o);
}

/// Two unit squares in z = 0 and z = 1, the second 3 times larger in area.
Mesh TwoSquares() {
  Mesh m;
  const float s = std::sqrt(3.0f);
  m.vertices = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                {0, 0, 1}, {s, 0, 1}, {s, s, 1}, {0, s, 1}};
  m.triangles = {{0, 1, 2}, {0, 2, 3}, {4, 5, 6}, {4, 6, 7}};
  return m;
}

Eigen::Matrix3Xd RandomPoints(int n, std::uint64_t seed, double scale) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  Eigen::Matrix3Xd p(3, n);
  for (int i = 0; i < n; ++i) p.col(i) = Vec3(u(rng), u(rng), u(rng));
  return p;
}

TEST(ShapeMetrics, SamplingIsDeterministicUniformAndOnTheSurface) {
  const Mesh squares = TwoSquares();
  const Eigen::Matrix3Xd a = SamplePointsOnMesh(squares, 20000, 7);
  const Eigen::Matrix3Xd b = SamplePointsOnMesh(squares, 20000, 7);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, SamplePointsOnMesh(squares, 20000, 8));
  const double upper = static_cast<double>((a.row(2).array() > 0.5).count()) / a.cols();
  EXPECT_NEAR(upper, 0.75, 0.01);  // area ratio 3 : 1
  // Uniform within a square: mean at the centre.
  double mx = 0.0;
  int n = 0;
  for (int i = 0; i < a.cols(); ++i) {
    if (a(2, i) < 0.5) {
      mx += a(0, i);
      ++n;
    }
  }
  EXPECT_NEAR(mx / n, 0.5, 0.02);
  // On the surface.
  const Mesh sphere = SphereMesh(1.0);
  const MeshDistance dist(sphere);
  const Eigen::Matrix3Xd s = SamplePointsOnMesh(sphere, 2000, 1);
  for (int i = 0; i < s.cols(); ++i) EXPECT_LT(dist.Distance(s.col(i)), 1e-6);
  EXPECT_EQ(SamplePointsOnMesh(sphere, 0, 1).cols(), 0);
  EXPECT_THROW(SamplePointsOnMesh(Mesh{}, 5, 1), std::invalid_argument);
}

TEST(ShapeMetrics, KdTreeMatchesBruteForce) {
  const Eigen::Matrix3Xd pts = RandomPoints(5000, 1, 1.0);
  const Eigen::Matrix3Xd queries = RandomPoints(1000, 2, 1.2);
  const core::Timer timer;
  const KdTree tree(pts);
  const double build_ms = timer.ElapsedMs();
  for (int q = 0; q < queries.cols(); ++q) {
    int best = -1;
    double best_d = 1e9;
    for (int i = 0; i < pts.cols(); ++i) {
      const double d = (pts.col(i) - queries.col(q)).norm();
      if (d < best_d) {
        best_d = d;
        best = i;
      }
    }
    const KdTree::Neighbor nn = tree.Nearest(queries.col(q));
    EXPECT_EQ(nn.index, best);
    EXPECT_DOUBLE_EQ(nn.distance, best_d);
    if (q < 50) {
      std::vector<int> within = tree.WithinRadius(queries.col(q), 0.2);
      std::sort(within.begin(), within.end());
      std::vector<int> expected;
      for (int i = 0; i < pts.cols(); ++i) {
        if ((pts.col(i) - queries.col(q)).norm() <= 0.2) expected.push_back(i);
      }
      EXPECT_EQ(within, expected);
    }
  }
  // Speed: 30 000 points, 30 000 queries.
  const Eigen::Matrix3Xd big = RandomPoints(30000, 3, 1.0);
  const Eigen::Matrix3Xd bigq = RandomPoints(30000, 4, 1.0);
  const core::Timer t2;
  const KdTree big_tree(big);
  const double big_build = t2.ElapsedMs();
  const Eigen::VectorXd d = NearestDistances(bigq, big_tree);
  std::printf("[ kd-tree ] build 5000 pts %.2f ms; 30000 pts %.1f ms, 30000 queries %.1f ms\n",
              build_ms, big_build, t2.ElapsedMs() - big_build);
  EXPECT_EQ(d.size(), 30000);
  EXPECT_EQ(KdTree(Eigen::Matrix3Xd(3, 0)).Nearest(Vec3::Zero()).index, -1);
}

TEST(ShapeMetrics, MeshDistanceMatchesBruteForce) {
  const Mesh sphere = SphereMesh(0.5, 24);
  const MeshDistance dist(sphere);
  const Eigen::Matrix3Xd queries = RandomPoints(300, 5, 1.0);
  for (int q = 0; q < queries.cols(); ++q) {
    double best = 1e9;
    for (const Eigen::Vector3i& t : sphere.triangles) {
      const Vec3 p = ClosestPointOnTriangle(queries.col(q), sphere.vertices[t[0]].cast<double>(),
                                            sphere.vertices[t[1]].cast<double>(),
                                            sphere.vertices[t[2]].cast<double>());
      best = std::min(best, (p - queries.col(q)).norm());
    }
    const MeshDistance::Closest c = dist.ClosestPoint(queries.col(q));
    EXPECT_NEAR(c.distance, best, 1e-12);
    EXPECT_NEAR((c.point - queries.col(q)).norm(), c.distance, 1e-12);
    EXPECT_GE(c.triangle, 0);
  }
  // Closest point on a triangle: vertex, edge and face regions.
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  EXPECT_EQ(ClosestPointOnTriangle(Vec3(-1, -1, 0), a, b, c), a);
  EXPECT_EQ(ClosestPointOnTriangle(Vec3(2, -0.5, 0), a, b, c), b);
  EXPECT_TRUE(ClosestPointOnTriangle(Vec3(0.5, -1, 3), a, b, c).isApprox(Vec3(0.5, 0, 0)));
  EXPECT_TRUE(ClosestPointOnTriangle(Vec3(1, 1, 0), a, b, c).isApprox(Vec3(0.5, 0.5, 0)));
  EXPECT_TRUE(ClosestPointOnTriangle(Vec3(0.2, 0.3, -2), a, b, c).isApprox(Vec3(0.2, 0.3, 0)));
  EXPECT_THROW(MeshDistance(Mesh{}), std::invalid_argument);
}

TEST(ShapeMetrics, ChamferOfSpheres) {
  const Mesh s1 = SphereMesh(1.0);
  const Mesh s11 = SphereMesh(1.1);
  const ShapeComparison self = CompareMeshes(s1, s1);
  EXPECT_EQ(self.chamfer.chamfer, 0.0);
  EXPECT_EQ(self.fscore.fscore, 1.0);
  const Eigen::Matrix3Xd pa = SamplePointsOnMesh(s1, 5000, 3);
  EXPECT_EQ(ChamferDistance(pa, pa).chamfer, 0.0);

  const core::Timer timer;
  const ShapeComparison cmp = CompareMeshes(s1, s11);
  const double ms = timer.ElapsedMs();
  std::printf(
      "[ chamfer ] spheres r 1 and 1.1: CD %.5f (1->1.1 %.5f, 1.1->1 %.5f), F@%.3f = %.3f, "
      "%d + %d samples, %.1f ms\n",
      cmp.chamfer.chamfer, cmp.chamfer.a_to_b, cmp.chamfer.b_to_a, cmp.fscore.threshold,
      cmp.fscore.fscore, ShapeMetricsOptions{}.num_samples, ShapeMetricsOptions{}.num_samples, ms);
  EXPECT_NEAR(cmp.chamfer.chamfer, 0.1, 0.005);
  EXPECT_NEAR(cmp.chamfer.a_to_b, 0.1, 0.005);
  EXPECT_NEAR(cmp.chamfer.b_to_a, 0.1, 0.005);
  EXPECT_NEAR(cmp.fscore.threshold, 0.01 * 2.2, 1e-3);  // 1 % of the reference size
  EXPECT_EQ(cmp.fscore.fscore, 0.0);

  ShapeMetricsOptions loose;
  loose.fscore_threshold = 0.15;
  const ShapeComparison c2 = CompareMeshes(s1, s11, loose);
  EXPECT_EQ(c2.fscore.precision, 1.0);
  EXPECT_EQ(c2.fscore.recall, 1.0);
  EXPECT_EQ(c2.fscore.fscore, 1.0);
  EXPECT_EQ(c2.fscore.threshold, 0.15);
  // Chamfer is symmetric.
  const ShapeComparison c3 = CompareMeshes(s11, s1, loose);
  EXPECT_NEAR(c3.chamfer.chamfer, c2.chamfer.chamfer, 1e-12);
}

TEST(ShapeMetrics, FScoreBehaviour) {
  // A = prediction {origin, far point}; B = reference {origin}.
  Eigen::Matrix3Xd a(3, 2), b(3, 1);
  a << 0, 1, 0, 0, 0, 0;
  b << 0, 0, 0;
  const FScoreResult f = FScore(a, b, 0.5);
  EXPECT_EQ(f.precision, 0.5);
  EXPECT_EQ(f.recall, 1.0);
  EXPECT_NEAR(f.fscore, 2.0 * 0.5 * 1.0 / 1.5, 1e-15);
  const ChamferResult c = ChamferDistance(a, b);
  EXPECT_EQ(c.a_to_b, 0.5);  // (0 + 1) / 2
  EXPECT_EQ(c.b_to_a, 0.0);
  EXPECT_EQ(c.chamfer, 0.25);
  // Nothing within the threshold: F = 0, not NaN.
  Eigen::Matrix3Xd far(3, 1);
  far << 5, 5, 5;
  EXPECT_EQ(FScore(far, b, 0.1).fscore, 0.0);
  EXPECT_THROW(FScore(a, b, 0.0), std::invalid_argument);
  EXPECT_THROW(ChamferDistance(Eigen::Matrix3Xd(3, 0), b), std::invalid_argument);
  // F-score rises with the threshold.
  const Mesh s1 = SphereMesh(1.0), s105 = SphereMesh(1.05);
  double last = -1.0;
  for (const double tau : {0.01, 0.04, 0.05, 0.051, 0.06, 0.1}) {
    ShapeMetricsOptions o;
    o.num_samples = 5000;
    o.fscore_threshold = tau;
    const double fs = CompareMeshes(s1, s105, o).fscore.fscore;
    EXPECT_GE(fs, last);
    last = fs;
  }
  EXPECT_EQ(last, 1.0);
  ShapeMetricsOptions bad;
  bad.num_samples = 0;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::shape
