#include "progress.h"

#include <unistd.h>

#include <cstdio>

namespace dspslam::cli {

ProgressLine::ProgressLine(double log_period_s)
    : terminal_(isatty(fileno(stderr)) != 0), log_period_s_(log_period_s) {}

void ProgressLine::Update(const std::string& text, bool done) {
  if (terminal_) {
    std::fprintf(stderr, "\r%s %s", text.c_str(), done ? "\n" : "");
    std::fflush(stderr);
    return;
  }
  const auto now = std::chrono::steady_clock::now();
  if (!done && printed_ && std::chrono::duration<double>(now - last_).count() < log_period_s_) {
    return;
  }
  std::fprintf(stderr, "%s\n", text.c_str());
  std::fflush(stderr);
  last_ = now;
  printed_ = true;
}

}  // namespace dspslam::cli
