#include "model/row_ops.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>

#include "model/simd.h"

namespace hivt::model {
namespace {

constexpr double kEps = 1e-5;  // nn.LayerNorm's default, used by every norm in HiVT

struct RowBlock {
  const float* x;
  int64_t x_row_stride;
  float* y;
  const float* weight;  // [groups, dim]
  const float* bias;
  int64_t groups;
  int64_t dim;
};

void NormalizeScalar(const RowBlock& block, bool relu, int64_t begin, int64_t end) {
  const int64_t dim = block.dim;
  int64_t group = begin % block.groups;
  for (int64_t r = begin; r < end; ++r) {
    const float* x = block.x + r * block.x_row_stride;
    float* y = block.y + r * dim;
    const float* weight = block.weight + group * dim;
    const float* bias = block.bias + group * dim;
    if (++group == block.groups) group = 0;
    float sum = 0.0f;
    for (int64_t j = 0; j < dim; ++j) sum += x[j];
    const float mean = sum / static_cast<float>(dim);
    float square_sum = 0.0f;
    for (int64_t j = 0; j < dim; ++j) square_sum += (x[j] - mean) * (x[j] - mean);
    const float inverse_std =
        1.0f / std::sqrt(square_sum / static_cast<float>(dim) + static_cast<float>(kEps));
    for (int64_t j = 0; j < dim; ++j) {
      const float value = (x[j] - mean) * inverse_std * weight[j] + bias[j];
      y[j] = relu ? std::max(value, 0.0f) : value;
    }
  }
}

// Softmax's two passes around the exp: each row less its max (a row of -inf only stays -inf and
// comes out NaN, as from ATen's softmax), then each row times the inverse of its sum.
void ShiftByMaxScalar(float* data, int64_t rows, int64_t length) {
  for (int64_t r = 0; r < rows; ++r) {
    float* row = data + r * length;
    float max = -std::numeric_limits<float>::infinity();
    for (int64_t j = 0; j < length; ++j) max = std::max(max, row[j]);
    if (std::isinf(max) && max < 0) max = 0.0f;
    for (int64_t j = 0; j < length; ++j) row[j] -= max;
  }
}

void DivideBySumScalar(float* data, int64_t rows, int64_t length) {
  for (int64_t r = 0; r < rows; ++r) {
    float* row = data + r * length;
    float sum = 0.0f;
    for (int64_t j = 0; j < length; ++j) sum += row[j];
    const float inverse = 1.0f / sum;
    for (int64_t j = 0; j < length; ++j) row[j] *= inverse;
  }
}

#if HIVT_HAS_AVX2_KERNELS
// The same loops 8 floats at a time (model/simd.h); LayerNorm for widths a multiple of 8.
__attribute__((target("avx2,fma"))) void NormalizeAvx2(const RowBlock& block, bool relu,
                                                       int64_t begin, int64_t end) {
  const int64_t dim = block.dim;
  const int64_t pair_end = dim - dim % 16;
  const __m256 zero = _mm256_setzero_ps();
  int64_t group = begin % block.groups;
  for (int64_t r = begin; r < end; ++r) {
    const float* x = block.x + r * block.x_row_stride;
    float* y = block.y + r * dim;
    const float* weight = block.weight + group * dim;
    const float* bias = block.bias + group * dim;
    if (++group == block.groups) group = 0;
    // Two partial sums per pass halve the chain of dependent adds a 64-wide row makes.
    __m256 sum_even = zero;
    __m256 sum_odd = zero;
    for (int64_t j = 0; j < pair_end; j += 16) {
      sum_even = _mm256_add_ps(sum_even, _mm256_loadu_ps(x + j));
      sum_odd = _mm256_add_ps(sum_odd, _mm256_loadu_ps(x + j + 8));
    }
    if (pair_end < dim) sum_even = _mm256_add_ps(sum_even, _mm256_loadu_ps(x + pair_end));
    const __m256 mean =
        _mm256_set1_ps(HorizontalSum(_mm256_add_ps(sum_even, sum_odd)) / static_cast<float>(dim));
    __m256 squares_even = zero;
    __m256 squares_odd = zero;
    for (int64_t j = 0; j < pair_end; j += 16) {
      const __m256 even = _mm256_sub_ps(_mm256_loadu_ps(x + j), mean);
      const __m256 odd = _mm256_sub_ps(_mm256_loadu_ps(x + j + 8), mean);
      squares_even = _mm256_fmadd_ps(even, even, squares_even);
      squares_odd = _mm256_fmadd_ps(odd, odd, squares_odd);
    }
    if (pair_end < dim) {
      const __m256 last = _mm256_sub_ps(_mm256_loadu_ps(x + pair_end), mean);
      squares_even = _mm256_fmadd_ps(last, last, squares_even);
    }
    const float variance =
        HorizontalSum(_mm256_add_ps(squares_even, squares_odd)) / static_cast<float>(dim);
    const __m256 inverse_std =
        _mm256_set1_ps(1.0f / std::sqrt(variance + static_cast<float>(kEps)));
    for (int64_t j = 0; j < dim; j += 8) {
      const __m256 scaled =
          _mm256_mul_ps(_mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(x + j), mean), inverse_std),
                        _mm256_loadu_ps(weight + j));
      __m256 value = _mm256_add_ps(scaled, _mm256_loadu_ps(bias + j));
      // maxps returns its second operand when either is NaN: zero first, so that a NaN passes
      // through as from ATen's relu (and the scalar loop) instead of turning into 0.
      if (relu) value = _mm256_max_ps(zero, value);
      _mm256_storeu_ps(y + j, value);
    }
  }
}

