// Parity of tools/convert_deepsdf.py: a random DeepSDF-shaped checkpoint (8 × 512, weight norm,
// code 64, re-injection before layer 4) is made and evaluated by PyTorch, converted, and
// evaluated by SdfDecoder on the same inputs. Skipped when no Python with PyTorch is found
// ($DSPSLAM_PYTHON, python3, /usr/bin/python3; Debian: apt-get install python3-torch).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>
#include <string>

#include "shape/sdf_decoder.h"
#include "testing/test_support.h"

namespace dspslam::shape {
namespace {

std::optional<std::string> PythonWithTorch() {
  std::vector<std::string> candidates;
  if (const char* env = std::getenv("DSPSLAM_PYTHON")) candidates.emplace_back(env);
  candidates.emplace_back("python3");
  candidates.emplace_back("/usr/bin/python3");
  for (const std::string& python : candidates) {
    const std::string cmd = "'" + python + "' -c 'import torch' > /dev/null 2>&1";
    if (std::system(cmd.c_str()) == 0) return python;
  }
  return std::nullopt;
}

TEST(DeepSdfConverter, ParityWithPyTorch) {
  const std::optional<std::string> python = PythonWithTorch();
  if (!python) {
    GTEST_SKIP() << "PyTorch not found ($DSPSLAM_PYTHON, python3, /usr/bin/python3); install "
                    "python3-torch to run the DeepSDF converter parity test";
  }
  const testing::TempDir dir;
  const auto script = testing::SourceDir() / "tools" / "convert_deepsdf.py";
  const std::string cmd = "'" + *python + "' '" + script.string() + "' --parity-case '" +
                          dir.path().string() + "' > '" + (dir / "log.txt").string() + "' 2>&1";
  ASSERT_EQ(std::system(cmd.c_str()), 0) << "converter failed; see " << cmd;

  const SdfDecoder decoder = SdfDecoder::Load(dir / "deepsdf.dsdf");
  EXPECT_EQ(decoder.architecture(), DecoderArchitecture::DeepSdf());
  EXPECT_EQ(decoder.class_name(), "car");
  EXPECT_EQ(decoder.info().training_codes.cols(), 4);
  const Eigen::Matrix3f R = decoder.info().canonical_rotation;
  // Object x = canonical z, object y = canonical x, object z = canonical y.
  EXPECT_EQ(R * Eigen::Vector3f::UnitZ(), Eigen::Vector3f::UnitX());
  EXPECT_EQ(R * Eigen::Vector3f::UnitX(), Eigen::Vector3f::UnitY());
  EXPECT_EQ(R * Eigen::Vector3f::UnitY(), Eigen::Vector3f::UnitZ());

  std::ifstream in(dir / "parity.bin", std::ios::binary);
  ASSERT_TRUE(in.good());
  std::uint32_t num_codes = 0, n = 0;
  in.read(reinterpret_cast<char*>(&num_codes), 4);
  in.read(reinterpret_cast<char*>(&n), 4);
  ASSERT_EQ(num_codes, 4u);
  double max_diff = 0.0, max_value = 0.0;
  for (std::uint32_t c = 0; c < num_codes; ++c) {
    Eigen::VectorXf code(64);
    Eigen::Matrix3Xf canonical(3, n);
    Eigen::VectorXf expected(n);
    in.read(reinterpret_cast<char*>(code.data()), 64 * 4);
    in.read(reinterpret_cast<char*>(canonical.data()), static_cast<std::streamsize>(n) * 12);
    in.read(reinterpret_cast<char*>(expected.data()), static_cast<std::streamsize>(n) * 4);
    ASSERT_TRUE(in.good());
    EXPECT_TRUE(decoder.info().training_codes.col(c).isApprox(code));
    Eigen::Matrix3Xf points(3, n);
    for (std::uint32_t i = 0; i < n; ++i) {
      points.col(i) = CanonicalToNormalised(decoder.info(), canonical.col(i));
    }
    Eigen::VectorXf sdf;
    decoder.Evaluate(points, code, &sdf);
    max_diff = std::max<double>(max_diff, (sdf - expected).cwiseAbs().maxCoeff());
    max_value = std::max<double>(max_value, expected.cwiseAbs().maxCoeff());
  }
  RecordProperty("max_abs_difference", std::to_string(max_diff));
  std::fprintf(stderr,
               "DeepSDF parity: max |C++ - PyTorch| = %.3g over 4000 points (max |sdf| %.3g)\n",
               max_diff, max_value);
  EXPECT_LE(max_diff, 1e-5);
  EXPECT_GT(max_value, 1e-3);  // the outputs are not all trivially zero
}

}  // namespace
}  // namespace dspslam::shape
