#include "shape/decoder_file.h"

#include <array>
#include <bit>
#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>
#include <stdexcept>

#include "core/byte_io.h"
#include "core/error.h"
#include "core/files.h"

namespace dspslam::shape {
namespace {

constexpr std::uint32_t kMaxClassName = 256;
constexpr std::uint32_t kMaxProvenance = 1 << 20;
constexpr std::uint32_t kMaxTrainingCodes = 1 << 20;

using core::ByteReader;
using core::ByteWriter;

}  // namespace

std::string SerializeDecoder(const SdfDecoder& decoder) {
  const DecoderArchitecture& a = decoder.architecture();
  const DecoderInfo& info = decoder.info();
  ByteWriter w;
  w.Raw(kDecoderMagic);
  w.U32(kDecoderFormatVersion);
  w.String(info.class_name);
  w.I32(a.code_size);
  w.I32(a.hidden_layers);
  w.I32(a.width);
  w.U32(static_cast<std::uint32_t>(a.reinject_layers.size()));
  for (int layer : a.reinject_layers) w.I32(layer);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) w.F32(info.canonical_rotation(r, c));
  }
  w.F32(info.canonical_scale);
  w.F32(info.metres_per_unit);
  for (int k = 0; k < 3; ++k) w.F32(info.mean_box[k]);
  w.F32(info.clamp_distance);
  w.F32(info.code_regularisation);
  w.String(info.provenance);
  for (int k = 0; k < a.code_size; ++k) w.F32(info.mean_code[k]);
  w.U32(static_cast<std::uint32_t>(info.training_codes.cols()));
  for (Eigen::Index j = 0; j < info.training_codes.cols(); ++j) {
    for (int k = 0; k < a.code_size; ++k) w.F32(info.training_codes(k, j));
  }
  const std::vector<DecoderLayer>& layers = decoder.layers();
  w.U32(static_cast<std::uint32_t>(layers.size()));
  for (const DecoderLayer& layer : layers) {
    w.U32(static_cast<std::uint32_t>(layer.weight.rows()));
    w.U32(static_cast<std::uint32_t>(layer.weight.cols()));
    for (Eigen::Index r = 0; r < layer.weight.rows(); ++r) {
      for (Eigen::Index c = 0; c < layer.weight.cols(); ++c) w.F32(layer.weight(r, c));
    }
    for (Eigen::Index r = 0; r < layer.bias.size(); ++r) w.F32(layer.bias(r));
  }
  const std::uint32_t checksum = Crc32(w.bytes());
  w.U32(checksum);
  return std::move(w.bytes());
}

