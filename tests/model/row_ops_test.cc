// The per-row kernels: NormalizeRows gives nn.LayerNorm's values (with per-group affine and
// ReLU) and SoftmaxRowsInPlace softmax's, on the fused inference path for every layout the model
// hands them, and ATen's own path, with gradients, under autograd.
#include "model/row_ops.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

namespace hivt::model {
namespace {

at::Tensor Reference(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias,
                     bool relu) {
  const at::Tensor y = at::layer_norm(x, {x.size(-1)}, {}, {}, 1e-5) * weight + bias;
  return relu ? y.relu() : y;
}

void ExpectMatches(const at::Tensor& x, const at::Tensor& weight, const at::Tensor& bias) {
  for (bool relu : {false, true}) {
    const at::Tensor actual = NormalizeRows(x, weight, bias, relu);
    const at::Tensor expected = Reference(x, weight, bias, relu);
    ASSERT_EQ(actual.sizes(), expected.sizes());
    EXPECT_TRUE(actual.is_contiguous());
    EXPECT_TRUE(at::allclose(actual, expected, 1e-5, 1e-5))
        << "relu " << relu << ", max abs difference "
        << (actual - expected).abs().max().item<double>();
  }
}

TEST(RowNormTest, FusedRowsEqualLayerNormForAnyWidth) {
  c10::InferenceMode guard;
  at::manual_seed(1);
  for (int64_t dim : {64, 128, 10, 1}) {  // multiples of 8 take the 8-wide loops where they can
    SCOPED_TRACE(dim);
    ExpectMatches(at::randn({37, dim}) * 3 + 1, at::randn({dim}), at::randn({dim}));
  }
}

TEST(RowNormTest, ReluPassesNanThroughAsAtenDoesForAnyWidth) {
  c10::InferenceMode guard;
  for (int64_t dim : {128, 10}) {  // the 8-wide loop and the scalar one
    SCOPED_TRACE(dim);
    at::Tensor x = at::randn({3, dim});
    x[1][2] = INFINITY;  // its row's mean is inf, so every (x - mean) is NaN
    x[2][0] = NAN;
    const at::Tensor actual = NormalizeRows(x, at::ones({dim}), at::zeros({dim}), /*relu=*/true);
    const at::Tensor expected = Reference(x, at::ones({dim}), at::zeros({dim}), /*relu=*/true);
    EXPECT_TRUE(at::isnan(expected[1]).all().item<bool>());
    EXPECT_TRUE(at::isnan(actual[1]).all().item<bool>()) << actual[1];
    EXPECT_TRUE(at::isnan(actual[2]).all().item<bool>()) << actual[2];
    EXPECT_TRUE(at::isfinite(actual[0]).all().item<bool>());
  }
}

TEST(RowNormTest, GroupsTakeTheirOwnAffine) {
  c10::InferenceMode guard;
  at::manual_seed(2);
  // [rows, branches, D], as the multiple-input embedding normalises its branches.
  ExpectMatches(at::randn({9, 2, 64}), at::randn({2, 64}), at::randn({2, 64}));
  ExpectMatches(at::randn({9, 3, 12}), at::randn({3, 12}), at::randn({3, 12}));
}

TEST(RowNormTest, StridedAndPermutedInputsGiveTheSameValues) {
  c10::InferenceMode guard;
  at::manual_seed(3);
  // A narrow of the last dimension (the decoder's fused first layer) is read in place ...
  const at::Tensor wide = at::randn({6, 5, 2 * 64});
  ExpectMatches(wide.narrow(-1, 64, 64), at::randn({64}), at::randn({64}));
  // ... rows that do not merge into one stride are copied first.
  ExpectMatches(at::randn({5, 6, 64}).transpose(0, 1), at::randn({64}), at::randn({64}));
  ExpectMatches(at::randn({64, 7}).t(), at::randn({64}), at::randn({64}));
}

TEST(RowNormTest, EmptyInputGivesAnEmptyResult) {
  c10::InferenceMode guard;
  EXPECT_EQ(NormalizeRows(at::empty({0, 64}), at::ones({64}), at::zeros({64})).sizes(),
            (std::vector<int64_t>{0, 64}));
}

TEST(RowNormTest, AutogradGetsLayerNormsGradients) {
  at::manual_seed(4);
  const at::Tensor x = at::randn({4, 2, 16}).requires_grad_();
  const at::Tensor weight = at::randn({2, 16}).requires_grad_();
  const at::Tensor bias = at::randn({2, 16}).requires_grad_();
  NormalizeRows(x, weight, bias, /*relu=*/true).pow(2).sum().backward();
  const at::Tensor x_ref = x.detach().clone().requires_grad_();
  const at::Tensor weight_ref = weight.detach().clone().requires_grad_();
  const at::Tensor bias_ref = bias.detach().clone().requires_grad_();
  Reference(x_ref, weight_ref, bias_ref, /*relu=*/true).pow(2).sum().backward();
  EXPECT_TRUE(at::allclose(x.grad(), x_ref.grad(), 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(weight.grad(), weight_ref.grad(), 1e-5, 1e-5));
  EXPECT_TRUE(at::allclose(bias.grad(), bias_ref.grad(), 1e-5, 1e-5));
}

TEST(RowSoftmaxTest, FusedRowsEqualSoftmaxWithACausalMask) {
  c10::InferenceMode guard;
  at::manual_seed(5);
  for (int64_t length : {21, 51, 1}) {
    SCOPED_TRACE(length);
    // [agents * heads, rows, length] + the temporal encoder's causal mask, as it softmaxes them.
    const at::Tensor mask = at::full({length, length}, -INFINITY).triu(1);
    const at::Tensor logits = at::randn({6, length, length}) * 4 + mask;
    at::Tensor scores = logits.clone();
    SoftmaxRowsInPlace(scores);
    EXPECT_TRUE(at::allclose(scores, at::softmax(logits, -1), 1e-6, 1e-6))
        << "max abs difference " << (scores - at::softmax(logits, -1)).abs().max().item<double>();
  }
}

TEST(RowSoftmaxTest, RowsMaskedOutEntirelyGiveNanAsAten) {
  c10::InferenceMode guard;
  at::Tensor scores = at::full({2, 3}, -INFINITY);
  scores[1].fill_(0.0);
  SoftmaxRowsInPlace(scores);
  EXPECT_TRUE(at::isnan(scores[0]).all().item<bool>());
  EXPECT_TRUE(at::allclose(scores[1], at::full({3}, 1.0 / 3)));
}

TEST(RowSoftmaxTest, AutogradGetsSoftmaxsGradients) {
  at::manual_seed(6);
  const at::Tensor logits = at::randn({4, 9}).requires_grad_();
  at::Tensor scores = logits * 1.0;
  SoftmaxRowsInPlace(scores);
  (scores * at::arange(9)).sum().backward();
  const at::Tensor reference = logits.detach().clone().requires_grad_();
  (at::softmax(reference, -1) * at::arange(9)).sum().backward();
  EXPECT_TRUE(at::allclose(logits.grad(), reference.grad(), 1e-6, 1e-6));
}

}  // namespace
}  // namespace hivt::model
