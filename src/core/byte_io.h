#pragma once
// Little-endian, unpadded bytes of the project's binary files (decoder files, vocabularies): a
// writer that appends, and a reader that checks every read against the bytes left and names the
// file and field when one runs past the end (core::InputError "<where>: <field>: <what>").
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>

#include "core/error.h"

namespace dspslam::core {

class ByteWriter {
 public:
  void U8(std::uint8_t v) { out_.push_back(static_cast<char>(v)); }
  void U32(std::uint32_t v) { Unsigned(v, 4); }
  void I32(std::int32_t v) { U32(static_cast<std::uint32_t>(v)); }
  void U64(std::uint64_t v) { Unsigned(v, 8); }
  void F32(float v) { U32(std::bit_cast<std::uint32_t>(v)); }
  void F64(double v) { U64(std::bit_cast<std::uint64_t>(v)); }
  /// A u32 length, then the bytes.
  void String(const std::string& s) {
    U32(static_cast<std::uint32_t>(s.size()));
    out_ += s;
  }
  void Raw(std::string_view s) { out_ += s; }
  void Raw(const void* data, std::size_t size) {
    out_.append(static_cast<const char*>(data), size);
  }
  /// Overwrites 8 bytes at `pos` (e.g. a size known only at the end).
  void PatchU64(std::size_t pos, std::uint64_t v) {
    for (int i = 0; i < 8; ++i) out_[pos + i] = static_cast<char>((v >> (8 * i)) & 0xffu);
  }
  std::string& bytes() { return out_; }

 private:
  void Unsigned(std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out_.push_back(static_cast<char>((v >> (8 * i)) & 0xffu));
  }
  std::string out_;
};

class ByteReader {
 public:
  /// `where` (usually the file name) starts every message.
  ByteReader(std::string_view data, std::string where) : data_(data), where_(std::move(where)) {}

  [[noreturn]] void Fail(const std::string& field, const std::string& what) const {
    ThrowInputError(where_, field + ": " + what);
  }
  void Need(std::size_t bytes, const std::string& field) const {
    if (data_.size() - pos_ < bytes) {
      Fail(field, "truncated file: needs " + std::to_string(bytes) + " bytes at offset " +
                      std::to_string(pos_) + ", the file has " + std::to_string(data_.size()) +
                      " bytes");
    }
  }
  std::uint8_t U8(const std::string& field) {
    return static_cast<std::uint8_t>(Unsigned(1, field));
  }
  std::uint32_t U32(const std::string& field) {
    return static_cast<std::uint32_t>(Unsigned(4, field));
  }
  std::int32_t I32(const std::string& field) { return static_cast<std::int32_t>(U32(field)); }
  std::uint64_t U64(const std::string& field) { return Unsigned(8, field); }
  float F32(const std::string& field) { return std::bit_cast<float>(U32(field)); }
  double F64(const std::string& field) { return std::bit_cast<double>(U64(field)); }
  /// A float that must be finite.
  float Finite(const std::string& field) {
    const float v = F32(field);
    if (!std::isfinite(v)) Fail(field, "value is not finite");
    return v;
  }
  /// A u32 length (at most max_size), then the bytes.
  std::string String(const std::string& field, std::uint32_t max_size) {
    const std::uint32_t size = U32(field + " length");
    if (size > max_size) {
      Fail(field,
           "length " + std::to_string(size) + " exceeds the limit " + std::to_string(max_size));
    }
    Need(size, field);
    std::string s(data_.substr(pos_, size));
    pos_ += size;
    return s;
  }
  /// `count` finite floats into `out`, in file order.
  void Floats(float* out, std::size_t count, const std::string& field) {
    if (count > (data_.size() - pos_) / 4) Need(count * 4, field);
    for (std::size_t i = 0; i < count; ++i) {
      out[i] = F32(field);
      if (!std::isfinite(out[i])) Fail(field, "value " + std::to_string(i) + " is not finite");
    }
  }
  void Raw(void* out, std::size_t size, const std::string& field) {
    Need(size, field);
    std::memcpy(out, data_.data() + pos_, size);
    pos_ += size;
  }
  std::size_t pos() const { return pos_; }
  std::size_t remaining() const { return data_.size() - pos_; }

 private:
  std::uint64_t Unsigned(int bytes, const std::string& field) {
    Need(static_cast<std::size_t>(bytes), field);
    std::uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) {
      v |= static_cast<std::uint64_t>(static_cast<unsigned char>(data_[pos_ + i])) << (8 * i);
    }
    pos_ += static_cast<std::size_t>(bytes);
    return v;
  }
  std::string_view data_;
  std::string where_;
  std::size_t pos_ = 0;
};

}  // namespace dspslam::core
