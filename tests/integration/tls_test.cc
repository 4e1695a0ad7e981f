// TLS and mutual TLS on the real hivt-server binary, with throwaway certificates made by the
// openssl command line at test time: a test CA, a server certificate for localhost / 127.0.0.1,
// a client certificate from the same CA, and a second, untrusted CA with a client certificate.
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>

#include <absl/strings/str_cat.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include "channel.h"
#include "grpc/health/v1/health.grpc.pb.h"
#include "support/server_process.h"

namespace hivt {
namespace {

namespace fs = std::filesystem;
using testing::ServerProcess;

// Runs a shell command line; true when it exits 0.
bool Shell(const std::string& command) { return std::system(command.c_str()) == 0; }

class Certificates {
 public:
  // Writes every file into `dir`; false when openssl is missing or fails.
  static bool Make(const fs::path& dir) {
    fs::create_directories(dir);
    const std::string d = dir.string();
    const std::string key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes";
    std::ofstream(dir / "server.ext") << "subjectAltName=DNS:localhost,IP:127.0.0.1\n";
    auto ca = [&](const std::string& name) {
      return absl::StrCat("openssl req -x509 ", key, " -days 2 -subj /CN=", name, " -keyout ", d,
                          "/", name, ".key -out ", d, "/", name, ".pem");
    };
    auto signed_by = [&](const std::string& name, const std::string& issuer,
                         const std::string& extensions) {
      return absl::StrCat("openssl req -new ", key, " -subj /CN=", name, " -keyout ", d, "/", name,
                          ".key -out ", d, "/", name, ".csr && openssl x509 -req -days 2 -in ", d,
                          "/", name, ".csr -CA ", d, "/", issuer, ".pem -CAkey ", d, "/", issuer,
                          ".key -CAcreateserial -out ", d, "/", name, ".pem", extensions);
    };
    const std::string quiet = " >/dev/null 2>&1";
    return Shell(ca("test-ca") + quiet) && Shell(ca("other-ca") + quiet) &&
           Shell(signed_by("localhost", "test-ca", " -extfile " + d + "/server.ext") + quiet) &&
           Shell(signed_by("client", "test-ca", "") + quiet) &&
           Shell(signed_by("intruder", "other-ca", "") + quiet);
  }
};

class TlsTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    // One directory per process: ctest runs each test in a process of its own, side by side.
    dir_ = new fs::path(fs::path(::testing::TempDir()) / absl::StrCat("hivt_tls_test_", getpid()));
    made_ = Certificates::Make(*dir_);
  }
  static void TearDownTestSuite() {
    std::error_code ignored;
    fs::remove_all(*dir_, ignored);
    delete dir_;
  }

  void SetUp() override {
    if (!made_) GTEST_SKIP() << "could not make test certificates (is openssl installed?)";
  }

  static std::string File(const std::string& name) { return (*dir_ / name).string(); }

  // Starts the server with server.tls set to `mode` and the test CA's server certificate.
  std::unique_ptr<ServerProcess> StartServer(const std::string& mode) {
    const fs::path config = *dir_ / absl::StrCat("server_", mode, ".yaml");
    std::ofstream(config) << "server:\n  tls:\n    mode: " << mode << "\n    cert_file: \""
                          << File("localhost.pem") << "\"\n    key_file: \""
                          << File("localhost.key") << "\"\n"
                          << (mode == "mtls" ? absl::StrCat("    client_ca_file: \"",
                                                            File("test-ca.pem"), "\"\n")
                                             : std::string());
    absl::StatusOr<std::unique_ptr<ServerProcess>> server =
        ServerProcess::Start({"--config", config.string(), "--predictor", "constant_velocity"});
    EXPECT_TRUE(server.ok()) << server.status();
    return server.ok() ? *std::move(server) : nullptr;
  }

