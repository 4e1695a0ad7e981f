// The process-wide settings a model runs under, applied once by each program's main before it
// loads a model: libtorch's intra-op threads and how freed memory is kept. Libraries never apply
// them, so loading a model changes nothing outside it.
#pragma once

namespace hivt::model {

// SetIntraOpThreads(intra_op_threads) (model/threads.h) when it is positive; 0 keeps libtorch's
// default. Then KeepFreedMemoryForReuse() (model/memory.h). Call before starting threads that
// run models.
void ConfigureRuntime(int intra_op_threads);

}  // namespace hivt::model
