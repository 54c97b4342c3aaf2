#include "shape/marching_cubes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <vector>

#include "shape/mesh.h"
#include "shape/shape_family.h"
#include "shape/shape_metrics.h"

namespace dspslam::shape {
namespace {

using Box = Eigen::AlignedBox3d;

BatchSdf SphereSdf(const Vec3& c, double r, double scale = 1.0) {
  return [c = c.cast<float>().eval(), r, scale](const Eigen::Matrix3Xf& p, Eigen::VectorXf* d) {
    *d = (scale * ((p.colwise() - c).colwise().norm().array() - static_cast<float>(r)))
             .matrix()
             .transpose();
  };
}

BatchSdf BoxSdf(const Vec3& c, const Vec3& half) {
  const RoundBox box{c, half, 0.0};
  return [box](const Eigen::Matrix3Xf& p, Eigen::VectorXf* d) {
    d->resize(p.cols());
    for (Eigen::Index i = 0; i < p.cols(); ++i) {
      (*d)(i) = static_cast<float>(box.Sdf(p.col(i).cast<double>()));
    }
  };
}

BatchSdf TorusSdf(double R, double r) {
  return [R, r](const Eigen::Matrix3Xf& p, Eigen::VectorXf* d) {
    d->resize(p.cols());
    for (Eigen::Index i = 0; i < p.cols(); ++i) {
      const double q = std::hypot(p(0, i), p(1, i)) - R;
      (*d)(i) = static_cast<float>(std::hypot(q, static_cast<double>(p(2, i))) - r);
    }
  };
}

double MaxAbsSdf(const BatchSdf& sdf, const Mesh& mesh) {
  Eigen::VectorXf d;
  sdf(mesh.VertexMatrix(), &d);
  return d.cwiseAbs().maxCoeff();
}

/// Every triangle's normal points away from the centre of a star-shaped solid.
int InwardTriangles(const Mesh& mesh, const Vec3& centre) {
  int inward = 0;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Vec3 a = mesh.vertices[t[0]].cast<double>();
    const Vec3 b = mesh.vertices[t[1]].cast<double>();
    const Vec3 c = mesh.vertices[t[2]].cast<double>();
    if ((b - a).cross(c - a).dot((a + b + c) / 3.0 - centre) <= 0.0) ++inward;
  }
  return inward;
}

void ExpectClosedSphereLike(const Mesh& mesh) {
  const MeshTopology t = AnalyzeTopology(mesh);
  EXPECT_TRUE(t.watertight()) << "boundary " << t.boundary_edges << " non-manifold "
                              << t.non_manifold_edges << " inconsistent " << t.inconsistent_edges
                              << " degenerate " << t.degenerate_triangles;
  EXPECT_EQ(t.euler_characteristic, 2);
  EXPECT_EQ(t.components, 1);
  EXPECT_EQ(t.num_vertices, mesh.num_vertices());  // no unused vertices
}

TEST(MarchingCubes, SphereIsWatertightWithAccurateVolume) {
  const double r = 0.8;
  const Vec3 c(0.03, -0.02, 0.01);
  const BatchSdf sdf = SphereSdf(c, r);
  for (const int n : {16, 32, 64, 128}) {
    MarchingCubesOptions o;
    o.resolution = n;
    MarchingCubesStats stats;
    const Mesh mesh = MarchingCubes(sdf, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), o, &stats);
    ExpectClosedSphereLike(mesh);
    const double exact = 4.0 / 3.0 * M_PI * r * r * r;
    const double rel = MeshVolume(mesh) / exact - 1.0;
    EXPECT_EQ(InwardTriangles(mesh, c), 0);
    const double cell = 2.0 / n;
    const double max_sdf = MaxAbsSdf(sdf, mesh);
    std::printf(
        "[ sphere N=%3d ] V %d F %d, volume error %+.4f %%, max |sdf(vertex)| %.2e m "
        "(%.4f cells), evaluations %lld of %lld (%.1f %%), %.1f ms\n",
        n, mesh.num_vertices(), mesh.num_triangles(), 100.0 * rel, max_sdf, max_sdf / cell,
        static_cast<long long>(stats.sdf_evaluations),
        static_cast<long long>(stats.dense_grid_points),
        100.0 * static_cast<double>(stats.sdf_evaluations) /
            static_cast<double>(stats.dense_grid_points),
        stats.time_ms);
    if (n >= 32) {
      EXPECT_LT(std::abs(rel), 0.01);
    }
    EXPECT_LT(max_sdf, 0.1 * cell);
    // Vertex normals (area-weighted face normals) point outwards.
    ASSERT_EQ(mesh.normals.size(), mesh.vertices.size());
    double mean_dot = 0.0;
    for (int i = 0; i < mesh.num_vertices(); ++i) {
      const Vec3 radial = (mesh.vertices[i].cast<double>() - c).normalized();
      const double dot = mesh.normals[i].cast<double>().dot(radial);
      EXPECT_GT(dot, 0.7);
      mean_dot += dot / mesh.num_vertices();
    }
    EXPECT_GT(mean_dot, 0.99);
  }
}

