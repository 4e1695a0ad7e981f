// Transport security of the gRPC port and of channels to it: TLS, and mutual TLS where the server
// requires a client certificate signed by its configured CA. Files are PEM; each error names the
// file and what is wrong with it.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include <absl/status/statusor.h>
#include <grpcpp/security/credentials.h>
#include <grpcpp/security/server_credentials.h>

namespace hivt::service {

// How the gRPC port is secured (server.tls).
enum class TransportSecurity {
  kUnset,      // plaintext, allowed only on a loopback address: never exposed by omission
  kPlaintext,  // plaintext, deliberately (e.g. behind a TLS-terminating proxy)
  kTls,
  kMutualTls,  // clients must present a certificate signed by client_ca_file
};

// "plaintext" (also for kUnset: that is what it serves), "tls" or "mtls", as server.tls.mode reads.
const char* TransportSecurityName(TransportSecurity mode);

struct TlsConfig {
  TransportSecurity mode = TransportSecurity::kUnset;
  std::string cert_file;       // PEM certificate chain of the server
  std::string key_file;        // PEM private key
  std::string client_ca_file;  // mtls: PEM CAs the client certificates must chain to
};

struct ServerTlsFiles {
  std::filesystem::path cert_file;       // the server's certificate chain
  std::filesystem::path key_file;        // its private key
  std::filesystem::path client_ca_file;  // non-empty: mutual TLS, clients must chain to these CAs
};

// TLS server credentials; with client_ca_file, a client without a certificate that verifies
// against it is refused during the handshake.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTlsFiles& files);

// The credentials the gRPC port listens with under `tls`: insecure for plaintext (set or not),
// else MakeServerCredentials of its files.
absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> ListenCredentials(const TlsConfig& tls);

struct ChannelTlsFiles {
  std::filesystem::path ca_file;    // CAs that the server's certificate must chain to
  std::filesystem::path cert_file;  // with key_file: the client certificate for mutual TLS
  std::filesystem::path key_file;
};

// TLS channel credentials. An empty ca_file trusts gRPC's default roots.
absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const ChannelTlsFiles& files);

}  // namespace hivt::service
