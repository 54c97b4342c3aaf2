// Single-view fits of the shipped class decoders (models/<class>.dsdf) on held-out family shapes
// (parameter seeds ≥ 1 000 000, not used in training): the "must show" numbers on a few
// shapes — median Chamfer ≤ 3 % of the box diagonal, pose error ≤ 0.15 m and 5°. Skipped with
// a message when a decoder file is missing. `dspslam shape eval` measures more shapes.
#include "shape/shape_fit.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <string>
#include <vector>

#include "shape/decoder_training.h"
#include "shape/shape_family.h"
#include "testing/test_support.h"

namespace dspslam::shape {
namespace {

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

class ShippedDecoder : public ::testing::TestWithParam<std::string> {};

TEST_P(ShippedDecoder, SingleViewFitOnHeldOutShapes) {
  const std::string name = GetParam();
  const std::filesystem::path file = dspslam::testing::SourceDir() / "models" / (name + ".dsdf");
  if (!std::filesystem::exists(file)) {
    GTEST_SKIP() << file << " not found (shipped decoders not built yet); skipping";
  }
  const SdfDecoder decoder = SdfDecoder::Load(file);
  ASSERT_EQ(decoder.class_name(), name);
  const ShapeFamily& family = FamilyByName(name);
  constexpr int kShapes = 5;
  std::vector<double> chamfer, translation, yaw;
  for (int i = 0; i < kShapes; ++i) {
    const std::uint64_t seed = 1'000'000 + static_cast<std::uint64_t>(i);
    const TruthShape truth = TruthFromFamily(family, seed, 96);
    ShapeFitOptions options;  // box perturbed by 0.3 m, 10°, 10 %; class defaults
    options.seed = seed;
    options.view.mask_stride = 2;
    options.mesh_resolution = 48;
    options.metric_samples = 5000;
    const ShapeFitReport r = FitSingleView(decoder, truth, options);
    EXPECT_EQ(r.points, 250) << r.shape;
    EXPECT_GT(r.rays, 150) << r.shape;
    EXPECT_LT(r.chamfer_percent, 5.0) << r.shape;
    chamfer.push_back(r.chamfer_percent);
    translation.push_back(r.translation_error_m);
    yaw.push_back(r.yaw_error_deg);
  }
  EXPECT_LE(Median(chamfer), 3.0) << name;
  EXPECT_LE(Median(translation), 0.15) << name;
  EXPECT_LE(Median(yaw), 5.0) << name;
  RecordProperty("median_chamfer_percent", std::to_string(Median(chamfer)));
  RecordProperty("median_translation_m", std::to_string(Median(translation)));
  RecordProperty("median_yaw_deg", std::to_string(Median(yaw)));
}

INSTANTIATE_TEST_SUITE_P(Classes, ShippedDecoder,
                         ::testing::Values("car", "bus", "motorcycle", "pedestrian"),
                         [](const auto& info) { return info.param; });

TEST(DefaultShapeOptimizerOptions, PerClassValues) {
  const ShapeOptimizerOptions base;
  EXPECT_EQ(DefaultShapeOptimizerOptions("car").render.residual_clamp_m, 1.0);
  EXPECT_EQ(DefaultShapeOptimizerOptions("bus").k_code, 0.1);
  EXPECT_FALSE(DefaultShapeOptimizerOptions("pedestrian").flip_check);
  EXPECT_EQ(DefaultShapeOptimizerOptions("pedestrian").huber_surface_m, 0.1);
  EXPECT_EQ(DefaultShapeOptimizerOptions("truck").render.residual_clamp_m,
            base.render.residual_clamp_m);
  EXPECT_EQ(DefaultShapeOptimizerOptions("motorcycle").k_code, base.k_code);
  EXPECT_EQ(base.render.bound_half_extents, Eigen::Vector3d::Zero());
  // From a decoder: the class values and a render bound from the mean training box.
  DecoderInfo info;
  info.class_name = "car";
  info.mean_box = Eigen::Vector3f(1.76f, 0.7f, 0.64f);
  const SdfDecoder decoder = SdfDecoder::Random(ShippedArchitecture(), 1);
  const SdfDecoder car(decoder.architecture(), decoder.layers(), info);
  const ShapeOptimizerOptions o = DefaultShapeOptimizerOptions(car);
  EXPECT_EQ(o.render.residual_clamp_m, 1.0);
  EXPECT_NEAR(o.render.bound_half_extents.x(), 0.8 * 1.76, 1e-6);
  EXPECT_NEAR(o.render.bound_half_extents.z(), 0.8 * 0.64, 1e-6);
  EXPECT_EQ(o.code_precision.size(), 0);  // no training codes: DSP-SLAM's prior
  EXPECT_EQ(o.k_code, base.k_code);
  // With training codes: whitened prior centred at their mean.
  info.training_codes = Eigen::MatrixXf::Random(decoder.code_size(), 40);
  const ShapeOptimizerOptions w =
      DefaultShapeOptimizerOptions(SdfDecoder(decoder.architecture(), decoder.layers(), info));
  EXPECT_EQ(w.k_code, 0.1);
  ASSERT_EQ(w.code_mean.size(), decoder.code_size());
  EXPECT_LT((w.code_mean - info.training_codes.rowwise().mean()).norm(), 1e-5);
  ASSERT_EQ(w.code_precision.rows(), decoder.code_size());
  EXPECT_LT((w.code_precision - w.code_precision.transpose()).norm(), 1e-9);
}

TEST(TruthFromMesh, RecentresTheMeshAtItsBoxCentre) {
  const ShapeFamily& car = FamilyByName("car");
  Mesh mesh = car.Build(car.DefaultParams()).ToMesh(32);
  for (Eigen::Vector3f& v : mesh.vertices) v += Eigen::Vector3f(1.0f, -2.0f, 0.5f);
  const TruthShape t = TruthFromMesh(mesh, "moved car");
  EXPECT_LT(t.box.center().norm(), 1e-5);
  // Ray casting works on the unsigned mesh distance.
  EXPECT_NEAR(t.distance(Vec3(t.box.max().x() + 1.0, 0.0, 0.0)), 1.0, 0.05);
  EXPECT_FALSE(t.family_shape.has_value());
}

}  // namespace
}  // namespace dspslam::shape
