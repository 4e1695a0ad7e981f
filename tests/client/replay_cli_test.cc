// hivt-client replay end to end: the real hivt-server with the bundled deploy/server.yaml on free
// loopback ports, a bundled AV2 scene replayed as a planner session and as Predict calls. Counts
// only, no timing: a session frame is either answered or counted as skipped by a later answer
// (docs/api.md 5.2), a unary frame always gets its one status.
#include <memory>
#include <string>
#include <utility>

#include <absl/strings/str_cat.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "common/paths.h"
#include "support/binary_test.h"
#include "support/server_process.h"

namespace hivt {
namespace {

class ReplayCliTest : public testing::BinaryTest {
 protected:
  ReplayCliTest() : BinaryTest(HIVT_CLIENT_BINARY, "hivt_client_replay") {}

  static std::string SceneArgs() {
    return absl::StrCat(
        "--scene '",
        (SourceDir() / "data/scenes/0a1e6f0a-1817-4a98-b02e-db8c9327d151/scenario.csv").string(),
        "'");
  }

  // Runs replay against `target` with `args`; the parsed JSON report, or null when stdout is not
  // JSON.
  nlohmann::json Replay(const std::string& target, const std::string& args, int* exit_code) {
    *exit_code = Run(absl::StrCat("replay --target ", target, " ", SceneArgs(), " ", args));
    return nlohmann::json::parse(Stdout(), nullptr, /*allow_exceptions=*/false);
  }
};

class ReplayAgainstServerTest : public ReplayCliTest {
 protected:
  void SetUp() override {
    ReplayCliTest::SetUp();
    absl::StatusOr<std::unique_ptr<testing::ServerProcess>> server =
        testing::ServerProcess::Start({"--config", (SourceDir() / "deploy/server.yaml").string()});
    ASSERT_TRUE(server.ok()) << server.status();
    server_ = *std::move(server);
  }

  std::unique_ptr<testing::ServerProcess> server_;
};

TEST_F(ReplayAgainstServerTest, ASessionAnswersOrSkipsEveryFrameItWasSent) {
  int exit_code = -1;
  const nlohmann::json report =
      Replay(server_->grpc_address(), "--frames 20 --rate 20 --json", &exit_code);
  ASSERT_EQ(exit_code, 0) << Stderr();
  ASSERT_TRUE(report.is_object()) << Stdout();
  EXPECT_EQ(report["mode"], "session");
  EXPECT_EQ(report["connection_errors"], 0);
  EXPECT_EQ(report["streams"], 1);
  const nlohmann::json& frames = report["frames"];
  EXPECT_EQ(frames["sent"], 20);
  EXPECT_EQ(frames["answered"].get<int>() + frames["skipped"].get<int>(), 20) << frames;
  EXPECT_EQ(frames["unanswered"], 0);
  EXPECT_GE(frames["answered"].get<int>(), 1);
  EXPECT_EQ(report["hd_maps_sent"]["inline"], 1);  // once, in the open
  EXPECT_EQ(report["hd_maps_sent"]["by_content_id"], 0);
}

TEST_F(ReplayAgainstServerTest, UnaryCallsAnswerEveryFrameItWasSent) {
  int exit_code = -1;
  const nlohmann::json report =
      Replay(server_->grpc_address(), "--frames 20 --rate 20 --json --unary", &exit_code);
  ASSERT_EQ(exit_code, 0) << Stderr();
  ASSERT_TRUE(report.is_object()) << Stdout();
  EXPECT_EQ(report["mode"], "unary");
  EXPECT_EQ(report["connection_errors"], 0);
  EXPECT_EQ(report["frames"]["sent"], 20);
  EXPECT_EQ(report["frames"]["answered"], 20);
  EXPECT_EQ(report["frames"]["skipped"], 0);
  // Inline until an answer names the map's content id (how soon depends on timing), by id after.
  const nlohmann::json& maps = report["hd_maps_sent"];
  EXPECT_GE(maps["inline"].get<int>(), 1);
  EXPECT_EQ(maps["inline"].get<int>() + maps["by_content_id"].get<int>(),
            20 + maps["resent_after_not_found"].get<int>())
      << maps;
}

TEST_F(ReplayAgainstServerTest, FramesLoopTheScenesWithANewSessionPerPass) {
  int exit_code = -1;
  const nlohmann::json report =
      Replay(server_->grpc_address(), "--frames 65 --rate 200 --sessions 2 --json", &exit_code);
  ASSERT_EQ(exit_code, 0) << Stderr();
  ASSERT_TRUE(report.is_object()) << Stdout();
  EXPECT_EQ(report["streams"], 4);  // 60 + 5 frames per session
  EXPECT_EQ(report["frames"]["sent"], 130);
  EXPECT_EQ(report["frames"]["unanswered"], 0);
}

TEST_F(ReplayCliTest, ANonListeningServerIsAConnectionErrorAndExitsOne) {
  int exit_code = -1;
  const nlohmann::json report = Replay("127.0.0.1:1", "--frames 5 --rate 50 --json", &exit_code);
  EXPECT_EQ(exit_code, 1);
  ASSERT_TRUE(report.is_object()) << Stdout();
  EXPECT_GE(report["connection_errors"].get<int>(), 1);
  EXPECT_NE(Stderr().find("connection error"), std::string::npos) << Stderr();
}

}  // namespace
}  // namespace hivt
