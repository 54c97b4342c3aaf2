#pragma once
// Wall-clock timing and summary statistics for stats.json and the benchmarks.
#include <chrono>
#include <vector>

namespace dspslam::core {

/// Monotonic stopwatch, started on construction.
class Timer {
 public:
  Timer() : start_(std::chrono::steady_clock::now()) {}
  void Restart() { start_ = std::chrono::steady_clock::now(); }
  double ElapsedMs() const {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start_)
        .count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

/// Summary of a sample: count, mean, standard deviation (population), median, p95, min, max.
/// All zero for an empty sample.
struct Summary {
  std::size_t count = 0;
  double mean = 0, stddev = 0, median = 0, p95 = 0, min = 0, max = 0, rmse = 0;
};

/// Percentiles use linear interpolation between order statistics (q in [0, 1]).
double Percentile(std::vector<double> values, double q);
Summary Summarize(const std::vector<double>& values);

}  // namespace dspslam::core
