// Run-time choice of the AVX2 loops in the fused inference kernels (row_ops.cc, graph_ops.cc).
// The build targets baseline x86-64, which the compiler does not vectorise those loops for; the
// machines we serve on have AVX2, so each kernel has an AVX2 variant (compiled with the target
// attribute) and a plain one, picked per call.
#pragma once

#if defined(__x86_64__) && defined(__GNUC__)
#define HIVT_HAS_AVX2_KERNELS 1
#include <immintrin.h>
#else
#define HIVT_HAS_AVX2_KERNELS 0
#endif

namespace hivt::model {

#if HIVT_HAS_AVX2_KERNELS
// Whether this CPU runs AVX2 with FMA.
inline bool CpuHasAvx2() {
  static const bool has = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  return has;
}

// The sum of the 8 lanes of v.
__attribute__((target("avx2,fma"))) inline float HorizontalSum(__m256 v) {
  const __m128 folded = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  const __m128 pairs = _mm_add_ps(folded, _mm_movehl_ps(folded, folded));
  return _mm_cvtss_f32(_mm_add_ss(pairs, _mm_shuffle_ps(pairs, pairs, 1)));
}
#else
inline bool CpuHasAvx2() { return false; }
#endif

}  // namespace hivt::model
