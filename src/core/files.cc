#include "core/files.h"

#include <fcntl.h>
#include <stdio.h>

#include <cerrno>
#include <cstring>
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

ResultFolder::ResultFolder(std::filesystem::path dir) {
  namespace fs = std::filesystem;
  dir = dir.lexically_normal();
  if (!dir.has_filename()) dir = dir.parent_path();  // "out/" names the folder "out"
  dir_ = dir;
  partial_ = dir;
  partial_ += ".partial";
  std::error_code ec;
  if (fs::exists(dir_, ec) && !fs::is_directory(dir_, ec)) {
    ThrowInputError(dir_.string(), "is a file, not a folder for the results");
  }
  fs::remove_all(partial_, ec);  // left by a killed run
  fs::create_directories(partial_, ec);
  if (ec) ThrowInputError(dir_.string(), "cannot create the result folder: " + ec.message());
  // A probe file: a folder that exists may still refuse files (permissions, read-only mount).
  WriteFileAtomically(partial_ / ".write_test", [](std::ostream& out) { out << "ok\n"; });
  fs::remove(partial_ / ".write_test", ec);
}

ResultFolder::~ResultFolder() {
  if (committed_) return;
  std::error_code ec;
  std::filesystem::remove_all(partial_, ec);
}

void ResultFolder::Commit() {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::exists(dir_, ec)) {
    // One atomic step: DIR is the new result and DIR.partial the old one, at every instant.
    if (renameat2(AT_FDCWD, partial_.c_str(), AT_FDCWD, dir_.c_str(), RENAME_EXCHANGE) != 0) {
      ThrowInputError(dir_.string(),
                      std::string("cannot put the new result in place: ") + std::strerror(errno));
    }
    fs::remove_all(partial_, ec);
  } else {
    fs::rename(partial_, dir_, ec);
    if (ec) ThrowInputError(dir_.string(), "cannot put the new result in place: " + ec.message());
  }
  committed_ = true;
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
