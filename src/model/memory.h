// Memory the forward frees stays in the process for the next forward. glibc returns blocks above
// its mmap threshold to the kernel on free and trims the heap top beyond 128 KiB, so each forward
// faulted its temporaries in again: on the 2-core dev VM page faults took about a fifth of a
// HiVT-64 batch-8 forward, which ran 2-3x faster with the memory kept (docs/performance.md).
#pragma once

namespace hivt::model {

// Process-wide and idempotent. The resident size then stays near the largest forward's peak
// instead of falling between forwards.
void KeepFreedMemoryForReuse();

}  // namespace hivt::model
