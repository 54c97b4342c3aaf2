#include "core/allocator.h"

#include <cstdlib>  // defines __GLIBC__ under glibc

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace dspslam::core {

void KeepFreedMemoryForReuse() {
#if defined(__GLIBC__)
  // A fixed mmap threshold also turns off glibc's own adjustment of it. 32 MB is the largest it
  // accepts on 64-bit systems; the trim threshold only needs to exceed any heap the run reaches.
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
#endif
}

}  // namespace dspslam::core
