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

/// The whole content of a file. Throws InputError naming the file when it is missing, a folder,
/// or cannot be read.
std::string ReadFileToString(const std::filesystem::path& path);

}  // namespace dspslam::core