TEST(MarchingCubes, BoxIsWatertightWithAccurateVolume) {
  const Vec3 half(0.61, 0.43, 0.29);
  const Vec3 c(0.013, 0.021, -0.017);
  const BatchSdf sdf = BoxSdf(c, half);
  for (const bool isotropic : {true, false}) {
    MarchingCubesOptions o;
    o.resolution = 64;
    o.isotropic = isotropic;
    const Mesh mesh = MarchingCubes(sdf, Box(Vec3(-0.8, -0.6, -0.5), Vec3(0.8, 0.6, 0.5)), o);
    ExpectClosedSphereLike(mesh);
    const double exact = 8.0 * half.prod();
    const double rel = MeshVolume(mesh) / exact - 1.0;
    std::printf("[ box isotropic=%d ] V %d F %d, volume error %+.4f %%\n", isotropic,
                mesh.num_vertices(), mesh.num_triangles(), 100.0 * rel);
    EXPECT_LT(std::abs(rel), 0.01);
    EXPECT_EQ(InwardTriangles(mesh, c), 0);
    // Vertices are on the surface except where edges and corners are cut (≤ 1/3 cell there).
    EXPECT_LT(MaxAbsSdf(sdf, mesh), 0.33 * (1.6 / 64));
  }
}

TEST(MarchingCubes, GridAlignedZerosGiveNoDegenerateTriangles) {
  // Box faces exactly on grid planes: many samples are exactly 0.
  const BatchSdf sdf = BoxSdf(Vec3::Zero(), Vec3(0.5, 0.25, 0.75));
  MarchingCubesOptions o;
  o.resolution = 32;
  o.isotropic = false;
  const Mesh mesh = MarchingCubes(sdf, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), o);
  ExpectClosedSphereLike(mesh);
  EXPECT_NEAR(MeshVolume(mesh), 0.75, 0.02);  // the 12 edges are cut by about half a cell
}

TEST(MarchingCubes, TorusHasGenusOne) {
  MarchingCubesOptions o;
  o.resolution = 64;
  const Mesh mesh =
      MarchingCubes(TorusSdf(0.6, 0.2), Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), o);
  const MeshTopology t = AnalyzeTopology(mesh);
  EXPECT_TRUE(t.watertight());
  EXPECT_EQ(t.euler_characteristic, 0);
  const double exact = 2.0 * M_PI * M_PI * 0.6 * 0.2 * 0.2;
  EXPECT_NEAR(MeshVolume(mesh) / exact, 1.0, 0.01);
}

