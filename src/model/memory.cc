#include "model/memory.h"

#include <mutex>

#include <malloc.h>

namespace hivt::model {

void KeepFreedMemoryForReuse() {
  static std::once_flag once;
  std::call_once(once, [] {
    // 32 MiB is the largest mmap threshold glibc accepts on 64-bit (half its heap size); larger
    // blocks are still mapped per allocation. The trim threshold keeps a forward's peak.
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  });
}

}  // namespace hivt::model
