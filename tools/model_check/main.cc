// hivt-model-check: loads a reference fixture directory (config.json, weights.pt, input.pt,
// output.pt), runs our forward, and prints the max absolute and relative error of every tensor
// in output.pt. Exit 0 when all are within --atol, 1 otherwise or on failure, 2 on usage errors.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>
#include <absl/strings/str_format.h>
#include <absl/strings/str_join.h>
#include <nlohmann/json.hpp>

#include "model/hivt_model.h"
#include "model/parity.h"
#include "model/runtime.h"

namespace {

constexpr int kExitOk = 0;
constexpr int kExitFailure = 1;
constexpr int kExitUsage = 2;

struct CheckOptions {
  std::filesystem::path fixture;
  double atol = 1e-4;
  std::string device = "cpu";
  int threads = 0;
  bool json = false;
};

int Run(const CheckOptions& flags) {
  absl::StatusOr<hivt::model::ParityCase> parity_case = hivt::model::LoadParityCase(flags.fixture);
  if (!parity_case.ok()) {
    std::cerr << "error: " << parity_case.status().ToString() << "\n";
    return kExitFailure;
  }
  hivt::model::HivtOptions options = parity_case->options;
  options.device = flags.device;
  absl::StatusOr<std::unique_ptr<hivt::model::HivtModel>> model =
      hivt::model::HivtModel::Create(options, parity_case->weights_path);
  if (!model.ok()) {
    std::cerr << "error: " << model.status().ToString() << "\n";
    return kExitFailure;
  }
  const auto start = std::chrono::steady_clock::now();
  absl::StatusOr<hivt::model::HivtOutput> output =
      (*model)->ForwardWithIntermediates(parity_case->input);
  const double forward_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  if (!output.ok()) {
    std::cerr << "error: " << output.status().ToString() << "\n";
    return kExitFailure;
  }
  const std::vector<hivt::model::TensorComparison> comparisons =
      hivt::model::CompareWithReference(*output, parity_case->expected, flags.atol);
  bool all_pass = !comparisons.empty();
  for (const auto& comparison : comparisons) all_pass = all_pass && comparison.Passes(flags.atol);

  if (flags.json) {
    nlohmann::json report;
    report["fixture"] = flags.fixture.string();
    report["atol"] = flags.atol;
    report["forward_ms"] = forward_ms;
    report["pass"] = all_pass;
    for (const auto& comparison : comparisons) {
      report["tensors"].push_back({{"name", comparison.name},
                                   {"max_abs_error", comparison.max_abs_error},
                                   {"max_rel_error", comparison.max_rel_error},
                                   {"problem", comparison.problem},
                                   {"pass", comparison.Passes(flags.atol)}});
    }
    std::cout << report.dump(1) << "\n";
  } else {
    std::cout << absl::StrFormat("fixture %s (atol %g, forward with intermediates %.1f ms)\n",
                                 flags.fixture.string(), flags.atol, forward_ms);
    std::cout << absl::StrFormat("%-20s %14s %14s  %s\n", "tensor", "max_abs_err", "max_rel_err",
                                 "result");
    for (const auto& comparison : comparisons) {
      std::cout << absl::StrFormat(
          "%-20s %14.3e %14.3e  %s\n", comparison.name, comparison.max_abs_error,
          comparison.max_rel_error,
          comparison.Passes(flags.atol)
              ? "ok"
              : (comparison.problem.empty() ? "FAIL" : "FAIL: " + comparison.problem));
    }
    std::cout << (all_pass ? "PASS\n" : "FAIL\n");
  }
  return all_pass ? kExitOk : kExitFailure;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Compares hivt::model with the official HiVT on a reference fixture directory "
      "(config.json, weights.pt, input.pt, output.pt). Relative error is "
      "|ours - ref| / (|ref| + atol)."};
  CheckOptions flags;
  app.add_option("--fixture", flags.fixture, "fixture case directory")
      ->required()
      ->check(CLI::ExistingDirectory);
  app.add_option("--atol", flags.atol, "largest max absolute error that passes")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  app.add_option("--device", flags.device, "cpu, cuda or cuda:<index>")->capture_default_str();
  app.add_option("--threads", flags.threads, "intra-op threads (0: libtorch default)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--json", flags.json, "print a JSON report instead of the table");
  app.set_version_flag("--version", std::string("hivt-model-check ") + HIVT_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? kExitOk : kExitUsage;
  }
  hivt::model::ConfigureRuntime(flags.threads);
  return Run(flags);
}
