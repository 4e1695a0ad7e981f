// HivtLoss against a direct evaluation of the reference's formulas (best mode by summed distance,
// Laplace NLL of that mode, soft-target cross-entropy), and the frame rotation of the targets.
#include "training/loss.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include <ATen/ATen.h>
#include <gtest/gtest.h>

namespace hivt::training {
namespace {

// Loops over plain numbers, one formula per line of the reference.
struct Expected {
  double regression = 0.0;
  double classification = 0.0;
};

Expected Reference(const at::Tensor& y_hat, const at::Tensor& pi, const at::Tensor& target,
                   const at::Tensor& valid) {
  const int64_t modes = y_hat.size(0), nodes = y_hat.size(1), steps = y_hat.size(2);
  auto yh = y_hat.accessor<float, 4>();
  auto p = pi.accessor<float, 2>();
  auto y = target.accessor<float, 3>();
  auto v = valid.accessor<bool, 2>();
  double nll_sum = 0.0, ce_sum = 0.0;
  int nll_count = 0, ce_count = 0;
  for (int64_t n = 0; n < nodes; ++n) {
    std::vector<double> distance(modes, 0.0);
    int valid_steps = 0;
    for (int64_t t = 0; t < steps; ++t) valid_steps += v[n][t] ? 1 : 0;
    for (int64_t f = 0; f < modes; ++f) {
      for (int64_t t = 0; t < steps; ++t) {
        if (v[n][t])
          distance[f] += std::hypot(yh[f][n][t][0] - y[n][t][0], yh[f][n][t][1] - y[n][t][1]);
      }
    }
    if (valid_steps == 0) continue;
    const int64_t best = std::min_element(distance.begin(), distance.end()) - distance.begin();
    for (int64_t t = 0; t < steps; ++t) {
      if (!v[n][t]) continue;
      for (int c = 0; c < 2; ++c) {
        const double scale = std::max<double>(yh[best][n][t][2 + c], 1e-6);
        nll_sum += std::log(2.0 * scale) + std::abs(y[n][t][c] - yh[best][n][t][c]) / scale;
        ++nll_count;
      }
    }
    double target_norm = 0.0, logit_norm = 0.0;
    for (int64_t f = 0; f < modes; ++f) {
      target_norm += std::exp(-distance[f] / valid_steps);
      logit_norm += std::exp(p[n][f]);
    }
    for (int64_t f = 0; f < modes; ++f) {
      const double soft = std::exp(-distance[f] / valid_steps) / target_norm;
      ce_sum -= soft * (p[n][f] - std::log(logit_norm));
    }
    ++ce_count;
  }
  return {nll_sum / nll_count, ce_sum / ce_count};
}

TEST(HivtLossTest, MatchesTheReferenceFormulasWithMaskedStepsAndNodes) {
  at::manual_seed(3);
  const int64_t modes = 6, nodes = 4, steps = 5;
  at::Tensor y_hat = at::randn({modes, nodes, steps, 4});
  y_hat.narrow(-1, 2, 2).abs_().add_(0.05);
  y_hat[0][1][2][3] = 1e-8;  // below the clamp
  const at::Tensor pi = at::randn({nodes, modes});
  const at::Tensor target = at::randn({nodes, steps, 2});
  at::Tensor valid = at::ones({nodes, steps}, at::kBool);
  valid[1][4] = false;
  valid[2][0] = false;
  valid[2][3] = false;
  valid[3].fill_(false);  // no target: contributes nothing

  const LossTerms terms = HivtLoss(y_hat, pi, target, valid);
  const Expected expected = Reference(y_hat, pi, target, valid);
  EXPECT_EQ(terms.num_target_nodes, 3);
  EXPECT_NEAR(terms.regression.item<double>(), expected.regression, 1e-4);
  EXPECT_NEAR(terms.classification.item<double>(), expected.classification, 1e-5);
  EXPECT_NEAR(terms.total.item<double>(), expected.regression + expected.classification, 1e-4);
}

TEST(HivtLossTest, GradientsReachLocationsScalesAndLogitsAndPassTheClamp) {
  at::manual_seed(4);
  at::Tensor raw = at::randn({2, 1, 3, 4});
  raw.narrow(-1, 2, 2).abs_().add_(0.1);
  raw[1][0][1][2] = 1e-9;
  const at::Tensor y_hat = raw.clone().requires_grad_(true);
  const at::Tensor pi = at::randn({1, 2}).requires_grad_(true);
  const at::Tensor target = raw.select(0, 1).narrow(-1, 0, 2).clone();  // mode 1 is best
  const LossTerms terms = HivtLoss(y_hat, pi, target, at::ones({1, 3}, at::kBool));
  terms.total.backward();
  ASSERT_TRUE(y_hat.grad().defined());
  EXPECT_TRUE(at::isfinite(y_hat.grad()).all().item<bool>());
  // Only the best mode is regressed; the clamped scale still gets the NLL's slope 1/s.
  EXPECT_EQ(y_hat.grad()[0].abs().sum().item<double>(), 0.0);
  EXPECT_NEAR(y_hat.grad()[1][0][1][2].item<double>(), 1.0 / 1e-6 / 6.0, 1.0);
  EXPECT_GT(pi.grad().abs().sum().item<double>(), 0.0);
}

TEST(HivtLossTest, L1LocationLossGivesEveryNodeTheSameLocationGradientWhateverItsScale) {
  // Two nodes, one mode, one step: the same error of +0.5 m in x, scales 0.01 and 10.
  at::Tensor raw = at::zeros({1, 2, 1, 4});
  raw[0][0][0][2] = raw[0][0][0][3] = 0.01;
  raw[0][1][0][2] = raw[0][1][0][3] = 10.0;
  raw[0][0][0][0] = raw[0][1][0][0] = -0.5;
  const at::Tensor target = at::zeros({2, 1, 2});
  const at::Tensor valid = at::ones({2, 1}, at::kBool);
  const at::Tensor pi = at::zeros({2, 1});

  const at::Tensor y_hat = raw.clone().requires_grad_(true);
  const LossTerms l1 = HivtLoss(y_hat, pi, target, valid, LocationLoss::kL1);
  l1.regression.backward();
  // d/dx of mean |e| over 4 entries: -1/4 for both nodes (the NLL adds nothing to locations).
  EXPECT_NEAR(y_hat.grad()[0][0][0][0].item<double>(), -0.25, 1e-6);
  EXPECT_NEAR(y_hat.grad()[0][1][0][0].item<double>(), -0.25, 1e-6);
  // The scales still learn from the NLL: d/ds (log 2s + 0.5 / s) / 4 for the x entry.
  EXPECT_NEAR(y_hat.grad()[0][0][0][2].item<double>(), (1.0 / 0.01 - 0.5 / 1e-4) / 4.0, 1e-2);
  // The term's value: the reference NLL plus the mean L1 distance.
  const LossTerms nll = HivtLoss(raw, pi, target, valid);
  EXPECT_NEAR(l1.regression.item<double>(), nll.regression.item<double>() + 0.25, 1e-5);

  const at::Tensor reference = raw.clone().requires_grad_(true);
  HivtLoss(reference, pi, target, valid).regression.backward();
  // The reference: sign(error) / scale, a thousand times larger for the small scale.
  EXPECT_NEAR(
      reference.grad()[0][0][0][0].item<double>() / reference.grad()[0][1][0][0].item<double>(),
      1000.0, 1e-2);
}

TEST(HivtLossTest, NoValidStepGivesAZeroLossThatStillBacksUp) {
  const at::Tensor y_hat = at::rand({6, 2, 3, 4}).requires_grad_(true);
  const at::Tensor pi = at::rand({2, 6}).requires_grad_(true);
  const LossTerms terms = HivtLoss(y_hat, pi, at::zeros({2, 3, 2}), at::zeros({2, 3}, at::kBool));
  EXPECT_EQ(terms.num_target_nodes, 0);
  EXPECT_EQ(terms.total.item<double>(), 0.0);
  terms.total.backward();
  EXPECT_EQ(y_hat.grad().abs().sum().item<double>(), 0.0);
}

TEST(HivtLossTest, TargetsRotateIntoTheAgentFrame) {
  // An agent heading +90 degrees: a future 1 m along +y in the scene is 1 m ahead (+x) for it.
  const at::Tensor y = at::tensor({0.0f, 1.0f, -1.0f, 0.0f}).view({1, 2, 2});
  const at::Tensor rotated = TargetsInAgentFrames(y, at::tensor({static_cast<float>(M_PI / 2)}));
  EXPECT_NEAR(rotated[0][0][0].item<double>(), 1.0, 1e-6);
  EXPECT_NEAR(rotated[0][0][1].item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(rotated[0][1][0].item<double>(), 0.0, 1e-6);
  EXPECT_NEAR(rotated[0][1][1].item<double>(), 1.0, 1e-6);
}

}  // namespace
}  // namespace hivt::training
