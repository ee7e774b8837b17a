// Content addresses: SHA-256 (OpenSSL) as lowercase hex plus the byte length.
#ifndef CLOUDGI_COMMON_DIGEST_H_
#define CLOUDGI_COMMON_DIGEST_H_

#include <cstdint>
#include <map>
#include <span>
#include <string>

#include "absl/strings/string_view.h"

namespace cloudgi {

struct Digest {
  std::string hash;  // 64 lowercase hex characters; empty = "no blob"
  int64_t size = 0;

  bool empty() const { return hash.empty(); }
  bool operator==(const Digest&) const = default;
  auto operator<=>(const Digest&) const = default;
  std::string ToString() const;  // "hash/size"
};

// Incremental SHA-256 for streamed data.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(const Sha256&) = delete;
  Sha256& operator=(const Sha256&) = delete;
  void Update(const void* data, size_t size);
  void Update(absl::string_view s) { Update(s.data(), s.size()); }
  std::string FinishHex();  // may be called once

 private:
  void* ctx_;  // EVP_MD_CTX*
  bool finished_ = false;
};

std::string Sha256Hex(absl::string_view bytes);
Digest DigestOf(absl::string_view bytes);
// True for 64 lowercase hex characters (what a digest hash must look like on the wire).
bool IsValidHash(absl::string_view hash);

// A set of lightmaps as one hash (BakeRequest.known_fingerprint): SHA-256 hex of
// "<model id> <digest hash>\n" per entry, in model id order.
std::string LightmapSetFingerprint(const std::map<std::string, std::string>& model_digests);

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_DIGEST_H_
