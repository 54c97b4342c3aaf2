#pragma once
// One progress line for the long commands (run, sim, train-decoder). On a terminal it is
// rewritten in place; into a log file or a pipe it becomes a plain line at most every
// `log_period_s` seconds and one at the end, so logs hold no carriage returns (issue 18).
#include <chrono>
#include <string>

namespace dspslam::cli {

class ProgressLine {
 public:
  explicit ProgressLine(double log_period_s = 10.0);
  /// `text` is the line without the leading "\r" or trailing newline; `done` ends it.
  void Update(const std::string& text, bool done);

 private:
  bool terminal_;
  double log_period_s_;
  std::chrono::steady_clock::time_point last_;
  bool printed_ = false;
};

}  // namespace dspslam::cli