  // A health check through a channel made exactly as hivt-client makes it.
  static grpc::Status Check(const std::string& address, const client::ChannelSecurity& security) {
    absl::StatusOr<std::shared_ptr<grpc::Channel>> channel =
        client::MakeChannel(address, security, grpc::ChannelArguments());
    if (!channel.ok()) return grpc::Status(grpc::StatusCode::INTERNAL, channel.status().ToString());
    auto stub = grpc::health::v1::Health::NewStub(*channel);
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(10));
    grpc::health::v1::HealthCheckRequest request;
    grpc::health::v1::HealthCheckResponse response;
    grpc::Status status = stub->Check(&context, request, &response);
    if (status.ok() && response.status() != grpc::health::v1::HealthCheckResponse::SERVING) {
      return grpc::Status(grpc::StatusCode::UNKNOWN, "not SERVING");
    }
    return status;
  }

  static client::ChannelSecurity TrustingTestCa() {
    client::ChannelSecurity security;
    security.ca_file = File("test-ca.pem");
    return security;
  }

  static client::ChannelSecurity WithClientCertificate(const std::string& name) {
    client::ChannelSecurity security = TrustingTestCa();
    security.cert_file = File(name + ".pem");
    security.key_file = File(name + ".key");
    return security;
  }

  static fs::path* dir_;
  static bool made_;
};

fs::path* TlsTest::dir_ = nullptr;
bool TlsTest::made_ = false;

TEST_F(TlsTest, TlsServerAnswersAClientThatTrustsItsCa) {
  std::unique_ptr<ServerProcess> server = StartServer("tls");
  ASSERT_NE(server, nullptr);
  EXPECT_TRUE(Check(server->grpc_address(), TrustingTestCa()).ok());
  // The certificate names localhost too, so the name the client checks may be overridden to it.
  client::ChannelSecurity by_name = TrustingTestCa();
  by_name.server_name = "localhost";
  EXPECT_TRUE(Check(server->grpc_address(), by_name).ok());
}

TEST_F(TlsTest, TlsServerRefusesPlaintextClients) {
  std::unique_ptr<ServerProcess> server = StartServer("tls");
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(Check(server->grpc_address(), client::ChannelSecurity{}).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, ClientRefusesAServerItsCaDidNotSign) {
  std::unique_ptr<ServerProcess> server = StartServer("tls");
  ASSERT_NE(server, nullptr);
  client::ChannelSecurity other;
  other.ca_file = File("other-ca.pem");
  EXPECT_EQ(Check(server->grpc_address(), other).error_code(), grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, MutualTlsAcceptsAClientCertificateFromTheConfiguredCa) {
  std::unique_ptr<ServerProcess> server = StartServer("mtls");
  ASSERT_NE(server, nullptr);
  EXPECT_TRUE(Check(server->grpc_address(), WithClientCertificate("client")).ok());
}

TEST_F(TlsTest, MutualTlsRefusesClientsWithoutACertificate) {
  std::unique_ptr<ServerProcess> server = StartServer("mtls");
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(Check(server->grpc_address(), TrustingTestCa()).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, MutualTlsRefusesACertificateFromAnotherCa) {
  std::unique_ptr<ServerProcess> server = StartServer("mtls");
  ASSERT_NE(server, nullptr);
  EXPECT_EQ(Check(server->grpc_address(), WithClientCertificate("intruder")).error_code(),
            grpc::StatusCode::UNAVAILABLE);
}

TEST_F(TlsTest, ServerDoesNotStartWithAMissingCertificate) {
  const fs::path config = *dir_ / "missing_cert.yaml";
  std::ofstream(config) << "server:\n  tls:\n    mode: tls\n    cert_file: \"" << File("absent.pem")
                        << "\"\n    key_file: \"" << File("localhost.key") << "\"\n";
  absl::StatusOr<std::unique_ptr<ServerProcess>> server =
      ServerProcess::Start({"--config", config.string()});
  ASSERT_FALSE(server.ok());
  EXPECT_NE(server.status().message().find("absent.pem: cannot be opened"), std::string::npos)
      << server.status();
}

}  // namespace
}  // namespace hivt
