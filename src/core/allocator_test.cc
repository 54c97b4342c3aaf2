#include "core/allocator.h"

#include <gtest/gtest.h>
#include <sys/resource.h>

#include <cstdlib>
#include <cstring>
#include <vector>

namespace dspslam::core {
namespace {

long MinorFaults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

// One keyframe's worth of buffers: three 3 MB blocks written and freed together, as the
// mapper's LiDAR points and the front end's scratch are. Returns the page faults it took.
long KeyframeLikeRound() {
  const long before = MinorFaults();
  std::vector<void*> blocks;
  for (int i = 0; i < 3; ++i) {
    void* b = std::malloc(3 << 20);
    std::memset(b, i + 1, 3 << 20);  // touch every page
    blocks.push_back(b);
  }
  for (void* b : blocks) std::free(b);
  return MinorFaults() - before;
}

#if defined(__GLIBC__)
TEST(KeepFreedMemoryForReuse, LaterRoundsTakeNoPageFaults) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "the sanitizer's own allocator replaces glibc's (and quarantines freed memory)";
#endif
  KeepFreedMemoryForReuse();
  KeyframeLikeRound();  // the heap grows once
  KeyframeLikeRound();
  // By default glibc maps the first round's blocks and unmaps them on free, then trims the
  // heap's top once it exceeds twice the last such block: every round faulted its 2 300 pages
  // in again. Kept, they cost nothing the third time (a few faults of other bookkeeping).
  EXPECT_LT(KeyframeLikeRound(), 100);
}
#endif

}  // namespace
}  // namespace dspslam::core
