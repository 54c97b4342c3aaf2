#include "geometry/robust_alignment.h"

#include <gtest/gtest.h>

#include <Eigen/LU>
#include <stdexcept>

#include "geometry/geometry_test_util.h"
#include "geometry/so3.h"

namespace dspslam::geometry {
namespace {

using test::Rng;

struct Matches {
  Sim3 T_dst_src;
  Eigen::Matrix3Xd src, dst;
  std::vector<bool> outlier;
};

// n points in a 20 m box (a loop's map points), dst = T·src + N(0, sigma²) per axis; the first
// outlier_ratio·n matches moved by a random 1–10 m, far beyond any threshold used here.
Matches MakeMatches(int n, double outlier_ratio, double sigma, double scale, Rng* rng) {
  Matches m;
  const SE3 T = rng->Pose(10.0);
  m.T_dst_src = Sim3(T.rotation(), T.translation(), scale);
  m.src.resize(3, n);
  m.dst.resize(3, n);
  for (int i = 0; i < n; ++i) {
    const Vec3 p(rng->Uniform(-10, 10), rng->Uniform(-10, 10), rng->Uniform(-3, 3));
    m.src.col(i) = p;
    m.dst.col(i) = m.T_dst_src * p + rng->NormalVec3(sigma);
    const bool outlier = i < static_cast<int>(outlier_ratio * n);
    if (outlier) m.dst.col(i) += rng->UnitVector() * rng->Uniform(1.0, 10.0);
    m.outlier.push_back(outlier);
  }
  return m;
}

// Expected accuracy of the least-squares fit on the true inliers with noise sigma per axis on
// dst: the inlier centroid maps with σ/√n per axis; with q the inliers mapped into dst and
// centred there, the rotation has information Σ(|q|² I − q qᵀ)/σ² and log-scale Σ|q|²/σ².
struct FitErrorScale {
  double centroid_rms = 0;
  double rotation_rms = 0;
  double log_scale_rms = 0;
};

FitErrorScale ExpectedFitError(const Matches& m, double sigma) {
  std::vector<Vec3> q;
  Vec3 mean = Vec3::Zero();
  for (Eigen::Index i = 0; i < m.dst.cols(); ++i) {
    if (m.outlier[static_cast<size_t>(i)]) continue;
    q.push_back(m.T_dst_src * Vec3(m.src.col(i)));
    mean += q.back();
  }
  mean /= static_cast<double>(q.size());
  Mat3 info = Mat3::Zero();
  double spread2 = 0;
  for (Vec3& x : q) {
    x -= mean;
    info += x.squaredNorm() * Mat3::Identity() - x * x.transpose();
    spread2 += x.squaredNorm();
  }
  const double n = static_cast<double>(q.size());
  return {sigma * std::sqrt(3.0 / n), sigma * std::sqrt(info.inverse().trace()),
          sigma / std::sqrt(spread2)};
}

Vec3 Centroid(const Matches& m) {
  Vec3 c = Vec3::Zero();
  int k = 0;
  for (Eigen::Index i = 0; i < m.src.cols(); ++i) {
    if (m.outlier[static_cast<size_t>(i)]) continue;
    c += m.src.col(i);
    ++k;
  }
  return c / k;
}

// `label` empty: nothing recorded.
void ExpectWithinNoise(const RobustAlignmentResult& r, const Matches& m, double sigma,
                       const std::string& label) {
  const FitErrorScale e = ExpectedFitError(m, sigma);
  const Vec3 c = Centroid(m);
  const double centroid = (r.T_dst_src * c - m.T_dst_src * c).norm();
  const double rotation =
      RotationAngle(r.T_dst_src.rotation() * m.T_dst_src.rotation().transpose());
  const double log_scale = std::abs(std::log(r.T_dst_src.scale() / m.T_dst_src.scale()));
  EXPECT_LT(centroid, 4 * e.centroid_rms) << label;
  EXPECT_LT(rotation, 4 * e.rotation_rms) << label;
  EXPECT_LT(log_scale, 4 * e.log_scale_rms) << label;
  if (label.empty()) return;
  ::testing::Test::RecordProperty(label + "_centroid_error_m", test::Sci(centroid));
  ::testing::Test::RecordProperty(label + "_centroid_rms_m", test::Sci(e.centroid_rms));
  ::testing::Test::RecordProperty(label + "_rotation_error_rad", test::Sci(rotation));
  ::testing::Test::RecordProperty(label + "_rotation_rms_rad", test::Sci(e.rotation_rms));
  ::testing::Test::RecordProperty(label + "_log_scale_error", test::Sci(log_scale));
}

void ExpectInliersExact(const RobustAlignmentResult& r, const Matches& m) {
  for (size_t i = 0; i < m.outlier.size(); ++i) EXPECT_EQ(r.inlier[i], !m.outlier[i]) << i;
  EXPECT_EQ(r.inliers.size(),
            static_cast<size_t>(std::count(m.outlier.begin(), m.outlier.end(), false)));
}

// 40 % outliers, 2 cm noise, threshold 5σ (a true inlier's |error| is χ(3)·σ; beyond 5σ with
// probability 1.5e-5): SE3 within 4× the least-squares accuracy, exactly the true inliers.
TEST(RobustAlignment, Se3WithFortyPercentOutliersRecoversTheTransformAndTheInliers) {
  const double sigma = 0.02;
  Rng rng(21);
  for (int trial = 0; trial < 10; ++trial) {
    const Matches m = MakeMatches(100, 0.4, sigma, 1.0, &rng);
    RobustAlignmentOptions options;
    options.max_error_m = 5 * sigma;
    options.seed = trial;
    const std::optional<RobustAlignmentResult> r = RobustAlign(m.src, m.dst, options);
    ASSERT_TRUE(r.has_value()) << trial;
    EXPECT_EQ(r->T_dst_src.scale(), 1.0);
    ExpectInliersExact(*r, m);
    ExpectWithinNoise(*r, m, sigma, trial == 0 ? "se3" : "");
    // Inlier RMS: σ√3 up to the 6 fitted dof and sampling.
    EXPECT_NEAR(r->rms_error_m, sigma * std::sqrt(3.0), 0.25 * sigma) << trial;
    if (trial == 0) RecordProperty("iterations", std::to_string(r->iterations));
  }
}

TEST(RobustAlignment, Sim3RecoversTheScale) {
  const double sigma = 0.02;
  Rng rng(22);
  for (const double scale : {0.3, 2.5}) {
    const Matches m = MakeMatches(100, 0.4, sigma, scale, &rng);
    RobustAlignmentOptions options;
    options.with_scale = true;
    options.max_error_m = 5 * sigma;
    const std::optional<RobustAlignmentResult> r = RobustAlign(m.src, m.dst, options);
    ASSERT_TRUE(r.has_value()) << scale;
    ExpectInliersExact(*r, m);
    ExpectWithinNoise(*r, m, sigma, scale < 1 ? "sim3_small" : "sim3_large");
    // SE3 cannot explain a scale of 2.5: the same data fail without with_scale.
    if (scale > 1) {
      options.with_scale = false;
      EXPECT_FALSE(RobustAlign(m.src, m.dst, options).has_value());
    }
  }
}

// Per-match sigmas: precise matches (1 cm) whose error is 12 cm are outliers at 2.8σ, though a
// fixed 20 cm threshold would take them; imprecise ones (5 cm) stay inliers.
TEST(RobustAlignment, PerMatchSigmasScaleTheThreshold) {
  Rng rng(23);
  Matches m = MakeMatches(80, 0.0, 0.0, 1.0, &rng);
  std::vector<double> sigmas(80);
  for (int i = 0; i < 80; ++i) {
    const bool precise = i % 2 == 0;
    sigmas[static_cast<size_t>(i)] = precise ? 0.01 : 0.05;
    const Vec3 error = precise && i < 20 ? Vec3(0.12, 0, 0) : rng.NormalVec3(0.3 * sigmas[i]);
    m.dst.col(i) += m.T_dst_src.rotation() * error;
    m.outlier[static_cast<size_t>(i)] = precise && i < 20;
  }
  RobustAlignmentOptions options;
  const std::optional<RobustAlignmentResult> weighted = RobustAlign(m.src, m.dst, options, sigmas);
  ASSERT_TRUE(weighted.has_value());
  ExpectInliersExact(*weighted, m);
  const std::optional<RobustAlignmentResult> fixed = RobustAlign(m.src, m.dst, options);
  ASSERT_TRUE(fixed.has_value());
  EXPECT_EQ(fixed->inliers.size(), 80u);
}

TEST(RobustAlignment, TooFewInliersGiveNothing) {
  Rng rng(24);
  RobustAlignmentOptions options;
  options.max_error_m = 0.1;
  options.min_inliers = 20;
  // 19 consistent matches of 60.
  const Matches m = MakeMatches(60, 41.0 / 60.0, 0.01, 1.0, &rng);
  EXPECT_FALSE(RobustAlign(m.src, m.dst, options).has_value());
  options.min_inliers = 15;
  const std::optional<RobustAlignmentResult> r = RobustAlign(m.src, m.dst, options);
  ASSERT_TRUE(r.has_value());
  ExpectInliersExact(*r, m);
  // Fewer than 3 matches; collinear points.
  EXPECT_FALSE(RobustAlign(m.src.leftCols(2), m.dst.leftCols(2), options).has_value());
  Eigen::Matrix3Xd line(3, 30);
  for (int i = 0; i < 30; ++i) line.col(i) = Vec3(1, 2, 3) + i * Vec3(0.3, -0.1, 0.2);
  EXPECT_FALSE(RobustAlign(line, line, options).has_value());
  EXPECT_THROW(RobustAlign(m.src, m.dst.leftCols(5), options), std::invalid_argument);
  const std::vector<double> bad_sigmas(60, -1.0);
  EXPECT_THROW(RobustAlign(m.src, m.dst, options, bad_sigmas), std::invalid_argument);
}

TEST(RobustAlignment, SameSeedSameResult) {
  Rng rng(25);
  const Matches m = MakeMatches(100, 0.5, 0.02, 1.0, &rng);
  RobustAlignmentOptions options;
  options.max_error_m = 0.1;
  const auto a = RobustAlign(m.src, m.dst, options);
  const auto b = RobustAlign(m.src, m.dst, options);
  ASSERT_TRUE(a && b);
  EXPECT_EQ(a->T_dst_src.Matrix(), b->T_dst_src.Matrix());
  EXPECT_EQ(a->inliers, b->inliers);
  EXPECT_EQ(a->iterations, b->iterations);
}

TEST(RobustAlignment, OptionsAreChecked) {
  RobustAlignmentOptions o;
  EXPECT_NO_THROW(o.Check());
  o.max_error_m = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.min_inliers = 2;
  EXPECT_THROW(o.Check(), std::invalid_argument);
  o = {};
  o.confidence = 0;
  EXPECT_THROW(o.Check(), std::invalid_argument);
}

}  // namespace
}  // namespace dspslam::geometry
