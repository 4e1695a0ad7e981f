#include "model/runtime.h"

#include "model/memory.h"
#include "model/threads.h"

namespace hivt::model {

void ConfigureRuntime(int intra_op_threads) {
  if (intra_op_threads > 0) SetIntraOpThreads(intra_op_threads);
  KeepFreedMemoryForReuse();
}

}  // namespace hivt::model
