// Soak: the real hivt-server under mixed load (valid requests with and without an inline HD map,
// invalid, cancelled and expired ones) for HIVT_SOAK_SECONDS (default 600), sampling the
// server's resident memory and open file descriptors every 5 s. Every call must end with the
// status its kind calls for, and after the warm-up neither RSS nor descriptors may keep growing.
// HIVT_SOAK_CSV names a file for the samples (docs/reliability.md plots them).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <string>
#include <thread>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "common/mutex.h"
#include "common/paths.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene/scene_dir.h"
#include "scene_request.h"
#include "support/server_process.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;

struct Sample {
  double at_s;
  int64_t rss_kib;
  int open_fds;
  int64_t calls;
};

int64_t ResidentKib(pid_t pid) {
  std::ifstream status(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atoll(line.c_str() + 6);
  }
  return -1;
}

int OpenFds(pid_t pid) {
  int count = 0;
  for (const auto& entry : fs::directory_iterator(absl::StrCat("/proc/", pid, "/fd"))) {
    (void)entry;
    ++count;
  }
  return count;
}

enum class Kind { kValid, kValidInlineMap, kInvalid, kCancelled, kExpired };
constexpr int kKinds = 5;

v1::PredictRequest Request(Kind kind) {
  const fs::path dir = SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151";
  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(dir / "scenario.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  client::SceneRequestOptions options;
  options.map_source = v1::MAP_SOURCE_NONE;
  if (kind == Kind::kValidInlineMap) {
    options.map_source = v1::MAP_SOURCE_HD;
    options.map_json = scene::FindHdMapFile(dir).value();
  }
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
  EXPECT_TRUE(scene.ok()) << scene.status();
  v1::PredictRequest request;
  *request.add_scenes() = *scene;
  if (kind == Kind::kInvalid) {  // a valid state with a NaN position
    v1::Agent* agent = request.mutable_scenes(0)->mutable_agents(0);
    v1::AgentState* now = agent->mutable_states(agent->states_size() - 1);
    now->set_valid(true);
    now->set_x(std::numeric_limits<double>::quiet_NaN());
  }
  return request;
}

bool Acceptable(Kind kind, grpc::StatusCode code) {
  switch (kind) {
    case Kind::kValid:
    case Kind::kValidInlineMap:
      return code == grpc::StatusCode::OK;
    case Kind::kInvalid:
      return code == grpc::StatusCode::INVALID_ARGUMENT;
    case Kind::kCancelled:  // the cancel may come after the answer
      return code == grpc::StatusCode::CANCELLED || code == grpc::StatusCode::OK;
    case Kind::kExpired:  // a 2 ms deadline may still be met
      return code == grpc::StatusCode::DEADLINE_EXCEEDED || code == grpc::StatusCode::OK;
  }
  return false;
}

TEST(SoakTest, MixedLoadKeepsMemoryAndDescriptorsFlatAndEveryStatusRight) {
  const char* seconds_env = std::getenv("HIVT_SOAK_SECONDS");
  const double seconds = seconds_env != nullptr ? std::atof(seconds_env) : 600.0;
  ASSERT_GT(seconds, 10.0) << "HIVT_SOAK_SECONDS too short to judge growth";
  // Under AddressSanitizer freed memory waits in a quarantine (256 MiB by default) that fills
  // for minutes and would read as growth: the server gets a small one.
  const char* asan = std::getenv("ASAN_OPTIONS");
  setenv("ASAN_OPTIONS", absl::StrCat(asan != nullptr ? asan : "", ":quarantine_size_mb=8").c_str(),
         1);
  absl::StatusOr<std::unique_ptr<testing::ServerProcess>> server =
      testing::ServerProcess::Start({"--predictor", "constant_velocity"});
  ASSERT_TRUE(server.ok()) << server.status();
  const pid_t pid = (*server)->pid();
  std::vector<v1::PredictRequest> requests;
  for (int k = 0; k < kKinds; ++k) requests.push_back(Request(static_cast<Kind>(k)));

  std::atomic<bool> stop{false};
  std::atomic<int64_t> calls{0};
  hivt::Mutex mu;
  std::map<std::pair<int, int>, int64_t> wrong;  // (kind, code) -> count
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&, c] {
      auto stub = v1::PredictionService::NewStub(
          grpc::CreateChannel((*server)->grpc_address(), grpc::InsecureChannelCredentials()));
      for (int64_t n = c; !stop.load(); n += 4) {
        const Kind kind = static_cast<Kind>(n % kKinds);
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() +
                             (kind == Kind::kExpired ? std::chrono::milliseconds(2)
                                                     : std::chrono::milliseconds(30000)));
        v1::PredictResponse response;
        grpc::Status status;
        if (kind == Kind::kCancelled) {
          hivt::Notification done;
          stub->async()->Predict(&context, &requests[static_cast<int>(kind)], &response,
                                 [&](grpc::Status s) {
                                   status = std::move(s);
                                   done.Notify();
                                 });
          context.TryCancel();
          done.WaitForNotification();
        } else {
          status = stub->Predict(&context, requests[static_cast<int>(kind)], &response);
        }
        ++calls;
        if (!Acceptable(kind, status.error_code())) {
          hivt::MutexLock lock(&mu);
          ++wrong[{static_cast<int>(kind), static_cast<int>(status.error_code())}];
        }
      }
    });
  }

  std::vector<Sample> samples;
  const absl::Time start = absl::Now();
  const absl::Time end = start + absl::Seconds(seconds);
  hivt::Notification never;  // a timer: waits time out, nothing notifies
  for (absl::Time next = start; next <= end; next += absl::Seconds(5)) {
    never.WaitForNotificationWithTimeout(next - absl::Now());
    samples.push_back(
        {absl::ToDoubleSeconds(absl::Now() - start), ResidentKib(pid), OpenFds(pid), calls.load()});
  }
  stop = true;
  for (std::thread& caller : callers) caller.join();

  if (const char* csv = std::getenv("HIVT_SOAK_CSV")) {
    std::ofstream out(csv);
    out << "seconds,rss_kib,open_fds,calls\n";
    for (const Sample& s : samples) {
      out << s.at_s << "," << s.rss_kib << "," << s.open_fds << "," << s.calls << "\n";
    }
  }
  for (const auto& [kind_code, count] : wrong) {
    ADD_FAILURE() << count << " calls of kind " << kind_code.first << " ended with code "
                  << kind_code.second;
  }
  // Growth is judged after a warm-up of a quarter of the run (allocator pools, HD map cache,
  // gRPC's per-connection buffers settle): the later peak may exceed the warm value by 32 MiB.
  const size_t warm = samples.size() / 4;
  ASSERT_GT(samples.size(), warm + 2);
  int64_t rss_peak_later = 0;
  int fds_min = std::numeric_limits<int>::max();
  int fds_max = 0;
  for (size_t i = warm; i < samples.size(); ++i) {
    rss_peak_later = std::max(rss_peak_later, samples[i].rss_kib);
    fds_min = std::min(fds_min, samples[i].open_fds);
    fds_max = std::max(fds_max, samples[i].open_fds);
  }
  std::printf("soak: %.0f s, %lld calls, RSS %lld KiB after warm-up, peak %lld KiB, fds %d-%d\n",
              seconds, static_cast<long long>(calls.load()),
              static_cast<long long>(samples[warm].rss_kib), static_cast<long long>(rss_peak_later),
              fds_min, fds_max);
  EXPECT_LE(rss_peak_later, samples[warm].rss_kib + 32 * 1024);
  EXPECT_LE(fds_max - fds_min, 8);
  EXPECT_GT(calls.load(), 100);
}

}  // namespace
}  // namespace hivt
