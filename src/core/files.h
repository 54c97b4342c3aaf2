#pragma once
// Writing output files so that nothing half-written is left behind: the content goes to a
// temporary file next to the target, which is renamed over the target only when complete.
#include <filesystem>
#include <functional>
#include <ostream>
#include <string>

namespace dspslam::core {

/// Calls write(stream) on a temporary file in the target's folder and renames it to `path`
/// when write returns and the stream is good. On any failure (exception from write, I/O error)
/// the temporary file is removed, `path` is untouched, and the error is rethrown (InputError
/// naming the file for I/O errors). Creates missing parent folders.
void WriteFileAtomically(const std::filesystem::path& path,
                         const std::function<void(std::ostream&)>& write);

/// A result folder that appears whole or not at all (`dspslam run --out DIR`): the results are
/// written into DIR.partial, and Commit() puts that folder in DIR's place with one atomic
/// exchange (renameat2 RENAME_EXCHANGE), then removes the previous result. Killed at any point
/// (kill -9 included), DIR holds either the previous result, untouched, or the new one, never a
/// mix; a stale DIR.partial of a killed run is removed by the next one. Destroyed without
/// Commit() (an exception), the partial folder is removed and DIR is untouched.
class ResultFolder {
 public:
  /// Checks now, before any work, that DIR can be written: InputError naming DIR when it is a
  /// file, lies under one, or its parent cannot be written.
  explicit ResultFolder(std::filesystem::path dir);
  ~ResultFolder();
  ResultFolder(const ResultFolder&) = delete;
  ResultFolder& operator=(const ResultFolder&) = delete;

  /// Where to write: DIR.partial.
  const std::filesystem::path& path() const { return partial_; }
  /// DIR.partial becomes DIR (the previous DIR is removed). InputError when that fails.
  void Commit();

 private:
  std::filesystem::path dir_, partial_;
  bool committed_ = false;
};

/// The whole content of a file. Throws InputError naming the file when it is missing, a folder,
/// or cannot be read.
std::string ReadFileToString(const std::filesystem::path& path);

}  // namespace dspslam::core
