#include "shape/sdf_decoder.h"

#include <gtest/gtest.h>

#include <cmath>

#include <Eigen/Geometry>

#include "shape/sdf_samples.h"

namespace dspslam::shape {
namespace {

// Plain double-precision forward pass straight from the layer list (the definition in the
// header comment), for checking the optimised float path.
double ReferenceSdf(const SdfDecoder& decoder, const Eigen::Vector3d& p_norm,
                    const Eigen::VectorXd& code) {
  const DecoderArchitecture& a = decoder.architecture();
  const DecoderInfo& info = decoder.info();
  const Eigen::Matrix3d R = info.canonical_rotation.cast<double>();
  const double k = info.canonical_scale;
  const Eigen::Vector3d p_canon = R.transpose() * p_norm / k;
  Eigen::VectorXd input(a.code_size + 3);
  input << code, p_canon;
  Eigen::VectorXd x = input;
  for (int l = 0; l < a.NumLinearLayers(); ++l) {
    Eigen::VectorXd in = x;
    if (l > 0 && a.TakesInput(l) && l < a.hidden_layers) {
      in.resize(x.size() + input.size());
      in << x, input;
    }
    const DecoderLayer& layer = decoder.layers()[l];
    x = layer.weight.cast<double>() * in + layer.bias.cast<double>();
    if (l < a.hidden_layers) x = x.cwiseMax(0.0);
  }
  return k * std::tanh(x(0));
}

DecoderArchitecture SmallArchitecture() {
  DecoderArchitecture a;
  a.code_size = 6;
  a.hidden_layers = 4;
  a.width = 24;
  a.reinject_layers = {2};
  return a;
}

// A random decoder with a non-trivial canonical frame (rotation and scale).
SdfDecoder RotatedDecoder(std::uint64_t seed) {
  const SdfDecoder base = SdfDecoder::Random(SmallArchitecture(), seed);
  DecoderInfo info = base.info();
  info.canonical_rotation =
      Eigen::AngleAxisf(0.7f, Eigen::Vector3f(0.3f, -0.5f, 0.8f).normalized()).toRotationMatrix();
  info.canonical_scale = 1.7f;
  return SdfDecoder(base.architecture(), base.layers(), info);
}

Eigen::Matrix3Xf RandomPoints(int n, std::uint64_t seed) {
  DeterministicRng rng(seed);
  Eigen::Matrix3Xf p(3, n);
  for (int i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) p(k, i) = static_cast<float>(rng.Uniform(-1.0, 1.0));
  }
  return p;
}

Eigen::VectorXf RandomCode(int size, std::uint64_t seed) {
  DeterministicRng rng(seed);
  Eigen::VectorXf z(size);
  for (int i = 0; i < size; ++i) z(i) = static_cast<float>(0.5 * rng.Normal());
  return z;
}

TEST(DecoderArchitecture, DeepSdfShapes) {
  const DecoderArchitecture a = DecoderArchitecture::DeepSdf();
  EXPECT_NO_THROW(a.Check());
  EXPECT_EQ(a.NumLinearLayers(), 9);
  EXPECT_EQ(a.LayerInputs(0), 67);
  EXPECT_EQ(a.LayerOutputs(3), 445);  // 512 − 67
  EXPECT_EQ(a.LayerHiddenInputs(4), 445);
  EXPECT_EQ(a.LayerInputs(4), 512);
  EXPECT_EQ(a.LayerOutputs(8), 1);
  EXPECT_TRUE(a.TakesInput(4));
  EXPECT_FALSE(a.TakesInput(5));
  const long expected = (512L * 67 + 512) + 2 * (512L * 512 + 512) + (445L * 512 + 445) +
                        4 * (512L * 512 + 512) + (512 + 1);
  EXPECT_EQ(a.NumParameters(), expected);
  EXPECT_EQ(a.Describe(), "code 64, 8x512, reinject {4}");
}

TEST(DecoderArchitecture, CheckRejectsBadValues) {
  DecoderArchitecture a = SmallArchitecture();
  a.reinject_layers = {0};
  EXPECT_THROW(a.Check(), std::invalid_argument);
  a.reinject_layers = {4};
  EXPECT_THROW(a.Check(), std::invalid_argument);
  a.reinject_layers = {2, 2};
  EXPECT_THROW(a.Check(), std::invalid_argument);
  a = SmallArchitecture();
  a.width = a.code_size + 3;
  EXPECT_THROW(a.Check(), std::invalid_argument);
  a = SmallArchitecture();
  a.code_size = 0;
  EXPECT_THROW(a.Check(), std::invalid_argument);
}

TEST(SdfDecoder, MatchesDoubleReference) {
  const SdfDecoder decoder = RotatedDecoder(3);
  const Eigen::Matrix3Xf points = RandomPoints(700, 11);
  const Eigen::VectorXf code = RandomCode(decoder.code_size(), 5);
  Eigen::VectorXf sdf;
  decoder.Evaluate(points, code, &sdf);
  ASSERT_EQ(sdf.size(), 700);
  double max_err = 0.0;
  for (int i = 0; i < points.cols(); ++i) {
    const double ref = ReferenceSdf(decoder, points.col(i).cast<double>(), code.cast<double>());
    max_err = std::max(max_err, std::abs(ref - sdf(i)));
  }
  EXPECT_LT(max_err, 1e-5);
}

TEST(SdfDecoder, BlockBoundariesGiveTheSameValues) {
  const SdfDecoder decoder = RotatedDecoder(4);
  const Eigen::VectorXf code = RandomCode(decoder.code_size(), 6);
  const int n = 2 * SdfDecoder::kBlockSize + 37;
  const Eigen::Matrix3Xf points = RandomPoints(n, 12);
  Eigen::VectorXf all;
  DecoderWorkspace ws;
  decoder.Evaluate(points, code, &all, &ws);
  for (int i : {0, 1, SdfDecoder::kBlockSize - 1, SdfDecoder::kBlockSize,
                SdfDecoder::kBlockSize + 1, n - 1}) {
    Eigen::VectorXf one;
    decoder.Evaluate(points.col(i), code, &one, &ws);
    EXPECT_NEAR(one(0), all(i), 1e-6f) << "point " << i;
  }
  Eigen::VectorXf empty;
  decoder.Evaluate(Eigen::Matrix3Xf(3, 0), code, &empty);
  EXPECT_EQ(empty.size(), 0);
}

TEST(SdfDecoder, GradientsMatchNumericDifferences) {
  const SdfDecoder decoder = RotatedDecoder(7);
  const Eigen::Matrix3Xf points = RandomPoints(SdfDecoder::kBlockSize + 40, 13);
  const Eigen::VectorXf code = RandomCode(decoder.code_size(), 8);
  Eigen::VectorXf sdf, sdf_plain;
  Eigen::Matrix3Xf grad_point;
  Eigen::MatrixXf grad_code;
  decoder.EvaluateWithGradients(points, code, &sdf, &grad_point, &grad_code);
  decoder.Evaluate(points, code, &sdf_plain);
  EXPECT_EQ((sdf - sdf_plain).cwiseAbs().maxCoeff(), 0.0f);
  const double h = 1e-6;
  const Eigen::VectorXd z = code.cast<double>();
  int checked = 0;
  for (int i = 0; i < points.cols(); i += 9) {
    const Eigen::Vector3d p = points.col(i).cast<double>();
    Eigen::Vector3d numeric_p;
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d dp = Eigen::Vector3d::Zero();
      dp[k] = h;
      numeric_p[k] =
          (ReferenceSdf(decoder, p + dp, z) - ReferenceSdf(decoder, p - dp, z)) / (2 * h);
    }
    Eigen::VectorXd numeric_z(z.size());
    for (int k = 0; k < z.size(); ++k) {
      Eigen::VectorXd dz = Eigen::VectorXd::Zero(z.size());
      dz[k] = h;
      numeric_z[k] =
          (ReferenceSdf(decoder, p, z + dz) - ReferenceSdf(decoder, p, z - dz)) / (2 * h);
    }
    const double scale_p = std::max(1e-3, numeric_p.norm());
    const double scale_z = std::max(1e-3, numeric_z.norm());
    EXPECT_LT((grad_point.col(i).cast<double>() - numeric_p).norm() / scale_p, 1e-3) << i;
    EXPECT_LT((grad_code.col(i).cast<double>() - numeric_z).norm() / scale_z, 1e-3) << i;
    ++checked;
  }
  EXPECT_GT(checked, 50);
  // Either pointer may be null and the other stays the same.
  Eigen::Matrix3Xf grad_point_only;
  decoder.EvaluateWithGradients(points, code, &sdf, &grad_point_only, nullptr);
  EXPECT_EQ((grad_point_only - grad_point).cwiseAbs().maxCoeff(), 0.0f);
  Eigen::MatrixXf grad_code_only;
  decoder.EvaluateWithGradients(points, code, &sdf, nullptr, &grad_code_only);
  EXPECT_EQ((grad_code_only - grad_code).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(SdfDecoder, WeightedCodeGradientIsTheWeightedSum) {
  const SdfDecoder decoder = RotatedDecoder(9);
  const Eigen::Matrix3Xf points = RandomPoints(1100, 14);
  const Eigen::VectorXf code = RandomCode(decoder.code_size(), 10);
  Eigen::VectorXf sdf, sdf2, sum;
  Eigen::MatrixXf grad_code;
  decoder.EvaluateWithGradients(points, code, &sdf, nullptr, &grad_code);
  auto weight = [](Eigen::Index i, float value) { return (i % 3 == 0 ? 1.0f : -0.5f) + value; };
  decoder.EvaluateWeightedCodeGradient(points, code, weight, &sdf2, &sum);
  Eigen::VectorXf expected = Eigen::VectorXf::Zero(code.size());
  for (int i = 0; i < points.cols(); ++i) expected += weight(i, sdf(i)) * grad_code.col(i);
  EXPECT_LT((sum - expected).norm(), 1e-4f * std::max(1.0f, expected.norm()));
  EXPECT_EQ((sdf - sdf2).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(SdfDecoder, GeometricInitIsASphere) {
  DecoderArchitecture a;
  a.code_size = 8;
  a.hidden_layers = 4;
  a.width = 128;
  a.reinject_layers = {2};
  const SdfDecoder decoder = SdfDecoder::Random(a, 1, /*geometric_init=*/true, 0.5f);
  Eigen::Matrix3Xf points(3, 4);
  points << 0, 0, 0.25, 1.2,  //
      0, 0, 0, 0.3,           //
      0, 0.2, 0, -0.3;
  Eigen::VectorXf sdf;
  decoder.Evaluate(points, Eigen::VectorXf::Zero(8), &sdf);
  EXPECT_NEAR(sdf(0), std::tanh(-0.5f), 1e-6f);  // every ReLU is 0 at the origin
  EXPECT_LT(sdf(1), 0.0f);
  EXPECT_LT(sdf(2), 0.0f);
  EXPECT_GT(sdf(3), 0.25f);
  // Code columns start at zero: the code has no effect yet.
  Eigen::VectorXf sdf_code;
  decoder.Evaluate(points, Eigen::VectorXf::Constant(8, 0.7f), &sdf_code);
  EXPECT_EQ((sdf - sdf_code).cwiseAbs().maxCoeff(), 0.0f);
}

TEST(SdfDecoder, ConstructorRejectsInconsistentInput) {
  const SdfDecoder decoder = SdfDecoder::Random(SmallArchitecture(), 1);
  std::vector<DecoderLayer> layers = decoder.layers();
  layers[1].weight.resize(3, 3);
  EXPECT_THROW(SdfDecoder(decoder.architecture(), layers, decoder.info()), std::invalid_argument);
  layers = decoder.layers();
  layers[2].bias(0) = std::nanf("");
  EXPECT_THROW(SdfDecoder(decoder.architecture(), layers, decoder.info()), std::invalid_argument);
  layers = decoder.layers();
  layers.pop_back();
  EXPECT_THROW(SdfDecoder(decoder.architecture(), layers, decoder.info()), std::invalid_argument);
  DecoderInfo info = decoder.info();
  info.canonical_rotation(0, 0) = 2.0f;
  EXPECT_THROW(SdfDecoder(decoder.architecture(), decoder.layers(), info), std::invalid_argument);
  info = decoder.info();
  info.mean_code = Eigen::VectorXf::Zero(3);
  EXPECT_THROW(SdfDecoder(decoder.architecture(), decoder.layers(), info), std::invalid_argument);
  Eigen::VectorXf sdf;
  EXPECT_THROW(decoder.Evaluate(RandomPoints(4, 1), Eigen::VectorXf::Zero(2), &sdf),
               std::invalid_argument);
}

TEST(SdfDecoder, RandomIsAPureFunctionOfTheSeed) {
  const SdfDecoder a = SdfDecoder::Random(SmallArchitecture(), 42);
  const SdfDecoder b = SdfDecoder::Random(SmallArchitecture(), 42);
  const SdfDecoder c = SdfDecoder::Random(SmallArchitecture(), 43);
  EXPECT_EQ(a.ToBytes(), b.ToBytes());
  EXPECT_NE(a.ToBytes(), c.ToBytes());
}

}  // namespace
}  // namespace dspslam::shape

namespace dspslam::shape {
namespace {

// The AVX2 kernel (padded rows, fused layers) and the Eigen kernel agree to float rounding, for
// widths that are not multiples of 8, several re-injections and a canonical frame.
TEST(SdfDecoder, Avx2KernelMatchesGeneric) {
  if (!SdfDecoder::CpuHasAvx2()) GTEST_SKIP() << "this CPU has no AVX2 + FMA";
  struct Case {
    int code, layers, width;
    std::vector<int> reinject;
  };
  for (const Case& c : {Case{5, 4, 21, {2}}, Case{16, 4, 64, {2}}, Case{3, 5, 37, {1, 3}},
                        Case{7, 1, 13, {}}, Case{64, 8, 512, {4}}}) {
    DecoderArchitecture a;
    a.code_size = c.code;
    a.hidden_layers = c.layers;
    a.width = c.width;
    a.reinject_layers = c.reinject;
    SCOPED_TRACE(a.Describe());
    const SdfDecoder base = SdfDecoder::Random(a, 21, /*geometric_init=*/true);
    DecoderInfo info = base.info();
    info.canonical_rotation =
        Eigen::AngleAxisf(-0.4f, Eigen::Vector3f(1, 2, 3).normalized()).toRotationMatrix();
    info.canonical_scale = 0.8f;
    SdfDecoder fast(a, base.layers(), info);
    fast.set_kernel(DecoderKernel::kAvx2);
    ASSERT_EQ(fast.kernel(), DecoderKernel::kAvx2);
    SdfDecoder generic = fast;
    generic.set_kernel(DecoderKernel::kGeneric);
    ASSERT_EQ(generic.kernel(), DecoderKernel::kGeneric);
    const int n = c.width >= 512 ? 100 : SdfDecoder::kBlockSize + 77;
    const Eigen::Matrix3Xf points = RandomPoints(n, 31);
    const Eigen::VectorXf code = RandomCode(c.code, 32);
    Eigen::VectorXf s1, s2;
    Eigen::Matrix3Xf gp1, gp2;
    Eigen::MatrixXf gc1, gc2;
    DecoderWorkspace ws;  // shared across kernels: each prepares it for itself
    fast.EvaluateWithGradients(points, code, &s1, &gp1, &gc1, &ws);
    generic.EvaluateWithGradients(points, code, &s2, &gp2, &gc2, &ws);
    const float tol = 2e-5f;
    EXPECT_LT((s1 - s2).cwiseAbs().maxCoeff(), tol * std::max(1.0f, s2.cwiseAbs().maxCoeff()));
    EXPECT_LT((gp1 - gp2).cwiseAbs().maxCoeff(), tol * std::max(1.0f, gp2.cwiseAbs().maxCoeff()));
    EXPECT_LT((gc1 - gc2).cwiseAbs().maxCoeff(), tol * std::max(1.0f, gc2.cwiseAbs().maxCoeff()));
    Eigen::VectorXf e1, e2, w1, w2;
    fast.Evaluate(points, code, &e1, &ws);
    EXPECT_EQ(e1, s1);
    generic.Evaluate(points, code, &e2);
    EXPECT_EQ(e2, s2);
    const auto weight = [](Eigen::Index i, float v) { return (i % 2 ? 0.3f : -1.0f) * (1 + v); };
    fast.EvaluateWeightedCodeGradient(points, code, weight, &e1, &w1, &ws);
    generic.EvaluateWeightedCodeGradient(points, code, weight, &e2, &w2, &ws);
    EXPECT_LT((w1 - w2).cwiseAbs().maxCoeff(), 1e-4f * std::max(1.0f, w2.cwiseAbs().maxCoeff()));
  }
}

}  // namespace
}  // namespace dspslam::shape
