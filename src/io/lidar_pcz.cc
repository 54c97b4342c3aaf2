#include "io/lidar_pcz.h"

#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <string>

#include "core/error.h"
#include "core/files.h"
#include "io/zstd_frame.h"

namespace dspslam::io {
namespace fs = std::filesystem;

static_assert(std::endian::native == std::endian::little, ".pcz files are little-endian");

namespace {

constexpr char kMagic[8] = {'D', 'S', 'P', 'P', 'C', 'Z', '1', '\n'};
constexpr int kFields = 5;  // x, y, z, intensity, time_offset
constexpr uint32_t kMaxPoints = 50'000'000;

#pragma pack(push, 1)
struct Header {
  char magic[8];
  uint32_t points;
  double xyz_step, time_step, intensity_step;
  uint64_t compressed_bytes;
};
#pragma pack(pop)
static_assert(sizeof(Header) == 44);

// The fields in file order.
constexpr float lidar::LidarPoint::*kFieldMembers[kFields] = {
    &lidar::LidarPoint::x, &lidar::LidarPoint::y, &lidar::LidarPoint::z,
    &lidar::LidarPoint::intensity, &lidar::LidarPoint::time_offset};

double Step(const Header& h, int f) {
  return f < 3 ? h.xyz_step : (f == 3 ? h.intensity_step : h.time_step);
}

const char* FieldName(int f) {
  static const char* kNames[] = {"x", "y", "z", "intensity", "time_offset"};
  return kNames[f];
}

Header ReadHeader(const fs::path& path, std::ifstream& in, uintmax_t bytes) {
  Header h{};
  if (bytes < sizeof(Header) || !in.read(reinterpret_cast<char*>(&h), sizeof(Header)) ||
      std::memcmp(h.magic, kMagic, sizeof(kMagic)) != 0) {
    core::ThrowInputError(path.string(), "not a .pcz LiDAR scan (no DSPPCZ1 header)");
  }
  for (double s : {h.xyz_step, h.time_step, h.intensity_step}) {
    if (!(std::isfinite(s) && s > 0)) {
      core::ThrowInputError(path.string(), "header has a quantisation step that is not > 0");
    }
  }
  if (h.points > kMaxPoints) {
    core::ThrowInputError(path.string(), "header announces " + std::to_string(h.points) +
                                             " points; at most " + std::to_string(kMaxPoints));
  }
  if (h.compressed_bytes != bytes - sizeof(Header)) {
    core::ThrowInputError(path.string(), "size " + std::to_string(bytes) + " bytes, the header " +
                                             "announces " +
                                             std::to_string(h.compressed_bytes + sizeof(Header)) +
                                             "; truncated file?");
  }
  return h;
}

uintmax_t FileSize(const fs::path& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    core::ThrowInputError(path.string(), "LiDAR scan file not found");
  const uintmax_t bytes = fs::file_size(path, ec);
  if (ec) core::ThrowInputError(path.string(), "cannot read the file size: " + ec.message());
  return bytes;
}

}  // namespace

void WriteLidarPcz(const fs::path& path, const std::vector<lidar::LidarPoint>& points,
                   const PczOptions& options) {
  Header h{};
  std::memcpy(h.magic, kMagic, sizeof(kMagic));
  if (points.size() > kMaxPoints) throw std::invalid_argument("WriteLidarPcz: too many points");
  h.points = static_cast<uint32_t>(points.size());
  h.xyz_step = options.xyz_step_m;
  h.time_step = options.time_step_s;
  h.intensity_step = options.intensity_step;
  const size_t n = points.size();
  // Per field: zigzag-coded deltas of the quantised values, as 4 byte planes (the high planes
  // are mostly zeros, which is what zstd then removes).
  std::vector<uint8_t> planes(n * kFields * 4);
  for (int f = 0; f < kFields; ++f) {
    const double step = Step(h, f);
    uint32_t prev = 0;
    uint8_t* plane = planes.data() + static_cast<size_t>(f) * 4 * n;
    for (size_t i = 0; i < n; ++i) {
      const double v = points[i].*kFieldMembers[f];
      const double q = std::round(v / step);
      if (!(std::abs(q) < 2147483648.0)) {
        throw std::invalid_argument("WriteLidarPcz: point " + std::to_string(i) + " " +
                                    FieldName(f) + " = " + std::to_string(v) +
                                    " does not fit the quantised range");
      }
      const auto qi = static_cast<uint32_t>(static_cast<int32_t>(q));
      const auto d = static_cast<int32_t>(qi - prev);  // mod 2^32
      const uint32_t zz = (static_cast<uint32_t>(d) << 1) ^ static_cast<uint32_t>(d >> 31);
      for (int b = 0; b < 4; ++b) plane[static_cast<size_t>(b) * n + i] = (zz >> (8 * b)) & 0xff;
      prev = qi;
    }
  }
  const std::string packed =
      CompressZstd(std::string_view(reinterpret_cast<const char*>(planes.data()), planes.size()),
                   options.zstd_level);
  h.compressed_bytes = packed.size();
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(&h), sizeof(h));
    out.write(packed.data(), static_cast<std::streamsize>(packed.size()));
  });
}

void CheckLidarPczHeader(const fs::path& path) {
  const uintmax_t bytes = FileSize(path);
  std::ifstream in(path, std::ios::binary);
  ReadHeader(path, in, bytes);
}

std::vector<lidar::LidarPoint> ReadLidarPcz(const fs::path& path) {
  const uintmax_t bytes = FileSize(path);
  std::ifstream in(path, std::ios::binary);
  const Header h = ReadHeader(path, in, bytes);
  std::string packed(h.compressed_bytes, '\0');
  if (!in.read(packed.data(), static_cast<std::streamsize>(packed.size()))) {
    core::ThrowInputError(path.string(), "cannot read " + std::to_string(bytes) + " bytes");
  }
  const size_t n = h.points;
  const std::string planes = DecompressZstd(packed, n * kFields * 4, path);
  std::vector<lidar::LidarPoint> points(n);
  for (int f = 0; f < kFields; ++f) {
    const double step = Step(h, f);
    uint32_t q = 0;
    const auto* plane =
        reinterpret_cast<const uint8_t*>(planes.data()) + static_cast<size_t>(f) * 4 * n;
    for (size_t i = 0; i < n; ++i) {
      uint32_t zz = 0;
      for (int b = 0; b < 4; ++b)
        zz |= static_cast<uint32_t>(plane[static_cast<size_t>(b) * n + i]) << (8 * b);
      const uint32_t d = (zz >> 1) ^ (0u - (zz & 1u));
      q += d;
      points[i].*kFieldMembers[f] = static_cast<float>(static_cast<int32_t>(q) * step);
    }
  }
  return points;
}

}  // namespace dspslam::io
