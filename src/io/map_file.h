#pragma once
// Map files (.dspmap): the whole sparse map with its objects, so that a map can be saved after a
// run and reused (`dspslam run --save-map`, issue 16). Versioned binary: a fixed header, then
// one zstd frame with a checksum. Everything is stored exactly (doubles as their bits), so
// save → load → save gives the same bytes. The layout is in docs/map_format.md.
#include <cstdint>
#include <filesystem>

#include "map/map.h"

namespace dspslam::io {

constexpr const char* kMapExtension = ".dspmap";
/// The version this build writes; it reads this one only and names both when they differ.
constexpr uint32_t kMapFileVersion = 1;

/// Writes atomically (a temporary file renamed at the end: an old map is never half-replaced).
void WriteMapFile(const std::filesystem::path& path, const map::MapContents& contents);

/// Throws core::InputError naming the file and what is wrong: missing, not a map file, another
/// version, truncated, corrupt, or contents that are not a consistent map.
map::MapContents ReadMapFile(const std::filesystem::path& path);

}  // namespace dspslam::io