SdfDecoder ParseDecoder(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (bytes.size() < kDecoderMagic.size() ||
      bytes.substr(0, kDecoderMagic.size()) != kDecoderMagic) {
    r.Fail("magic", "not a decoder file (the first 8 bytes are not \\x89DSDF\\r\\n\\x1a)");
  }
  r.U64("magic");  // skip the 8 magic bytes
  const std::uint32_t version = r.U32("version");
  if (version != kDecoderFormatVersion) {
    r.Fail("version", "unsupported format version " + std::to_string(version) +
                          " (this build reads " + std::to_string(kDecoderFormatVersion) + ")");
  }
  DecoderInfo info;
  info.class_name = r.String("class_name", kMaxClassName);
  DecoderArchitecture a;
  a.code_size = r.I32("code_size");
  a.hidden_layers = r.I32("hidden_layers");
  a.width = r.I32("width");
  const std::uint32_t num_reinject = r.U32("reinject_count");
  if (num_reinject > 64) r.Fail("reinject_count", std::to_string(num_reinject) + " exceeds 64");
  a.reinject_layers.clear();
  for (std::uint32_t i = 0; i < num_reinject; ++i)
    a.reinject_layers.push_back(r.I32("reinject_layers"));
  try {
    a.Check();
  } catch (const std::invalid_argument& e) {
    r.Fail("architecture", e.what());
  }
  for (int row = 0; row < 3; ++row) {
    for (int col = 0; col < 3; ++col)
      info.canonical_rotation(row, col) = r.Finite("canonical_rotation");
  }
  info.canonical_scale = r.Finite("canonical_scale");
  info.metres_per_unit = r.Finite("metres_per_unit");
  for (int k = 0; k < 3; ++k) info.mean_box[k] = r.Finite("mean_box");
  info.clamp_distance = r.Finite("clamp_distance");
  info.code_regularisation = r.Finite("code_regularisation");
  info.provenance = r.String("provenance", kMaxProvenance);
  info.mean_code.resize(a.code_size);
  r.Floats(info.mean_code.data(), a.code_size, "mean_code");
  const std::uint32_t num_codes = r.U32("training_code_count");
  if (num_codes > kMaxTrainingCodes) {
    r.Fail("training_code_count", std::to_string(num_codes) + " exceeds the limit");
  }
  info.training_codes.resize(a.code_size, num_codes);
  r.Floats(info.training_codes.data(), static_cast<std::size_t>(a.code_size) * num_codes,
           "training_codes");
  const std::uint32_t num_layers = r.U32("layer_count");
  if (static_cast<int>(num_layers) != a.NumLinearLayers()) {
    r.Fail("layer_count", std::to_string(num_layers) + " layers, the architecture has " +
                              std::to_string(a.NumLinearLayers()));
  }
  std::vector<DecoderLayer> layers(num_layers);
  for (std::uint32_t l = 0; l < num_layers; ++l) {
    const std::string name = "layer " + std::to_string(l);
    const std::uint32_t rows = r.U32(name + " rows");
    const std::uint32_t cols = r.U32(name + " cols");
    if (static_cast<int>(rows) != a.LayerOutputs(static_cast<int>(l)) ||
        static_cast<int>(cols) != a.LayerInputs(static_cast<int>(l))) {
      r.Fail(name + " size", std::to_string(rows) + "x" + std::to_string(cols) +
                                 " disagrees with the architecture (" +
                                 std::to_string(a.LayerOutputs(static_cast<int>(l))) + "x" +
                                 std::to_string(a.LayerInputs(static_cast<int>(l))) + ")");
    }
    // Row-major in the file, column-major in memory: read into the transpose.
    Eigen::MatrixXf transposed(cols, rows);
    r.Floats(transposed.data(), static_cast<std::size_t>(rows) * cols, name + " weight");
    layers[l].weight = transposed.transpose();
    layers[l].bias.resize(rows);
    r.Floats(layers[l].bias.data(), rows, name + " bias");
  }
  const std::size_t body = r.pos();
  const std::uint32_t stored = r.U32("checksum");
  if (r.remaining() != 0) {
    r.Fail("checksum", std::to_string(r.remaining()) + " unexpected bytes after the checksum");
  }
  const std::uint32_t computed = Crc32(bytes.substr(0, body));
  if (stored != computed) {
    std::ostringstream msg;
    msg << "mismatch (stored 0x" << std::hex << stored << ", computed 0x" << computed
        << "): the file is corrupt";
    r.Fail("checksum", msg.str());
  }
  try {
    return SdfDecoder(std::move(a), std::move(layers), std::move(info));
  } catch (const std::invalid_argument& e) {
    r.Fail("content", e.what());
  }
}

// ---------------------------------------------------------------------------------------------

std::string SdfDecoder::ToBytes() const { return SerializeDecoder(*this); }

SdfDecoder SdfDecoder::FromBytes(std::string_view bytes, const std::string& where) {
  return ParseDecoder(bytes, where);
}

SdfDecoder SdfDecoder::Load(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) core::ThrowInputError(path.string(), "cannot open decoder file");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) core::ThrowInputError(path.string(), "read error");
  return ParseDecoder(bytes, path.string());
}

void SdfDecoder::Save(const std::filesystem::path& path) const {
  const std::string bytes = ToBytes();
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  });
}

}  // namespace dspslam::shape
