#include "io/text_lines.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

#include "core/error.h"

namespace dspslam::io::internal {
namespace fs = std::filesystem;

std::vector<TextLine> ReadTextLines(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) core::ThrowInputError(path.string(), "file not found");
  if (fs::is_directory(path, ec)) core::ThrowInputError(path.string(), "is a folder, not a file");
  std::ifstream in(path);
  if (!in) core::ThrowInputError(path.string(), "cannot open for reading");
  std::vector<TextLine> lines;
  std::string text;
  int number = 0;
  while (std::getline(in, text)) {
    ++number;
    if (!text.empty() && text.back() == '\r') text.pop_back();
    TextLine line{number, text, {}};
    std::istringstream fields(text);
    for (std::string f; fields >> f;) line.fields.push_back(std::move(f));
    if (line.fields.empty() || line.fields.front().front() == '#') continue;
    lines.push_back(std::move(line));
  }
  if (in.bad()) core::ThrowInputError(path.string(), "read failed");
  return lines;
}

std::optional<double> ParseFiniteDouble(std::string_view text) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  double value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || ptr != text.data() + text.size() || !std::isfinite(value)) {
    return std::nullopt;
  }
  return value;
}

std::optional<int64_t> ParseInt64(std::string_view text) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  int64_t value = 0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc() || ptr != text.data() + text.size()) return std::nullopt;
  return value;
}

std::string Where(const fs::path& path, int line) {
  return path.string() + ":" + std::to_string(line);
}

}  // namespace dspslam::io::internal
