#include "core/files.h"

#include <fstream>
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

}  // namespace dspslam::core
