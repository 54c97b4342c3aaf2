#include "core/files.h"

#include <fstream>
#include <sstream>
#include <system_error>

#include "core/error.h"

namespace dspslam::core {

void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (path.has_parent_path()) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) ThrowInputError(path.parent_path().string(), "cannot create folder: " + ec.message());
  }
  fs::path tmp = path;
  tmp += ".partial";
  try {
    {
      std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
      if (!out) ThrowInputError(path.string(), "cannot open for writing");
      write(out);
      out.flush();
      if (!out) ThrowInputError(path.string(), "write failed (disk full?)");
    }
    fs::rename(tmp, path, ec);
    if (ec) ThrowInputError(path.string(), "cannot rename temporary file: " + ec.message());
  } catch (...) {
    fs::remove(tmp, ec);
    throw;
  }
}

std::string ReadFileToString(const std::filesystem::path& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec))
    ThrowInputError(path.string(), "is a folder, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) ThrowInputError(path.string(), "cannot open for reading (missing file?)");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  if (in.bad()) ThrowInputError(path.string(), "read failed");
  return std::move(buffer).str();
}

}  // namespace dspslam::core
