// model_bench: HiVT forward time on realistic synthetic scenes per model, scene size, batch size
// and intra-op thread count, with the achieved GFLOP/s (FLOPs counted as in
// docs/performance.md) next to a plain 1024x1024 torch::mm on the same libtorch and threads. A
// batch is a span of scenes given to HivtModel::ForwardScenes, as the server runs it.
// Prints, never asserts. --dump_scenes=DIR writes the batched inputs (input.pt layout) so that
// bench/model/official_forward.py can time the official model on the very same inputs.
// --profile=MODEL/SCENE/BATCH/THREADS prints libtorch's per-operator self time for that forward.
//
// Threads are pinned from HIVT_BENCH_THREADS=N, the variable official_forward.py reads too, so
// both sides of the ratio run alike: N intra-op threads (at::set_num_threads), OMP_NUM_THREADS=N
// and OPENBLAS_NUM_THREADS=1 (the BLAS single-threaded under the intra-op threads, as
// SetIntraOpThreads runs the model). Without HIVT_BENCH_THREADS it refuses to time anything;
// OMP_NUM_THREADS or OPENBLAS_NUM_THREADS set to other values are refused too. The two libraries
// read them when they load, so when they are unset the binary sets them and runs itself again.
// Every forward row carries the thread counts in effect. The plain-GEMM reference runs OpenBLAS
// at N threads: it measures the machine, not the model.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include <ATen/ATen.h>
#include <ATen/Parallel.h>
#include <absl/strings/numbers.h>
#include <absl/strings/str_split.h>
#include <benchmark/benchmark.h>
#include <c10/core/InferenceMode.h>
#include <dlfcn.h>
#include <torch/csrc/autograd/profiler_legacy.h>
#include <torch/serialize.h>
#include <torch/version.h>
#include <unistd.h>

#include "model/batching.h"
#include "model/hivt_model.h"
#include "model/runtime.h"
#include "model/threads.h"
#include "model/weights.h"

