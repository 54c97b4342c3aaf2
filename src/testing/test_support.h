#pragma once
// Test helpers: a temporary folder removed at the end of the test, and the real-data folder
// (../shared/data next to the checkout, or $DSPSLAM_SHARED_DATA) which may be absent.
#include <gtest/gtest.h>

#include <filesystem>
#include <optional>
#include <string>

namespace dspslam::testing {

/// A fresh, empty folder under the system temp dir; removed with everything in it on destruction.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

/// The folder `name` inside the shared real-data folder, or nullopt when it is absent.
std::optional<std::filesystem::path> SharedData(const std::string& name);

/// The project's source folder (for files bundled in the repository).
std::filesystem::path SourceDir();

}  // namespace dspslam::testing

/// Skips the current test with a message when ../shared/data/<name> is absent; otherwise
/// declares `const std::filesystem::path var` pointing at it.
#define DSPSLAM_SHARED_DATA_OR_SKIP(var, name)                                            \
  const auto var##_optional = ::dspslam::testing::SharedData(name);                       \
  if (!var##_optional) {                                                                  \
    GTEST_SKIP() << "real data '" << (name) << "' not found (set DSPSLAM_SHARED_DATA or " \
                 << "place ../shared/data next to the checkout); skipping";               \
  }                                                                                       \
  const std::filesystem::path var = *var##_optional
