#include "core/worker_pool.h"

#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>

namespace dspslam::core {

void WorkerPoolOptions::Check() const {
  if (threads < 1) throw std::invalid_argument("WorkerPoolOptions.threads must be >= 1");
  if (capacity < 1) throw std::invalid_argument("WorkerPoolOptions.capacity must be >= 1");
  if (nice < 0 || nice > 19) throw std::invalid_argument("WorkerPoolOptions.nice must be 0..19");
}

void LowerThreadPriority(int nice, const std::string& name) {
  const pid_t tid = gettid();
  errno = 0;
  const int current = getpriority(PRIO_PROCESS, static_cast<id_t>(tid));
  if ((current == -1 && errno != 0) ||
      setpriority(PRIO_PROCESS, static_cast<id_t>(tid), current + nice) != 0) {
    spdlog::warn("{}: cannot lower its priority ({})", name, std::strerror(errno));
  }
}

}  // namespace dspslam::core
