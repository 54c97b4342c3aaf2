#pragma once
// Compact LiDAR scan files (.pcz) for long sequences: the generic format's five values per point
// quantised to fixed steps (1 mm, 1 µs and 1/1024 of intensity by default, far below any
// LiDAR's noise), delta-coded from point to point, split into byte planes and compressed with
// zstd. A simulated scan shrinks about 4x against the 20-byte float records; the layout is in
// docs/sequence_format.md.
#include <filesystem>
#include <vector>

#include "lidar/lidar_scan.h"

namespace dspslam::io {

constexpr const char* kPczExtension = ".pcz";

struct PczOptions {
  double xyz_step_m = 0.001;           ///< quantisation step of x, y, z
  double time_step_s = 1e-6;           ///< of time_offset
  double intensity_step = 1.0 / 1024;  ///< of intensity
  int zstd_level = 6;                  ///< 1 (fastest) .. 19 (smallest)
};

/// Writes atomically (temporary file renamed at the end). Throws std::invalid_argument naming
/// the point when a value does not fit the quantised range (|value / step| >= 2^31) or is not
/// finite.
void WriteLidarPcz(const std::filesystem::path& path, const std::vector<lidar::LidarPoint>& points,
                   const PczOptions& options = {});

/// Throws core::InputError naming the file when it is missing, not a .pcz file, truncated or
/// corrupt.
std::vector<lidar::LidarPoint> ReadLidarPcz(const std::filesystem::path& path);

/// Checks the header only (cheap): the magic, the steps and the sizes it announces.
void CheckLidarPczHeader(const std::filesystem::path& path);

}  // namespace dspslam::io