namespace hivt::model {
namespace {

struct ModelSpec {
  const char* name;
  HivtOptions options;
};

struct SceneSpec {
  const char* name;
  int agents;
  int lanes;
};

std::vector<ModelSpec> Models() {
  HivtOptions hivt64;
  hivt64.historical_steps = 20;
  hivt64.future_steps = 30;
  hivt64.embed_dim = 64;
  hivt64.parallel = false;  // the official Argoverse 1 configuration
  HivtOptions hivt128;
  hivt128.historical_steps = 50;
  hivt128.future_steps = 60;
  hivt128.embed_dim = 128;
  hivt128.parallel = true;
  return {{"hivt64_20_30", hivt64}, {"hivt128_50_60", hivt128}};
}

const SceneSpec kScenes[] = {{"a20_l150", 20, 150}, {"a60_l500", 60, 500}};

// A scene of `spec.agents` road users on `spec.lanes` lane segments (2 m, polylines of 9
// segments) in a 140 m square: vehicles follow lanes at 0-14 m/s with a gentle yaw rate, with
// late appearances, gaps and early ends as in recorded data.
HivtInput MakeScene(const HivtOptions& options, const SceneSpec& spec, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::normal_distribution<float> noise(0.0f, 0.02f);
  const int64_t steps = options.historical_steps;
  const int64_t total = steps + options.future_steps;
  const int64_t agents = spec.agents;
  const int64_t lanes = spec.lanes;
  constexpr float kHalfSize = 70.0f;
  constexpr float kPi = 3.14159265f;

  std::vector<float> lane_start(lanes * 2), lane_vector(lanes * 2);
  std::vector<float> polyline_heading;
  for (int64_t l = 0; l < lanes; ++l) {
    if (l % 9 == 0) {
      lane_start[2 * l] = (uniform(rng) * 2 - 1) * kHalfSize;
      lane_start[2 * l + 1] = (uniform(rng) * 2 - 1) * kHalfSize;
      polyline_heading.push_back(std::floor(uniform(rng) * 4) * kPi / 2 +
                                 0.1f * (uniform(rng) - 0.5f));
    } else {
      lane_start[2 * l] = lane_start[2 * l - 2] + lane_vector[2 * l - 2];
      lane_start[2 * l + 1] = lane_start[2 * l - 1] + lane_vector[2 * l - 1];
      polyline_heading.back() += 0.05f * (uniform(rng) - 0.5f);
    }
    lane_vector[2 * l] = 2.0f * std::cos(polyline_heading.back());
    lane_vector[2 * l + 1] = 2.0f * std::sin(polyline_heading.back());
  }

  at::Tensor positions = at::zeros({agents, total, 2});
  at::Tensor padding = at::zeros({agents, total}, at::kBool);
  auto pos = positions.accessor<float, 3>();
  auto pad = padding.accessor<bool, 2>();
  for (int64_t a = 0; a < agents; ++a) {
    const int64_t lane = static_cast<int64_t>(uniform(rng) * static_cast<float>(lanes)) % lanes;
    float px = lane_start[2 * lane], py = lane_start[2 * lane + 1];
    float heading = std::atan2(lane_vector[2 * lane + 1], lane_vector[2 * lane]);
    const float speed = uniform(rng) < 0.15f ? 0.0f : 14.0f * uniform(rng);
    const float yaw_rate = 0.2f * (uniform(rng) - 0.5f);
    const float pattern = uniform(rng);
    const int64_t first =
        a > 0 && pattern < 0.1f ? 1 + static_cast<int64_t>(uniform(rng) * steps / 2) : 0;
    const int64_t gap = a > 0 && pattern >= 0.1f && pattern < 0.2f
                            ? 2 + static_cast<int64_t>(uniform(rng) * (steps - 6))
                            : -1;
    const int64_t last = a > 0 && pattern >= 0.2f && pattern < 0.25f ? steps - 3 : total - 1;
    for (int64_t t = 0; t < total; ++t) {
      px += 0.1f * speed * std::cos(heading);
      py += 0.1f * speed * std::sin(heading);
      heading += 0.1f * yaw_rate;
      const bool observed = t >= first && t <= last && t != gap && t != gap + 1;
      pad[a][t] = !observed;
      if (observed) {
        pos[a][t][0] = px + noise(rng);
        pos[a][t][1] = py + noise(rng);
      }
    }
  }

  HivtInput scene;
  scene.positions = positions;
  scene.padding_mask = padding;
  const at::Tensor history = positions.narrow(1, 0, steps);
  const at::Tensor observed = padding.narrow(1, 0, steps).logical_not();
  scene.x = at::zeros({agents, steps, 2});
  const at::Tensor both =
      at::logical_and(observed.narrow(1, 1, steps - 1), observed.narrow(1, 0, steps - 1));
  scene.x.narrow(1, 1, steps - 1)
      .copy_((history.narrow(1, 1, steps - 1) - history.narrow(1, 0, steps - 1)) *
             both.unsqueeze(-1));
  scene.bos_mask = at::zeros({agents, steps}, at::kBool);
  scene.bos_mask.select(1, 0).copy_(observed.select(1, 0));
  scene.bos_mask.narrow(1, 1, steps - 1)
      .copy_(at::logical_and(observed.narrow(1, 1, steps - 1),
                             observed.narrow(1, 0, steps - 1).logical_not()));
  scene.rotate_angles = at::zeros({agents});
  for (int64_t a = 0; a < agents; ++a) {
    std::vector<int64_t> seen;
    for (int64_t t = steps - 1; t >= 0 && seen.size() < 2; --t) {
      if (!pad[a][t]) seen.push_back(t);
    }
    if (seen.size() == 2) {
      scene.rotate_angles[a] = std::atan2(pos[a][seen[0]][1] - pos[a][seen[1]][1],
                                          pos[a][seen[0]][0] - pos[a][seen[1]][0]);
    }
  }
  std::vector<int64_t> pairs;
  for (int64_t j = 0; j < agents; ++j) {
    for (int64_t i = 0; i < agents; ++i) {
      if (i != j) pairs.insert(pairs.end(), {j, i});
    }
  }
  scene.edge_index = at::tensor(pairs, at::kLong).view({-1, 2}).t().contiguous();
  scene.lane_vectors = at::from_blob(lane_vector.data(), {lanes, 2}).clone();
  scene.is_intersections = at::randint(0, 2, {lanes}, at::kByte);
  scene.turn_directions = at::randint(0, 3, {lanes}, at::kByte);
  scene.traffic_controls = at::randint(0, 2, {lanes}, at::kByte);
  std::vector<int64_t> lane_actor;
  std::vector<float> lane_actor_vectors;
  for (int64_t l = 0; l < lanes; ++l) {
    for (int64_t a = 0; a < agents; ++a) {
      if (pad[a][steps - 1]) continue;
      const float dx = lane_start[2 * l] - pos[a][steps - 1][0];
      const float dy = lane_start[2 * l + 1] - pos[a][steps - 1][1];
      if (std::sqrt(dx * dx + dy * dy) < options.map_radius) {
        lane_actor.insert(lane_actor.end(), {l, a});
        lane_actor_vectors.insert(lane_actor_vectors.end(), {dx, dy});
      }
    }
  }
  const int64_t num_pairs = static_cast<int64_t>(lane_actor_vectors.size() / 2);
  scene.lane_actor_index = at::tensor(lane_actor, at::kLong).view({num_pairs, 2}).t().contiguous();
  scene.lane_actor_vectors = at::from_blob(lane_actor_vectors.data(), {num_pairs, 2}).clone();
  scene.y = at::zeros({agents, options.future_steps, 2});
  return scene;
}

std::vector<HivtInput> MakeScenes(const HivtOptions& options, const SceneSpec& spec, int batch) {
  std::vector<HivtInput> scenes;
  for (int s = 0; s < batch; ++s) scenes.push_back(MakeScene(options, spec, 1000 + s));
  return scenes;
}

// The scenes as one graph, as the official model takes a batch.
HivtInput MakeBatch(const HivtOptions& options, const SceneSpec& spec, int batch) {
  return *BatchInputs(MakeScenes(options, spec, batch));
}

// An error of the first scene that failed, or OK.
absl::Status FirstError(const std::vector<absl::StatusOr<HivtOutput>>& outputs) {
  for (const absl::StatusOr<HivtOutput>& output : outputs) {
    if (!output.ok()) return output.status();
  }
  return absl::OkStatus();
}

// Matmul FLOPs (2 per multiply-add) of our forward, from the graph sizes. Element-wise work,
// softmax and LayerNorm are not counted. See docs/performance.md.
double ForwardFlops(const HivtOptions& o, int64_t agents, int64_t aa_edges, int64_t al_edges,
                    int64_t global_edges) {
  const double d = static_cast<double>(o.embed_dim);
  const double nodes = static_cast<double>(o.historical_steps * agents);
  const double n = static_cast<double>(agents);
  const double len = static_cast<double>(o.historical_steps + 1);
  const double modes = static_cast<double>(o.num_modes);
  const double horizon = static_cast<double>(o.future_steps);
  const double layer_node = 3 * d * d + d * d + d * d + 8 * d * d;  // q|hh|self, ih, out, mlp
  const double edge_embed = 4 * 2 * d + 2 * d * d + d * d;          // two branches, aggr
  double macs = 0;
  macs += nodes * (2 * d + 2 * d * d) + nodes * layer_node;          // AA nodes
  macs += static_cast<double>(aa_edges) * (edge_embed + 2 * d * d);  // AA edges, k|v
  const double full_layer = len * n * 12 * d * d + 2 * n * len * len * d;
  const double last_layer = len * n * 2 * d * d + n * 10 * d * d + 2 * n * len * d;
  macs += static_cast<double>(o.num_temporal_layers - 1) * full_layer + last_layer;
  macs += n * layer_node + static_cast<double>(al_edges) * (edge_embed + 2 * d * d);
  macs += static_cast<double>(global_edges) * edge_embed;
  macs +=
      static_cast<double>(o.num_global_layers) *
      (n * (5 * d * d + d * d + d * d + 8 * d * d) + static_cast<double>(global_edges) * 2 * d * d);
  macs += n * d * modes * d;
  const double rows = modes * n;
  macs += rows * d * 2 * d + n * d * 2 * d + rows * (d * d + d) + rows * d * 2 * d +
          rows * d * 4 * horizon;
  return 2 * macs;
}

double GemmGflops(int threads) {
  at::set_num_threads(threads);
  SetBlasThreads(threads);  // the machine's GEMM: the BLAS's own pool at full width
  c10::InferenceMode guard;
  const at::Tensor a = at::randn({1024, 1024});
  const at::Tensor b = at::randn({1024, 1024});
  at::Tensor c = at::mm(a, b);
  double best = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(600);
  while (std::chrono::steady_clock::now() < deadline) {
    const auto start = std::chrono::steady_clock::now();
    at::mm_out(c, a, b);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    best = std::max(best, 2.0 * 1024 * 1024 * 1024 / seconds * 1e-9);
  }
  return best;
}

constexpr const char* kThreadsVariable = "HIVT_BENCH_THREADS";

// OpenBLAS's thread count as the loaded library reports it; -1 when the BLAS is not OpenBLAS.
int OpenBlasThreads() {
  using GetThreads = int (*)();
  static const auto openblas_get_num_threads =
      reinterpret_cast<GetThreads>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  return openblas_get_num_threads == nullptr ? -1 : openblas_get_num_threads();
}

// The intra-op thread count from HIVT_BENCH_THREADS with OMP_NUM_THREADS and
// OPENBLAS_NUM_THREADS set to match from the process start (see the top of the file), or 0 when
// it is missing or contradicted (said on stderr). Does not return when it runs the binary again
// with the two set.
int PinThreads(char** argv) {
  const char* value = std::getenv(kThreadsVariable);
  int threads = 0;
  if (value == nullptr || !absl::SimpleAtoi(value, &threads) || threads < 1) {
    std::fprintf(stderr,
                 "model_bench: set %s=N (N >= 1 intra-op threads, the same value "
                 "official_forward.py runs with); refusing to time an unpinned forward\n",
                 kThreadsVariable);
    return 0;
  }
  const std::pair<const char*, std::string> pinned[] = {
      {"OMP_NUM_THREADS", std::to_string(threads)}, {"OPENBLAS_NUM_THREADS", "1"}};
  std::vector<std::string> missing;  // NAME=VALUE for the run again
  for (const auto& [name, wanted] : pinned) {
    const char* given = std::getenv(name);
    if (given == nullptr) {
      missing.push_back(std::string(name) + "=" + wanted);
    } else if (wanted != given) {
      std::fprintf(stderr, "model_bench: %s=%s contradicts %s=%d (which pins %s=%s); unset it\n",
                   name, given, kThreadsVariable, threads, name, wanted.c_str());
      return 0;
    }
  }
  if (!missing.empty()) {
    std::vector<char*> environment;
    for (char** variable = environ; *variable != nullptr; ++variable) {
      environment.push_back(*variable);
    }
    for (std::string& variable : missing) environment.push_back(variable.data());
    environment.push_back(nullptr);
    execve("/proc/self/exe", argv, environment.data());
    std::fprintf(stderr, "model_bench: could not run itself again: %s\n",
                 std::generic_category().message(errno).c_str());
    return 0;
  }
  return threads;
}

struct BenchContext {
  int threads = 1;           // HIVT_BENCH_THREADS
  double gemm_gflops = 0.0;  // at `threads`, measured before the forwards
};

void BM_Gemm1024(benchmark::State& state) {
  at::set_num_threads(static_cast<int>(state.range(0)));
  SetBlasThreads(static_cast<int>(state.range(0)));
  c10::InferenceMode guard;
  const at::Tensor a = at::randn({1024, 1024});
  const at::Tensor b = at::randn({1024, 1024});
  at::Tensor c = at::empty({1024, 1024});
  for (auto _ : state) {
    at::mm_out(c, a, b);
    benchmark::DoNotOptimize(c.data_ptr());
  }
  state.counters["GFLOP/s"] = benchmark::Counter(2.0 * 1024 * 1024 * 1024 * 1e-9,
                                                 benchmark::Counter::kIsIterationInvariantRate);
}

void BM_Forward(benchmark::State& state, const BenchContext& context, const ModelSpec& model_spec,
                const SceneSpec& scene_spec) {
  const int batch = static_cast<int>(state.range(0));
  const int threads = static_cast<int>(state.range(1));
  SetIntraOpThreads(threads);  // as the server runs it
  const HivtOptions& options = model_spec.options;
  absl::StatusOr<TensorDict> weights = InitialStateDict(options, /*seed=*/1);
  absl::StatusOr<std::unique_ptr<HivtModel>> model = HivtModel::Create(options, *weights);
  if (!model.ok()) {
    state.SkipWithError(model.status().ToString().c_str());
    return;
  }
  const std::vector<HivtInput> scenes = MakeScenes(options, scene_spec, batch);
  const HivtInput input = *BatchInputs(scenes);  // one graph: its edges give the FLOP count
  absl::StatusOr<HivtOutput> probe = (*model)->ForwardWithIntermediates(input);
  if (!probe.ok()) {
    state.SkipWithError(probe.status().ToString().c_str());
    return;
  }
  const auto edges = [&probe](const char* name) {
    return FindTensor(probe->intermediates, name)->size(1);
  };
  const double flops = ForwardFlops(options, input.x.size(0), edges("aa_edge_index"),
                                    edges("al_edge_index"), edges("global_edge_index"));
  if (const absl::Status warm_up = FirstError((*model)->ForwardScenes(scenes)); !warm_up.ok()) {
    state.SkipWithError(warm_up.ToString().c_str());
    return;
  }
  double seconds = 0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    std::vector<absl::StatusOr<HivtOutput>> outputs = (*model)->ForwardScenes(scenes);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    benchmark::DoNotOptimize(outputs);
  }
  const double gflops = flops * static_cast<double>(state.iterations()) / seconds * 1e-9;
  const double gemm = context.gemm_gflops;
  state.counters["scenes/s"] =
      benchmark::Counter(batch, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["GFLOP/scene"] = flops / batch * 1e-9;
  state.counters["GFLOP/s"] = gflops;
  state.counters["gemm_GFLOP/s"] = gemm;
  state.counters["of_gemm"] = gflops / gemm;
  state.counters["aa_edges/scene"] = static_cast<double>(edges("aa_edge_index")) / batch;
  state.counters["al_edges/scene"] = static_cast<double>(edges("al_edge_index")) / batch;
  state.counters["intra_op_threads"] = at::get_num_threads();
  state.counters["blas_threads"] = OpenBlasThreads();
}

// Every shared object whose path mentions blas, as mapped into this process.
void PrintBlasLibraries() {
  std::ifstream maps("/proc/self/maps");
  std::set<std::string> libraries;
  std::string line;
  while (std::getline(maps, line)) {
    const size_t slash = line.find('/');
    if (slash == std::string::npos) continue;
    const std::string path = line.substr(slash);
    if (path.find("blas") != std::string::npos) libraries.insert(path);
  }
  for (const std::string& path : libraries) {
    std::error_code error;
    const std::filesystem::path real = std::filesystem::canonical(path, error);
    std::printf("BLAS library loaded: %s%s\n", path.c_str(),
                error || real == path ? "" : (" -> " + real.string()).c_str());
  }
  if (libraries.empty()) std::printf("BLAS library loaded: none found in /proc/self/maps\n");
}

// Writes the batched inputs of every model at batch 1, 8 and 32 for the small scenes.
int DumpScenes(const std::filesystem::path& dir) {
  std::filesystem::create_directories(dir);
  for (const ModelSpec& model : Models()) {
    for (int batch : {1, 8, 32}) {
      const HivtInput input = MakeBatch(model.options, kScenes[0], batch);
      c10::impl::GenericDict dict(c10::StringType::get(), c10::TensorType::get());
      const std::pair<const char*, const at::Tensor*> fields[] = {
          {"x", &input.x},
          {"positions", &input.positions},
          {"edge_index", &input.edge_index},
          {"y", &input.y},
          {"padding_mask", &input.padding_mask},
          {"bos_mask", &input.bos_mask},
          {"rotate_angles", &input.rotate_angles},
          {"lane_vectors", &input.lane_vectors},
          {"is_intersections", &input.is_intersections},
          {"turn_directions", &input.turn_directions},
          {"traffic_controls", &input.traffic_controls},
          {"lane_actor_index", &input.lane_actor_index},
          {"lane_actor_vectors", &input.lane_actor_vectors},
          {"ptr", &input.ptr}};
      for (const auto& [name, tensor] : fields) dict.insert(name, *tensor);
      const std::vector<char> bytes = torch::pickle_save(dict);
      const std::filesystem::path path = dir / (std::string(model.name) + "_" + kScenes[0].name +
                                                "_b" + std::to_string(batch) + ".pt");
      std::ofstream(path, std::ios::binary)
          .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      std::printf("wrote %s\n", path.c_str());
    }
  }
  return 0;
}

// Self time (own time minus the operators it calls) and call count per operator over `forwards`
// forwards, from libtorch's profiler: where the time goes when no single kernel dominates. The
// profiler adds about a microsecond per call, so counts matter as much as the times.
int PrintOpProfile(const std::string& spec) {
  const std::vector<std::string> parts = absl::StrSplit(spec, '/');
  int batch = 0;
  int threads = 0;
  if (parts.size() != 4 || !absl::SimpleAtoi(parts[2], &batch) ||
      !absl::SimpleAtoi(parts[3], &threads) || batch < 1 || threads < 1) {
    std::fprintf(stderr, "--profile wants MODEL/SCENE/BATCH/THREADS, got '%s'\n", spec.c_str());
    return 2;
  }
  const std::vector<ModelSpec> models = Models();
  const auto model_spec = std::find_if(models.begin(), models.end(),
                                       [&](const ModelSpec& m) { return m.name == parts[0]; });
  const auto scene_spec = std::find_if(std::begin(kScenes), std::end(kScenes),
                                       [&](const SceneSpec& s) { return s.name == parts[1]; });
  if (model_spec == models.end() || scene_spec == std::end(kScenes)) {
    std::fprintf(stderr, "--profile: unknown model or scene in '%s'\n", spec.c_str());
    return 2;
  }
  SetIntraOpThreads(threads);
  absl::StatusOr<TensorDict> weights = InitialStateDict(model_spec->options, /*seed=*/1);
  absl::StatusOr<std::unique_ptr<HivtModel>> model =
      HivtModel::Create(model_spec->options, *weights);
  if (!model.ok()) {
    std::fprintf(stderr, "%s\n", model.status().ToString().c_str());
    return 1;
  }
  const std::vector<HivtInput> scenes = MakeScenes(model_spec->options, *scene_spec, batch);
  for (int i = 0; i < 3; ++i) (void)(*model)->ForwardScenes(scenes);  // warm-up

  namespace profiler = torch::autograd::profiler;
  constexpr int kForwards = 20;
  profiler::enableProfilerLegacy(torch::profiler::impl::ProfilerConfig(
      torch::profiler::impl::ProfilerState::CPU, /*report_input_shapes=*/false,
      /*profile_memory=*/false));
  const auto start = std::chrono::steady_clock::now();
  for (int i = 0; i < kForwards; ++i) (void)(*model)->ForwardScenes(scenes);
  const double wall_us =
      std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - start).count();
  const profiler::thread_event_lists events = profiler::disableProfilerLegacy();

