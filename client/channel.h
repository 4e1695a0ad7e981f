// Channels from hivt-client to a server: plaintext, TLS or mutual TLS, chosen by the same flags on
// every subcommand.
#pragma once

#include <memory>
#include <string>

#include <CLI/CLI.hpp>
#include <absl/status/statusor.h>
#include <grpcpp/grpcpp.h>

#include "service/transport_security.h"

namespace hivt::client {

struct ChannelSecurity {
  bool tls = false;  // also implied by any of the files or the server name
  std::string ca_file;
  std::string cert_file;
  std::string key_file;
  std::string server_name;  // the name the server certificate must carry, if not the target's host
};

// --tls, --tls-ca, --tls-cert, --tls-key, --tls-server-name.
void AddChannelSecurityOptions(CLI::App* command, ChannelSecurity& security);

// A channel to `target`; fails when a TLS file cannot be read.
absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const std::string& target,
                                                           const ChannelSecurity& security,
                                                           grpc::ChannelArguments args);

}  // namespace hivt::client
