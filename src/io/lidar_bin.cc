#include "io/lidar_bin.h"

#include <bit>
#include <cmath>
#include <cstring>
#include <fstream>
#include <string>
#include <system_error>

#include "core/error.h"
#include "core/files.h"
#include "io/lidar_pcz.h"

namespace dspslam::io {
namespace fs = std::filesystem;

// The files are raw little-endian float32; reading them by memcpy needs a little-endian host.
static_assert(std::endian::native == std::endian::little, "LiDAR .bin files are little-endian");

namespace {

std::string RecordText(int floats_per_point) {
  return floats_per_point == kKittiFloatsPerPoint ? "4 float32: x y z reflectance"
                                                  : "5 float32: x y z intensity time_offset";
}

std::uintmax_t CheckedSize(const fs::path& path, int floats_per_point) {
  if (floats_per_point != kKittiFloatsPerPoint && floats_per_point != kGenericFloatsPerPoint) {
    throw std::invalid_argument("ReadLidarBin: floats_per_point must be 4 or 5");
  }
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    core::ThrowInputError(path.string(), "LiDAR scan file not found");
  const std::uintmax_t bytes = fs::file_size(path, ec);
  if (ec) core::ThrowInputError(path.string(), "cannot read the file size: " + ec.message());
  const std::uintmax_t record = 4u * static_cast<unsigned>(floats_per_point);
  if (bytes % record != 0) {
    core::ThrowInputError(path.string(),
                          "size " + std::to_string(bytes) + " bytes is not a multiple of the " +
                              std::to_string(record) + "-byte point record (" +
                              RecordText(floats_per_point) + "); truncated file or wrong format?");
  }
  return bytes;
}

}  // namespace

void CheckLidarBinSize(const fs::path& path, int floats_per_point) {
  CheckedSize(path, floats_per_point);
}

std::vector<lidar::LidarPoint> ReadLidarScanFile(const fs::path& path, int floats_per_point) {
  return path.extension() == kPczExtension ? ReadLidarPcz(path)
                                           : ReadLidarBin(path, floats_per_point);
}

void CheckLidarScanFile(const fs::path& path, int floats_per_point) {
  if (path.extension() == kPczExtension)
    CheckLidarPczHeader(path);
  else
    CheckLidarBinSize(path, floats_per_point);
}

std::vector<lidar::LidarPoint> ReadLidarBin(const fs::path& path, int floats_per_point) {
  const std::uintmax_t bytes = CheckedSize(path, floats_per_point);
  std::vector<float> raw(bytes / 4);
  std::ifstream in(path, std::ios::binary);
  if (!in.read(reinterpret_cast<char*>(raw.data()), static_cast<std::streamsize>(bytes))) {
    core::ThrowInputError(path.string(), "cannot read " + std::to_string(bytes) + " bytes");
  }
  const std::size_t n = raw.size() / static_cast<std::size_t>(floats_per_point);
  std::vector<lidar::LidarPoint> points(n);
  for (std::size_t i = 0; i < n; ++i) {
    const float* r = raw.data() + i * static_cast<std::size_t>(floats_per_point);
    for (int k = 0; k < floats_per_point; ++k) {
      if (!std::isfinite(r[k])) {
        core::ThrowInputError(
            path.string(),
            "point " + std::to_string(i) + " has a NaN or infinite value; expected finite numbers");
      }
    }
    if (floats_per_point == kGenericFloatsPerPoint && std::abs(r[4]) > lidar::kMaxTimeOffsetS) {
      core::ThrowInputError(path.string(),
                            "point " + std::to_string(i) + " has a time offset of " +
                                std::to_string(r[4]) + " s; expected within ±" +
                                std::to_string(static_cast<int>(lidar::kMaxTimeOffsetS)) +
                                " s of the scan's time (a sweep lasts 0.05-0.2 s)");
    }
    auto& p = points[i];
    p.x = r[0];
    p.y = r[1];
    p.z = r[2];
    p.intensity = r[3];
    p.time_offset = floats_per_point == kGenericFloatsPerPoint ? r[4] : 0.0f;
  }
  return points;
}

void WriteLidarBin(const fs::path& path, const std::vector<lidar::LidarPoint>& points) {
  std::vector<float> raw;
  raw.reserve(points.size() * kGenericFloatsPerPoint);
  for (const auto& p : points) {
    raw.insert(raw.end(), {p.x, p.y, p.z, p.intensity, p.time_offset});
  }
  core::WriteFileAtomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(raw.data()),
              static_cast<std::streamsize>(raw.size() * sizeof(float)));
  });
}

}  // namespace dspslam::io
