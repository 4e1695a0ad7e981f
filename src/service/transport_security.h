// Transport security of the gRPC port and of channels to it: TLS, and mutual TLS where the server
// requires a client certificate signed by its configured CA. Files are PEM; each error names the
// file and what is wrong with it.
#pragma once

#include <filesystem>
#include <memory>

#include <absl/status/statusor.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/security/server_credentials.h>

namespace hivt::service {

struct ServerTlsFiles {
  std::filesystem::path cert_file;       // the server's certificate chain
  std::filesystem::path key_file;        // its private key
  std::filesystem::path client_ca_file;  // non-empty: mutual TLS, clients must chain to these CAs
};

// TLS server credentials; with client_ca_file, a client without a certificate that verifies
// against it is refused during the handshake.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTlsFiles& files);

struct ChannelTlsFiles {
  std::filesystem::path ca_file;    // CAs that the server's certificate must chain to
  std::filesystem::path cert_file;  // with key_file: the client certificate for mutual TLS
  std::filesystem::path key_file;
};

// TLS channel credentials. An empty ca_file trusts gRPC's default roots.
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const ChannelTlsFiles& files);

}  // namespace hivt::service
