#include "common/heap.h"

#include <malloc.h>

namespace hivt {

void ReleaseFreedHeapMemory() { malloc_trim(0); }

}  // namespace hivt
