// Intra-op threads for the forward. libtorch parallelises each operation itself; an OpenBLAS
// with its own thread pool (libopenblas0-pthread) then starts a second set of threads on the
// same cores for every matmul, and the two contend: on 2 cores the HiVT-128 forward at 2 threads
// ran twice as slow as with OpenBLAS kept to one thread (docs/performance.md).
#pragma once

namespace hivt::model {

// libtorch's intra-op threads (process-wide), with the BLAS kept single-threaded under them.
void SetIntraOpThreads(int threads);

// OpenBLAS's own thread count, for measuring the machine's plain GEMM throughput; false when the
// loaded BLAS is not OpenBLAS (then the BLAS decides).
bool SetBlasThreads(int threads);

}  // namespace hivt::model
