#pragma once
// LiDAR scan files: flat little-endian float32 records, one per point.
//  - KITTI velodyne .bin: 4 floats (x, y, z, reflectance); time offsets are read as 0.
//  - generic sequence .bin: 5 floats (x, y, z, intensity, time_offset in seconds relative to
//    the scan time).
#include <filesystem>
#include <vector>

#include "lidar/lidar_scan.h"

namespace dspslam::io {

constexpr int kKittiFloatsPerPoint = 4;
constexpr int kGenericFloatsPerPoint = 5;

/// Reads all points. Throws core::InputError naming the file when it is missing, when its size
/// is not a multiple of floats_per_point * 4 bytes (giving the byte count), or when a value is
/// NaN or infinite (giving the point index).
std::vector<lidar::LidarPoint> ReadLidarBin(const std::filesystem::path& path,
                                            int floats_per_point);

/// Writes the 5-float generic format atomically (temporary file renamed at the end).
void WriteLidarBin(const std::filesystem::path& path, const std::vector<lidar::LidarPoint>& points);

/// Throws core::InputError like ReadLidarBin when the size is wrong; only looks at the size.
void CheckLidarBinSize(const std::filesystem::path& path, int floats_per_point);

/// A scan file of either format by its extension: .pcz (lidar_pcz.h) or float32 records.
std::vector<lidar::LidarPoint> ReadLidarScanFile(const std::filesystem::path& path,
                                                 int floats_per_point);
/// The cheap check of either format (CheckLidarBinSize or CheckLidarPczHeader).
void CheckLidarScanFile(const std::filesystem::path& path, int floats_per_point);

}  // namespace dspslam::io
