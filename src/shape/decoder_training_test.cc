#include "shape/decoder_training.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "core/error.h"
#include "testing/test_support.h"

namespace dspslam::shape {
namespace {

// SDF samples of a sphere of radius r (normalised frame): 70 % within ±0.05 of the surface,
// 30 % uniform in the unit ball.
SdfSamples SphereSamples(double radius, int n, std::uint64_t seed) {
  DeterministicRng rng(seed);
  SdfSamples s;
  s.points.resize(3, n);
  s.sdf.resize(n);
  for (int i = 0; i < n; ++i) {
    Eigen::Vector3d d(rng.Normal(), rng.Normal(), rng.Normal());
    d.normalize();
    double r;
    if (i < 0.7 * n) {
      r = radius + 0.02 * rng.Normal();
    } else {
      r = std::cbrt(rng.Uniform());
    }
    s.points.col(i) = (r * d).cast<float>();
    s.sdf(i) = static_cast<float>(r - radius);
  }
  s.normalisation.scale = 1.0;
  s.normalisation.box = Eigen::Vector3d::Constant(2 * radius);
  s.name = "sphere " + std::to_string(radius);
  return s;
}

// Radius of the decoder's zero level along +x (bisection on [0.05, 1]).
double ZeroRadius(const SdfDecoder& decoder, const Eigen::VectorXf& code,
                  const Eigen::Vector3f& direction = Eigen::Vector3f::UnitX()) {
  auto f = [&](double r) {
    Eigen::VectorXf sdf;
    decoder.Evaluate(Eigen::Matrix3Xf(static_cast<float>(r) * direction), code, &sdf);
    return sdf(0);
  };
  double lo = 0.05, hi = 1.0;
  if (f(lo) > 0 || f(hi) < 0) return -1.0;
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) < 0 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

DecoderTrainingOptions TinyOptions() {
  DecoderTrainingOptions o;
  o.architecture.code_size = 3;
  o.architecture.hidden_layers = 3;
  o.architecture.width = 32;
  o.architecture.reinject_layers = {};
  o.epochs = 25;
  o.shapes_per_batch = 3;
  o.points_per_shape = 256;
  o.chunk_shapes = 2;
  o.decoder_learning_rate = 3e-3;
  o.code_learning_rate = 1e-2;
  o.code_init_stddev = 0.3;
  o.threads = 2;
  o.seed = 7;
  return o;
}

const std::vector<double> kRadii = {0.3, 0.5, 0.7};

std::vector<SdfSamples> ThreeSpheres() {
  std::vector<SdfSamples> shapes;
  for (size_t i = 0; i < kRadii.size(); ++i) shapes.push_back(SphereSamples(kRadii[i], 3000, i));
  return shapes;
}

TEST(TrainDecoder, LearnsThreeSpheres) {
  const std::vector<SdfSamples> shapes = ThreeSpheres();
  const DecoderTrainingOptions options = TinyOptions();
  // 25 epochs × 12 rounds × 1 batch = 300 Adam steps.
  const DecoderTrainingResult r = TrainDecoder(shapes, options, "sphere", "unit test");
  ASSERT_EQ(r.epoch_losses.size(), 25u);
  // The loss starts near the mean |clamped target| (a sphere init is not any of the three)
  // and must fall to a small fraction of the clamp δ = 0.1.
  EXPECT_GT(r.epoch_losses.front(), 0.01);
  EXPECT_LT(r.final_loss, 0.006);
  EXPECT_LT(r.final_loss, 0.3 * r.epoch_losses.front());
  for (size_t i = 0; i < kRadii.size(); ++i) {
    const Eigen::VectorXf code = r.codes.col(static_cast<Eigen::Index>(i));
    EXPECT_NEAR(ZeroRadius(r.decoder, code), kRadii[i], 0.03) << "sphere " << i;
    EXPECT_NEAR(ZeroRadius(r.decoder, code, Eigen::Vector3f(0.6f, -0.0f, -0.8f)), kRadii[i], 0.03);
  }
  // File metadata.
  const DecoderInfo& info = r.decoder.info();
  EXPECT_EQ(info.class_name, "sphere");
  EXPECT_EQ(info.training_codes, r.codes);
  EXPECT_TRUE(info.mean_code.isApprox(r.codes.rowwise().mean()));
  EXPECT_THAT(info.provenance, ::testing::HasSubstr("unit test"));
  EXPECT_THAT(info.provenance, ::testing::HasSubstr("seed: 7"));
  EXPECT_FLOAT_EQ(info.metres_per_unit, 1.0f);

  // The code-only fit recovers an unseen radius between the training ones.
  const SdfSamples unseen = SphereSamples(0.4, 3000, 99);
  SdfFitOptions fit;
  fit.iterations = 150;
  fit.batch_size = 1024;
  fit.learning_rate = 3e-2;
  const SdfFitResult f = FitCodeToSdfSamples(r.decoder, unseen, fit);
  EXPECT_LT(f.loss, f.initial_loss);
  EXPECT_NEAR(ZeroRadius(r.decoder, f.code), 0.4, 0.04);
}

TEST(TrainDecoder, SameSeedGivesIdenticalBytesWhateverTheThreads) {
  const std::vector<SdfSamples> shapes = ThreeSpheres();
  DecoderTrainingOptions options = TinyOptions();
  options.epochs = 2;
  const std::string a = TrainDecoder(shapes, options, "sphere", "").decoder.ToBytes();
  options.threads = 1;
  const std::string b = TrainDecoder(shapes, options, "sphere", "").decoder.ToBytes();
  EXPECT_EQ(a, b);
  options.seed = 8;
  const std::string c = TrainDecoder(shapes, options, "sphere", "").decoder.ToBytes();
  EXPECT_NE(a, c);
}

TEST(TrainDecoder, OptionsAreChecked) {
  DecoderTrainingOptions o = TinyOptions();
  o.epochs = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = TinyOptions();
  o.lr_drops = {1.5};
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = TinyOptions();
  o.architecture.width = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  EXPECT_THROW(TrainDecoder({}, TinyOptions(), "x", ""), std::invalid_argument);
  SdfFitOptions f;
  f.batch_size = 0;
  EXPECT_THROW(f.Check(), std::invalid_argument);
}

TEST(SampleMeshFolder, ReadsSortedMeshesAndRejectsEmptyFolders) {
  const testing::TempDir dir;
  // A tetrahedron as OBJ and as ASCII PLY, plus a file to ignore.
  {
    std::ofstream obj(dir / "b_tet.obj");
    obj << "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::ofstream ply(dir / "a_tet.ply");
    ply << "ply\nformat ascii 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
           "property float z\nelement face 4\nproperty list uchar int vertex_indices\n"
           "end_header\n0 0 0\n2 0 0\n0 2 0\n0 0 2\n3 0 2 1\n3 0 1 3\n3 0 3 2\n3 1 2 3\n";
    std::ofstream txt(dir / "notes.txt");
    txt << "not a mesh\n";
  }
  SdfSampleOptions options;
  options.num_samples = 500;
  const std::vector<SdfSamples> samples = SampleMeshFolder(dir.path(), options, 1, 0, 2);
  ASSERT_EQ(samples.size(), 2u);
  EXPECT_EQ(samples[0].name, "a_tet.ply");
  EXPECT_EQ(samples[1].name, "b_tet.obj");
  EXPECT_NEAR(samples[0].normalisation.scale, std::sqrt(12.0) / 2, 1e-6);
  EXPECT_GT((samples[1].sdf.array() < 0).count(), 50);

  const testing::TempDir empty;
  try {
    SampleMeshFolder(empty.path(), options, 1);
    FAIL() << "no exception";
  } catch (const core::InputError& e) {
    EXPECT_THAT(e.what(), ::testing::HasSubstr(empty.path().string()));
  }
}

// The shipped decoders (models/*.dsdf): they load, and the mesh of the mean code has about
// the class's mean box.
TEST(ShippedDecoders, LoadAndMeanShapeHasTheClassBox) {
  for (const ShapeFamily* family : AllFamilies()) {
    const auto path = testing::SourceDir() / "models" / (family->name() + ".dsdf");
    SCOPED_TRACE(path.string());
    ASSERT_TRUE(std::filesystem::exists(path));
    const SdfDecoder decoder = SdfDecoder::Load(path);
    EXPECT_EQ(decoder.class_name(), family->name());
    EXPECT_LT(std::filesystem::file_size(path), 1u << 20);
    // The family's mean box (metres) over the first training seeds.
    Eigen::Vector3d mean_box = Eigen::Vector3d::Zero();
    const int n = 32;
    for (int s = 0; s < n; ++s) mean_box += family->BoxDimensions(family->Sample(s));
    mean_box /= n;
    const DecoderInfo& info = decoder.info();
    const Eigen::Vector3d recorded = info.mean_box.cast<double>() * info.metres_per_unit;
    EXPECT_LT(((recorded - mean_box).array() / mean_box.array()).abs().maxCoeff(), 0.05)
        << recorded.transpose() << " vs " << mean_box.transpose();
    const Mesh mesh = DecoderMesh(decoder, decoder.mean_code(), 48);
    ASSERT_FALSE(mesh.empty());
    const Eigen::Vector3d box = MeshBounds(mesh).sizes() * info.metres_per_unit;
    EXPECT_LT(((box - mean_box).array() / mean_box.array()).abs().maxCoeff(), 0.15)
        << box.transpose() << " vs " << mean_box.transpose();
  }
}

}  // namespace
}  // namespace dspslam::shape
