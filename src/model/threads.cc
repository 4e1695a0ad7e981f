#include "model/threads.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>

namespace hivt::model {

bool SetBlasThreads(int threads) {
  // Looked up at run time: libtorch reaches the BLAS through the libblas.so.3 alternative, which
  // may be OpenBLAS (with this entry point) or another implementation (without it).
  using SetThreads = void (*)(int);
  static const auto openblas_set_num_threads =
      reinterpret_cast<SetThreads>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  if (openblas_set_num_threads == nullptr) return false;
  openblas_set_num_threads(threads);
  return true;
}

void SetIntraOpThreads(int threads) {
  at::set_num_threads(threads);
  SetBlasThreads(1);
}

}  // namespace hivt::model
