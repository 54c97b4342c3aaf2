#include "io/file_names.h"

#include <fmt/format.h>

namespace dspslam::io {

std::string NumberedFileName(std::int64_t index, std::string_view extension) {
  return fmt::format("{:06d}{}", index, extension);
}

}  // namespace dspslam::io
