#include "model/batched_matmul.h"

#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <dlfcn.h>

#include "model/row_ops.h"

namespace hivt::model {
namespace {

// The Fortran BLAS entry point (column-major, LP64 integers as Debian's BLAS builds have).
using Sgemm = void (*)(const char* transa, const char* transb, const int* m, const int* n,
                       const int* k, const float* alpha, const float* a, const int* lda,
                       const float* b, const int* ldb, const float* beta, float* c, const int* ldc);

// Looked up at run time, as in threads.cc: libtorch reaches the BLAS through the libblas.so.3
// alternative, which is loaded with it.
Sgemm FindSgemm() {
  static const auto sgemm = reinterpret_cast<Sgemm>(dlsym(RTLD_DEFAULT, "sgemm_"));
  return sgemm;
}

// How a row-major matrix view is handed to a column-major BLAS: its transpose as stored ('N',
// leading dimension = row stride), or itself when stored by columns ('T').
struct BlasOperand {
  char trans;
  int64_t leading;
};

bool AsOperand(const at::Tensor& matrices, BlasOperand* operand) {
  const int64_t rows = matrices.size(1);
  const int64_t cols = matrices.size(2);
  const int64_t row_stride = matrices.stride(1);
  const int64_t col_stride = matrices.stride(2);
  if (col_stride == 1 || cols == 1) {
    *operand = {'N', std::max<int64_t>({row_stride, cols, 1})};
    return true;
  }
  if (row_stride == 1 || rows == 1) {
    *operand = {'T', std::max<int64_t>({col_stride, rows, 1})};
    return true;
  }
  return false;
}

bool FitsInt(int64_t value) { return value <= std::numeric_limits<int>::max(); }

// Whether a [B, M, K] times b [B, K, N] can go to sgemm directly, with their operand layouts.
bool DirectOperands(const at::Tensor& a, const at::Tensor& b, BlasOperand* a_operand,
                    BlasOperand* b_operand) {
  return FindSgemm() != nullptr && !at::GradMode::is_enabled() && a.dim() == 3 && b.dim() == 3 &&
         a.device().is_cpu() && b.device().is_cpu() && a.scalar_type() == at::kFloat &&
         b.scalar_type() == at::kFloat && a.size(0) == b.size(0) && a.size(2) == b.size(1) &&
         AsOperand(a, a_operand) && AsOperand(b, b_operand) && FitsInt(a.size(1)) &&
         FitsInt(a.size(2)) && FitsInt(b.size(2)) && FitsInt(a_operand->leading) &&
         FitsInt(b_operand->leading);
}

// c[i] = a[i] b[i] + beta c[i] for every batch entry i, c's rows `c_row_stride` apart and its
// entries `c_step` apart; m, n, k > 0.
void RunSgemms(const at::Tensor& a, const BlasOperand& a_operand, const at::Tensor& b,
               const BlasOperand& b_operand, float beta, float* c_data, int64_t c_step,
               int64_t c_row_stride) {
  const Sgemm sgemm = FindSgemm();
  const int64_t batch = a.size(0);
  const int m = static_cast<int>(a.size(1));
  const int k = static_cast<int>(a.size(2));
  const int n = static_cast<int>(b.size(2));
  const float alpha = 1.0f;
  const int lda = static_cast<int>(a_operand.leading);
  const int ldb = static_cast<int>(b_operand.leading);
  const int ldc = static_cast<int>(c_row_stride);
  const float* a_data = a.data_ptr<float>();
  const float* b_data = b.data_ptr<float>();
  const int64_t a_step = a.stride(0);
  const int64_t b_step = b.stride(0);
  // Row-major C = A B is column-major C^T = B^T A^T: B goes first.
  const int64_t macs_per_entry = static_cast<int64_t>(m) * n * k;
  // About a million multiply-adds per task: below that, waking a second thread costs more.
  const int64_t grain = std::max<int64_t>(1, (1 << 20) / std::max<int64_t>(macs_per_entry, 1));
  at::parallel_for(0, batch, grain, [&](int64_t begin, int64_t end) {
    for (int64_t i = begin; i < end; ++i) {
      sgemm(&b_operand.trans, &a_operand.trans, &n, &m, &k, &alpha, b_data + i * b_step, &ldb,
            a_data + i * a_step, &lda, &beta, c_data + i * c_step, &ldc);
    }
  });
}

}  // namespace

at::Tensor DirectLinear(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias) {
  int64_t row_stride = 0;
  const bool direct = FindSgemm() != nullptr && !at::GradMode::is_enabled() && x.dim() >= 1 &&
                      x.device().is_cpu() && x.scalar_type() == at::kFloat && weight.dim() == 2 &&
                      weight.scalar_type() == at::kFloat && weight.device().is_cpu() &&
                      weight.is_contiguous() && bias.defined() && bias.dim() == 1 &&
                      bias.scalar_type() == at::kFloat && bias.is_contiguous() &&
                      x.size(-1) == weight.size(1) && bias.size(0) == weight.size(0) &&
                      UniformRows(x, &row_stride);
  const int64_t in = weight.size(1);
  const int64_t out = weight.size(0);
  const int64_t rows = in == 0 ? 0 : x.numel() / in;
  if (!direct || rows == 0 || in == 0 || out == 0 || !FitsInt(rows) || !FitsInt(in) ||
      !FitsInt(out) || !FitsInt(std::max(row_stride, in))) {
    return at::linear(x, weight, bias);
  }
  std::vector<int64_t> sizes = x.sizes().vec();
  sizes.back() = out;
  at::Tensor result = at::empty(sizes, x.options());
  float* result_data = result.data_ptr<float>();
  const float* bias_data = bias.data_ptr<float>();
  for (int64_t r = 0; r < rows; ++r) std::copy(bias_data, bias_data + out, result_data + r * out);
  // Row-major result = x weight^T + result is column-major result^T = weight x^T + result^T, as
  // ATen's addmm calls it.
  const int m = static_cast<int>(out);
  const int n = static_cast<int>(rows);
  const int k = static_cast<int>(in);
  const int lda = k;
  const int ldb = static_cast<int>(std::max(row_stride, in));
  const float one = 1.0f;
  FindSgemm()("T", "N", &m, &n, &k, &one, weight.data_ptr<float>(), &lda, x.data_ptr<float>(), &ldb,
              &one, result_data, &m);
  return result;
}

at::Tensor BatchedMatmul(const at::Tensor& a, const at::Tensor& b, const at::Tensor& add) {
  BlasOperand a_operand{};
  BlasOperand b_operand{};
  const bool direct = DirectOperands(a, b, &a_operand, &b_operand) &&
                      (!add.defined() || add.scalar_type() == at::kFloat);
  if (!direct) return add.defined() ? at::baddbmm(add, a, b) : at::bmm(a, b);

  const int64_t batch = a.size(0);
  const int64_t m = a.size(1);
  const int64_t k = a.size(2);
  const int64_t n = b.size(2);
  at::Tensor c = add.defined() ? add.expand({batch, m, n}).contiguous()
                               : at::empty({batch, m, n}, a.options());
  if (batch == 0 || m == 0 || n == 0) return c;
  if (k == 0) return add.defined() ? c : c.zero_();
  RunSgemms(a, a_operand, b, b_operand, add.defined() ? 1.0f : 0.0f, c.data_ptr<float>(), m * n,
            std::max<int64_t>(n, 1));
  return c;
}

void BatchedMatmulInto(const at::Tensor& a, const at::Tensor& b, const at::Tensor& out) {
  BlasOperand a_operand{};
  BlasOperand b_operand{};
  const bool direct = DirectOperands(a, b, &a_operand, &b_operand) && out.dim() == 3 &&
                      out.scalar_type() == at::kFloat && out.device().is_cpu() &&
                      out.size(0) == a.size(0) && out.size(1) == a.size(1) &&
                      out.size(2) == b.size(2) && (out.stride(2) == 1 || out.size(2) == 1) &&
                      out.stride(1) >= std::max<int64_t>(out.size(2), 1) && FitsInt(out.stride(1));
  if (!direct) {
    out.copy_(at::bmm(a, b));
    return;
  }
  if (out.numel() == 0) return;
  if (a.size(2) == 0) {
    out.zero_();
    return;
  }
  RunSgemms(a, a_operand, b, b_operand, 0.0f, out.data_ptr<float>(), out.stride(0), out.stride(1));
}

}  // namespace hivt::model
