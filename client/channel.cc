#include "channel.h"

#include <utility>

namespace hivt::client {

void AddChannelSecurityOptions(CLI::App* command, ChannelSecurity& security) {
  command->add_flag("--tls", security.tls, "connect with TLS (trusting the system CAs)");
  command->add_option("--tls-ca", security.ca_file, "PEM CAs the server certificate must chain to")
      ->check(CLI::ExistingFile);
  command->add_option("--tls-cert", security.cert_file, "PEM client certificate (mutual TLS)")
      ->check(CLI::ExistingFile);
  command->add_option("--tls-key", security.key_file, "PEM private key of --tls-cert")
      ->check(CLI::ExistingFile);
  command->add_option("--tls-server-name", security.server_name,
                      "name to verify in the server certificate instead of the target's host");
}

absl::StatusOr<std::shared_ptr<grpc::Channel>> MakeChannel(const std::string& target,
                                                           const ChannelSecurity& security,
                                                           grpc::ChannelArguments args) {
  const bool tls = security.tls || !security.ca_file.empty() || !security.cert_file.empty() ||
                   !security.key_file.empty() || !security.server_name.empty();
  if (!tls) return grpc::CreateCustomChannel(target, grpc::InsecureChannelCredentials(), args);
  absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> credentials =
      service::MakeChannelCredentials({security.ca_file, security.cert_file, security.key_file});
  if (!credentials.ok()) return credentials.status();
  if (!security.server_name.empty()) {
    args.SetSslTargetNameOverride(security.server_name);
  }
  return grpc::CreateCustomChannel(target, *std::move(credentials), args);
}

}  // namespace hivt::client
