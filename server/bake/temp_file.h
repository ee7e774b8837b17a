// An unlinked temporary file for what a bake holds but need not keep resident (sun shadow
// caches over the budget, finished lightmaps): its pages are the kernel's page cache, which the
// kernel can write out and drop, not the bake's resident memory. Gone when closed, however the
// bake ends.
#ifndef CLOUDGI_SERVER_BAKE_TEMP_FILE_H_
#define CLOUDGI_SERVER_BAKE_TEMP_FILE_H_

#include <cstddef>
#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace cloudgi {

class TempFile {
 public:
  // Under $TMPDIR (else /tmp); `what` names the user in errors ("sun shadow cache").
  static absl::StatusOr<TempFile> Create(absl::string_view what);
  TempFile() = default;
  TempFile(TempFile&& other) noexcept;
  TempFile& operator=(TempFile&& other) noexcept;
  TempFile(const TempFile&) = delete;
  TempFile& operator=(const TempFile&) = delete;
  ~TempFile();

  bool open() const { return fd_ >= 0; }
  // `bytes` at byte `offset`; a failed write is RESOURCE_EXHAUSTED (most likely a full disk).
  absl::Status Write(int64_t offset, const void* data, size_t bytes) const;
  absl::Status Read(int64_t offset, void* data, size_t bytes) const;

 private:
  int fd_ = -1;
  std::string what_;
};

}  // namespace cloudgi

#endif  // CLOUDGI_SERVER_BAKE_TEMP_FILE_H_
