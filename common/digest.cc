#include "common/digest.h"

#include <openssl/evp.h>

#include "absl/strings/str_cat.h"
#include "common/check.h"

namespace cloudgi {

std::string Digest::ToString() const { return absl::StrCat(hash, "/", size); }

Sha256::Sha256() : ctx_(EVP_MD_CTX_new()) {
  CHECK(ctx_ != nullptr);
  CHECK(EVP_DigestInit_ex(static_cast<EVP_MD_CTX*>(ctx_), EVP_sha256(), nullptr) == 1);
}

Sha256::~Sha256() { EVP_MD_CTX_free(static_cast<EVP_MD_CTX*>(ctx_)); }

void Sha256::Update(const void* data, size_t size) {
  CHECK(!finished_);
  CHECK(EVP_DigestUpdate(static_cast<EVP_MD_CTX*>(ctx_), data, size) == 1);
}

std::string Sha256::FinishHex() {
  CHECK(!finished_);
  finished_ = true;
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  CHECK(EVP_DigestFinal_ex(static_cast<EVP_MD_CTX*>(ctx_), md, &len) == 1);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out(len * 2, '0');
  for (unsigned int i = 0; i < len; ++i) {
    out[2 * i] = kHex[md[i] >> 4];
    out[2 * i + 1] = kHex[md[i] & 15];
  }
  return out;
}

std::string Sha256Hex(absl::string_view bytes) {
  Sha256 h;
  h.Update(bytes);
  return h.FinishHex();
}

Digest DigestOf(absl::string_view bytes) {
  return Digest{Sha256Hex(bytes), static_cast<int64_t>(bytes.size())};
}

std::string LightmapSetFingerprint(const std::map<std::string, std::string>& model_digests) {
  Sha256 h;
  for (const auto& [id, digest] : model_digests) h.Update(absl::StrCat(id, " ", digest, "\n"));
  return h.FinishHex();
}

bool IsValidHash(absl::string_view hash) {
  if (hash.size() != 64) return false;
  for (char c : hash) {
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

}  // namespace cloudgi
