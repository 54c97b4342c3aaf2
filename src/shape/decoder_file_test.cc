#include "shape/decoder_file.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <fstream>
#include <iterator>

#include "core/error.h"
#include "shape/sdf_samples.h"
#include "testing/test_support.h"

namespace dspslam::shape {
namespace {

using ::testing::HasSubstr;

SdfDecoder TestDecoder() {
  DecoderArchitecture a;
  a.code_size = 5;
  a.hidden_layers = 3;
  a.width = 16;
  a.reinject_layers = {1};
  const SdfDecoder random = SdfDecoder::Random(a, 17);
  DecoderInfo info;
  info.class_name = "car";
  info.canonical_rotation << 0, 0, 1, 1, 0, 0, 0, 1, 0;
  info.canonical_scale = 1.25f;
  info.metres_per_unit = 2.4f;
  info.mean_box = Eigen::Vector3f(1.7f, 0.7f, 0.6f);
  info.clamp_distance = 0.1f;
  info.code_regularisation = 1e-4f;
  info.provenance = "test: seed 17, ünïcode ok";
  info.mean_code = Eigen::VectorXf::LinSpaced(5, -0.1f, 0.2f);
  info.training_codes = Eigen::MatrixXf::Random(5, 3);
  return SdfDecoder(a, random.layers(), info);
}

std::string ReadAll(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

void WriteAll(const std::filesystem::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// Replaces the trailing checksum so that a deliberately edited body parses up to its defect.
std::string Reseal(std::string bytes) {
  const std::size_t body = bytes.size() - kDecoderChecksumBytes;
  const std::uint32_t h = Crc32(std::string_view(bytes).substr(0, body));
  for (int i = 0; i < 4; ++i) bytes[body + i] = static_cast<char>((h >> (8 * i)) & 0xff);
  return bytes;
}

// The message of the InputError thrown by loading `bytes` from a file (empty if none).
std::string LoadError(const testing::TempDir& dir, const std::string& bytes) {
  const auto path = dir / "broken.dsdf";
  WriteAll(path, bytes);
  try {
    SdfDecoder::Load(path);
  } catch (const core::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(DecoderFile, Crc32KnownValues) {
  EXPECT_EQ(Crc32(""), 0u);
  EXPECT_EQ(Crc32("123456789"), 0xcbf43926u);  // the standard check value
  EXPECT_EQ(Crc32("The quick brown fox jumps over the lazy dog"), 0x414fa339u);
}

TEST(DecoderFile, RoundTripIsBitExact) {
  const testing::TempDir dir;
  const SdfDecoder original = TestDecoder();
  const auto path = dir / "sub" / "car.dsdf";
  original.Save(path);
  EXPECT_FALSE(std::filesystem::exists(dir / "sub" / "car.dsdf.partial"));
  const SdfDecoder loaded = SdfDecoder::Load(path);
  EXPECT_EQ(loaded.architecture(), original.architecture());
  EXPECT_EQ(loaded.class_name(), "car");
  ASSERT_EQ(loaded.layers().size(), original.layers().size());
  for (size_t l = 0; l < loaded.layers().size(); ++l) {
    const auto& a = loaded.layers()[l];
    const auto& b = original.layers()[l];
    ASSERT_EQ(a.weight.rows(), b.weight.rows());
    ASSERT_EQ(a.weight.cols(), b.weight.cols());
    for (Eigen::Index i = 0; i < a.weight.size(); ++i) {
      ASSERT_EQ(std::bit_cast<std::uint32_t>(a.weight.data()[i]),
                std::bit_cast<std::uint32_t>(b.weight.data()[i]));
    }
    EXPECT_EQ(a.bias, b.bias);
  }
  const DecoderInfo& li = loaded.info();
  const DecoderInfo& oi = original.info();
  EXPECT_EQ(li.canonical_rotation, oi.canonical_rotation);
  EXPECT_EQ(li.canonical_scale, oi.canonical_scale);
  EXPECT_EQ(li.metres_per_unit, oi.metres_per_unit);
  EXPECT_EQ(li.mean_box, oi.mean_box);
  EXPECT_EQ(li.provenance, oi.provenance);
  EXPECT_EQ(li.mean_code, oi.mean_code);
  EXPECT_EQ(li.training_codes, oi.training_codes);
  EXPECT_EQ(loaded.ToBytes(), ReadAll(path));

  Eigen::Matrix3Xf points = Eigen::Matrix3Xf::Random(3, 600);
  Eigen::VectorXf a, b;
  original.Evaluate(points, original.mean_code(), &a);
  loaded.Evaluate(points, loaded.mean_code(), &b);
  EXPECT_EQ(a, b);
}

TEST(DecoderFile, HeaderLayoutIsAsDocumented) {
  const std::string bytes = TestDecoder().ToBytes();
  EXPECT_EQ(bytes.substr(0, 8), std::string(kDecoderMagic));
  EXPECT_EQ(static_cast<unsigned char>(bytes[8]), kDecoderFormatVersion);  // u32 LE version
  EXPECT_EQ(bytes[9], 0);
  EXPECT_EQ(static_cast<unsigned char>(bytes[12]), 3);  // class name length
  EXPECT_EQ(bytes.substr(16, 3), "car");
}

TEST(DecoderFile, TruncatedFilesAreRejectedNamingTheFile) {
  const testing::TempDir dir;
  const std::string bytes = TestDecoder().ToBytes();
  for (std::size_t size : {std::size_t{0}, std::size_t{5}, std::size_t{10}, std::size_t{40},
                           bytes.size() / 2, bytes.size() - 5, bytes.size() - 1}) {
    const std::string message = LoadError(dir, bytes.substr(0, size));
    EXPECT_THAT(message, HasSubstr("broken.dsdf")) << size;
    if (size >= 8) {
      EXPECT_THAT(message, HasSubstr("truncated")) << size;
    }
  }
}

TEST(DecoderFile, FlippedByteFailsTheChecksum) {
  const testing::TempDir dir;
  std::string bytes = TestDecoder().ToBytes();
  bytes[bytes.size() - 40] ^= 0x01;  // a weight's low mantissa bit
  const std::string message = LoadError(dir, bytes);
  EXPECT_THAT(message, HasSubstr("broken.dsdf"));
  EXPECT_THAT(message, HasSubstr("checksum"));
}

TEST(DecoderFile, BadMagicAndVersionAreRejected) {
  const testing::TempDir dir;
  std::string bytes = TestDecoder().ToBytes();
  std::string bad_magic = bytes;
  bad_magic[1] = 'X';
  EXPECT_THAT(LoadError(dir, bad_magic), HasSubstr("magic"));
  EXPECT_THAT(LoadError(dir, "ply\nformat ascii 1.0\n"), HasSubstr("magic"));
  std::string bad_version = bytes;
  bad_version[8] = 2;
  const std::string message = LoadError(dir, Reseal(bad_version));
  EXPECT_THAT(message, HasSubstr("version"));
  EXPECT_THAT(message, HasSubstr("broken.dsdf"));
}

TEST(DecoderFile, NonFiniteAndInconsistentValuesAreRejected) {
  const testing::TempDir dir;
  const std::string bytes = TestDecoder().ToBytes();
  // The last bias (output layer) sits just before the checksum.
  std::string nan_bias = bytes;
  const std::uint32_t nan_bits = std::bit_cast<std::uint32_t>(std::nanf(""));
  const std::size_t at = bytes.size() - kDecoderChecksumBytes - 4;
  for (int i = 0; i < 4; ++i) nan_bias[at + i] = static_cast<char>((nan_bits >> (8 * i)) & 0xff);
  const std::string nan_message = LoadError(dir, Reseal(nan_bias));
  EXPECT_THAT(nan_message, HasSubstr("layer 3 bias"));
  EXPECT_THAT(nan_message, HasSubstr("not finite"));
  // width (offset 8 magic + 4 version + 4 + 3 name + 4 code + 4 layers) changed: layer sizes
  // no longer agree.
  std::string wide = bytes;
  wide[8 + 4 + 4 + 3 + 4 + 4] = 20;
  EXPECT_THAT(LoadError(dir, Reseal(wide)), HasSubstr("disagrees with the architecture"));
  // Trailing garbage.
  EXPECT_THAT(LoadError(dir, bytes + "x"), HasSubstr("unexpected bytes"));
  // A rotation that is not one.
  std::string bad_rotation = TestDecoder().ToBytes();
  const std::size_t rot = 8 + 4 + 4 + 3 + 4 * 4 + 4;  // after reinject list of one entry
  const std::uint32_t two = std::bit_cast<std::uint32_t>(2.0f);
  for (int i = 0; i < 4; ++i) bad_rotation[rot + i] = static_cast<char>((two >> (8 * i)) & 0xff);
  EXPECT_THAT(LoadError(dir, Reseal(bad_rotation)), HasSubstr("rotation"));
}

TEST(DecoderFile, MissingFileNamesIt) {
  try {
    SdfDecoder::Load("/nonexistent/folder/x.dsdf");
    FAIL() << "no exception";
  } catch (const core::InputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/nonexistent/folder/x.dsdf"));
  }
}

}  // namespace
}  // namespace dspslam::shape