  struct OpTotal {
    int64_t calls = 0;
    double self_us = 0;
  };
  std::map<std::string, OpTotal> totals;
  double top_level_us = 0;
  for (const std::vector<profiler::LegacyEvent>& thread_events : events) {
    struct Open {
      const profiler::LegacyEvent* push;
      double children_us;
    };
    std::vector<Open> stack;
    for (const profiler::LegacyEvent& event : thread_events) {
      if (event.kindStr() == "push") {
        stack.push_back({&event, 0.0});
      } else if (event.kindStr() == "pop" && !stack.empty()) {
        const Open open = stack.back();
        stack.pop_back();
        const double elapsed = open.push->cpuElapsedUs(event);
        OpTotal& total = totals[open.push->name()];
        ++total.calls;
        total.self_us += elapsed - open.children_us;
        if (stack.empty()) {
          top_level_us += elapsed;
        } else {
          stack.back().children_us += elapsed;
        }
      }
    }
  }
  std::vector<std::pair<std::string, OpTotal>> rows(totals.begin(), totals.end());
  std::sort(rows.begin(), rows.end(),
            [](const auto& a, const auto& b) { return a.second.self_us > b.second.self_us; });
  int64_t calls = 0;
  for (const auto& row : rows) calls += row.second.calls;
  std::printf(
      "%s: %.2f ms per forward under the profiler, %.2f ms inside operators, %.0f "
      "operator calls\n",
      spec.c_str(), wall_us / kForwards * 1e-3, top_level_us / kForwards * 1e-3,
      static_cast<double>(calls) / kForwards);
  std::printf("%-40s %10s %12s %8s\n", "operator", "calls", "self ms", "share");
  for (size_t i = 0; i < rows.size() && i < 40; ++i) {
    const OpTotal& total = rows[i].second;
    std::printf("%-40s %10.1f %12.3f %7.1f%%\n", rows[i].first.c_str(),
                static_cast<double>(total.calls) / kForwards, total.self_us / kForwards * 1e-3,
                100.0 * total.self_us / top_level_us);
  }
  return 0;
}

}  // namespace
}  // namespace hivt::model

