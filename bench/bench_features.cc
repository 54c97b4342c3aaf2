// ORB extraction figures (bench/README.md):
//   bench_features [IMAGE] [--runs N] [--cv_threads N]
// times OrbExtractor::Extract (2000 features, 8 levels, 1.2, FAST 20 / 7) and, as the baseline in
// the same run, cv::ORB::detectAndCompute with 2000 features on one KITTI frame (default: the
// first left colour frame of kitti_raw_0052_78 in the shared data folder), interleaved so both see
// the same machine load; prints median and p95 wall time of each and the ratio, then the spatial
// spread of both keypoint sets on a coarse grid.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgcodecs.hpp>

#include "features/orb_extractor.h"

namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const size_t k = std::min(v.size() - 1, static_cast<size_t>(q * (v.size() - 1) + 0.5));
  return v[k];
}

struct Spread {
  double covered = 0;    ///< share of grid cells holding at least one keypoint
  double max_share = 0;  ///< largest share of the keypoints in one cell
};

Spread SpreadOf(const std::vector<cv::Point2f>& pts, cv::Size size, int cols, int rows) {
  std::vector<int> count(cols * rows, 0);
  for (const auto& p : pts) {
    const int c = std::clamp(static_cast<int>(p.x * cols / size.width), 0, cols - 1);
    const int r = std::clamp(static_cast<int>(p.y * rows / size.height), 0, rows - 1);
    ++count[r * cols + c];
  }
  Spread s;
  int covered = 0, most = 0;
  for (const int n : count) {
    covered += n > 0;
    most = std::max(most, n);
  }
  s.covered = static_cast<double>(covered) / count.size();
  s.max_share = pts.empty() ? 0.0 : static_cast<double>(most) / pts.size();
  return s;
}

std::string DefaultImage() {
  const char* env = std::getenv("DSPSLAM_SHARED_DATA");
  const std::filesystem::path root = env != nullptr ? env : "../shared/data";
  return (root / "kitti_raw_0052_78/image_02/data/0000000000.png").string();
}

}  // namespace

int main(int argc, char** argv) {
  std::string path = DefaultImage();
  int runs = 60, cv_threads = 1;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--runs" && i + 1 < argc) {
      runs = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--cv_threads" && i + 1 < argc) {
      cv_threads = std::atoi(argv[++i]);
    } else if (a == "--help" || a == "-h") {
      std::printf("usage: bench_features [IMAGE] [--runs N] [--cv_threads N]\n");
      return 0;
    } else {
      path = a;
    }
  }
  const cv::Mat image = cv::imread(path, cv::IMREAD_GRAYSCALE);
  if (image.empty()) {
    std::fprintf(stderr, "bench_features: cannot read image '%s'\n", path.c_str());
    return 2;
  }
  cv::setNumThreads(cv_threads);

  dspslam::features::OrbOptions options;  // 2000 features, 8 levels, 1.2, FAST 20 / 7
  const dspslam::features::OrbExtractor extractor(options);
  const auto orb = cv::ORB::create(options.num_features, static_cast<float>(options.scale_factor),
                                   options.num_levels, 31, 0, 2, cv::ORB::HARRIS_SCORE, 31,
                                   options.ini_fast_threshold);

  dspslam::features::FeatureSet ours;
  std::vector<cv::KeyPoint> theirs;
  cv::Mat theirs_desc;
  for (int i = 0; i < 3; ++i) {  // warm-up: page in code and buffers
    ours = extractor.Extract(image);
    orb->detectAndCompute(image, cv::noArray(), theirs, theirs_desc);
  }
  std::vector<double> t_ours, t_cv;
  for (int i = 0; i < runs; ++i) {
    auto t0 = Clock::now();
    ours = extractor.Extract(image);
    auto t1 = Clock::now();
    orb->detectAndCompute(image, cv::noArray(), theirs, theirs_desc);
    auto t2 = Clock::now();
    t_ours.push_back(Ms(t1 - t0));
    t_cv.push_back(Ms(t2 - t1));
  }

  std::printf("image %s (%dx%d), %d runs, OpenCV threads %d\n", path.c_str(), image.cols,
              image.rows, runs, cv::getNumThreads());
  std::printf("%-28s %8s %8s %8s\n", "", "median", "p95", "count");
  std::printf("%-28s %7.2fms %7.2fms %8d\n", "OrbExtractor::Extract", Percentile(t_ours, 0.5),
              Percentile(t_ours, 0.95), ours.size());
  std::printf("%-28s %7.2fms %7.2fms %8zu\n", "cv::ORB::detectAndCompute", Percentile(t_cv, 0.5),
              Percentile(t_cv, 0.95), theirs.size());
  std::printf("ratio Extract / cv::ORB (median): %.2f\n",
              Percentile(t_ours, 0.5) / Percentile(t_cv, 0.5));

  std::vector<cv::Point2f> p_ours, p_cv;
  for (const auto& kp : ours.keypoints) p_ours.emplace_back(kp.uv.x(), kp.uv.y());
  for (const auto& kp : theirs) p_cv.emplace_back(kp.pt);
  std::printf("\nspatial spread (share of cells with >= 1 keypoint, largest share in one cell)\n");
  for (const auto& [cols, rows] : {std::pair{20, 6}, std::pair{35, 10}}) {
    const Spread a = SpreadOf(p_ours, image.size(), cols, rows);
    const Spread b = SpreadOf(p_cv, image.size(), cols, rows);
    std::printf(
        "  %2dx%-2d grid: Extract covered %5.1f%%  max %4.1f%%   cv::ORB covered %5.1f%%  "
        "max %4.1f%%\n",
        cols, rows, 100 * a.covered, 100 * a.max_share, 100 * b.covered, 100 * b.max_share);
  }
  std::vector<int> per_level(extractor.num_levels(), 0);
  for (const auto& kp : ours.keypoints) ++per_level[kp.octave];
  std::printf("\nExtract per level (quota):");
  for (int l = 0; l < extractor.num_levels(); ++l) {
    std::printf(" %d(%d)", per_level[l], extractor.level_quotas()[l]);
  }
  std::printf("\n");
  return 0;
}
