// Batched matrix products for many small matrices. libtorch's CPU bmm without MKL runs one
// dispatched addmm_ per batch entry (with its select, as_strided and resolve_conj calls): for the
// temporal attention's 160 (agent, head) pairs of a HiVT-64 batch-1 forward that bookkeeping cost
// more than the arithmetic. Here each entry is one direct BLAS sgemm call.
#pragma once

#include <ATen/core/Tensor.h>

namespace hivt::model {

// a [B, M, K] times b [B, K, N], plus `add` (broadcast to [B, M, N]) when it is defined: the
// values of at::bmm / at::baddbmm. Float CPU tensors whose matrices have unit stride along rows
// or columns go to the BLAS directly, when autograd is off and the BLAS in use exports sgemm_;
// anything else runs at::bmm / at::baddbmm.
at::Tensor BatchedMatmul(const at::Tensor& a, const at::Tensor& b, const at::Tensor& add = {});

// out = a b for a view `out` [B, M, N] of a larger tensor whose rows have unit stride (as the
// heads of [rows, agents, D] are), written in place: no product tensor and no copy into the
// layout the next layer reads. Same BLAS conditions as BatchedMatmul; otherwise out.copy_(bmm).
void BatchedMatmulInto(const at::Tensor& a, const at::Tensor& b, const at::Tensor& out);

// at::linear(x, weight, bias) for x [..., in], weight [out, in], bias [out]. Rows of float CPU
// inputs outside autograd go to the BLAS as ATen's addmm sends them (the bias written into the
// output, then one sgemm adding the product), without the ~10 dispatched operations (t, expand,
// copy_, resolve_conj, ...) around it that cost as much as the product at HiVT-64's sizes;
// anything else runs at::linear.
at::Tensor DirectLinear(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias);

}  // namespace hivt::model