int main(int argc, char** argv) {
  using hivt::model::BenchContext;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--dump_scenes=", 14) == 0) {
      return hivt::model::DumpScenes(argv[i] + 14);  // inputs only: nothing is timed
    }
  }
  BenchContext context;
  context.threads = hivt::model::PinThreads(argv);
  if (context.threads == 0) return 2;
  hivt::model::ConfigureRuntime(context.threads);
  std::vector<char*> args;
  for (int i = 0; i < argc; ++i) {
    if (std::strncmp(argv[i], "--profile=", 10) == 0) {
      return hivt::model::PrintOpProfile(argv[i] + 10);
    }
    args.push_back(argv[i]);
  }
  int bench_argc = static_cast<int>(args.size());
  benchmark::Initialize(&bench_argc, args.data());
  if (benchmark::ReportUnrecognizedArguments(bench_argc, args.data())) return 1;

  context.gemm_gflops = hivt::model::GemmGflops(context.threads);
  hivt::model::PrintBlasLibraries();
  std::printf(
      "threads pinned: %s=%d -> at::set_num_threads %d, OMP_NUM_THREADS=%s, "
      "OPENBLAS_NUM_THREADS=%s (forward rows: intra_op_threads, blas_threads)\n",
      hivt::model::kThreadsVariable, context.threads, context.threads,
      std::getenv("OMP_NUM_THREADS"), std::getenv("OPENBLAS_NUM_THREADS"));
  std::printf("libtorch %s; GEMM 1024x1024: %.1f GFLOP/s (%d threads, OpenBLAS at full width)\n",
              TORCH_VERSION, context.gemm_gflops, context.threads);

  benchmark::RegisterBenchmark("Gemm1024", hivt::model::BM_Gemm1024)
      ->ArgName("threads")
      ->Arg(context.threads)
      ->Unit(benchmark::kMillisecond)
      ->UseRealTime();
  for (const auto& model : hivt::model::Models()) {
    for (const auto& scene : hivt::model::kScenes) {
      const std::string name = std::string("Forward/") + model.name + "/" + scene.name;
      benchmark::RegisterBenchmark(name.c_str(), hivt::model::BM_Forward, std::cref(context), model,
                                   scene)
          ->ArgNames({"batch", "threads"})
          ->ArgsProduct({{1, 8, 32}, {context.threads}})
          ->Unit(benchmark::kMillisecond)
          ->UseRealTime();
    }
  }
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
