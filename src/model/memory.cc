#include "model/memory.h"

#include <malloc.h>

namespace hivt::model {

void KeepFreedMemoryForReuse() {
  static const bool kept = [] {
    // 32 MiB is the largest mmap threshold glibc accepts on 64-bit (half its heap size); larger
    // blocks are still mapped per allocation. The trim threshold keeps a forward's peak.
    const bool threshold_set = mallopt(M_MMAP_THRESHOLD, 32 << 20) == 1;
    const bool trim_set = mallopt(M_TRIM_THRESHOLD, 1 << 30) == 1;
    return threshold_set && trim_set;
  }();
  (void)kept;
}

}  // namespace hivt::model
