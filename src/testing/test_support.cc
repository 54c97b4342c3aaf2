#include "testing/test_support.h"

#include <atomic>
#include <cstdlib>
#include <random>
#include <system_error>

namespace dspslam::testing {

TempDir::TempDir() {
  static std::atomic<int> counter{0};
  std::random_device rd;
  const auto base = std::filesystem::temp_directory_path();
  for (int attempt = 0; attempt < 100; ++attempt) {
    auto candidate = base / ("dspslam_test_" + std::to_string(rd()) + "_" +
                             std::to_string(counter.fetch_add(1)));
    if (std::filesystem::create_directory(candidate)) {
      path_ = candidate;
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary folder");
}

TempDir::~TempDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

std::optional<std::filesystem::path> SharedData(const std::string& name) {
  const char* env = std::getenv("DSPSLAM_SHARED_DATA");
  std::filesystem::path root = env ? env : (SourceDir() / ".." / "shared" / "data");
  const auto dir = root / name;
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) return std::nullopt;
  return dir;
}

std::filesystem::path SourceDir() {
  const char* env = std::getenv("DSPSLAM_SOURCE_DIR");
  return env ? std::filesystem::path(env) : std::filesystem::current_path();
}

}  // namespace dspslam::testing
