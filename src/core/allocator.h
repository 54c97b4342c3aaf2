#pragma once
// Process-wide allocator settings for a streaming run (call once from main, before any thread
// starts). Every keyframe hands ≈ 110 000 LiDAR points (2.6 MB) to the mapper, and the object
// front end builds buffers of the same size. glibc's default serves such blocks with mmap and
// gives them back on free (its trim threshold too returns the heap's top), so each keyframe
// faulted its buffers in afresh: on the 2-core KVM machine the front end's first pass over the
// points took 4.3 ms of its 9 ms (sync, multi-class stress). Kept in the heap, they are reused.
// Real-time systems commonly configure malloc this way.

namespace dspslam::core {

/// Blocks up to 32 MB come from the heap, and freed memory stays with the process (its peak
/// resident size grows by a few percent: 220 → 230 MB on the stress preset). A no-op where the
/// C library is not glibc.
void KeepFreedMemoryForReuse();

}  // namespace dspslam::core
