// Thread stacks that leave room for static TLS.
//
// glibc carves a thread's static TLS blocks out of the stack size the creator asked for (glibc
// bug 11787). libtorch, OpenBLAS and glog together carry about 100 KiB of static TLS, which is
// all of the 100 KiB stack that the Prometheus exposer's HTTP server (civetweb) asks for its
// worker threads: pthread_create fails with EINVAL and /metrics cannot start. Every caller of
// pthread_attr_setstacksize in this process gets the static TLS on top of what it asked for, the
// same correction other runtimes apply to their own thread stacks.
#include <cstddef>

#include <dlfcn.h>
#include <link.h>
#include <pthread.h>

namespace {

int AddTlsSegment(dl_phdr_info* info, size_t /*size*/, void* total) {
  for (int i = 0; i < info->dlpi_phnum; ++i) {
    const ElfW(Phdr)& header = info->dlpi_phdr[i];
    if (header.p_type != PT_TLS) continue;
    const size_t align = header.p_align > 0 ? header.p_align : 1;
    *static_cast<size_t*>(total) += (header.p_memsz + align - 1) / align * align;
  }
  return 0;
}

// The static TLS of the libraries loaded at start; fixed once the process runs.
size_t StaticTlsBytes() {
  static const size_t bytes = [] {
    size_t total = 0;
    dl_iterate_phdr(AddTlsSegment, &total);
    return total;
  }();
  return bytes;
}

}  // namespace

extern "C" int pthread_attr_setstacksize(pthread_attr_t* attr, size_t stack_size) {
  using SetStackSize = int (*)(pthread_attr_t*, size_t);
  static const auto libc_set_stack_size =
      reinterpret_cast<SetStackSize>(dlsym(RTLD_NEXT, "pthread_attr_setstacksize"));
  return libc_set_stack_size(attr, stack_size + StaticTlsBytes());
}
