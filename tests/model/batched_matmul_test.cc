// BatchedMatmul: the values of at::bmm / at::baddbmm for every layout the model hands it, and
// autograd where the direct BLAS path cannot give it.
#include "model/batched_matmul.h"

#include <ATen/ATen.h>
#include <c10/core/InferenceMode.h>
#include <gtest/gtest.h>

namespace hivt::model {
namespace {

void ExpectClose(const at::Tensor& actual, const at::Tensor& expected) {
  ASSERT_EQ(actual.sizes(), expected.sizes());
  EXPECT_TRUE(at::allclose(actual, expected, /*rtol=*/1e-5, /*atol=*/1e-5))
      << "max abs difference " << (actual - expected).abs().max().item<double>();
}

TEST(BatchedMatmulTest, ContiguousProductsEqualBmm) {
  c10::InferenceMode guard;
  at::manual_seed(1);
  const at::Tensor a = at::randn({7, 5, 3});
  const at::Tensor b = at::randn({7, 3, 4});
  ExpectClose(BatchedMatmul(a, b), at::bmm(a, b));
}

TEST(BatchedMatmulTest, TransposedAndStridedOperandsEqualBmm) {
  c10::InferenceMode guard;
  at::manual_seed(2);
  // As the temporal attention passes them: queries [rows, batch, dim] viewed batch-first, keys
  // transposed, both without a contiguous copy.
  const at::Tensor queries = at::randn({6, 9, 8}).transpose(0, 1);
  const at::Tensor keys = at::randn({9, 6, 8}).transpose(1, 2);
  ASSERT_FALSE(queries.is_contiguous());
  ASSERT_FALSE(keys.is_contiguous());
  ExpectClose(BatchedMatmul(queries, keys), at::bmm(queries, keys));
  const at::Tensor columns = at::randn({4, 8, 5}).transpose(1, 2);  // stored by columns
  const at::Tensor right = at::randn({4, 8, 3});
  ExpectClose(BatchedMatmul(columns, right), at::bmm(columns, right));
}

TEST(BatchedMatmulTest, AddedTermBroadcastsAsInBaddbmm) {
  c10::InferenceMode guard;
  at::manual_seed(3);
  const at::Tensor a = at::randn({5, 4, 3});
  const at::Tensor b = at::randn({5, 3, 4});
  const at::Tensor mask = at::full({4, 4}, -INFINITY).triu(1);
  const at::Tensor out = BatchedMatmul(a, b, mask);
  ExpectClose(out.tril(), at::baddbmm(mask, a, b).tril());
  EXPECT_TRUE(at::isinf(out.triu(1).masked_select(mask.isinf().expand_as(out))).all().item<bool>());
  const at::Tensor rows = mask.narrow(0, 3, 1);  // one query row, as the last temporal layer
  ExpectClose(BatchedMatmul(a.narrow(1, 3, 1), b, rows), at::baddbmm(rows, a.narrow(1, 3, 1), b));
}

TEST(BatchedMatmulTest, EmptyInnerDimensionGivesZerosOrTheAddedTerm) {
  c10::InferenceMode guard;
  const at::Tensor a = at::randn({3, 2, 0});
  const at::Tensor b = at::randn({3, 0, 4});
  ExpectClose(BatchedMatmul(a, b), at::zeros({3, 2, 4}));
  const at::Tensor add = at::randn({2, 4});
  ExpectClose(BatchedMatmul(a, b, add), add.expand({3, 2, 4}));
  EXPECT_EQ(BatchedMatmul(at::randn({0, 2, 3}), at::randn({0, 3, 4})).sizes(),
            (at::IntArrayRef{0, 2, 4}));
}

TEST(BatchedMatmulTest, GradientsFlowWhenAutogradRecords) {
  at::manual_seed(4);
  const at::Tensor a = at::randn({3, 2, 4}).requires_grad_();
  const at::Tensor b = at::randn({3, 4, 5}).requires_grad_();
  BatchedMatmul(a, b).sum().backward();
  ASSERT_TRUE(a.grad().defined());
  ExpectClose(a.grad(), at::ones({3, 2, 5}).bmm(b.detach().transpose(1, 2)));
}

TEST(BatchedMatmulTest, DoubleInputsTakeLibtorchsPath) {
  c10::InferenceMode guard;
  const at::Tensor a = at::randn({2, 3, 4}, at::kDouble);
  const at::Tensor b = at::randn({2, 4, 2}, at::kDouble);
  const at::Tensor out = BatchedMatmul(a, b);
  EXPECT_EQ(out.scalar_type(), at::kDouble);
  ExpectClose(out, at::bmm(a, b));
}

TEST(BatchedMatmulTest, ProductsIntoAStridedOutputLandInTheirColumns) {
  at::manual_seed(7);
  // Three agents by two heads of width 4: each (agent, head) product fills its columns of
  // [rows, agents, 8], as the temporal attention writes its output for out_proj.
  const at::Tensor weights = at::randn({6, 5, 7});
  const at::Tensor values = at::randn({7, 6, 4}).transpose(0, 1);
  const at::Tensor expected = at::bmm(weights, values).transpose(0, 1).reshape({5, 3, 8});
  for (const bool inference : {true, false}) {  // sgemm into the view, or bmm copied into it
    c10::InferenceMode guard(inference);
    const at::Tensor out = at::full({5, 3, 8}, NAN);
    BatchedMatmulInto(weights, values, out.view({5, 6, 4}).transpose(0, 1));
    ExpectClose(out, expected);
  }
  c10::InferenceMode guard;
  const at::Tensor out = at::full({2, 3}, NAN);
  BatchedMatmulInto(at::randn({1, 2, 0}), at::randn({1, 0, 3}), out.unsqueeze(0));
  ExpectClose(out, at::zeros({2, 3}));
}

}  // namespace
}  // namespace hivt::model
