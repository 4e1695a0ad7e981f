#include "service/transport_security.h"

#include <fstream>
#include <sstream>
#include <string>

#include <absl/strings/match.h>
#include <absl/strings/str_cat.h>

namespace hivt::service {
namespace {

// The file's text, which must hold at least one PEM block: gRPC itself would only fail later,
// at the first handshake, with a message that names no file.
absl::StatusOr<std::string> ReadPem(const std::filesystem::path& path, const char* what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return absl::NotFoundError(absl::StrCat(what, " file ", path.string(), ": cannot be opened"));
  }
  std::ostringstream text;
  text << in.rdbuf();
  std::string pem = text.str();
  if (!absl::StrContains(pem, "-----BEGIN ")) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " file ", path.string(), ": not PEM (no -----BEGIN line)"));
  }
  return pem;
}

}  // namespace

const char* TransportSecurityName(TransportSecurity mode) {
  return mode == TransportSecurity::kTls         ? "tls"
         : mode == TransportSecurity::kMutualTls ? "mtls"
                                                 : "plaintext";
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> MakeServerCredentials(
    const ServerTlsFiles& files) {
  absl::StatusOr<std::string> cert = ReadPem(files.cert_file, "certificate");
  if (!cert.ok()) return cert.status();
  absl::StatusOr<std::string> key = ReadPem(files.key_file, "private key");
  if (!key.ok()) return key.status();
  grpc::SslServerCredentialsOptions options(GRPC_SSL_DONT_REQUEST_CLIENT_CERTIFICATE);
  options.pem_key_cert_pairs.push_back({*key, *cert});
  if (!files.client_ca_file.empty()) {
    absl::StatusOr<std::string> ca = ReadPem(files.client_ca_file, "client CA");
    if (!ca.ok()) return ca.status();
    options.pem_root_certs = *ca;
    options.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(options);
}

absl::StatusOr<std::shared_ptr<grpc::ServerCredentials>> ListenCredentials(const TlsConfig& tls) {
  switch (tls.mode) {
    case TransportSecurity::kUnset:
    case TransportSecurity::kPlaintext:
      return grpc::InsecureServerCredentials();
    case TransportSecurity::kTls:
      return MakeServerCredentials({tls.cert_file, tls.key_file, {}});
    case TransportSecurity::kMutualTls:
      return MakeServerCredentials({tls.cert_file, tls.key_file, tls.client_ca_file});
  }
  return absl::InternalError("unknown transport security mode");
}

absl::StatusOr<std::shared_ptr<grpc::ChannelCredentials>> MakeChannelCredentials(
    const ChannelTlsFiles& files) {
  grpc::SslCredentialsOptions options;
  if (!files.ca_file.empty()) {
    absl::StatusOr<std::string> ca = ReadPem(files.ca_file, "CA");
    if (!ca.ok()) return ca.status();
    options.pem_root_certs = *ca;
  }
  if (files.cert_file.empty() != files.key_file.empty()) {
    return absl::InvalidArgumentError("client certificate and private key: give both or neither");
  }
  if (!files.cert_file.empty()) {
    absl::StatusOr<std::string> cert = ReadPem(files.cert_file, "certificate");
    if (!cert.ok()) return cert.status();
    absl::StatusOr<std::string> key = ReadPem(files.key_file, "private key");
    if (!key.ok()) return key.status();
    options.pem_cert_chain = *cert;
    options.pem_private_key = *key;
  }
  return grpc::SslCredentials(options);
}

}  // namespace hivt::service