__attribute__((target("avx2,fma"))) float HorizontalMax(__m256 v) {
  const __m128 folded = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  const __m128 pairs = _mm_max_ps(folded, _mm_movehl_ps(folded, folded));
  return _mm_cvtss_f32(_mm_max_ss(pairs, _mm_shuffle_ps(pairs, pairs, 1)));
}

__attribute__((target("avx2,fma"))) void ShiftByMaxAvx2(float* data, int64_t rows, int64_t length) {
  const int64_t vector_end = length - length % 8;
  for (int64_t r = 0; r < rows; ++r) {
    float* row = data + r * length;
    __m256 max8 = _mm256_set1_ps(-std::numeric_limits<float>::infinity());
    for (int64_t j = 0; j < vector_end; j += 8)
      max8 = _mm256_max_ps(max8, _mm256_loadu_ps(row + j));
    float max = HorizontalMax(max8);
    for (int64_t j = vector_end; j < length; ++j) max = std::max(max, row[j]);
    if (std::isinf(max) && max < 0) max = 0.0f;
    const __m256 shift = _mm256_set1_ps(max);
    for (int64_t j = 0; j < vector_end; j += 8) {
      _mm256_storeu_ps(row + j, _mm256_sub_ps(_mm256_loadu_ps(row + j), shift));
    }
    for (int64_t j = vector_end; j < length; ++j) row[j] -= max;
  }
}

__attribute__((target("avx2,fma"))) void DivideBySumAvx2(float* data, int64_t rows,
                                                         int64_t length) {
  const int64_t vector_end = length - length % 8;
  for (int64_t r = 0; r < rows; ++r) {
    float* row = data + r * length;
    __m256 sum8 = _mm256_setzero_ps();
    for (int64_t j = 0; j < vector_end; j += 8)
      sum8 = _mm256_add_ps(sum8, _mm256_loadu_ps(row + j));
    float sum = HorizontalSum(sum8);
    for (int64_t j = vector_end; j < length; ++j) sum += row[j];
    const float inverse = 1.0f / sum;
    const __m256 scale = _mm256_set1_ps(inverse);
    for (int64_t j = 0; j < vector_end; j += 8) {
      _mm256_storeu_ps(row + j, _mm256_mul_ps(_mm256_loadu_ps(row + j), scale));
    }
    for (int64_t j = vector_end; j < length; ++j) row[j] *= inverse;
  }
}
#endif

void Normalize(const RowBlock& block, bool relu, int64_t begin, int64_t end) {
#if HIVT_HAS_AVX2_KERNELS
  if (block.dim % 8 == 0 && CpuHasAvx2()) return NormalizeAvx2(block, relu, begin, end);
#endif
  NormalizeScalar(block, relu, begin, end);
}

