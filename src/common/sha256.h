// SHA-256 digests (OpenSSL) for content keys and provenance.
#pragma once

#include <filesystem>
#include <string>

#include <absl/status/statusor.h>
#include <absl/strings/string_view.h>

struct evp_md_ctx_st;  // OpenSSL's EVP_MD_CTX

namespace hivt {

std::string Sha256Hex(absl::string_view bytes);

// The digest of a whole file, lower-case hex; NOT_FOUND when it cannot be read.
absl::StatusOr<std::string> FileSha256Hex(const std::filesystem::path& path);

// The digest of bytes that arrive in pieces (a file streamed to a parser): Update with every piece
// in order, then HexDigest once. Not thread-safe.
class Sha256Hasher {
 public:
  Sha256Hasher();
  ~Sha256Hasher();
  Sha256Hasher(const Sha256Hasher&) = delete;
  Sha256Hasher& operator=(const Sha256Hasher&) = delete;

  void Update(absl::string_view bytes);
  // Lower-case hex of everything passed to Update; ends the digest (no Update after it).
  std::string HexDigest();

 private:
  evp_md_ctx_st* context_;
};

}  // namespace hivt
