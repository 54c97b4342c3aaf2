#include "shape/sdf_samples.h"

#include <gtest/gtest.h>

#include <cmath>

#include "shape/shape_family.h"

namespace dspslam::shape {
namespace {

// Axis-aligned box [-h, h] as 12 outward triangles.
Mesh BoxMesh(const Eigen::Vector3f& h) {
  Mesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back((i & 1) ? h.x() : -h.x(), (i & 2) ? h.y() : -h.y(),
                            (i & 4) ? h.z() : -h.z());
  }
  const int faces[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                           {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.emplace_back(f[0], f[1], f[2]);
    m.triangles.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

double BoxSdf(const Eigen::Vector3d& p, const Eigen::Vector3d& h) {
  const Eigen::Vector3d q = p.cwiseAbs() - h;
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

TEST(DeterministicRng, ReproducibleAndNormal) {
  DeterministicRng a(5), b(5), c(6);
  for (int i = 0; i < 10; ++i) {
    const double x = a.Normal();
    EXPECT_EQ(x, b.Normal());
    (void)c;
  }
  EXPECT_NE(DeterministicRng(5).Next(), DeterministicRng(6).Next());
  DeterministicRng rng(1);
  double sum = 0, sum2 = 0;
  const int n = 40000;
  for (int i = 0; i < n; ++i) {
    const double x = rng.Normal();
    sum += x;
    sum2 += x * x;
  }
  EXPECT_NEAR(sum / n, 0.0, 0.02);
  EXPECT_NEAR(sum2 / n, 1.0, 0.03);
  for (int i = 0; i < 1000; ++i) {
    const int k = rng.Index(7);
    EXPECT_GE(k, 0);
    EXPECT_LT(k, 7);
  }
  EXPECT_NE(DeriveSeed(1, 0), DeriveSeed(1, 1));
  EXPECT_NE(DeriveSeed(1, 0), DeriveSeed(2, 0));
}

TEST(SdfSamples, FamilyShapeSamplesAreExactAndNormalised) {
  const ShapeFamily& car = FamilyByName("car");
  const ParametricShape shape = car.Build(car.Sample(3));
  SdfSampleOptions options;
  options.num_samples = 4000;
  options.mesh_resolution = 48;
  const SdfSamples s = SampleShapeSdf(shape, options, 9);
  ASSERT_EQ(s.size(), 4000);
  ASSERT_EQ(s.sdf.size(), 4000);
  EXPECT_NEAR(s.normalisation.scale, 0.5 * shape.BoxDimensions().norm(), 1e-9);
  EXPECT_LT(s.normalisation.center.norm(), 1e-9);  // family shapes are centred on their box
  int fine_near = 0;
  const int n_fine = static_cast<int>(options.fine_fraction * options.num_samples);
  for (int i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d p =
        s.points.col(i).cast<double>() * s.normalisation.scale + s.normalisation.center;
    EXPECT_NEAR(s.sdf(i), shape.Sdf(p) / s.normalisation.scale, 1e-5) << i;
    if (i < n_fine && std::abs(s.sdf(i)) < 5 * options.fine_sigma) ++fine_near;
    EXPECT_LT(s.points.col(i).norm(), 1.5f);
  }
  // Fine samples sit within a few σ of the surface (surface points are projected onto it).
  EXPECT_GT(fine_near, 0.97 * n_fine);
  // Both signs are present, and the uniform tail reaches beyond the shape.
  EXPECT_GT((s.sdf.array() < 0).count(), 500);
  EXPECT_GT((s.sdf.array() > 0.2f).count(), 100);
  // Pure function of the seed.
  const SdfSamples again = SampleShapeSdf(shape, options, 9);
  EXPECT_EQ(again.points, s.points);
  EXPECT_EQ(again.sdf, s.sdf);
  EXPECT_NE(SampleShapeSdf(shape, options, 10).points, s.points);
}

TEST(MeshSdf, ClosedBoxIsExact) {
  const Eigen::Vector3f h(1.0f, 0.5f, 0.25f);
  const MeshSdf sdf(BoxMesh(h));
  DeterministicRng rng(2);
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d p(rng.Uniform(-1.5, 1.5), rng.Uniform(-1, 1), rng.Uniform(-0.6, 0.6));
    EXPECT_NEAR(sdf.Sdf(p), BoxSdf(p, h.cast<double>()), 1e-9) << p.transpose();
  }
}

TEST(MeshSdf, SignSurvivesHolesAndFlippedTriangles) {
  const Eigen::Vector3f h(1.0f, 0.5f, 0.25f);
  Mesh mesh = BoxMesh(h);
  std::swap(mesh.triangles[2][1], mesh.triangles[2][2]);  // flipped face
  mesh.triangles.erase(mesh.triangles.begin() + 6);       // a hole: half of a side
  const MeshSdf sdf(mesh, 9);
  DeterministicRng rng(3);
  int wrong = 0;
  const int n = 2000;
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d p(rng.Uniform(-1.5, 1.5), rng.Uniform(-1, 1), rng.Uniform(-0.6, 0.6));
    const double exact = BoxSdf(p, h.cast<double>());
    if (std::abs(exact) < 1e-6) continue;
    if ((sdf.Sdf(p) < 0) != (exact < 0)) ++wrong;
  }
  // Single-ray parity would be wrong for every ray through the hole; the vote fixes most.
  EXPECT_LT(wrong, n / 100);
}

TEST(SdfSamples, MeshSamplesMatchTheBoxSdf) {
  const Eigen::Vector3f h(2.0f, 0.8f, 0.6f);
  Mesh mesh = BoxMesh(h);
  for (Eigen::Vector3f& v : mesh.vertices) v += Eigen::Vector3f(5.0f, -1.0f, 0.6f);  // off-centre
  SdfSampleOptions options;
  options.num_samples = 3000;
  const SdfSamples s = SampleMeshSdf(mesh, options, 4);
  ASSERT_EQ(s.size(), 3000);
  EXPECT_NEAR((s.normalisation.center - Eigen::Vector3d(5, -1, 0.6)).norm(), 0.0, 1e-6);
  EXPECT_NEAR(s.normalisation.scale, h.cast<double>().norm(), 1e-6);
  for (int i = 0; i < s.size(); ++i) {
    const Eigen::Vector3d p = s.points.col(i).cast<double>() * s.normalisation.scale;
    EXPECT_NEAR(s.sdf(i), BoxSdf(p, h.cast<double>()) / s.normalisation.scale, 1e-5);
  }
}

TEST(SdfSampleOptions, CheckRejectsBadValues) {
  SdfSampleOptions o;
  EXPECT_NO_THROW(o.Check());
  o.fine_fraction = 0.9;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.sign_rays = 4;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.fine_sigma = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::shape
