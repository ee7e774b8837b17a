// Little-endian byte writer/reader for the project's binary blob formats. The reader is
// bounds-checked: blobs come from untrusted clients.
#ifndef CLOUDGI_COMMON_BYTE_IO_H_
#define CLOUDGI_COMMON_BYTE_IO_H_

#include <bit>
#include <cstdint>
#include <cstring>
#include <string>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"

namespace cloudgi {

static_assert(std::endian::native == std::endian::little, "CloudGI blobs assume little-endian");

class ByteWriter {
 public:
  void PutBytes(const void* p, size_t n) { out_.append(static_cast<const char*>(p), n); }
  void PutU32(uint32_t v) { PutBytes(&v, 4); }
  void PutU16(uint16_t v) { PutBytes(&v, 2); }
  void PutFloats(const float* f, size_t n) { PutBytes(f, n * sizeof(float)); }
  std::string Take() && { return std::move(out_); }

 private:
  std::string out_;
};

class ByteReader {
 public:
  explicit ByteReader(absl::string_view in) : in_(in) {}
  absl::Status GetBytes(void* p, size_t n) {
    if (n > in_.size() - pos_) return absl::InvalidArgumentError("truncated blob");
    std::memcpy(p, in_.data() + pos_, n);
    pos_ += n;
    return absl::OkStatus();
  }
  absl::Status GetU32(uint32_t& v) { return GetBytes(&v, 4); }
  absl::Status GetU16(uint16_t& v) { return GetBytes(&v, 2); }
  absl::Status GetFloats(float* f, size_t n) { return GetBytes(f, n * sizeof(float)); }
  size_t remaining() const { return in_.size() - pos_; }

 private:
  absl::string_view in_;
  size_t pos_ = 0;
};

}  // namespace cloudgi

#endif  // CLOUDGI_COMMON_BYTE_IO_H_
