// Returning freed heap memory to the kernel. The forward keeps what it frees for the next one
// (model/memory.h), which is right while batches run back to back; after a burst the server
// would keep its peak resident size while idle, so the batcher hands the memory back once the
// queue has stayed empty for a moment.
#pragma once

namespace hivt {

// Releases the free memory of every malloc arena (glibc malloc_trim). Thread-safe; costs a few
// milliseconds when much is free, so call it off the request path.
void ReleaseFreedHeapMemory();

}  // namespace hivt
