#pragma once
// File names of per-frame / per-scan files (docs/sequence_format.md): the index in six digits,
// zero-padded, then the extension: 42, ".png" → "000042.png".
#include <cstdint>
#include <string>
#include <string_view>

namespace dspslam::io {

std::string NumberedFileName(std::int64_t index, std::string_view extension);

}  // namespace dspslam::io
