// Faults on the real hivt-server: a replica SIGKILLed under load and restarted on the same port
// (every call is answered or fails retriably, none hangs), and an OSM file replaced while the
// server answers from it (every forecast comes from one whole version of the file).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <absl/strings/str_cat.h>
#include <absl/time/clock.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include "common/mutex.h"
#include "common/paths.h"
#include "hivt/v1/prediction_service.grpc.pb.h"
#include "scene/scenario_csv.h"
#include "scene_request.h"
#include "support/server_process.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using testing::ServerProcess;

v1::PredictRequest SceneRequest(const fs::path& dir, v1::MapSource source) {
  absl::StatusOr<scene::ScenarioFile> scenario = scene::ReadScenarioCsv(dir / "scenario.csv");
  EXPECT_TRUE(scenario.ok()) << scenario.status();
  client::SceneRequestOptions options;
  options.map_source = source;
  absl::StatusOr<v1::Scene> scene = client::SceneFromScenario(*scenario, options);
  EXPECT_TRUE(scene.ok()) << scene.status();
  v1::PredictRequest request;
  if (scene.ok()) *request.add_scenes() = *scene;
  return request;
}

// Outcomes of calls made by several threads, and a way to wait for a number of successes.
class Outcomes {
 public:
  void Add(grpc::StatusCode code, absl::Duration took) {
    hivt::MutexLock lock(&mu_);
    ++by_code_[code];
    longest_ = std::max(longest_, took);
  }
  int Count(grpc::StatusCode code) {
    hivt::MutexLock lock(&mu_);
    return by_code_[code];
  }
  // Waits until `n` more calls than now have succeeded; false after `timeout`.
  bool AwaitMoreOk(int n, absl::Duration timeout) {
    hivt::MutexLock lock(&mu_);
    const int target = by_code_[grpc::StatusCode::OK] + n;
    // Await runs the predicate under mu_, where clang's analysis cannot follow it.
    auto reached = [&]() ABSL_NO_THREAD_SAFETY_ANALYSIS {
      return by_code_[grpc::StatusCode::OK] >= target;
    };
    return mu_.AwaitWithDeadline(reached, absl::Now() + timeout);
  }
  std::map<grpc::StatusCode, int> ByCode() {
    hivt::MutexLock lock(&mu_);
    return by_code_;
  }
  absl::Duration Longest() {
    hivt::MutexLock lock(&mu_);
    return longest_;
  }

 private:
  hivt::Mutex mu_;
  std::map<grpc::StatusCode, int> by_code_ ABSL_GUARDED_BY(mu_);
  absl::Duration longest_ ABSL_GUARDED_BY(mu_) = absl::ZeroDuration();
};

