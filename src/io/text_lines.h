#pragma once
// Internal to io: line-oriented text files (timestamps, KITTI calib and times) split into fields,
// with the line numbers error messages need.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace dspslam::io::internal {

struct TextLine {
  int number = 0;                   ///< 1-based line number in the file
  std::string text;                 ///< the line without its end-of-line characters
  std::vector<std::string> fields;  ///< whitespace-separated fields
};

/// The non-blank lines of a file; lines whose first field starts with '#' are skipped too.
/// InputError naming the file when it is missing or unreadable.
std::vector<TextLine> ReadTextLines(const std::filesystem::path& path);

/// Whole-string parses; nullopt for trailing junk, out of range, or (for doubles) NaN / inf.
std::optional<double> ParseFiniteDouble(std::string_view text);
std::optional<int64_t> ParseInt64(std::string_view text);

/// "<file>:<line>"
std::string Where(const std::filesystem::path& path, int line);

}  // namespace dspslam::io::internal
