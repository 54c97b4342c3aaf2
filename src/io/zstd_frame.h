#pragma once
// One zstd frame with its content checksum: how the project's binary files (.pcz scans, .dspmap
// maps) compress their payload, so that a damaged file fails to read instead of giving wrong data.
#include <cstddef>
#include <filesystem>
#include <string>
#include <string_view>

namespace dspslam::io {

/// The frame for `bytes` at zstd level `level` (1 fastest .. 19 smallest).
std::string CompressZstd(std::string_view bytes, int level);

/// The content of `frame`, which must be `expected_bytes` long. Throws core::InputError naming
/// `path` (the file the frame came from) when it is not, or when the frame is corrupt.
std::string DecompressZstd(std::string_view frame, std::size_t expected_bytes,
                           const std::filesystem::path& path);

}  // namespace dspslam::io