TEST(FaultTest, ASigkilledServerRestartedOnItsPortLeavesNoCallHanging) {
  absl::StatusOr<std::unique_ptr<ServerProcess>> first =
      ServerProcess::Start({"--predictor", "constant_velocity"});
  ASSERT_TRUE(first.ok()) << first.status();
  const std::string address = (*first)->grpc_address();
  const v1::PredictRequest request = SceneRequest(
      SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151", v1::MAP_SOURCE_NONE);
  constexpr auto kDeadline = std::chrono::seconds(5);
  Outcomes outcomes;
  std::atomic<bool> stop{false};
  std::vector<std::thread> callers;
  for (int c = 0; c < 4; ++c) {
    callers.emplace_back([&] {
      auto stub = v1::PredictionService::NewStub(
          grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
      while (!stop.load()) {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + kDeadline);
        v1::PredictResponse response;
        const absl::Time sent = absl::Now();
        const grpc::Status status = stub->Predict(&context, request, &response);
        outcomes.Add(status.error_code(), absl::Now() - sent);
      }
    });
  }
  ASSERT_TRUE(outcomes.AwaitMoreOk(20, absl::Seconds(60)));
  EXPECT_EQ((*first)->SignalAndWait(SIGKILL), 128 + SIGKILL);
  absl::StatusOr<std::unique_ptr<ServerProcess>> second =
      ServerProcess::Start({"--listen", address, "--predictor", "constant_velocity"});
  ASSERT_TRUE(second.ok()) << second.status();
  // The callers' channels reconnect on their own (gRPC's backoff) and are answered again.
  EXPECT_TRUE(outcomes.AwaitMoreOk(20, absl::Seconds(60)));
  stop = true;
  for (std::thread& caller : callers) caller.join();

  const std::map<grpc::StatusCode, int> by_code = outcomes.ByCode();
  for (const auto& [code, count] : by_code) {
    EXPECT_TRUE(code == grpc::StatusCode::OK || code == grpc::StatusCode::UNAVAILABLE)
        << count << " calls ended with code " << code << " (not retriable)";
  }
  EXPECT_GT(outcomes.Count(grpc::StatusCode::UNAVAILABLE), 0) << "the kill went unnoticed";
  EXPECT_LT(outcomes.Longest(), absl::Seconds(5)) << "a call waited for its deadline";
}

// Two complete OSM files of the same Pittsburgh area: the OpenStreetMap road graph and the
// stand-in derived from the HD map (data/osm/README.md).
const fs::path kOsmA = SourceDir() / "data/osm/pit_bloomfield.navmap.osm";
const fs::path kOsmB = SourceDir() / "data/osm/3bffdcff-c3a7-38b6-a0f2-64196d130958.derived.osm";
const fs::path kPittsburghScene =
    SourceDir() / "data/scenes/3bffdcff-c3a7-38b6-a0f2-64196d130958_s000";

// Puts `source`'s bytes at `target` by rename, as an operator's deploy should
// (the test below also rewrites the file in place, in two halves, as a careless copy would).
void Replace(const fs::path& source, const fs::path& target) {
  const fs::path staged = target.string() + ".staged";
  fs::copy_file(source, staged, fs::copy_options::overwrite_existing);
  fs::rename(staged, target);
}

double MaxDifference(const v1::SceneForecast& a, const v1::SceneForecast& b) {
  double worst = a.agents_size() == b.agents_size() ? 0.0 : INFINITY;
  for (int i = 0; i < std::min(a.agents_size(), b.agents_size()); ++i) {
    for (int m = 0; m < std::min(a.agents(i).trajectories_size(), b.agents(i).trajectories_size());
         ++m) {
      const auto& pa = a.agents(i).trajectories(m).points();
      const auto& pb = b.agents(i).trajectories(m).points();
      for (int k = 0; k < std::min(pa.size(), pb.size()); ++k) {
        worst = std::max({worst, std::abs(pa[k].x() - pb[k].x()), std::abs(pa[k].y() - pb[k].y())});
      }
    }
  }
  return worst;
}

// The bundled models (the config names none) on a Pittsburgh scene whose OSM file is replaced.
TEST(FaultTest, AnOsmFileReplacedWhileServingNeverGivesAHalfLoadedMap) {
  const fs::path dir = fs::path(::testing::TempDir()) / absl::StrCat("hivt_fault_osm_", getpid());
  fs::create_directories(dir);
  const fs::path live = dir / "pit.osm";
  fs::copy_file(kOsmA, live, fs::copy_options::overwrite_existing);
  const fs::path config = dir / "server.yaml";
  std::ofstream(config) << "predictor:\n  kind: hivt\n"
                           "maps:\n  osm:\n    regions:\n      PIT: \""
                        << live.string() << "\"\n    reload_on_change: true\n";
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start({"--config", config.string()});
  ASSERT_TRUE(server.ok()) << server.status();
  auto stub = v1::PredictionService::NewStub(
      grpc::CreateChannel((*server)->grpc_address(), grpc::InsecureChannelCredentials()));
  const v1::PredictRequest request = SceneRequest(kPittsburghScene, v1::MAP_SOURCE_OSM);
  auto predict = [&]() -> v1::SceneForecast {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(120));
    v1::PredictResponse response;
    const grpc::Status status = stub->Predict(&context, request, &response);
    EXPECT_TRUE(status.ok()) << status.error_message();
    return status.ok() ? response.scenes(0) : v1::SceneForecast();
  };
  // The forecast of each whole file, keyed by the checksum its version names.
  auto checksum_of = [](const v1::SceneForecast& forecast) {
    const size_t at = forecast.map_version().find("sha256:");
    return at == std::string::npos ? std::string() : forecast.map_version().substr(at);
  };
  std::map<std::string, v1::SceneForecast> reference;
  const v1::SceneForecast a = predict();
  ASSERT_EQ(a.map_source_used(), v1::MAP_SOURCE_OSM) << a.fallback_reason();
  reference[checksum_of(a)] = a;
  Replace(kOsmB, live);
  const absl::Time give_up = absl::Now() + absl::Seconds(120);
  v1::SceneForecast b;
  do {
    b = predict();  // the reload runs off the request path; the old version answers meanwhile
  } while (checksum_of(b) == checksum_of(a) && absl::Now() < give_up);
  ASSERT_NE(checksum_of(b), checksum_of(a)) << "the replaced file was never reloaded";
  ASSERT_EQ(b.map_source_used(), v1::MAP_SOURCE_OSM) << b.fallback_reason();
  reference[checksum_of(b)] = b;
  ASSERT_GT(MaxDifference(a, b), 1e-3) << "the two maps must give different forecasts";

  // Swap back and forth, by rename and once in place in two halves, forecasting throughout.
  for (int round = 0; round < 4; ++round) {
    const fs::path& next = round % 2 == 0 ? kOsmA : kOsmB;
    if (round == 2) {
      std::ifstream in(next, std::ios::binary);
      const std::string bytes((std::istreambuf_iterator<char>(in)),
                              std::istreambuf_iterator<char>());
      {
        std::ofstream out(live, std::ios::binary | std::ios::trunc);
        out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
      }
      const v1::SceneForecast during = predict();  // sees the half-written file's change
      EXPECT_EQ(during.map_source_used(), v1::MAP_SOURCE_OSM) << during.fallback_reason();
      std::ofstream(live, std::ios::binary | std::ios::trunc)
          .write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    } else {
      Replace(next, live);
    }
    for (int i = 0; i < 2; ++i) {
      const v1::SceneForecast forecast = predict();
      ASSERT_EQ(forecast.map_source_used(), v1::MAP_SOURCE_OSM) << forecast.fallback_reason();
      const auto whole = reference.find(checksum_of(forecast));
      ASSERT_NE(whole, reference.end()) << "a version of no whole file: " << forecast.map_version();
      EXPECT_LT(MaxDifference(forecast, whole->second), 1e-3) << forecast.map_version();
    }
  }
}

}  // namespace
}  // namespace hivt