TEST(MarchingCubes, CoarseToFineMatchesDenseWithFewEvaluations) {
  const BatchSdf sdf = SphereSdf(Vec3(0.01, 0.02, -0.03), 0.75);
  const Box box(Vec3::Constant(-1.0), Vec3::Constant(1.0));
  MarchingCubesOptions o;
  o.resolution = 128;
  MarchingCubesStats fast, dense;
  const Mesh a = MarchingCubes(sdf, box, o, &fast);
  o.coarse_to_fine = false;
  const Mesh b = MarchingCubes(sdf, box, o, &dense);
  const double ratio =
      static_cast<double>(fast.sdf_evaluations) / static_cast<double>(fast.dense_grid_points);
  std::printf(
      "[ coarse-to-fine N=128 ] %lld evaluations = %.2f %% of %lld (dense %lld), "
      "coarse cell %d, %lld calls, %.1f ms vs dense %.1f ms\n",
      static_cast<long long>(fast.sdf_evaluations), 100.0 * ratio,
      static_cast<long long>(fast.dense_grid_points), static_cast<long long>(dense.sdf_evaluations),
      fast.coarse_cell_size, static_cast<long long>(fast.sdf_calls), fast.time_ms, dense.time_ms);
  EXPECT_LT(ratio, 0.15);
  EXPECT_EQ(dense.sdf_evaluations, dense.dense_grid_points);
  EXPECT_EQ(fast.flood_cells, 0);
  // Same surface: same vertex and triangle counts, identical vertex sets.
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  ASSERT_EQ(a.num_triangles(), b.num_triangles());
  auto sorted = [](const Mesh& m) {
    std::vector<std::array<float, 3>> v;
    for (const Eigen::Vector3f& x : m.vertices) v.push_back({x.x(), x.y(), x.z()});
    std::sort(v.begin(), v.end());
    return v;
  };
  EXPECT_EQ(sorted(a), sorted(b));
  const MeshDistance to_b(b);
  double max_distance = 0.0;
  for (const Eigen::Vector3f& v : a.vertices) {
    max_distance = std::max(max_distance, to_b.Distance(v.cast<double>()));
  }
  EXPECT_EQ(max_distance, 0.0);
  // Sampled Chamfer between the two: only sampling noise.
  EXPECT_LT(CompareMeshes(a, b, {}).chamfer.chamfer, 0.01);
}

TEST(MarchingCubes, FloodFillClosesSurfacesOfOverestimatingSdfs) {
  // Three times the true distance: the coarse test wrongly discards cells near the surface;
  // the flood step must recover them.
  const BatchSdf sdf = SphereSdf(Vec3(0.01, 0.02, -0.03), 0.75, 3.0);
  const Box box(Vec3::Constant(-1.0), Vec3::Constant(1.0));
  MarchingCubesOptions o;
  o.resolution = 96;
  o.refine_margin = 0.2;  // make the coarse pass very aggressive
  MarchingCubesStats fast;
  const Mesh a = MarchingCubes(sdf, box, o, &fast);
  o.coarse_to_fine = false;
  const Mesh b = MarchingCubes(sdf, box, o);
  std::printf("[ flood ] %lld of %lld cells added by the flood step\n",
              static_cast<long long>(fast.flood_cells),
              static_cast<long long>(fast.cells_polygonised));
  EXPECT_GT(fast.flood_cells, 0);
  ExpectClosedSphereLike(a);
  EXPECT_EQ(a.num_vertices(), b.num_vertices());
  EXPECT_EQ(a.num_triangles(), b.num_triangles());
}

TEST(MarchingCubes, ShapeLeavingTheBoxIsClosedAtTheBoundary) {
  const BatchSdf sdf = SphereSdf(Vec3(0.5, 0.0, 0.0), 0.8);
  MarchingCubesOptions o;
  o.resolution = 48;
  const Mesh closed = MarchingCubes(sdf, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), o);
  EXPECT_TRUE(AnalyzeTopology(closed).watertight());
  o.close_at_boundary = false;
  const Mesh open = MarchingCubes(sdf, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), o);
  EXPECT_GT(AnalyzeTopology(open).boundary_edges, 0);
}