void ShiftByMax(float* data, int64_t rows, int64_t length) {
#if HIVT_HAS_AVX2_KERNELS
  if (CpuHasAvx2()) return ShiftByMaxAvx2(data, rows, length);
#endif
  ShiftByMaxScalar(data, rows, length);
}

void DivideBySum(float* data, int64_t rows, int64_t length) {
#if HIVT_HAS_AVX2_KERNELS
  if (CpuHasAvx2()) return DivideBySumAvx2(data, rows, length);
#endif
  DivideBySumScalar(data, rows, length);
}

at::Tensor NormalizeWithAten(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias,
                             bool relu) {
  const int64_t dim = x.size(-1);
  at::Tensor y = weight.dim() == 1
                     ? at::layer_norm(x, {dim}, weight, bias, kEps)
                     : at::addcmul(bias, at::layer_norm(x, {dim}, {}, {}, kEps), weight);
  return relu ? y.relu_() : y;
}

}  // namespace

at::Tensor NormalizeRows(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias,
                         bool relu) {
  const int64_t dim = x.size(-1);
  const int64_t groups = weight.dim() == 2 ? weight.size(0) : 1;
  const bool fused = !at::GradMode::is_enabled() && x.device().is_cpu() &&
                     x.scalar_type() == at::kFloat && weight.scalar_type() == at::kFloat &&
                     bias.scalar_type() == at::kFloat && weight.is_contiguous() &&
                     bias.is_contiguous() &&
                     (groups == 1 || (x.dim() >= 2 && x.size(-2) == groups));
  if (!fused) return NormalizeWithAten(x, weight, bias, relu);
  at::Tensor rows = x;
  int64_t row_stride = 0;
  if (!UniformRows(x, &row_stride)) {
    rows = x.contiguous();
    row_stride = dim;
  }
  at::Tensor y = at::empty(x.sizes(), x.options());
  const int64_t num_rows = dim == 0 ? 0 : x.numel() / dim;
  if (num_rows == 0) return y;
  const RowBlock block{rows.data_ptr<float>(),
                       row_stride,
                       y.data_ptr<float>(),
                       weight.data_ptr<float>(),
                       bias.data_ptr<float>(),
                       groups,
                       dim};
  // About 32k values per task: below that a second thread costs more than it saves.
  const int64_t grain = std::max<int64_t>(1, 32768 / dim);
  at::parallel_for(0, num_rows, grain,
                   [&](int64_t begin, int64_t end) { Normalize(block, relu, begin, end); });
  return y;
}

at::Tensor ApplyNorm(const torch::nn::LayerNormImpl& norm, const at::Tensor& x, bool relu) {
  return NormalizeRows(x, norm.weight, norm.bias, relu);
}

void SoftmaxRowsInPlace(at::Tensor& scores) {
  const bool fused = !at::GradMode::is_enabled() && scores.device().is_cpu() &&
                     scores.scalar_type() == at::kFloat && scores.is_contiguous() &&
                     scores.dim() >= 1;
  if (!fused) {
    scores = at::softmax(scores, -1);
    return;
  }
  const int64_t length = scores.size(-1);
  if (length == 0 || scores.numel() == 0) return;
  const int64_t rows = scores.numel() / length;
  float* data = scores.data_ptr<float>();
  ShiftByMax(data, rows, length);
  scores.exp_();  // ATen's vectorised exp over the whole tensor at once
  DivideBySum(data, rows, length);
}

bool UniformRows(const at::Tensor& x, int64_t* row_stride) {
  const int64_t dims = x.dim();
  if (x.stride(dims - 1) != 1 && x.size(dims - 1) > 1) return false;
  if (dims == 1) {
    *row_stride = x.size(0);
    return true;
  }
  for (int64_t d = 0; d + 2 < dims; ++d) {
    if (x.size(d) > 1 && x.stride(d) != x.stride(d + 1) * x.size(d + 1)) return false;
  }
  *row_stride = x.stride(dims - 2);
  return true;
}

}  // namespace hivt::model
