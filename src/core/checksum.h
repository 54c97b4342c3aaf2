#pragma once
// CRC-32 (IEEE 802.3, the zlib polynomial), so that Python's `zlib.crc32` checks the project's
// binary files (decoder files, vocabularies).
#include <cstdint>
#include <string_view>

namespace dspslam::core {

std::uint32_t Crc32(std::string_view bytes);

}  // namespace dspslam::core