TEST(MarchingCubes, EmptyAndInvalidInput) {
  const BatchSdf far = SphereSdf(Vec3(5, 5, 5), 0.5);
  MarchingCubesStats stats;
  const Mesh empty = MarchingCubes(far, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), {}, &stats);
  EXPECT_TRUE(empty.empty());
  EXPECT_EQ(empty.num_vertices(), 0);
  EXPECT_LT(stats.sdf_evaluations, 1000);  // only the coarse grid
  MarchingCubesOptions bad;
  bad.resolution = 0;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  bad = {};
  bad.coarse_cell_size = 3;
  EXPECT_THROW(bad.Check(), std::invalid_argument);
  EXPECT_THROW(MarchingCubes(far, Box(Vec3::Zero(), Vec3::Zero())), std::invalid_argument);
  const BatchSdf broken = [](const Eigen::Matrix3Xf&, Eigen::VectorXf* d) { d->resize(1); };
  EXPECT_THROW(MarchingCubes(broken, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0))),
               std::logic_error);
}

TEST(MarchingCubes, BatchesRespectTheLimit) {
  std::int64_t max_batch = 0;
  const BatchSdf inner = SphereSdf(Vec3::Zero(), 0.5);
  const BatchSdf sdf = [&](const Eigen::Matrix3Xf& p, Eigen::VectorXf* d) {
    max_batch = std::max<std::int64_t>(max_batch, p.cols());
    inner(p, d);
  };
  MarchingCubesOptions o;
  o.resolution = 64;
  o.batch_size = 1000;
  const Mesh m = MarchingCubes(sdf, Box(Vec3::Constant(-1.0), Vec3::Constant(1.0)), o);
  EXPECT_LE(max_batch, 1000);
  EXPECT_TRUE(AnalyzeTopology(m).watertight());
}

TEST(MarchingCubes, CarTimings) {
  const ParametricShape car = CarFamily().Build(CarFamily().DefaultParams());
  const Box3 box(car.Box().min() - Vec3::Constant(0.1), car.Box().max() + Vec3::Constant(0.1));
  for (const int n : {32, 64, 128}) {
    MarchingCubesOptions o;
    o.resolution = n;
    MarchingCubesStats fast, dense;
    // Process CPU time as well as wall time: the test machine may be shared.
    const std::clock_t c0 = std::clock();
    const Mesh a = MarchingCubes(car.AsBatchSdf(), box, o, &fast);
    const std::clock_t c1 = std::clock();
    o.coarse_to_fine = false;
    const Mesh b = MarchingCubes(car.AsBatchSdf(), box, o, &dense);
    const std::clock_t c2 = std::clock();
    auto cpu_ms = [](std::clock_t a0, std::clock_t a1) {
      return 1000.0 * static_cast<double>(a1 - a0) / CLOCKS_PER_SEC;
    };
    std::printf(
        "[ car N=%3d ] cells %dx%dx%d, V %d F %d, coarse-to-fine %.1f ms wall / %.1f ms "
        "CPU with %lld evaluations (%.1f %% of dense), dense %.1f ms wall / %.1f ms CPU\n",
        n, fast.cells.x(), fast.cells.y(), fast.cells.z(), a.num_vertices(), a.num_triangles(),
        fast.time_ms, cpu_ms(c0, c1), static_cast<long long>(fast.sdf_evaluations),
        100.0 * static_cast<double>(fast.sdf_evaluations) /
            static_cast<double>(fast.dense_grid_points),
        dense.time_ms, cpu_ms(c1, c2));
    EXPECT_TRUE(AnalyzeTopology(a).watertight());
    EXPECT_EQ(a.num_vertices(), b.num_vertices());
  }
}

}  // namespace
}  // namespace dspslam::shape
